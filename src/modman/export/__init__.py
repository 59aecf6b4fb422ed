"""Exporters: URDF (:mod:`modman.export.urdf`)."""

from modman.export.urdf import to_urdf, write_urdf

__all__ = ["to_urdf", "write_urdf"]
