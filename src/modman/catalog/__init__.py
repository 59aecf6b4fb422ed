"""Module catalogs: the intrinsic parameters of every module, read from ``modman-catalog/1`` YAML."""

from modman.catalog.loader import SCHEMA, as_catalog, builtin_catalog, catalog_from_dict, load_catalog
from modman.catalog.schema import (
    FALLBACK_PEAK_RATIO,
    ActuatorSpec,
    Branch,
    Catalog,
    Frame,
    JointLimits,
    JointRating,
    JointSpec,
    ModuleKind,
    ModuleSpec,
    PIDSpec,
    joint_rating,
)

__all__ = [
    "FALLBACK_PEAK_RATIO",
    "SCHEMA",
    "ActuatorSpec",
    "Branch",
    "Catalog",
    "Frame",
    "JointLimits",
    "JointRating",
    "JointSpec",
    "ModuleKind",
    "ModuleSpec",
    "PIDSpec",
    "as_catalog",
    "builtin_catalog",
    "catalog_from_dict",
    "joint_rating",
    "load_catalog",
]
