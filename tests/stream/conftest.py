"""Every stream test module must stop its own threads: checked after each module."""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest


def _stream_threads() -> list[str]:
    return [t.name for t in threading.enumerate() if t.name.startswith("modman-stream")]


@pytest.fixture(autouse=True, scope="module")
def no_leaked_threads() -> Iterator[None]:
    yield
    deadline = time.monotonic() + 3.0
    while _stream_threads() and time.monotonic() < deadline:
        time.sleep(0.02)
    assert _stream_threads() == [], "a stream server or client was left running"
