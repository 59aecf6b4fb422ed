"""Module catalogs: the intrinsic parameters of every module, read from ``modman-catalog/1`` YAML."""

from modman.catalog.loader import SCHEMA, as_catalog, builtin_catalog, catalog_from_dict, load_catalog
from modman.catalog.schema import (
    Branch,
    Catalog,
    Frame,
    JointLimits,
    JointSpec,
    ModuleKind,
    ModuleSpec,
)

__all__ = [
    "SCHEMA",
    "Branch",
    "Catalog",
    "Frame",
    "JointLimits",
    "JointSpec",
    "ModuleKind",
    "ModuleSpec",
    "as_catalog",
    "builtin_catalog",
    "catalog_from_dict",
    "load_catalog",
]
