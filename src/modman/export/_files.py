"""What the exporters share: checked names and file writes that fail with one clear line."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from modman.errors import ConfigurationError, ModmanError
from modman.validate import shown

__all__ = ["check_name", "remaining_mass", "write_document"]


def check_name(name: object) -> str:
    """The robot or model name: a non-empty string."""
    if not isinstance(name, str) or not name.strip():
        raise ConfigurationError(f"name must be a non-empty string, got {shown(name, 40)}")
    return name


def remaining_mass(
    mass: float, com: NDArray[np.float64], parts: Sequence[tuple[float, NDArray[np.float64]]], where: str
) -> tuple[float, NDArray[np.float64]]:
    """The mass and centre of mass left to a body when ``parts`` of it get bodies of their own.

    ``parts`` are ``(mass, centre)`` in the body's frame. The total mass and its first moment are
    kept, so gravity loads are the same with the parts as separate bodies (at those centres) as
    with one body (the gripper's jaws at zero travel: statics equals pinocchio on the URDF). The
    rotational inertia is kept as it was (an approximation: the parts are small).

    Raises:
        ConfigurationError: The parts weigh as much as the body or more.
    """
    m_parts = sum(m for m, _ in parts)
    rest = mass - m_parts
    if not rest > 0.0:
        raise ConfigurationError(
            f"{where}: its moving parts weigh {m_parts:g} kg, not less than the module's {mass:g} kg"
        )
    first = mass * np.asarray(com, dtype=np.float64) - sum((m * np.asarray(c) for m, c in parts), np.zeros(3))
    return rest, first / rest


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
