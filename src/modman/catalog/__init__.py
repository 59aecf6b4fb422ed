"""Module catalogs: the intrinsic parameters of every module, read from ``modman-catalog/1`` YAML."""

from modman.catalog import schema
from modman.catalog.loader import SCHEMA, as_catalog, builtin_catalog, catalog_from_dict, load_catalog
from modman.catalog.schema import FALLBACK_PEAK_RATIO as FALLBACK_PEAK_RATIO
from modman.catalog.schema import ActuatorSpec as ActuatorSpec
from modman.catalog.schema import Branch as Branch
from modman.catalog.schema import Catalog as Catalog
from modman.catalog.schema import Frame as Frame
from modman.catalog.schema import GripperContact as GripperContact
from modman.catalog.schema import GripperSpec as GripperSpec
from modman.catalog.schema import JawSpec as JawSpec
from modman.catalog.schema import JointLimits as JointLimits
from modman.catalog.schema import JointRating as JointRating
from modman.catalog.schema import JointSpec as JointSpec
from modman.catalog.schema import Mimic as Mimic
from modman.catalog.schema import ModuleKind as ModuleKind
from modman.catalog.schema import ModuleSpec as ModuleSpec
from modman.catalog.schema import PIDSpec as PIDSpec
from modman.catalog.schema import joint_rating as joint_rating

# The schema's names are listed once, in modman.catalog.schema.__all__ (re-exported above with
# redundant aliases, the explicit re-export form linters and type checkers read).
__all__ = ["SCHEMA", "as_catalog", "builtin_catalog", "catalog_from_dict", "load_catalog"]
__all__ += schema.__all__
