"""Errors of the slave/master bus."""

from __future__ import annotations

from modman.errors import ModmanError

__all__ = ["BusError"]


class BusError(ModmanError):
    """A bus problem: a bad code from a slave, an impossible connection, a faulted master."""
