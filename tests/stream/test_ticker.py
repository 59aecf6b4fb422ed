"""The deadline schedule, on a fake clock (timing itself is measured by `modman stream-check`)."""

from __future__ import annotations

import threading

import pytest

from modman.errors import ConfigurationError
from modman.stream import ticker as ticker_module
from modman.stream.ticker import Ticker


class FakeClock:
    """``time.monotonic`` / ``time.sleep`` stand-ins; work done by the caller is ``advance``."""

    def __init__(self) -> None:
        self.now = 100.0
        self.sleeps: list[float] = []

    def monotonic(self) -> float:
        return self.now

    def sleep(self, dt: float) -> None:
        self.sleeps.append(dt)
        self.now += dt

    def advance(self, dt: float) -> None:
        self.now += dt


@pytest.fixture
def clock(monkeypatch: pytest.MonkeyPatch) -> FakeClock:
    fake = FakeClock()
    monkeypatch.setattr(ticker_module, "time", fake)
    return fake


def test_deadlines_do_not_drift_with_the_work(clock: FakeClock) -> None:
    ticker = Ticker(100.0)
    times = []
    for _ in range(50):
        ticker.wait()
        times.append(clock.now)
        clock.advance(0.0037)  # work per tick
    assert times[-1] == pytest.approx(100.0 + 49 * 0.01, abs=1e-9)
    assert ticker.tick == 49 and ticker.skipped == 0


def test_late_ticks_are_skipped_and_counted_not_bunched(clock: FakeClock) -> None:
    ticker = Ticker(100.0)
    ticker.wait()
    clock.advance(0.0555)  # a stall of five and a half periods
    ticker.wait()
    assert ticker.tick == 5 and ticker.skipped == 4  # ticks 1..4 skipped, tick 5 runs at once
    assert clock.now == pytest.approx(100.0555)
    ticker.wait()
    assert ticker.tick == 6 and clock.now == pytest.approx(100.06)


def test_one_late_tick_still_runs(clock: FakeClock) -> None:
    ticker = Ticker(100.0)
    ticker.wait()
    clock.advance(0.015)  # late for tick 1 by half a period
    ticker.wait()
    assert ticker.tick == 1 and ticker.skipped == 0


def test_stop_event_ends_the_wait() -> None:
    stop = threading.Event()
    ticker = Ticker(1.0)
    assert ticker.wait(stop)
    stop.set()
    assert not ticker.wait(stop)  # returns at once instead of sleeping a second


@pytest.mark.parametrize("rate", [0, -5, float("nan"), float("inf"), 1e9, True, "100"])
def test_rate_must_be_sane(rate: object) -> None:
    with pytest.raises(ConfigurationError, match="rate"):
        Ticker(rate)  # type: ignore[arg-type]


def test_numpy_numbers_are_rates() -> None:
    import numpy as np

    assert Ticker(np.float32(50.0)).period == pytest.approx(0.02)  # type: ignore[arg-type]
