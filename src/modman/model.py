"""The kinematic model of an assembly (paper eqs. 5-8), built once.

The model is a tree with one node per link element. Node ``k`` has a parent node, a fixed
transform ``X_k`` and, when a model joint moves it, a signed screw ``S_k``::

    T_world_k(q) = T_world_parent(q) @ X_k @ exp([S_k] q_j)

Inside a module every link frame coincides with the module frame at zero configuration, so
``X_k = I`` and ``S_k = +-A_J`` (eq. 6). The first node of a module is its parent-port link, and
``X = M_ch(parent) @ T_off(phi) @ M_pa^-1`` (eqs. 7-8). End-effector frames hang from link nodes.

The model also keeps a reduced form for the compiled kernels (:class:`JointTree`): one frame per
model joint with its axis along z, so that each joint contributes ``Rz(q)`` or ``Tz(q)``. Modules
are mounted and axes completed to frames by :mod:`modman.placement` (:func:`axis_frames` is
re-exported here), the routine the assembly search places its batches with.
"""

from __future__ import annotations

import numbers
import os
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, Literal, TypeVar

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import se3
from modman.assembly import Assembly, assemble
from modman.catalog import Catalog, GripperSpec, JointLimits
from modman.errors import ConfigurationError, UnknownNameError, one_of
from modman.typing import Array, IntArray
from modman.validate import array, frozen, is_finite_real, real_array, shown

if TYPE_CHECKING:  # modman.placement imports numba: a model build does not need it
    from modman.calibration import Calibration
    from modman.placement import Bodies

__all__ = [
    "GripperInfo",
    "JointInfo",
    "JointTree",
    "LinkInfo",
    "Model",
    "as_model",
    "axis_frames",
    "build_model",
]

T = TypeVar("T")


@dataclass(frozen=True, slots=True)
class JointInfo:
    """A model joint.

    Attributes:
        name: Unique, stable name ``m{instance}_{module joint name}``, used in JSON and URDF.
        type: ``revolute`` or ``prismatic``.
        limits: Position, velocity and effort limits from the catalog (physical readings).
        instance: Index of the module instance in the assembly.
        module_joint: Index of the joint element within its module.
        sign: ``-1`` when the module is mounted so that the joint is crossed child -> parent.
    """

    name: str
    type: Literal["revolute", "prismatic"]
    limits: JointLimits
    instance: int
    module_joint: int
    sign: int


@dataclass(frozen=True, slots=True)
class LinkInfo:
    """A link element of the assembly.

    Attributes:
        name: ``m{instance}_{module link name}``.
        instance: Index of the module instance.
        module_link: Index of the link element within its module.
        via_joint: Module joint crossed from the parent node to reach it, ``-1`` for the link
            that carries the module's parent port (joined to the parent module).
    """

    name: str
    instance: int
    module_link: int
    via_joint: int = -1


@dataclass(frozen=True, slots=True)
class GripperInfo:
    """A gripper of the assembly: its mechanism, which is not part of the arm's model joints.

    Attributes:
        instance: Index of the gripper's module instance.
        prefix: ``m{instance}``, the prefix of its jaw, drive and pad names in the exports.
        spec: The gripper mechanism (:class:`modman.catalog.GripperSpec`).
        node: Link node the jaws slide on.
        ee: Index of the end effector whose chain ends on this module (its TCP is the grasp
            centre), ``-1`` when no chain ends there.
    """

    instance: int
    prefix: str
    spec: GripperSpec
    node: int
    ee: int

    def joint_name(self, jaw: int) -> str:
        """The exported name of jaw ``jaw`` (``m6_jaw_left``)."""
        return f"{self.prefix}_{self.spec.jaws[jaw].name}"

    @property
    def drive_name(self) -> str:
        """The exported name of the drive joint and of its actuator's body (``m6_gripper_drive``)."""
        return f"{self.prefix}_gripper_drive"

    @property
    def actuator_name(self) -> str:
        """The exported name of the drive's actuator (``m6_gripper``)."""
        return f"{self.prefix}_gripper"


@dataclass(frozen=True, eq=False)
class JointTree:
    """Reduced kinematic tree over the model joints, for the compiled kernels.

    With ``F_j`` the frame of joint ``j`` (z along its axis, origin on it) and ``Z_j(q)`` the
    motion ``Rz(q)`` (revolute) or ``Tz(q)`` (prismatic)::

        F_j = F_parent(j) @ Z_parent(q_parent) @ C[j]        (F_j = C[j] for a root joint)
        T_world_ee[e] = F_p @ Z_p(q_p) @ C_ee[e]              p = ee_parent[e] (or C_ee alone)
        T_world_link[l] = F_p @ Z_p(q_p) @ C_link[l]          p = link_parent[l]

    Attributes:
        parent: ``(n,)`` parent joint of each joint, ``-1`` for a root.
        prismatic: ``(n,)`` 1 for prismatic joints, 0 for revolute.
        C: ``(n, 4, 4)``.
        ee_parent: ``(n_ee,)``.
        C_ee: ``(n_ee, 4, 4)``.
        link_parent: ``(n_links,)``.
        C_link: ``(n_links, 4, 4)``.
        idx: ``(2 n + n_ee,)`` packed ``[parent | prismatic | ee_parent]`` for the kernels.
        Cs: ``(n + n_ee, 16)`` packed row-major ``[C | C_ee]`` for the kernels.
        pose_shape: ``(n_ee, 4, 4)``, the shape of one configuration's end-effector poses.
        jacobian_shape: ``(n_ee, 6, n)``, the shape of one configuration's Jacobians.
    """

    parent: IntArray
    prismatic: IntArray
    C: Array
    ee_parent: IntArray
    C_ee: Array
    link_parent: IntArray
    C_link: Array
    idx: IntArray = field(init=False, repr=False)
    Cs: Array = field(init=False, repr=False)
    n_ee: int = field(init=False, repr=False)
    pose_shape: tuple[int, int, int] = field(init=False, repr=False)
    jacobian_shape: tuple[int, int, int] = field(init=False, repr=False)

    def __post_init__(self) -> None:
        idx = np.concatenate([self.parent, self.prismatic, self.ee_parent]).astype(np.int64)
        Cs = np.concatenate([self.C.reshape(-1, 16), self.C_ee.reshape(-1, 16)])
        object.__setattr__(self, "idx", frozen(idx, np.int64))
        object.__setattr__(self, "Cs", frozen(Cs))
        object.__setattr__(self, "n_ee", len(self.ee_parent))
        # the single-configuration calls' result shapes, built once (50 ns of a 1.2 us call)
        object.__setattr__(self, "pose_shape", (len(self.ee_parent), 4, 4))
        object.__setattr__(self, "jacobian_shape", (len(self.ee_parent), 6, len(self.parent)))


@dataclass(frozen=True, eq=False)
class Model:
    """Kinematic model of an assembly. Build it with :func:`build_model`.

    Attributes:
        assembly: The assembly it models.
        joints: Model joints in model order (chain by chain, base to tip, shared joints once).
        links: Link elements, one per node, parents before children.
        end_effectors: End-effector names ``ee0, ee1, ...``; ``ee{k}`` ends chain ``k``.
        branches: Per instance, the branch digits its chains use (sorted).
        T_world_base: ``(4, 4)`` base pose.
        T_ee_tool: ``(n_ee, 4, 4)`` tool offset of each end effector.
        node_parent: ``(n_links,)`` parent node, ``-1`` for the root.
        node_X: ``(n_links, 4, 4)`` fixed transform parent node -> node (before its joint).
        node_joint: ``(n_links,)`` model joint moving the node, ``-1`` if none.
        node_screw: ``(n_links, 6)`` signed screw ``(w, v)`` of that joint in the ``X`` frame.
        ee_node: ``(n_ee,)`` node carrying each end-effector frame.
        ee_X: ``(n_ee, 4, 4)`` node frame -> end-effector frame (tool offset included).
        ee_mask: ``(n_ee, n)`` True where joint ``j`` is on end effector ``e``'s chain.
        tree: Reduced joint tree for the compiled kernels.
        bodies: The link elements' masses and capsules (:class:`modman.placement.Bodies`, each
            in its link frame: the link's module frame at ``q = 0``; on first use).
    """

    assembly: Assembly
    joints: tuple[JointInfo, ...]
    links: tuple[LinkInfo, ...]
    end_effectors: tuple[str, ...]
    branches: tuple[tuple[int, ...], ...]
    T_world_base: Array
    T_ee_tool: Array
    node_parent: IntArray
    node_X: Array
    node_joint: IntArray
    node_screw: Array
    ee_node: IntArray
    ee_X: Array
    ee_mask: NDArray[np.bool_]
    tree: JointTree = field(repr=False)
    _derived: dict[str, Any] = field(default_factory=dict, init=False, repr=False, compare=False)

    def derived(self, key: str, build: Callable[[Model], T]) -> T:
        """Data other packages derive from this model (collision capsules, mass tables, packed IK
        inputs), built once by ``build(model)`` and kept with the model, so it is freed with it.

        A cache keyed by the model elsewhere (a weak-key dictionary) would keep the model alive
        whenever the cached value refers back to it; here the model owns its derived data.

        Args:
            key: The caller's unique key, e.g. ``"planning.collision"``.
            build: Makes the value from the model on first use.
        """
        try:
            return self._derived[key]  # type: ignore[no-any-return]
        except KeyError:
            value = build(self)
            return self._derived.setdefault(key, value)  # type: ignore[no-any-return]

    @cached_property
    def bodies(self) -> Bodies:
        """Masses, centres of mass and collision capsules of the link elements (computed when
        first asked for: a model build does not pay for them)."""
        from modman import placement

        return _link_bodies(
            self.assembly, self.links, placement.bodies_of(self.assembly.catalog), placement.Bodies
        )

    @cached_property
    def grippers(self) -> tuple[GripperInfo, ...]:
        """The grippers of the assembly's modules (catalog ``gripper`` sections), instance order.

        Their jaws are not model joints: :attr:`dof`, the kinematics, IK and the design search
        do not see them; the MJCF and URDF exports and the simulation do.
        """
        asm = self.assembly
        out = []
        for i in range(len(asm.instances)):
            g = asm.module(i).gripper
            if g is None:
                continue
            link = asm.module(i).link_index(g.link)
            node = next(k for k, li in enumerate(self.links) if li.instance == i and li.module_link == link)
            ends = [e for e, c in enumerate(asm.chains) if c.instance == i]
            out.append(GripperInfo(i, f"m{i}", g, node, ends[0] if ends else -1))
        return tuple(out)

    @property
    def dof(self) -> int:
        """Number of model joints ``n``."""
        return len(self.joints)

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Joint names in model order."""
        return tuple(j.name for j in self.joints)

    @property
    def lower(self) -> Array:
        """``(n,)`` lower joint limits."""
        return np.array([j.limits.lower for j in self.joints], dtype=np.float64)

    @property
    def upper(self) -> Array:
        """``(n,)`` upper joint limits."""
        return np.array([j.limits.upper for j in self.joints], dtype=np.float64)

    @property
    def codes(self) -> str:
        """Connection codes of the modelled assembly."""
        return self.assembly.codes()

    def ee_index(self, name: str | int) -> int:
        """Index of an end effector given by name (``"ee1"``) or index (numpy integers too)."""
        if isinstance(name, numbers.Integral) and not isinstance(name, bool | np.bool_):
            if 0 <= name < len(self.end_effectors):
                return int(name)
        elif name in self.end_effectors:
            return self.end_effectors.index(name)
        raise UnknownNameError(f"unknown end effector {name!r}, {one_of(self.end_effectors)}")

    def check_q(self, q: ArrayLike) -> Array:
        """Validate joint values of shape ``(..., n)`` and return them as float64.

        Raises:
            ConfigurationError: Values that are not real numbers (text, bools), NaN, or a last
                axis that is not ``n``.
        """
        # real numbers of any shape (text and bools refused); the shape message names the model
        arr = array(q, "joint values", finite=False)
        if arr.ndim == 0 or arr.shape[-1] != self.dof:
            got = "a scalar" if arr.ndim == 0 else f"{arr.shape[-1]} values (shape {arr.shape})"
            raise ConfigurationError(
                f"expected {self.dof} joint values (shape (..., {self.dof})) for {self.codes}, got {got}"
            )
        if not np.all(np.isfinite(arr)):
            raise ConfigurationError("joint values must be finite numbers (no NaN or inf)")
        return arr

    def zero(self) -> Array:
        """``(n,)`` zero configuration."""
        return np.zeros(self.dof)

    def within_limits(self, q: ArrayLike, tol: float = 0.0) -> NDArray[np.bool_]:
        """``(...)`` True where every joint value of ``q (..., n)`` is within its limits (+ ``tol``)."""
        if not is_finite_real(tol) or tol < 0:
            raise ConfigurationError(f"tol must be a non-negative number, got {shown(tol, 40)}")
        arr = self.check_q(q)
        return np.all((arr >= self.lower - tol) & (arr <= self.upper + tol), axis=-1)


def build_model(
    assembly: Assembly | str,
    *,
    catalog: Catalog | None = None,
    T_world_base: ArrayLike | None = None,
    T_ee_tool: ArrayLike | None = None,
    calibration: Calibration | str | os.PathLike[str] | None = None,
) -> Model:
    """Build the kinematic model of an assembly (or of connection codes).

    Args:
        assembly: An :class:`Assembly`, or a connection-code string.
        catalog: Catalog for a code string (default: built-in); ignored for an Assembly.
        T_world_base: ``(4, 4)`` pose of the base in the world, identity by default.
        T_ee_tool: ``(n_ee, 4, 4)`` or ``(4, 4)`` (all end effectors) tool offsets, identity by
            default.
        calibration: A :class:`modman.calibration.Calibration` of this assembly, or its
            ``modman-calibration/1`` file: the joints' local frames, the base and the tool are
            corrected, and poses are in the measuring device's frame (``T_world_base``, when given,
            is then the device in the world).

    Returns:
        The immutable :class:`Model`.
    """
    if not isinstance(assembly, str | Assembly):
        raise ConfigurationError(
            f"build_model needs connection codes (a str) or an Assembly, got {type(assembly).__name__}"
        )
    asm = assemble(assembly, catalog) if isinstance(assembly, str) else assembly
    base = np.eye(4) if T_world_base is None else _transform(T_world_base, "T_world_base")
    n_ee = len(asm.chains)
    if T_ee_tool is None:
        tools = np.broadcast_to(np.eye(4), (n_ee, 4, 4))
    else:
        t = _float_array(T_ee_tool, "T_ee_tool")
        if t.shape == (4, 4):
            t = np.broadcast_to(t, (n_ee, 4, 4))
        if t.shape != (n_ee, 4, 4):
            raise ConfigurationError(f"T_ee_tool must have shape (4, 4) or ({n_ee}, 4, 4), got {t.shape}")
        tools = np.stack([_transform(x, "T_ee_tool") for x in t])
    cal = None
    if calibration is not None:  # modman.calibration: the identified geometry of this assembly
        from modman.calibration.errormodel import as_calibration

        cal = as_calibration(calibration)
        base = base @ cal.T_device_base

    # --- joint order: chain by chain, base to tip, each (instance, joint) once --------------
    joint_index: dict[tuple[int, int], int] = {}
    joints: list[JointInfo] = []
    branches: list[set[int]] = [set() for _ in asm.instances]
    chain_ends: list[tuple[int, int, int | None]] = []  # (instance, link, port)
    for k in range(n_ee):
        path = asm.chain_path(k)
        for n, i in enumerate(path):
            inst = asm.instances[i]
            spec = asm.module(i)
            child_port = asm.instances[path[n + 1]].parent_port if n + 1 < len(path) else asm.chains[k].port
            branch = spec.branch_for(inst.port, child_port)
            branches[i].add(branch.index)
            for j, sign in zip(branch.joints, branch.signs, strict=True):
                if (i, j) not in joint_index:
                    js = spec.joints[j]
                    joint_index[(i, j)] = len(joints)
                    joints.append(JointInfo(f"m{i}_{js.name}", js.type, js.limits, i, j, sign))
        end_i = asm.chains[k].instance
        end_spec = asm.module(end_i)
        end_port = asm.chains[k].port
        frame = end_spec.ports[end_port] if end_port is not None else end_spec.end_frame()
        chain_ends.append((end_i, end_spec.link_index(frame.link), end_port))

    # --- link nodes: per instance, breadth first from the parent-port link -------------------
    from modman import placement  # compiled: imported when a model is built, not with modman

    links: list[LinkInfo] = []
    node_of: dict[tuple[int, int], int] = {}
    parent_l: list[int] = []
    X_l: list[Array] = []
    joint_l: list[int] = []
    screw_l: list[Array] = []
    for i, inst in enumerate(asm.instances):
        spec = asm.module(i)
        if inst.parent is None:
            root_link, root_parent, X = 0, -1, base
        else:
            pspec = asm.module(inst.parent)
            assert inst.parent_port is not None and inst.port is not None
            root_link = spec.port_link(inst.port)
            root_parent = node_of[(inst.parent, pspec.port_link(inst.parent_port))]
            # eqs. 7-8: the parent's port, the offset, the inverse of this module's port
            X = placement.module_frame(
                pspec.ports[inst.parent_port].T, inst.offset, spec.ports[inst.port].T_inv
            )
        for link, from_link, j, sign in spec.walk(root_link):
            node_of[(i, link)] = len(links)
            links.append(LinkInfo(f"m{i}_{spec.links[link]}", i, link, j))
            if from_link < 0:
                parent_l.append(root_parent)
                X_l.append(X)
                joint_l.append(-1)
                screw_l.append(_ZERO6)
                continue
            parent_l.append(node_of[(i, from_link)])
            X_l.append(_EYE)
            mj = joint_index.get((i, j), -1)
            joint_l.append(mj)
            screw_l.append(sign * spec.joints[j].screw if mj >= 0 else _ZERO6)

    ee_node = np.array([node_of[(i, link)] for i, link, _ in chain_ends], dtype=np.int64)
    ee_X = np.empty((n_ee, 4, 4))
    tool_cal = _EYE if cal is None else cal.T_tool
    for e, (i, _, port) in enumerate(chain_ends):
        spec = asm.module(i)
        frame = spec.ports[port] if port is not None else spec.end_frame()
        ee_X[e] = frame.T @ tool_cal @ tools[e]

    node_parent = np.array(parent_l, dtype=np.int64)
    node_joint = np.array(joint_l, dtype=np.int64)
    node_X = np.array(X_l)
    if cal is not None:
        cal.check(asm.codes(), tuple(j.name for j in joints), n_ee)
        node_X = cal.correct_nodes(node_joint, node_X)
    node_screw = np.array(screw_l)
    n = len(joints)
    ee_mask = np.zeros((n_ee, n), dtype=bool)
    for e in range(n_ee):
        k = int(ee_node[e])
        while k >= 0:
            if node_joint[k] >= 0:
                ee_mask[e, node_joint[k]] = True
            k = int(node_parent[k])

    tree = _reduce(node_parent, node_X, node_joint, node_screw, ee_node, ee_X, n)
    return Model(
        assembly=asm,
        joints=tuple(joints),
        links=tuple(links),
        end_effectors=tuple(f"ee{k}" for k in range(n_ee)),
        branches=tuple(tuple(sorted(b)) for b in branches),
        T_world_base=frozen(base),
        T_ee_tool=frozen(tools),
        node_parent=frozen(node_parent, np.int64),
        node_X=frozen(node_X),
        node_joint=frozen(node_joint, np.int64),
        node_screw=frozen(node_screw),
        ee_node=frozen(ee_node, np.int64),
        ee_X=frozen(ee_X),
        ee_mask=frozen(ee_mask, np.bool_),
        tree=tree,
    )


_EYE = frozen(np.eye(4))
_ZERO6 = frozen(np.zeros(6))


def node_ancestors(node_parent: IntArray) -> list[list[int]]:
    """Per link node ``k``, ``[k, parent of k, ..., root]``: the nodes from it up to the root."""
    chains: list[list[int]] = []
    for k in range(len(node_parent)):
        chain, a = [], k
        while a >= 0:
            chain.append(a)
            a = int(node_parent[a])
        chains.append(chain)
    return chains


def _float_array(x: ArrayLike, name: str) -> Array:
    arr = real_array(x, name)  # text, bools, complex and ragged nestings refused
    if not np.all(np.isfinite(arr)):
        raise ConfigurationError(f"{name} must be finite (no NaN or inf)")
    return arr


def _transform(T: ArrayLike, name: str) -> Array:
    arr = _float_array(T, name)
    if arr.shape != (4, 4):
        raise ConfigurationError(f"{name} must be a 4x4 transform, got shape {arr.shape}")
    R = arr[:3, :3]
    if not (np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.isclose(np.linalg.det(R), 1.0, atol=1e-9)):
        raise ConfigurationError(f"{name} is not a rigid transform (its rotation is not orthonormal)")
    if not np.allclose(arr[3], [0.0, 0.0, 0.0, 1.0]):
        raise ConfigurationError(f"{name} must have last row [0, 0, 0, 1]")
    return arr


def axis_frames(S: ArrayLike) -> Array:
    """Frames ``G (k, 4, 4)`` with z along each screw axis of unit screws ``S (k, 6)`` and origin
    on it: ``exp([S] t) = G Z(t) G^-1`` with ``Z`` a rotation about (or translation along) z
    (:func:`modman.placement.axis_frames`, the one completion of an axis to a frame)."""
    from modman import placement

    return placement.axis_frames(np.asarray(S, dtype=np.float64))


def _reduce(
    node_parent: IntArray,
    node_X: Array,
    node_joint: IntArray,
    node_screw: Array,
    ee_node: IntArray,
    ee_X: Array,
    n: int,
) -> JointTree:
    """Fold the fixed transforms of the node tree into one constant per joint, link and EE."""
    N = len(node_parent)
    T0 = np.empty((N, 4, 4))  # node poses at q = 0
    owner = np.full(N, -1, dtype=np.int64)  # nearest model joint at or above each node
    F0 = np.empty((n, 4, 4))  # joint frames at q = 0
    parent = np.full(n, -1, dtype=np.int64)
    jnodes = np.flatnonzero(node_joint >= 0)
    G = np.empty((n, 4, 4))
    G[node_joint[jnodes]] = axis_frames(node_screw[jnodes]) if n else G
    for k in range(N):
        p = node_parent[k]
        X = node_X[k]
        if p < 0:
            T0[k] = X
        elif X is _EYE or (X[0, 0] == 1.0 and X[1, 1] == 1.0 and X[2, 2] == 1.0 and not X[:3, 3].any()):
            T0[k] = T0[p]  # inside a module every link frame is the module frame at q = 0
            owner[k] = owner[p]
        else:
            T0[k] = T0[p] @ X
            owner[k] = owner[p]
        j = node_joint[k]
        if j >= 0:
            F0[j] = T0[k] @ G[j]
            parent[j] = owner[k]
            owner[k] = j
    prismatic = (np.abs(node_screw[jnodes, :3]).sum(axis=1) == 0.0).astype(np.int64)
    order = np.empty(n, dtype=np.int64)
    order[node_joint[jnodes]] = np.arange(len(jnodes))
    prismatic = prismatic[order]
    F0_inv = se3.inverse(F0)

    def fold(par: IntArray, T: Array) -> Array:
        """``inv(F0[par]) @ T`` (``T`` itself where ``par < 0``)."""
        out = T.copy()
        has = par >= 0
        out[has] = F0_inv[par[has]] @ T[has]
        return out

    C = fold(parent, F0)
    ee_parent = owner[ee_node]
    C_ee = fold(ee_parent, T0[ee_node] @ ee_X)
    link_parent = owner.copy()
    C_link = fold(link_parent, T0)
    return JointTree(
        parent=frozen(parent, np.int64),
        prismatic=frozen(prismatic, np.int64),
        C=frozen(C),
        ee_parent=frozen(ee_parent, np.int64),
        C_ee=frozen(C_ee),
        link_parent=frozen(link_parent, np.int64),
        C_link=frozen(C_link),
    )


def _link_bodies(
    asm: Assembly, links: tuple[LinkInfo, ...], bodies: dict[str, Bodies], make: type[Bodies]
) -> Bodies:
    """Each link element's mass, centre of mass and capsules, from its module's bodies (``make``:
    the :class:`modman.placement.Bodies` class, passed in so this module need not import numba)."""
    N = len(links)
    mass, com = np.empty(N), np.empty((N, 3))
    cap_node, cap_module = [], []

    start = 0
    for i in range(len(asm.instances)):  # the nodes of an instance are contiguous
        b = bodies[asm.module(i).id]
        L = len(b.mass)
        ml = np.fromiter((links[k].module_link for k in range(start, start + L)), np.int64, L)
        mass[start : start + L] = b.mass[ml]
        com[start : start + L] = b.com[ml]
        if len(b.cap_r):
            node = np.empty(L, dtype=np.int64)
            node[ml] = np.arange(start, start + L)
            cap_node.append(node[b.cap_link])
            cap_module.append(b)
        start += L
    if cap_node:
        nodes = np.concatenate(cap_node)
        order = np.argsort(nodes, kind="stable")  # link order, then catalog order
        cap_a = np.concatenate([b.cap_a for b in cap_module])[order]
        cap_b = np.concatenate([b.cap_b for b in cap_module])[order]
        cap_r = np.concatenate([b.cap_r for b in cap_module])[order]
        sphere = np.concatenate([b.cap_sphere for b in cap_module])[order]
        nodes = nodes[order]
    else:
        nodes, cap_a, cap_b, cap_r = np.zeros(0, np.int64), np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0)
        sphere = np.zeros(0, dtype=np.bool_)
    return make(
        mass=frozen(mass),
        com=frozen(com),
        cap_link=frozen(nodes, np.int64),
        cap_a=frozen(cap_a),
        cap_b=frozen(cap_b),
        cap_r=frozen(cap_r),
        cap_sphere=frozen(sphere, np.bool_),
    )


def as_model(robot: Model | Assembly | str) -> Model:
    """The model of ``robot``: a :class:`Model` as is, an :class:`Assembly` or connection codes built
    with the built-in catalog (:func:`modman.build_model`).

    Raises:
        ConfigurationError: ``robot`` is none of these.
        CodeError: Malformed connection codes.
    """
    if isinstance(robot, Model):
        return robot
    if isinstance(robot, Assembly | str):
        return build_model(robot)
    raise ConfigurationError(
        f"expected a Model, an Assembly or connection codes, got {type(robot).__name__} {shown(robot)}"
    )
