"""Reading ``modman-catalog/1`` YAML files into a :class:`~modman.catalog.schema.Catalog`.

The format is declared once, as the msgspec structs at the end of this module (the pattern of
:mod:`modman.fileschema`); the top level (``schema``, ``modules``) is read here by hand because
its keys are module IDs, which the messages name. Every problem is reported as a
:class:`~modman.errors.CatalogError` naming the file, the module and the key, e.g.
``catalog.yaml, module '211', joint 'j1': 'axis' must be unit length``.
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
from typing import Annotated, Any, ClassVar

import msgspec
import yaml

from modman.catalog.geometry import Cylinder, Shape, Sphere
from modman.catalog.schema import (
    ActuatorSpec,
    Catalog,
    Frame,
    GripperContact,
    GripperSpec,
    JawSpec,
    JointLimits,
    JointSpec,
    JointType,
    Mimic,
    ModuleKind,
    ModuleSpec,
    PIDSpec,
)
from modman.errors import CatalogError, ConfigurationError, ModmanError, one_of
from modman.fileschema import (
    ID_PATTERN,
    Finite,
    Fraction,
    Name,
    NonEmpty,
    NonNegative,
    Positive,
    Schema,
    Vec3,
    convert,
    read_text,
)

__all__ = ["SCHEMA", "builtin_catalog", "catalog_from_dict", "load_catalog"]

SCHEMA = "modman-catalog/1"
_ID = re.compile(ID_PATTERN)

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
    text = read_text(p, "catalog", error=CatalogError)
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


# --- the file schema ------------------------------------------------------------------------
# One msgspec struct per mapping of the format (see modman.fileschema): keys, types and ranges are
# declared here; rules that tie keys together are the structs' __post_init__; rules about the
# whole module (the joint tree, port counts) are ModuleSpec's.


class _Limits(Schema, frozen=True):
    lower: Finite
    upper: Finite
    velocity: Positive | None = None
    effort: Positive | None = None

    def __post_init__(self) -> None:
        if self.lower > self.upper:
            raise ValueError(f"'lower' {self.lower:g} is above 'upper' {self.upper:g}")


class _Joint(Schema, frozen=True):
    label: ClassVar[tuple[str, ...]] = ("joint {name!r}", "joint {index}")
    name: Name
    type: JointType
    parent: Name
    child: Name
    axis: Vec3
    point: Vec3 | None = None
    limits: _Limits | None = None

    def __post_init__(self) -> None:
        norm = math.sqrt(sum(a * a for a in self.axis))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"'axis' must be unit length within 1e-6, has length {norm:.9g}")
        if self.type == "revolute" and self.point is None:
            raise ValueError("missing key 'point' (a revolute joint's axis passes through it)")
        if self.type == "prismatic" and self.point is not None:
            raise ValueError("a prismatic joint takes no 'point' (its screw is (0, axis))")
        if self.type == "prismatic" and self.limits is None:
            raise ValueError("a prismatic joint needs 'limits' (there is no natural default range)")


class _Port(Schema, frozen=True):
    label: ClassVar[tuple[str, ...]] = ("port {index}",)
    name: Name
    link: Name
    xyz: Vec3
    rpy: Vec3


class _Tcp(Schema, frozen=True):
    link: Name
    xyz: Vec3
    rpy: Vec3
    name: Name = "tcp"


class _Cylinder(Schema, frozen=True, tag_field="type", tag="cylinder"):
    label: ClassVar[tuple[str, ...]] = ("shape {index}",)
    start: Vec3 = msgspec.field(name="from")
    end: Vec3 = msgspec.field(name="to")
    radius: Positive

    def __post_init__(self) -> None:
        if self.start == self.end:
            raise ValueError("'from' and 'to' must differ")


class _Sphere(Schema, frozen=True, tag_field="type", tag="sphere"):
    label: ClassVar[tuple[str, ...]] = ("shape {index}",)
    center: Vec3
    radius: Positive


class _Actuator(Schema, frozen=True):
    rated_torque: Positive
    rated_speed_rpm: Positive
    size: Name = "generic"
    motor: str | None = None
    gear_ratio: Positive = 100.0
    peak_torque: Positive | None = None  # the rated torque when not given
    encoder_bits: Annotated[int, msgspec.Meta(ge=1, le=64)] = 19
    resolution_deg: Positive = 0.002
    supply_voltage: Positive = 48.0
    # overrides of the motor constants modman.control.actuator derives from the figures above
    torque_constant: Positive | None = None
    resistance: Positive | None = None
    rotor_inertia: NonNegative | None = None
    coulomb_friction: NonNegative | None = None
    viscous_friction: NonNegative | None = None

    def __post_init__(self) -> None:
        if self.peak_torque is not None and self.peak_torque < self.rated_torque:
            raise ValueError(
                f"'peak_torque' {self.peak_torque:g} is below 'rated_torque' {self.rated_torque:g}"
            )


_MOTOR_CONSTANTS = ("torque_constant", "resistance", "rotor_inertia", "coulomb_friction", "viscous_friction")


class _PID(Schema, frozen=True):
    kp: NonNegative
    ki: NonNegative
    kd: NonNegative
    i_limit: Fraction
    d_cutoff_hz: Positive


class _Mimic(Schema, frozen=True):
    joint: Name
    multiplier: Finite = 1.0
    offset: Finite = 0.0

    def __post_init__(self) -> None:
        if self.multiplier == 0.0:
            raise ValueError("'multiplier' must not be 0 (the jaw would not move)")


class _Jaw(Schema, frozen=True):
    label: ClassVar[tuple[str, ...]] = ("jaw {name!r}", "jaw {index}")
    name: Name
    axis: Vec3
    limits: _Limits
    mimic: _Mimic | None = None

    def __post_init__(self) -> None:
        norm = math.sqrt(sum(a * a for a in self.axis))
        if abs(norm - 1.0) > 1e-6:
            raise ValueError(f"'axis' must be unit length within 1e-6, has length {norm:.9g}")
        if abs(self.axis[2]) > 1e-9:
            raise ValueError("'axis' must be perpendicular to the module's z axis (the approach axis)")
        if self.mimic is None and (self.limits.velocity is None or self.limits.effort is None):
            raise ValueError("the driven jaw (no 'mimic') needs 'velocity' and 'effort' in its 'limits'")


class _Pad(Schema, frozen=True):
    half_size: tuple[Positive, Positive, Positive]
    friction: tuple[NonNegative, NonNegative, NonNegative]
    condim: Annotated[int, msgspec.Meta(ge=1, le=6)] = 4
    solref: tuple[Positive, Positive] = (0.001, 1.0)
    solimp: tuple[Fraction, Fraction, Positive] = (0.99, 0.999, 0.001)

    def __post_init__(self) -> None:
        if self.condim not in (1, 3, 4, 6):
            raise ValueError(f"'condim' must be 1, 3, 4 or 6, got {self.condim}")


class _Finger(Schema, frozen=True):
    thickness: Positive
    base: Finite


class _Spring(Schema, frozen=True):
    stiffness: Positive


class _Sensor(Schema, frozen=True):
    resolution: Positive
    noise: NonNegative
    drive_resolution: Positive


class _Gripper(Schema, frozen=True):
    link: Name
    center: Vec3
    jaws: NonEmpty[list[_Jaw]]
    jaw_mass: Positive
    pad: _Pad
    finger: _Finger
    spring: _Spring
    sensor: _Sensor


class _Module(Schema, frozen=True):
    name: Name
    kind: ModuleKind
    links: NonEmpty[list[Name]]
    ports: NonEmpty[list[_Port]]
    mass: Positive | None = None
    joints: list[_Joint] | None = None
    tcp: _Tcp | None = None
    geometry: dict[str, Any] | None = None  # link name -> shapes, read per link (named in errors)
    actuator: _Actuator | None = None
    pid: _PID | None = None
    extra: dict[str, Any] | None = None  # free-form, not interpreted
    gripper: _Gripper | None = None


def _joint_limits(j: _Joint) -> JointLimits:
    """The file's limits; a revolute joint without any gets ``[-pi, pi]`` (prismatic ones must
    give theirs: the schema refuses them otherwise)."""
    if j.limits is None:
        return JointLimits(lower=-math.pi, upper=math.pi)
    return JointLimits(j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.effort)


def _module(module_id: str, entry: Any, where: str) -> ModuleSpec:
    m = convert(entry, _Module, where, error=CatalogError)
    links = tuple(m.links)
    repeated = sorted({name for name in links if links.count(name) > 1})
    if repeated:  # before the joints, whose errors would name the wrong problem
        raise CatalogError(f"{where}: 'links' names {', '.join(map(repr, repeated))} more than once")
    joints = tuple(
        JointSpec(**{**msgspec.structs.asdict(j), "limits": _joint_limits(j)}) for j in m.joints or ()
    )
    if len({j.name for j in joints}) != len(joints):
        raise CatalogError(f"{where}: duplicate joint name in 'joints'")
    ports = tuple(Frame(name=p.name, link=p.link, xyz=p.xyz, rpy=p.rpy) for p in m.ports)
    if len({p.name for p in ports}) != len(ports):
        raise CatalogError(f"{where}: duplicate port name in 'ports'")
    P, kind = len(ports), m.kind
    if kind == "end_effector" and P != 1:
        raise CatalogError(f"{where}: an end effector has exactly one port, this one has {P}")
    if kind == "base" and P > 9:
        raise CatalogError(f"{where}: a base has at most 9 ports (one branch digit), this one has {P}")
    if kind != "base" and P > 3:
        raise CatalogError(
            f"{where}: a non-base module has at most 3 ports (P(P-1) <= 9 branches), this one has {P}"
        )
    if m.tcp is not None and kind != "end_effector":
        raise CatalogError(f"{where}: 'tcp' is for end effectors only, this module is kind {kind!r}")
    tcp = Frame(name=m.tcp.name, link=m.tcp.link, xyz=m.tcp.xyz, rpy=m.tcp.rpy) if m.tcp else None
    geometry = _geometry(m.geometry or {}, links, where)
    try:
        return ModuleSpec(
            id=module_id,
            name=m.name,
            kind=kind,
            links=links,
            joints=joints,
            ports=ports,
            tcp=tcp,
            mass=m.mass,
            geometry=MappingProxyType(geometry),
            actuator=_actuator(m.actuator),
            pid=PIDSpec(m.pid.kp, m.pid.ki, m.pid.kd, m.pid.i_limit, m.pid.d_cutoff_hz) if m.pid else None,
            extra=MappingProxyType(dict(m.extra or {})),
            gripper=_gripper(m.gripper, f"{where}, gripper") if m.gripper else None,
        )
    except ModmanError as exc:
        msg = str(exc)
        raise CatalogError(msg.replace(f"module {module_id!r}", where, 1)) from None


def _gripper(g: _Gripper, where: str) -> GripperSpec:
    """The gripper section: jaw names unique, exactly one driven jaw, every ``mimic`` naming the
    driven jaw and keeping the follower within its own limits over the driven jaw's travel."""
    names = [j.name for j in g.jaws]
    if len(set(names)) != len(names):
        raise CatalogError(f"{where}: duplicate jaw name in 'jaws'")
    if len(g.jaws) < 2:
        raise CatalogError(f"{where}: 'jaws' needs at least two jaws, has {len(g.jaws)}")
    driven = [j for j in g.jaws if j.mimic is None]
    if len(driven) != 1:
        raise CatalogError(f"{where}: exactly one jaw must be driven (have no 'mimic'), found {len(driven)}")
    lead = driven[0]
    for j in g.jaws:
        if j.mimic is None:
            continue
        jw = f"{where}, jaw {j.name!r}, mimic"
        if j.mimic.joint != lead.name:
            raise CatalogError(f"{jw}: 'joint' {j.mimic.joint!r} must be the driven jaw {lead.name!r}")
        ends = [j.mimic.multiplier * q + j.mimic.offset for q in (lead.limits.lower, lead.limits.upper)]
        if min(ends) < j.limits.lower - 1e-9 or max(ends) > j.limits.upper + 1e-9:
            raise CatalogError(
                f"{jw}: over the driven jaw's travel the jaw moves over [{min(ends):g}, {max(ends):g}],"
                f" outside its limits [{j.limits.lower:g}, {j.limits.upper:g}]"
            )
    if g.finger.base >= g.center[2] + g.pad.half_size[2]:
        raise CatalogError(f"{where}, finger: 'base' {g.finger.base:g} must be below the pads' top")
    pad = g.pad
    return GripperSpec(
        link=g.link,
        center=g.center,
        jaws=tuple(
            JawSpec(
                name=j.name,
                axis=j.axis,
                limits=JointLimits(j.limits.lower, j.limits.upper, j.limits.velocity, j.limits.effort),
                mimic=Mimic(j.mimic.joint, j.mimic.multiplier, j.mimic.offset) if j.mimic else None,
            )
            for j in g.jaws
        ),
        jaw_mass=g.jaw_mass,
        pad_half_size=pad.half_size,
        finger_thickness=g.finger.thickness,
        finger_base=g.finger.base,
        stiffness=g.spring.stiffness,
        sensor_resolution=g.sensor.resolution,
        sensor_noise=g.sensor.noise,
        drive_resolution=g.sensor.drive_resolution,
        contact=GripperContact(pad.friction, pad.condim, pad.solref, pad.solimp),
    )


def _geometry(raw: Mapping[str, Any], links: tuple[str, ...], where: str) -> dict[str, tuple[Shape, ...]]:
    out: dict[str, tuple[Shape, ...]] = {}
    for link, shapes in raw.items():
        if link not in links:
            raise CatalogError(f"{where}, geometry: unknown link {link!r}, {one_of(links)}")
        parsed = convert(shapes, list[_Cylinder | _Sphere], f"{where}, geometry {link!r}", error=CatalogError)
        out[link] = tuple(
            Cylinder(s.start, s.end, s.radius) if isinstance(s, _Cylinder) else Sphere(s.center, s.radius)
            for s in parsed
        )
    return out


def _actuator(a: _Actuator | None) -> ActuatorSpec | None:
    if a is None:
        return None
    return ActuatorSpec(
        size=a.size,
        motor=a.motor,
        gear_ratio=a.gear_ratio,
        rated_torque=a.rated_torque,
        peak_torque=a.peak_torque if a.peak_torque is not None else a.rated_torque,
        rated_speed_rpm=a.rated_speed_rpm,
        encoder_bits=a.encoder_bits,
        resolution_deg=a.resolution_deg,
        supply_voltage=a.supply_voltage,
        motor_constants=MappingProxyType(
            {k: getattr(a, k) for k in _MOTOR_CONSTANTS if getattr(a, k) is not None}
        ),
    )
