"""The exception hierarchy of modman.

Every error that bad input can cause is a :class:`ModmanError` subclass whose message is one
line naming what is wrong and where (which code, which key, which position), so the CLI can
print it as ``error: <message>`` and exit with status 2.
"""

from __future__ import annotations

from collections.abc import Iterable

__all__ = [
    "AssemblyError",
    "CatalogError",
    "CodeError",
    "ConfigurationError",
    "ModmanError",
    "UnknownModuleError",
    "UnknownNameError",
]


class ModmanError(Exception):
    """Base class of every error modman raises on bad input."""


class CatalogError(ModmanError):
    """A module catalog file is malformed (missing key, bad value, joint graph not a tree)."""


class CodeError(ModmanError):
    """A connection code string is malformed or inconsistent with the catalog."""


class UnknownModuleError(CodeError):
    """A module ID that the catalog does not hold."""


class AssemblyError(ModmanError):
    """An assembly (from codes or from a file) is not a valid tree of modules."""


class ConfigurationError(ModmanError):
    """A joint configuration or array argument has the wrong shape or non-numeric values."""


class UnknownNameError(ModmanError):
    """A name (end effector, joint, link, option value) that is not one of the valid ones."""


def one_of(valid: Iterable[object], limit: int = 12) -> str:
    """Format a list of valid alternatives for an error message, e.g. ``one of: a, b, c``."""
    items = [str(v) for v in valid]
    if not items:
        return "none are available"
    shown = ", ".join(items[:limit])
    more = f", ... ({len(items) - limit} more)" if len(items) > limit else ""
    return f"one of: {shown}{more}"
