"""Exporters: URDF (:mod:`modman.export.urdf`), MJCF (:mod:`modman.export.mjcf`)."""

from modman.export.mjcf import to_mjcf, write_mjcf
from modman.export.urdf import to_urdf, write_urdf

__all__ = ["to_mjcf", "to_urdf", "write_mjcf", "write_urdf"]
