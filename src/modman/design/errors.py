"""Errors of the assembly search: bad task files, unreachable schedulers, failed evaluations."""

from __future__ import annotations

from modman.errors import ModmanError
from modman.validate import shown

__all__ = ["DesignError", "SchedulerError", "TaskError", "shown"]


class DesignError(ModmanError):
    """The assembly search cannot run as asked (bad option values, an empty search space)."""


class TaskError(DesignError):
    """A task file is malformed: the message names the file, the entry and the key."""


class SchedulerError(DesignError):
    """A Dask scheduler cannot be reached or a cluster cannot be started."""
