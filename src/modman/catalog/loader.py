"""Reading ``modman-catalog/1`` YAML files into a :class:`~modman.catalog.schema.Catalog`.

Every problem is reported as a :class:`~modman.errors.CatalogError` naming the file, the module
and the key, e.g. ``catalog.yaml, module '211', joint 'j1': 'axis' must be unit length``.
"""

from __future__ import annotations

import functools
import math
import os
import re
from collections.abc import Mapping
from importlib import resources
from pathlib import Path
from types import MappingProxyType
from typing import Any

import yaml

from modman.validate import is_finite_real, shown
from modman.catalog.geometry import parse_geometry
from modman.catalog.schema import (
    JOINT_TYPES,
    MODULE_KINDS,
    Catalog,
    Frame,
    JointLimits,
    JointSpec,
    ModuleSpec,
    check_unit,
)
from modman.errors import CatalogError, ConfigurationError, ModmanError, one_of

__all__ = ["SCHEMA", "builtin_catalog", "catalog_from_dict", "load_catalog"]

SCHEMA = "modman-catalog/1"
_ID = re.compile(r"^[0-9]{3}$")
_JOINT_KEYS = {"name", "type", "parent", "child", "axis", "point", "limits"}
_FRAME_KEYS = {"name", "link", "xyz", "rpy"}
_LIMIT_KEYS = {"lower", "upper", "velocity", "effort"}
_MODULE_KEYS = {"name", "kind", "mass", "links", "joints", "ports", "tcp", "geometry"}

try:  # libyaml is several times faster; the pure-Python loader is the fallback.
    _BaseLoader: type = yaml.CSafeLoader
except AttributeError:  # pragma: no cover - depends on how PyYAML was built
    _BaseLoader = yaml.SafeLoader


class _UniqueKeyLoader(_BaseLoader):  # type: ignore[misc, valid-type]
    """A safe loader that rejects duplicate mapping keys (PyYAML keeps the last one silently)."""


def _construct_mapping(loader: Any, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
    loader.flatten_mapping(node)
    out: dict[Any, Any] = {}
    for key_node, value_node in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in out:
            line = key_node.start_mark.line + 1
            raise CatalogError(f"duplicate key {key!r} at line {line}")
        out[key] = loader.construct_object(value_node, deep=deep)
    return out


_UniqueKeyLoader.add_constructor(
    yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG,
    _construct_mapping,
)


def read_yaml(text: str, where: str) -> Any:
    """Parse YAML text, turning syntax errors into one-line :class:`CatalogError` messages."""
    try:
        return yaml.load(text, Loader=_UniqueKeyLoader)
    except CatalogError as exc:
        raise CatalogError(f"{where}: {exc}") from None
    except RecursionError:
        raise CatalogError(f"{where}: not valid YAML: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise CatalogError(f"{where}: not valid YAML{at}: {problem}") from None


def load_catalog(path: str | Path | None = None) -> Catalog:
    """Load a catalog file, or the built-in ModMan catalog when ``path`` is ``None``.

    Raises:
        CatalogError: The file cannot be read or is not a valid ``modman-catalog/1`` document.
    """
    if path is None:
        return builtin_catalog()
    if not isinstance(path, str | os.PathLike):
        raise CatalogError(f"a catalog path must be a str or a path, got {type(path).__name__}")
    p = Path(path)
    try:
        text = p.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise CatalogError(f"cannot read catalog {str(p)!r}: {exc.__class__.__name__}: {exc}") from None
    return catalog_from_dict(read_yaml(text, p.name), source=p.name)


def as_catalog(catalog: object) -> Catalog:
    """``catalog`` itself, or the built-in catalog for ``None``.

    Raises:
        ConfigurationError: ``catalog`` is something else (a path, say: :func:`load_catalog`
            reads a file).
    """
    if catalog is None:
        return builtin_catalog()
    if not isinstance(catalog, Catalog):
        raise ConfigurationError(
            "catalog must be a Catalog (modman.catalog.load_catalog reads a file), "
            f"got {type(catalog).__name__}"
        )
    return catalog


@functools.cache
def builtin_catalog() -> Catalog:
    """The built-in catalog ``modman.yaml`` (the ModMan family of the paper), loaded once."""
    text = resources.files("modman.catalog").joinpath("modman.yaml").read_text(encoding="utf-8")
    return catalog_from_dict(read_yaml(text, "modman.yaml"), source="modman.yaml")


def catalog_from_dict(data: Any, *, source: str = "<memory>") -> Catalog:
    """Validate a parsed ``modman-catalog/1`` document and build the :class:`Catalog`."""
    if not isinstance(data, Mapping):
        raise CatalogError(f"{source}: a catalog must be a mapping with keys 'schema' and 'modules'")
    if "schema" not in data:
        raise CatalogError(f"{source}: missing key 'schema' (expected {SCHEMA!r})")
    if data["schema"] != SCHEMA:
        raise CatalogError(f"{source}: unsupported 'schema' {data['schema']!r}, expected {SCHEMA!r}")
    modules = data.get("modules")
    if not isinstance(modules, Mapping) or not modules:
        raise CatalogError(f"{source}: 'modules' must be a non-empty mapping from module ID to module")
    out: dict[str, ModuleSpec] = {}
    names: dict[str, str] = {}
    for key, entry in modules.items():
        if not isinstance(key, str):
            raise CatalogError(
                f'{source}: module ID {key!r} must be a quoted three-digit string such as "002" '
                "(unquoted, YAML reads 002 as the integer 2)"
            )
        if not _ID.match(key):
            raise CatalogError(f"{source}: module ID {key!r} must be exactly three digits")
        where = f"{source}, module {key!r}"
        try:
            spec = _module(key, entry, where)
        except CatalogError as exc:
            msg = str(exc)
            raise CatalogError(msg if msg.startswith(source) else f"{source}, {msg}") from None
        if spec.name in names:
            raise CatalogError(f"{where}: 'name' {spec.name!r} is also used by module {names[spec.name]!r}")
        names[spec.name] = key
        out[key] = spec
    return Catalog(out, source=source)


# --- field readers ---------------------------------------------------------------------------


def _require(entry: Mapping[str, Any], key: str, where: str) -> Any:
    if key not in entry:
        raise CatalogError(f"{where}: missing key {key!r}")
    return entry[key]


def _check_keys(entry: Mapping[str, Any], allowed: set[str], where: str) -> None:
    for key in entry:
        if key not in allowed:
            raise CatalogError(f"{where}: unknown key {key!r}, {one_of(sorted(allowed))}")


def _number(value: Any, where: str, key: str) -> float:
    if not is_finite_real(value):
        raise CatalogError(f"{where}: {key!r} must be a finite number, got {shown(value, 40)}")
    return float(value)


def _vector(value: Any, where: str, key: str) -> tuple[float, float, float]:
    if not isinstance(value, list | tuple) or len(value) != 3:
        raise CatalogError(f"{where}: {key!r} must be a list of 3 numbers, got {value!r}")
    x, y, z = (_number(v, where, key) for v in value)
    return (x, y, z)


def _name(value: Any, where: str, key: str) -> str:
    if not isinstance(value, str) or not value or not re.match(r"^[A-Za-z0-9_.\-]+$", value):
        raise CatalogError(
            f"{where}: {key!r} must be a non-empty name of letters, digits, '_', '-' or '.', got {value!r}"
        )
    return value


def _frame(entry: Any, where: str) -> Frame:
    if not isinstance(entry, Mapping):
        raise CatalogError(f"{where}: must be a mapping with keys name, link, xyz, rpy")
    _check_keys(entry, _FRAME_KEYS, where)
    return Frame(
        name=_name(_require(entry, "name", where), where, "name"),
        link=_name(_require(entry, "link", where), where, "link"),
        xyz=_vector(_require(entry, "xyz", where), where, "xyz"),
        rpy=_vector(_require(entry, "rpy", where), where, "rpy"),
    )


def _limits(entry: Any, where: str) -> JointLimits:
    if not isinstance(entry, Mapping):
        raise CatalogError(f"{where}: 'limits' must be a mapping with keys lower, upper, velocity, effort")
    _check_keys(entry, _LIMIT_KEYS, f"{where}, limits")
    lower = _number(_require(entry, "lower", f"{where}, limits"), where, "lower")
    upper = _number(_require(entry, "upper", f"{where}, limits"), where, "upper")
    if lower > upper:
        raise CatalogError(f"{where}: limits 'lower' {lower} is above 'upper' {upper}")
    extra = {}
    for key in ("velocity", "effort"):
        if key in entry and entry[key] is not None:
            v = _number(entry[key], where, key)
            if v <= 0:
                raise CatalogError(f"{where}: limits {key!r} must be positive, got {v}")
            extra[key] = v
    return JointLimits(lower=lower, upper=upper, **extra)


def _joint(entry: Any, where: str) -> JointSpec:
    if not isinstance(entry, Mapping):
        raise CatalogError(f"{where}: must be a mapping with keys name, type, parent, child, axis")
    name = _name(_require(entry, "name", where), where, "name")
    where = f"{where} {name!r}"
    _check_keys(entry, _JOINT_KEYS, where)
    jtype = _require(entry, "type", where)
    if jtype not in JOINT_TYPES:
        raise CatalogError(f"{where}: 'type' {jtype!r} is not {one_of(JOINT_TYPES)}")
    axis = _vector(_require(entry, "axis", where), where, "axis")
    check_unit(axis, where)
    point: tuple[float, float, float] | None
    if jtype == "revolute":
        point = _vector(_require(entry, "point", where), where, "point")
    else:
        if "point" in entry:
            raise CatalogError(f"{where}: a prismatic joint takes no 'point' (its screw is (0, axis))")
        point = None
    if "limits" in entry:
        limits = _limits(entry["limits"], where)
    elif jtype == "revolute":
        limits = JointLimits(lower=-math.pi, upper=math.pi)
    else:
        raise CatalogError(f"{where}: a prismatic joint needs 'limits' (there is no natural default range)")
    return JointSpec(
        name=name,
        type=jtype,
        parent=_name(_require(entry, "parent", where), where, "parent"),
        child=_name(_require(entry, "child", where), where, "child"),
        axis=axis,
        point=point,
        limits=limits,
    )


def _module(module_id: str, entry: Any, where: str) -> ModuleSpec:
    if not isinstance(entry, Mapping):
        raise CatalogError(f"{where}: must be a mapping with keys name, kind, links, ports")
    name = _name(_require(entry, "name", where), where, "name")
    kind = _require(entry, "kind", where)
    if kind not in MODULE_KINDS:
        raise CatalogError(f"{where}: 'kind' {kind!r} is not {one_of(MODULE_KINDS)}")
    links = _require(entry, "links", where)
    if not isinstance(links, list) or not links:
        raise CatalogError(f"{where}: 'links' must be a non-empty list of link names")
    links_t = tuple(_name(v, where, "links") for v in links)
    repeated = sorted({name for name in links_t if links_t.count(name) > 1})
    if repeated:  # before the geometry and joints, whose errors would name the wrong problem
        raise CatalogError(f"{where}: 'links' names {', '.join(map(repr, repeated))} more than once")
    joints_raw = entry.get("joints", []) or []
    if not isinstance(joints_raw, list):
        raise CatalogError(f"{where}: 'joints' must be a list")
    joints = tuple(_joint(j, f"{where}, joint") for j in joints_raw)
    if len({j.name for j in joints}) != len(joints):
        raise CatalogError(f"{where}: duplicate joint name in 'joints'")
    ports_raw = _require(entry, "ports", where)
    if not isinstance(ports_raw, list) or not ports_raw:
        raise CatalogError(f"{where}: 'ports' must be a non-empty list of ports")
    ports = tuple(_frame(p, f"{where}, port {i}") for i, p in enumerate(ports_raw))
    if len({p.name for p in ports}) != len(ports):
        raise CatalogError(f"{where}: duplicate port name in 'ports'")
    P = len(ports)
    if kind == "end_effector" and P != 1:
        raise CatalogError(f"{where}: an end effector has exactly one port, this one has {P}")
    if kind == "base" and P > 9:
        raise CatalogError(f"{where}: a base has at most 9 ports (one branch digit), this one has {P}")
    if kind != "base" and P > 3:
        raise CatalogError(
            f"{where}: a non-base module has at most 3 ports (P(P-1) <= 9 branches), this one has {P}"
        )
    tcp = None
    if entry.get("tcp") is not None:
        if kind != "end_effector":
            raise CatalogError(f"{where}: 'tcp' is for end effectors only, this module is kind {kind!r}")
        tcp_raw = entry["tcp"]
        if isinstance(tcp_raw, Mapping) and "name" not in tcp_raw:
            tcp_raw = {"name": "tcp", **tcp_raw}
        tcp = _frame(tcp_raw, f"{where}, tcp")
    mass = None
    if entry.get("mass") is not None:
        mass = _number(entry["mass"], where, "mass")
        if mass <= 0:
            raise CatalogError(f"{where}: 'mass' must be positive, got {mass}")
    geometry = parse_geometry(entry["geometry"], links_t, where) if entry.get("geometry") else {}
    extra = {k: v for k, v in entry.items() if k not in _MODULE_KEYS}
    try:
        return ModuleSpec(
            id=module_id,
            name=name,
            kind=kind,
            links=links_t,
            joints=joints,
            ports=ports,
            tcp=tcp,
            mass=mass,
            geometry=MappingProxyType(geometry),
            extra=MappingProxyType(extra),
        )
    except ModmanError as exc:
        msg = str(exc)
        raise CatalogError(msg.replace(f"module {module_id!r}", where, 1)) from None
