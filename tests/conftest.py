"""Shared fixtures: the catalogs used across the suite, and hypothesis settings."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from hypothesis import HealthCheck, settings

from modman.catalog import Catalog, builtin_catalog, load_catalog

DATA = Path(__file__).parent / "data"

settings.register_profile(
    "modman",
    deadline=None,
    max_examples=60,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)
settings.load_profile("modman")


@pytest.fixture(scope="session")
def builtin() -> Catalog:
    return builtin_catalog()


@pytest.fixture(scope="session")
def test_catalog() -> Catalog:
    return load_catalog(DATA / "test_catalog.yaml")


@pytest.fixture(scope="session")
def conformance_catalog() -> Catalog:
    return load_catalog(DATA / "conformance" / "catalog.yaml")


@pytest.fixture(scope="session")
def conformance_cases() -> list[dict[str, Any]]:
    return json.loads((DATA / "conformance" / "cases.json").read_text())["cases"]  # type: ignore[no-any-return]
