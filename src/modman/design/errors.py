"""Errors of the assembly search: bad task files, unreachable schedulers, failed evaluations."""

from __future__ import annotations

from modman.errors import ModmanError

__all__ = ["DesignError", "SchedulerError", "TaskError", "shown"]


def shown(value: object, width: int = 60) -> str:
    """``repr(value)`` for an error message, at most ``width`` characters; an integer too large
    for ``repr`` (past 4300 digits Python refuses, and raises ValueError) by its size."""
    if isinstance(value, int) and not -(10**18) < value < 10**18:
        return f"an integer of {value.bit_length()} bits"
    return f"{value!r:.{width}}"


class DesignError(ModmanError):
    """The assembly search cannot run as asked (bad option values, an empty search space)."""


class TaskError(DesignError):
    """A task file is malformed: the message names the file, the entry and the key."""


class SchedulerError(DesignError):
    """A Dask scheduler cannot be reached or a cluster cannot be started."""
