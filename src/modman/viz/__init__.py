"""The browser viewer and configurator (viser): ``modman view``.

:class:`~modman.viz.viewer.Viewer` is imported lazily, so importing :mod:`modman.viz.configurator`
(pure assembly editing) does not import viser.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from modman.viz.viewer import Viewer

__all__ = ["Viewer"]


def __getattr__(name: str) -> Any:
    if name == "Viewer":
        from modman.viz.viewer import Viewer

        return Viewer
    raise AttributeError(f"module 'modman.viz' has no attribute {name!r}")
