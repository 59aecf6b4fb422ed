"""Viewer tests start viser servers on free ports; every one must be closed by its test."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest


def _ours() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith(("modman-viz", "modman-stream"))]


@pytest.fixture(autouse=True, scope="module")
def no_leaked_threads() -> Iterator[None]:
    yield
    deadline = time.monotonic() + 3.0
    while _ours() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _ours() == [], "a viewer or stream was left running"
