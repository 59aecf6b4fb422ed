"""Module intrinsic parameters (paper section III-B) as immutable, validated dataclasses.

A :class:`ModuleSpec` holds what a module knows before it is connected: its link elements, its
joint elements (screws ``A_J`` in the module frame), its port frames ``M_{i,p}`` and, derived from
those rather than typed in, its branches ``B_s``.
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from modman import se3
from modman.catalog.geometry import Shape
from modman.errors import CatalogError, CodeError, UnknownModuleError, one_of
from modman.validate import frozen

__all__ = [
    "FALLBACK_PEAK_RATIO",
    "ActuatorSpec",
    "Branch",
    "Catalog",
    "Frame",
    "GripperContact",
    "GripperSpec",
    "JawSpec",
    "JointLimits",
    "JointRating",
    "JointSpec",
    "Mimic",
    "ModuleKind",
    "ModuleSpec",
    "PIDSpec",
    "joint_rating",
]

ModuleKind = Literal["base", "link", "joint", "end_effector"]
JointType = Literal["revolute", "prismatic"]


@dataclass(frozen=True, slots=True)
class JointLimits:
    """Joint limits: position ``[lower, upper]`` (rad or m), speed (rad/s, m/s), effort (Nm, N)."""

    lower: float
    upper: float
    velocity: float | None = None
    effort: float | None = None


@dataclass(frozen=True, slots=True)
class ActuatorSpec:
    """The drive of a joint module's joint units: Table 2 of the paper (link-side figures).

    Attributes:
        size: ``large``, ``medium`` or ``small`` (Table 2's columns), or another name (e.g.
            ``generic``) for which sized estimates (rotor inertia, drivetrain) are scaled.
        motor: The motor, e.g. ``TBMS-7615A``; ``None`` when not given.
        gear_ratio: ``N`` (Table 2: 100).
        rated_torque: Continuous link torque (Nm; N for a prismatic joint).
        peak_torque: Peak link torque (Nm), at least the rated torque.
        rated_speed_rpm: Rated link speed (rpm, as Table 2 gives it).
        encoder_bits: Link encoder bits per turn (Table 2: 19).
        resolution_deg: Stated encoder resolution (degrees; Table 2: 0.002).
        supply_voltage: Bus voltage (V; 48 V is our reading of the connector's 48 V rail, Table 1).
        motor_constants: Overrides of the motor constants :mod:`modman.control.actuator` derives
            (``torque_constant``, ``resistance``, ``rotor_inertia``, ``coulomb_friction``,
            ``viscous_friction``); empty for the built-in catalog.
    """

    size: str
    rated_torque: float
    peak_torque: float
    rated_speed_rpm: float
    motor: str | None = None
    gear_ratio: float = 100.0
    encoder_bits: int = 19
    resolution_deg: float = 0.002
    supply_voltage: float = 48.0
    motor_constants: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def rated_speed(self) -> float:
        """Rated link speed (rad/s)."""
        return self.rated_speed_rpm * 2.0 * math.pi / 60.0


@dataclass(frozen=True, slots=True)
class PIDSpec:
    """A joint module's PID gains (:mod:`modman.control.pid`), per module size.

    Attributes:
        kp: Proportional gain (PWM duty / rad).
        ki: Integral gain (duty / (rad s)).
        kd: Derivative gain on the measured speed (duty s / rad).
        i_limit: Clamp of the integral term (duty), in ``[0, 1]``.
        d_cutoff_hz: Cut-off of the low-pass on the measured speed (Hz), positive.
    """

    kp: float
    ki: float
    kd: float
    i_limit: float
    d_cutoff_hz: float


FALLBACK_PEAK_RATIO = 2.0
"""Peak over rated torque for a joint whose module has no ``actuator`` data (:func:`joint_rating`).

Its ``effort`` limit is read as the rated (continuous) torque, as the built-in catalog writes it
(``effort`` = Table 2's rated torque), and the peak as twice that: Table 2's peak-to-rated ratios
are 1.67, 1.98 and 2.42. One rule for every consumer (statics, control, MJCF, design); a peak
equal to the effort (what the MJCF export used) would make the simulated motor clip at the
continuous rating while the controller's actuator model allows the peak."""


@dataclass(frozen=True, slots=True)
class JointRating:
    """What the drive of one joint can do; see :func:`joint_rating`.

    Attributes:
        rated_torque: Continuous torque (Nm; N if prismatic); ``inf`` when unknown.
        peak_torque: Peak torque; ``inf`` when unknown.
        rated_speed: Rated speed (rad/s; m/s if prismatic); ``None`` when unknown.
        actuator: The module's actuator data, or ``None`` when derived from the joint's limits.
    """

    rated_torque: float
    peak_torque: float
    rated_speed: float | None
    actuator: ActuatorSpec | None


def joint_rating(spec: ModuleSpec, joint: int) -> JointRating:
    """The rating of joint ``joint`` (index into ``spec.joints``): the one fallback rule.

    With actuator data (Table 2) the module's rated and peak torque and rated speed. Without,
    the joint's ``effort`` limit as rated torque, :data:`FALLBACK_PEAK_RATIO` times it as peak and
    its ``velocity`` limit as rated speed; without an ``effort`` limit, unbounded (``inf``).
    """
    act = spec.actuator
    if act is not None:
        return JointRating(act.rated_torque, act.peak_torque, act.rated_speed, act)
    limits = spec.joints[joint].limits
    if limits.effort is None:
        return JointRating(math.inf, math.inf, limits.velocity, None)
    return JointRating(limits.effort, FALLBACK_PEAK_RATIO * limits.effort, limits.velocity, None)


@dataclass(frozen=True)
class JointSpec:
    """A joint element of a module, in the module frame at zero configuration."""

    name: str
    type: JointType
    parent: str
    child: str
    axis: tuple[float, float, float]
    point: tuple[float, float, float] | None
    limits: JointLimits
    screw: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    """Screw ``A = (w, -w x point)`` (revolute) or ``(0, axis)`` (prismatic), shape (6,)."""

    def __post_init__(self) -> None:
        wx, wy, wz = self.axis
        if self.type == "prismatic":
            A = (0.0, 0.0, 0.0, wx, wy, wz)
        else:
            assert self.point is not None
            px, py, pz = self.point
            A = (wx, wy, wz, -(wy * pz - wz * py), -(wz * px - wx * pz), -(wx * py - wy * px))
        object.__setattr__(self, "screw", frozen(np.array(A)))


@dataclass(frozen=True, slots=True)
class Mimic:
    """A coupled joint: ``q = multiplier * q_joint + offset`` (URDF's ``<mimic>``)."""

    joint: str
    multiplier: float = 1.0
    offset: float = 0.0


@dataclass(frozen=True, slots=True)
class JawSpec:
    """A gripper jaw: a prismatic joint of the gripper mechanism, not a joint of the arm's model.

    Attributes:
        name: Jaw name, unique within the module (``jaw_left``).
        axis: Unit opening direction in the module frame: the jaw's pad face is at
            ``center + q * axis`` (``q`` = the jaw's travel from the closed position, m).
        limits: Travel range (m), speed (m/s) and force (N) of the jaw.
        mimic: How the jaw follows the driven jaw (``None`` for the driven jaw itself).
    """

    name: str
    axis: tuple[float, float, float]
    limits: JointLimits
    mimic: Mimic | None = None


@dataclass(frozen=True, slots=True)
class GripperContact:
    """MuJoCo contact parameters of the jaw pads (see MuJoCo's ``geom`` attributes).

    Attributes:
        friction: ``(sliding, torsional, rolling)`` friction coefficients.
        condim: Contact dimensionality (1, 3, 4 or 6).
        solref: ``(timeconst, dampratio)`` of the contact's reference dynamics.
        solimp: ``(dmin, dmax, width)`` of the contact's impedance.
    """

    friction: tuple[float, float, float]
    condim: int
    solref: tuple[float, float]
    solimp: tuple[float, float, float]


@dataclass(frozen=True)
class GripperSpec:
    """A parallel gripper: jaws coupled to one driven jaw, moved by one actuator through a
    series spring (paper section II-C: "coupled to each other to be driven by a single actuator",
    "detect gripping force using spring deflection").

    The drive sets a position ``p`` in the driven jaw's coordinate; the spring between the drive
    and the jaws deflects by ``d = q - p`` when the jaws are blocked, and each jaw presses with
    ``F = stiffness * d``.

    Attributes:
        link: The module link the jaws slide on.
        center: Grasp centre in the module frame (the pads' faces meet there at ``q = 0``).
        jaws: The jaws; exactly one has no ``mimic`` (the driven jaw, :attr:`driven`).
        jaw_mass: Mass of each jaw (kg).
        pad_half_size: Half sizes of a pad box ``(along x, thickness, along z)`` (m).
        finger_thickness: Thickness of the finger behind a pad (m).
        finger_base: Height (module z) where the fingers start (m): the palm's face.
        stiffness: Series-spring stiffness referred to one jaw (N/m).
        sensor_resolution: Step of the spring-deflection sensor (m).
        sensor_noise: Standard deviation of its noise (m).
        drive_resolution: Step of the drive's position encoder (m).
        contact: Contact parameters of the pads.
    """

    link: str
    center: tuple[float, float, float]
    jaws: tuple[JawSpec, ...]
    jaw_mass: float
    pad_half_size: tuple[float, float, float]
    finger_thickness: float
    finger_base: float
    stiffness: float
    sensor_resolution: float
    sensor_noise: float
    drive_resolution: float
    contact: GripperContact

    @property
    def driven(self) -> JawSpec:
        """The jaw without ``mimic``: the one the drive moves."""
        return next(j for j in self.jaws if j.mimic is None)

    @property
    def travel(self) -> float:
        """Travel of the driven jaw (m): its upper minus lower limit."""
        lim = self.driven.limits
        return lim.upper - lim.lower

    @property
    def speed(self) -> float:
        """Rated jaw speed (m/s): the driven jaw's velocity limit."""
        v = self.driven.limits.velocity
        assert v is not None  # the loader requires it
        return v

    @property
    def max_force(self) -> float:
        """Largest grip force per jaw (N): the driven jaw's effort limit."""
        f = self.driven.limits.effort
        assert f is not None  # the loader requires it
        return f

    def jaw_positions(self, q: float) -> tuple[float, ...]:
        """Every jaw's travel when the driven jaw is at ``q`` (the mimic rule)."""
        return tuple(q if j.mimic is None else j.mimic.multiplier * q + j.mimic.offset for j in self.jaws)

    def jaw_masses(self) -> tuple[tuple[float, NDArray[np.float64]], ...]:
        """Each jaw's mass and centre of mass (module frame, zero travel: the pad's centre).

        The module's ``mass`` includes them: the exports give the jaws bodies of their own and the
        palm the rest (:func:`modman.export._files.remaining_mass`), so the module weighs the same
        everywhere.
        """
        return tuple((self.jaw_mass, self.jaw_boxes(i)[0][1][:3, 3].copy()) for i in range(len(self.jaws)))

    def jaw_boxes(self, jaw: int) -> tuple[tuple[str, NDArray[np.float64], tuple[float, float, float]], ...]:
        """The boxes of jaw ``jaw`` in its frame (the module frame moved by ``q * axis``).

        Returns:
            ``(("pad", T, half), ("finger", T, half))``: each box's pose ``T (4, 4)`` and half
            sizes along its own axes ``(x, y, z)``, its ``y`` along the jaw's opening axis ``a``
            and its ``z`` along the module's ``z``. The pad's inner face is at :attr:`center`;
            the finger sits behind the pad, from :attr:`finger_base` to the pad's top.
        """
        a = np.asarray(self.jaws[jaw].axis, dtype=np.float64)
        z = np.array([0.0, 0.0, 1.0])
        R = np.column_stack([np.cross(a, z), a, z])
        c = np.asarray(self.center, dtype=np.float64)
        hx, hy, hz = self.pad_half_size
        top = c[2] + hz
        ft = self.finger_thickness
        pad = np.eye(4)
        pad[:3, :3] = R
        pad[:3, 3] = c + hy * a
        finger = np.eye(4)
        finger[:3, :3] = R
        finger[:3, 3] = c + (2.0 * hy + 0.5 * ft) * a
        finger[2, 3] = 0.5 * (self.finger_base + top)
        return (
            ("pad", frozen(pad), (hx, hy, hz)),
            ("finger", frozen(finger), (hx, 0.5 * ft, 0.5 * (top - self.finger_base))),
        )

    def pad_contacts(self, jaw: int) -> NDArray[np.float64]:
        """``(6, 3)`` centres of the pad's contact spheres in the jaw's frame.

        Their radius is the pad's half thickness, so they touch the pad's inner face; they sit in
        two columns (along the pad's x, at 0.7 of its half width) and three rows (along z: at the
        grasp centre and at 0.7 of the half height above and below it), OUR CHOICE: an object as
        small as the pad's width still meets a row of two at the grasp centre. Spheres rather than
        the box: MuJoCo's box-box collider gave between one and four contact points per pad on a
        held box, changing from step to step; a sphere gives one point against any object shape.
        (The slip of a held object measured the same with either.)
        """
        T = self.jaw_boxes(jaw)[0][1]
        hx, _, hz = self.pad_half_size
        grid = np.array([[sx * 0.7 * hx, 0.0, sz * 0.7 * hz] for sz in (0, -1, 1) for sx in (-1, 1)])
        return frozen(grid @ T[:3, :3].T + T[:3, 3])

    @property
    def jaw_inertia(self) -> float:
        """Each jaw's principal moments of inertia (kg m^2), OUR ESTIMATE: a radius of gyration
        of 1 cm about its centre of mass (the pad's centre); a jaw only slides, so only its mass
        matters to its motion."""
        return self.jaw_mass * 1e-4

    def travel_for(self, width: float) -> float:
        """The driven jaw's travel that gives an opening of ``width`` (m): :meth:`width` inverted
        (it is affine in the travel); ``width`` is not range-checked here."""
        lim = self.driven.limits
        closed, full = self.width(lim.lower), self.width(lim.upper)
        return lim.lower + (width - closed) / (full - closed) * (lim.upper - lim.lower)

    @property
    def width_range(self) -> tuple[float, float]:
        """``(closed, fully open)`` openings (m)."""
        lim = self.driven.limits
        return self.width(lim.lower), self.width(lim.upper)

    def width(self, q: float) -> float:
        """Opening between two jaws (m) when the driven jaw is at ``q``: the sum of their travels
        (two opposed jaws; for other layouts the sum of the first two)."""
        p = self.jaw_positions(q)
        return p[0] + p[1]


@dataclass(frozen=True)
class Frame:
    """A frame carried by a link (a port or a TCP), pose given in the module frame at zero."""

    name: str
    link: str
    xyz: tuple[float, float, float]
    rpy: tuple[float, float, float]
    T: NDArray[np.float64] = field(init=False, repr=False, compare=False)
    T_inv: NDArray[np.float64] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        T = se3.from_xyz_rpy(self.xyz, self.rpy)
        object.__setattr__(self, "T", frozen(T))
        object.__setattr__(self, "T_inv", frozen(se3.inverse(T)))


@dataclass(frozen=True, slots=True)
class Branch:
    """Branch ``B_s = {pa, J_s1 .. J_sk, ch}`` of a module (paper section III-A).

    Attributes:
        index: The branch digit ``s`` of the connection code.
        parent_port: Index of the parent-side port; ``None`` for a base.
        child_port: Index of the child-side port; ``None`` for a chain-ending single-port module,
            whose end frame is its ``tcp`` (or its port when it has none).
        joints: Joint indices on the path from the parent link to the child link, in path order.
        signs: ``+1`` where a joint is crossed parent -> child, ``-1`` where crossed the other
            way; the branch screw is ``sign * A`` so joint readings stay physical when reversed.
    """

    index: int
    parent_port: int | None
    child_port: int | None
    joints: tuple[int, ...]
    signs: tuple[int, ...]


@dataclass(frozen=True)
class ModuleSpec:
    """A module of the catalog: its intrinsic parameters and derived branches.

    Attributes:
        id: Three-digit module ID, e.g. ``"211"``.
        name: Human-readable unique name, e.g. ``"joint_large_a"``.
        kind: One of ``base``, ``link``, ``joint``, ``end_effector``.
        links: Link element names; ``links[0]`` carries the module frame.
        joints: Joint elements forming a tree over the links, rooted at ``links[0]``.
        ports: Connection ports; the port index is the position in this tuple.
        tcp: Tool frame of an end effector, or ``None``.
        mass: Module mass in kg, or ``None`` when unknown.
        geometry: Solid primitives per link name (module frame, zero configuration); may be empty.
        actuator: The drive of the module's joint units (Table 2), or ``None``; read ratings
            through :func:`joint_rating`, which holds the fallback for modules without one.
        pid: The module's PID gains, or ``None`` (the controller then designs gains).
        extra: The entry's free-form ``extra`` mapping, which modman does not interpret
            (colours, part numbers), read-only.
        gripper: The module's gripper mechanism (jaws, spring, sensor), or ``None``. Its jaws
            are not in :attr:`joints`: they are no joints of the arm's model (``dof``, IK and the
            design search do not see them), only of the simulation and the bus.
    """

    id: str
    name: str
    kind: ModuleKind
    links: tuple[str, ...]
    joints: tuple[JointSpec, ...]
    ports: tuple[Frame, ...]
    tcp: Frame | None = None
    mass: float | None = None
    geometry: Mapping[str, tuple[Shape, ...]] = field(
        default_factory=lambda: MappingProxyType({}), compare=False
    )
    actuator: ActuatorSpec | None = None
    pid: PIDSpec | None = None
    extra: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}), compare=False)
    gripper: GripperSpec | None = None
    branches: tuple[Branch, ...] = field(init=False, repr=False, compare=False)
    _link_index: Mapping[str, int] = field(init=False, repr=False, compare=False)
    _parent_joint: tuple[int, ...] = field(init=False, repr=False, compare=False)
    _walks: dict[int, tuple[tuple[int, int, int, int], ...]] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        where = f"module {self.id!r}"
        link_index = {name: i for i, name in enumerate(self.links)}
        if len(link_index) != len(self.links):
            raise CatalogError(f"{where}: duplicate link name in 'links'")
        parent_joint = [-1] * len(self.links)
        for j, joint in enumerate(self.joints):
            for key in ("parent", "child"):
                name = getattr(joint, key)
                if name not in link_index:
                    raise CatalogError(
                        f"{where}, joint {joint.name!r}: unknown link {name!r} in '{key}', "
                        f"{one_of(self.links)}"
                    )
            child = link_index[joint.child]
            if child == 0:
                raise CatalogError(
                    f"{where}, joint {joint.name!r}: 'child' is {joint.child!r}, the root link "
                    "links[0], which no joint may move"
                )
            if parent_joint[child] != -1:
                raise CatalogError(
                    f"{where}, joint {joint.name!r}: link {joint.child!r} is the child of two joints"
                    " (the joints must form a tree)"
                )
            parent_joint[child] = j
        for i, name in enumerate(self.links[1:], start=1):
            if parent_joint[i] == -1:
                raise CatalogError(
                    f"{where}: link {name!r} is the child of no joint (every link but links[0] "
                    "must be, so the joints form a tree)"
                )
        # Walk up from every link: a cycle means the graph is not a tree rooted at links[0].
        for i in range(len(self.links)):
            seen, k = set(), i
            while k != 0:
                if k in seen:
                    raise CatalogError(f"{where}: the joints form a cycle, not a tree")
                seen.add(k)
                k = link_index[self.joints[parent_joint[k]].parent]
        frames = [*self.ports, *([self.tcp] if self.tcp else [])]
        for frame in frames:
            if frame.link not in link_index:
                raise CatalogError(
                    f"{where}, frame {frame.name!r}: unknown link {frame.link!r}, {one_of(self.links)}"
                )
        if self.gripper is not None and self.gripper.link not in link_index:
            raise CatalogError(f"{where}, gripper: unknown link {self.gripper.link!r}, {one_of(self.links)}")
        object.__setattr__(self, "_link_index", MappingProxyType(link_index))
        object.__setattr__(self, "_parent_joint", tuple(parent_joint))
        object.__setattr__(self, "_walks", {})
        object.__setattr__(self, "branches", self._derive_branches())

    # --- structure -------------------------------------------------------------------------

    @property
    def dof(self) -> int:
        """Number of joint elements of the module (K^i)."""
        return len(self.joints)

    @property
    def is_terminal(self) -> bool:
        """True for single-port modules other than bases: they end a chain with ``s = 0``."""
        return self.kind != "base" and len(self.ports) == 1

    def link_index(self, name: str) -> int:
        """Index of a link element by name."""
        return self._link_index[name]

    def parent_joint(self, link: int) -> int:
        """Index of the joint whose child is ``link`` (``-1`` for ``links[0]``)."""
        return self._parent_joint[link]

    def parent_link(self, link: int) -> int:
        """Index of the parent link of ``link`` in the link tree (``-1`` for ``links[0]``)."""
        j = self._parent_joint[link]
        return -1 if j < 0 else self._link_index[self.joints[j].parent]

    def path(self, start: int, goal: int) -> tuple[tuple[int, int], ...]:
        """Joints on the link-tree path from link ``start`` to link ``goal``.

        Returns:
            ``((joint, sign), ...)`` in path order; ``sign = -1`` where the joint is crossed from
            its child link toward its parent link.
        """
        up = self._ancestors(start)
        down = self._ancestors(goal)
        common = set(up) & set(down)
        out: list[tuple[int, int]] = []
        for link in up:
            if link in common:
                break
            out.append((self._parent_joint[link], -1))
        tail: list[tuple[int, int]] = []
        for link in down:
            if link in common:
                break
            tail.append((self._parent_joint[link], +1))
        return (*out, *reversed(tail))

    def walk(self, root: int) -> tuple[tuple[int, int, int, int], ...]:
        """Every link, breadth first from link ``root``, as ``(link, from_link, joint, sign)``.

        ``from_link`` is the previous link on the way from ``root`` (``-1`` for the root itself)
        and ``sign`` is ``-1`` where ``joint`` is crossed from its child toward its parent.
        Memoised per root: the module is immutable and models are built often.
        """
        cached = self._walks.get(root)
        if cached is not None:
            return cached
        out = [(root, -1, -1, 0)]
        seen = {root}
        k = 0
        while k < len(out):
            link = out[k][0]
            k += 1
            for j, js in enumerate(self.joints):
                a, b = self._link_index[js.parent], self._link_index[js.child]
                for here, there, sign in ((a, b, 1), (b, a, -1)):
                    if here == link and there not in seen:
                        seen.add(there)
                        out.append((there, link, j, sign))
        result = tuple(out)
        self._walks[root] = result
        return result

    def _ancestors(self, link: int) -> list[int]:
        chain = [link]
        while link != 0:
            link = self.parent_link(link)
            chain.append(link)
        return chain

    def port_link(self, port: int) -> int:
        """Index of the link that carries port ``port``."""
        return self._link_index[self.ports[port].link]

    def end_frame(self) -> Frame:
        """Tool frame of a terminal module: its ``tcp``, else its only port."""
        return self.tcp if self.tcp is not None else self.ports[0]

    # --- branches --------------------------------------------------------------------------

    def _derive_branches(self) -> tuple[Branch, ...]:
        P = len(self.ports)
        pairs: list[tuple[int, int | None, int | None]]
        if self.kind == "base":
            pairs = [(s, None, s - 1) for s in range(1, P + 1)]
        elif P == 1:
            pairs = [(0, 0, None)]
        else:
            ordered = [(pa, ch) for pa in range(P) for ch in range(P) if pa != ch]
            pairs = [(s, pa, ch) for s, (pa, ch) in enumerate(ordered, start=1)]
        out = []
        for s, pa, ch in pairs:
            start = 0 if pa is None else self.port_link(pa)
            goal = self.port_link(ch) if ch is not None else self._link_index[self.end_frame().link]
            path = self.path(start, goal)
            out.append(
                Branch(
                    index=s,
                    parent_port=pa,
                    child_port=ch,
                    joints=tuple(j for j, _ in path),
                    signs=tuple(sign for _, sign in path),
                )
            )
        return tuple(out)

    def branch(self, s: int) -> Branch:
        """The branch with digit ``s``.

        Raises:
            CodeError: ``s`` is not a branch of this module; the message lists the valid digits.
        """
        for b in self.branches:
            if b.index == s:
                return b
        raise CodeError(
            f"branch digit {s} is out of range for module {self.id} ({self.name}, "
            f"{len(self.ports)} ports), {one_of(b.index for b in self.branches)}"
        )

    def branch_for(self, parent_port: int | None, child_port: int | None) -> Branch:
        """The branch from ``parent_port`` to ``child_port`` (``None`` where not applicable)."""
        for b in self.branches:
            if b.parent_port == parent_port and b.child_port == child_port:
                return b
        raise CodeError(
            f"module {self.id} ({self.name}) has no branch from port {parent_port} to port {child_port}"
        )


class Catalog(Mapping[str, ModuleSpec]):
    """An immutable mapping from module ID to :class:`ModuleSpec`.

    Look-ups of unknown IDs raise :class:`UnknownModuleError` listing the known IDs.
    """

    __slots__ = ("_modules", "source")

    def __init__(self, modules: Mapping[str, ModuleSpec], *, source: str = "<memory>") -> None:
        self._modules: Mapping[str, ModuleSpec] = MappingProxyType(dict(modules))
        self.source = source

    def __getitem__(self, module_id: str) -> ModuleSpec:
        try:
            return self._modules[module_id]
        except KeyError:
            raise UnknownModuleError(
                f"unknown module ID {module_id!r} (catalog {self.source}), {one_of(self._modules)}"
            ) from None

    def __iter__(self) -> Iterator[str]:
        return iter(self._modules)

    def __len__(self) -> int:
        return len(self._modules)

    def __repr__(self) -> str:
        return f"Catalog({len(self)} modules from {self.source})"

    def __hash__(self) -> int:
        return id(self)

    def __eq__(self, other: object) -> bool:
        return self is other
