"""What the exporters share: checked names and file writes that fail with one clear line."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from modman.errors import ConfigurationError, ModmanError
from modman.validate import shown

__all__ = ["check_name", "write_document"]


def check_name(name: object) -> str:
    """The robot or model name: a non-empty string."""
    if not isinstance(name, str) or not name.strip():
        raise ConfigurationError(f"name must be a non-empty string, got {shown(name, 40)}")
    return name


def write_document(
    path: str | Path, render: Callable[[], str], *, before: Callable[[], object] | None = None
) -> Path:
    """Write ``render()`` to ``path`` (after ``before()``, e.g. mesh files next to it).

    Raises:
        ModmanError: The directory does not exist or a file cannot be written.
    """
    p = Path(path)
    if not p.parent.is_dir():
        raise ModmanError(f"cannot write {str(p)!r}: directory {str(p.parent)!r} does not exist")
    try:
        if before is not None:
            before()
        p.write_text(render(), encoding="utf-8")
    except OSError as exc:
        raise ModmanError(f"cannot write {str(exc.filename or p)!r}: {exc.strerror or exc}") from None
    return p
