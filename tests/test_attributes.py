"""modman._attributes.Attribute: a typed read-only property declared in one line."""

from __future__ import annotations

import pytest

from modman._attributes import Attribute
from modman.stream.ticker import Ticker


class _Counter:
    def __init__(self) -> None:
        self._n = 3

    n = Attribute[int](lambda self: self._n, "How many.")


def test_reads_the_expression_refuses_assignment_and_keeps_its_docstring() -> None:
    c = _Counter()
    assert c.n == 3
    c._n = 4
    assert c.n == 4  # computed on every read, not cached
    with pytest.raises(AttributeError, match="has no setter"):
        c.n = 5  # type: ignore[misc]
    assert isinstance(_Counter.n, property) and _Counter.n.__doc__ == "How many."
    assert Ticker.period.__doc__ == "Seconds between ticks." and Ticker(50.0).period == 0.02
