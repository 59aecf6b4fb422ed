"""Statics: joint torques and connector loads that hold an assembly still under gravity and payload.

All functions are batch-first over configurations ``q (..., n)``; the gravity torques run in a
compiled kernel (:mod:`modman.statics._kernel`, microseconds per configuration), the connector
loads are vectorised numpy over the compiled link poses:

- :func:`gravity_torques`: ``tau (..., n)``, the generalized gravity ``g(q)`` of ``M qdd + C qd +
  g = tau`` (pinocchio's ``computeGeneralizedGravity``), i.e. the joint torques that hold the pose.
- :func:`connector_loads`: the wrench each module connection carries, in the connector frame.
- :func:`check_loads`: both, compared with the rated and peak torques of Table 2 and with the
  connector loads the paper's FEM analysis validated.

Masses and centres of mass per link element are the estimates of :mod:`modman.inertia` (module
mass split by geometry volume); the payload is a point mass at each end effector's tool frame
(or at an offset in it). Motion (inertial and Coriolis) loads are not included: these are static.

Connector frame: the child module's port frame at the connection, z the outward normal of the
child's connector face (pointing into the parent), x the offset reference line. The wrench is the
one the parent exerts on everything beyond the connection, at the port origin: ``F_z > 0`` is
tension (the parent pulls the child towards itself), ``F_xy`` shear, ``M_xy`` bending (the
paper's "torsion about the radial direction"), ``M_z`` torsion about the axis.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman.catalog import joint_rating
from modman.errors import ConfigurationError
from modman.inertia import link_mass_properties
from modman.kinematics import link_poses
from modman.model import Model, node_ancestors
from modman.typing import Array
from modman.validate import is_finite_real, real_array, shown

__all__ = [
    "CONNECTOR_BENDING_FOS",
    "CONNECTOR_BENDING_NM",
    "CONNECTOR_TENSILE_FOS",
    "CONNECTOR_TENSILE_N",
    "CONNECTOR_TORSION_FOS",
    "CONNECTOR_TORSION_NM",
    "GRAVITY",
    "ConnectorLoads",
    "LoadCheck",
    "check_loads",
    "connector_loads",
    "gravity_torques",
    "torque_ratings",
]


GRAVITY = (0.0, 0.0, -9.81)
"""m/s^2 in the world frame (pinocchio's and MuJoCo's default magnitude)."""
GRAVITY_ARRAY = np.array(GRAVITY)
GRAVITY_ARRAY.setflags(write=False)

# The paper's FEM analysis of one fixing wing (section II-A, Fig. 2): the loads and the factors of
# safety it reports, as it reports them. Two caveats, both the paper's:
# - it applies 160 Nm, "the maximum peak torque of the large joint module (Table 2)", but Table 2
#   gives 157 Nm; we keep the 160 Nm that was analysed (the rating is what was validated);
# - its factors do not all follow from its own stresses: 59.7 MPa x 8.46 = 505 MPa and
#   71.2 MPa x 7.09 = 505 MPa (one yield strength), but 127 MPa x 4.97 = 631 MPa. We keep 4.97 as
#   printed; with the 505 MPa of the other two it would be 3.98. The safety factors computed from
#   these (LoadCheck.connector_safety_factor) inherit that inconsistency.
CONNECTOR_TENSILE_N = 1000.0
"""N: tensile force of the paper's FEM analysis of one fixing wing (Fig. 2a)."""
CONNECTOR_TENSILE_FOS = 8.46
"""The paper's factor of safety at :data:`CONNECTOR_TENSILE_N` (max stress 59.7 MPa)."""
CONNECTOR_BENDING_NM = 160.0
"""Nm: torsion about the radial direction (a bending moment) of the FEM analysis (Fig. 2b); the
paper calls it the large joint's peak torque, which its Table 2 gives as 157 Nm."""
CONNECTOR_BENDING_FOS = 7.09
"""The paper's factor of safety at :data:`CONNECTOR_BENDING_NM` (max stress 71.2 MPa)."""
CONNECTOR_TORSION_NM = 160.0
"""Nm: torsion about the axial direction of the FEM analysis (Fig. 2c); 160 Nm as analysed (Table 2's
peak is 157 Nm)."""
CONNECTOR_TORSION_FOS = 4.97
"""The paper's factor of safety at :data:`CONNECTOR_TORSION_NM` (max stress 127 MPa): as printed,
though 127 MPa x 4.97 = 631 MPa disagrees with the 505 MPa the other two factors imply (3.98)."""


@dataclass(frozen=True, eq=False)
class _Mass:
    """Per-model constants: link masses and centres, and which joints / connections carry what."""

    mass: Array  # (L,)
    com: Array  # (L, 3) in the link frame
    joint_carries: Array  # (n, L) 1 where joint j carries link k
    joint_node: NDArray[np.int64]  # (n,)
    connections: tuple[tuple[int, int], ...]  # (parent instance, child instance)
    connection_node: NDArray[np.int64]  # (C,) child's root node
    connection_port: Array  # (C, 4, 4) root node frame -> child's port frame
    connection_carries: Array  # (C, L)
    ee_on_connection: Array  # (C, n_ee) 1 where the connection carries end effector e
    link_parent: NDArray[np.int64]  # (L,) of the reduced tree, for the kernel
    C_link: Array  # (L, 16)
    joint_carries_mask: NDArray[np.bool_]  # (n, L)
    no_payload: Array  # (n_ee,) zeros
    no_offset: Array  # (n_ee, 3) zeros


def _mass(model: Model) -> _Mass:
    return model.derived("statics.mass", _build_mass)


def _build_mass(model: Model) -> _Mass:
    asm = model.assembly
    props = {i: link_mass_properties(asm.module(i)) for i in range(len(asm.instances))}
    L, n = len(model.links), model.dof
    mass = np.ascontiguousarray(
        [props[lk.instance][lk.module_link].mass for lk in model.links], dtype=np.float64
    )
    com = np.ascontiguousarray(
        np.array([props[lk.instance][lk.module_link].com for lk in model.links]).reshape(L, 3)
    )
    ancestors = node_ancestors(model.node_parent)
    carries = np.zeros((n, L))
    joint_node = np.zeros(n, dtype=np.int64)
    for k in range(L):
        j = int(model.node_joint[k])
        if j >= 0:
            joint_node[j] = k
        for a in ancestors[k]:
            if model.node_joint[a] >= 0:
                carries[model.node_joint[a], k] = 1.0
    roots = {lk.instance: k for k, lk in enumerate(model.links) if lk.via_joint < 0}
    connections, nodes, ports = [], [], []
    for i, inst in enumerate(asm.instances):
        if inst.parent is None:
            continue
        assert inst.port is not None
        connections.append((inst.parent, i))
        nodes.append(roots[i])
        ports.append(asm.module(i).ports[inst.port].T)
    C = len(connections)
    conn_carries = np.zeros((C, L))
    ee_on = np.zeros((C, len(model.end_effectors)))
    for c, root in enumerate(nodes):
        for k in range(L):
            if root in ancestors[k]:
                conn_carries[c, k] = 1.0
        for e, node in enumerate(model.ee_node):
            if root in ancestors[int(node)]:
                ee_on[c, e] = 1.0
    out = _Mass(
        mass=mass,
        com=com,
        joint_carries=carries,
        joint_node=joint_node,
        connections=tuple(connections),
        connection_node=np.array(nodes, dtype=np.int64),
        connection_port=np.array(ports).reshape(C, 4, 4),
        connection_carries=conn_carries,
        ee_on_connection=ee_on,
        link_parent=np.ascontiguousarray(model.tree.link_parent),
        C_link=np.ascontiguousarray(model.tree.C_link.reshape(L, 16)),
        joint_carries_mask=np.ascontiguousarray(carries > 0.5),
        no_payload=np.zeros(len(model.end_effectors)),
        no_offset=np.zeros((len(model.end_effectors), 3)),
    )
    return out


MAX_PAYLOAD_KG = 1000.0
"""Our bound on a payload mass (kg): far above any ModMan arm's (Table 2's large joint holds 157 Nm),
low enough that torques and loads stay finite numbers."""
MAX_PAYLOAD_OFFSET_M = 10.0
"""Our bound on a payload's offset from its tool frame (m)."""
MAX_GRAVITY = 100.0
"""Our bound on the magnitude of the gravity vector (m/s^2, about 10 g)."""


def _real_array(value: object, name: str, what: str) -> Array:
    """``value`` as a float64 array of real numbers (:func:`modman.validate.real_array`), with
    this module's message naming ``what`` is expected."""
    try:
        return real_array(value, name)  # type: ignore[arg-type]
    except ConfigurationError:
        raise ConfigurationError(f"{name} must be {what}, got {shown(value, 80)}") from None


def _payload(model: Model, payload_kg: ArrayLike, payload_com: ArrayLike | None) -> tuple[Array, Array]:
    """``(m (n_ee,), offset (n_ee, 3))`` of the payload at each end effector."""
    E = len(model.end_effectors)
    what = f"one mass or one per end effector ({E}), in kg"
    if type(payload_kg) is float or type(payload_kg) is int:
        if not is_finite_real(payload_kg):  # float() of a 400-digit int overflows
            raise ConfigurationError(f"payload_kg must be {what}, got a number too large for a float")
        m = np.full(E, float(payload_kg))
    else:
        try:
            m = np.broadcast_to(_real_array(payload_kg, "payload_kg", what), (E,)).copy()
        except ValueError:
            raise ConfigurationError(f"payload_kg must be {what}, got {shown(payload_kg, 80)}") from None
    if not (np.isfinite(m).all() and (m >= 0).all() and (m <= MAX_PAYLOAD_KG).all()):
        raise ConfigurationError(
            f"payload_kg must be in [0, {MAX_PAYLOAD_KG:g}] kg, got {shown(m.tolist(), 80)}"
        )
    if payload_com is None:
        off = _mass(model).no_offset
    else:
        what = f"an offset of shape (3,) or ({E}, 3), in m"
        try:
            off = np.broadcast_to(_real_array(payload_com, "payload_com", what), (E, 3)).copy()
        except ValueError:
            raise ConfigurationError(
                f"payload_com must have shape (3,) or ({E}, 3), got {np.shape(payload_com)}"
            ) from None
        if not (np.all(np.isfinite(off)) and np.all(np.abs(off) <= MAX_PAYLOAD_OFFSET_M)):
            raise ConfigurationError(f"payload_com must be finite and within {MAX_PAYLOAD_OFFSET_M:g} m")
    return m, off


def _gravity(gravity: ArrayLike) -> Array:
    what = "a vector of 3 finite numbers (m/s^2)"
    g = _real_array(gravity, "gravity", what)
    if g.shape != (3,) or not np.all(np.isfinite(g)):
        raise ConfigurationError(f"gravity must be {what}, got {shown(gravity, 80)}")
    if not (np.abs(g) <= MAX_GRAVITY).all() or float(np.linalg.norm(g)) > MAX_GRAVITY:
        raise ConfigurationError(
            f"gravity must be at most {MAX_GRAVITY:g} m/s^2 in magnitude, got {g.tolist()}"
        )
    return g


def _batch(model: Model, q: ArrayLike) -> tuple[Array, tuple[int, ...]]:
    """Checked configurations ``(..., n)`` as one C-contiguous batch ``(B, n)``, and the ``...``."""
    arr = model.check_q(q)
    lead = arr.shape[:-1]
    return np.ascontiguousarray(arr.reshape(math.prod(lead), model.dof)), lead


def _mass_points(
    model: Model, q: Array, payload_kg: ArrayLike, payload_com: ArrayLike | None
) -> tuple[Array, Array, Array, Array, _Mass]:
    """Link poses ``(B, L, 4, 4)``, link mass centres ``(B, L, 3)`` and payload points ``(B, E, 3)``."""
    mp = _mass(model)
    m_pay, off = _payload(model, payload_kg, payload_com)
    T = link_poses(model, q)  # (B, L, 4, 4)
    p_link = np.einsum("blij,lj->bli", T[..., :3, :3], mp.com) + T[..., :3, 3]
    T_ee = T[:, model.ee_node] @ model.ee_X  # (B, E, 4, 4)
    p_pay = np.einsum("beij,ej->bei", T_ee[..., :3, :3], off) + T_ee[..., :3, 3]
    return T, p_link, p_pay, m_pay, mp


def gravity_torques(
    model: Model,
    q: ArrayLike,
    *,
    payload_kg: ArrayLike = 0.0,
    payload_com: ArrayLike | None = None,
    gravity: ArrayLike = GRAVITY,
) -> Array:
    """Joint torques that hold configurations still against gravity: ``q (..., n) -> (..., n)``.

    ``tau_j = -sum_k m_k g . dp_k/dq_j`` over the link elements (and payloads) joint ``j`` carries;
    for a revolute joint with world axis ``w`` through ``o`` that is ``-w . sum_k (p_k - o) x m_k g``.

    Args:
        model: The robot.
        q: ``(..., n)`` configurations.
        payload_kg: Payload mass at each end effector (kg): one value, or ``(n_ee,)``.
        payload_com: Payload centre in the end-effector (tool) frame, ``(3,)`` or ``(n_ee, 3)``;
            default the tool frame origin.
        gravity: Gravity acceleration in the world frame (m/s^2).

    Returns:
        ``(..., n)`` torques (Nm; N for prismatic joints), physical sign convention of the model
        joints: the torque the actuator must apply.

    Raises:
        ConfigurationError: Malformed ``q``; a payload mass that is not one non-negative real
            number or one per end effector (bools and complex numbers included); a payload
            offset or gravity that is not real numbers of the right shape, or not finite.
    """
    q2, lead = _batch(model, q)
    n = model.dof
    mp = _mass(model)
    # exact types: a bool is an int, but True is no mass (and is rejected by _payload)
    if (type(payload_kg) is float or type(payload_kg) is int) and payload_kg == 0.0 and payload_com is None:
        m_pay, off = mp.no_payload, mp.no_offset  # the control loop's call: skip the checks
    else:
        m_pay, off = _payload(model, payload_kg, payload_com)
    g = GRAVITY_ARRAY if gravity is GRAVITY else _gravity(gravity)
    out = np.empty((len(q2), n))
    if n:
        from modman.statics._kernel import gravity as kernel

        tree = model.tree
        kernel(q2, tree.idx, tree.Cs, mp.link_parent, mp.C_link, mp.mass, mp.com, mp.joint_carries_mask,
               model.ee_mask, m_pay, off, g, out)  # fmt: skip
    return out.reshape(*lead, n)


@dataclass(frozen=True, eq=False)
class ConnectorLoads:
    """Static wrench at every module connection, in the connector frame (see the module docstring).

    Attributes:
        connections: ``(parent instance, child instance)`` per connection, in instance order.
        force: ``(..., C, 3)`` force the parent exerts on the child side (N).
        moment: ``(..., C, 3)`` moment about the port origin (Nm).
    """

    connections: tuple[tuple[int, int], ...]
    force: Array
    moment: Array

    @property
    def tension(self) -> Array:
        """``(..., C)`` axial force pulling the connector apart (N), 0 in compression."""
        return np.maximum(self.force[..., 2], 0.0)

    @property
    def axial(self) -> Array:
        """``(..., C)`` signed axial force (N), positive in tension."""
        return self.force[..., 2]

    @property
    def shear(self) -> Array:
        """``(..., C)`` radial (shear) force magnitude (N)."""
        return np.hypot(self.force[..., 0], self.force[..., 1])

    @property
    def bending(self) -> Array:
        """``(..., C)`` moment about radial directions (N m), the paper's radial torsion."""
        return np.hypot(self.moment[..., 0], self.moment[..., 1])

    @property
    def torsion(self) -> Array:
        """``(..., C)`` moment about the connector axis magnitude (N m)."""
        return np.abs(self.moment[..., 2])

    @property
    def force_magnitude(self) -> Array:
        """``(..., C)`` total force (N)."""
        return np.linalg.norm(self.force, axis=-1)  # type: ignore[no-any-return]


def connector_loads(
    model: Model,
    q: ArrayLike,
    *,
    payload_kg: ArrayLike = 0.0,
    payload_com: ArrayLike | None = None,
    gravity: ArrayLike = GRAVITY,
) -> ConnectorLoads:
    """Static force and moment at each module connection: ``q (..., n)`` -> arrays ``(..., C, 3)``.

    The connection carries the weight of every link element beyond it and the payloads of the end
    effectors beyond it. Arguments as in :func:`gravity_torques`.

    Raises:
        ConfigurationError: As :func:`gravity_torques`.
    """
    q2, lead = _batch(model, q)
    g = _gravity(gravity)
    T, p_link, p_pay, m_pay, mp = _mass_points(model, q2, payload_kg, payload_com)
    C = len(mp.connections)
    if C == 0:
        z = np.zeros((*lead, 0, 3))
        return ConnectorLoads(connections=(), force=z, moment=z.copy())
    M_c = mp.connection_carries @ mp.mass + mp.ee_on_connection @ m_pay  # (C,)
    S_c = np.einsum("cl,l,bli->bci", mp.connection_carries, mp.mass, p_link) + np.einsum(
        "ce,e,bei->bci", mp.ee_on_connection, m_pay, p_pay
    )
    T_port = T[:, mp.connection_node] @ mp.connection_port  # (B, C, 4, 4)
    R, o = T_port[..., :3, :3], T_port[..., :3, 3]
    F_world = -M_c[None, :, None] * g  # the support force balances the weight
    M_world = -np.cross(S_c - M_c[None, :, None] * o, g)
    F = np.einsum("bcji,bcj->bci", R, np.broadcast_to(F_world, M_world.shape))
    M = np.einsum("bcji,bcj->bci", R, M_world)
    return ConnectorLoads(
        connections=mp.connections, force=F.reshape(*lead, C, 3), moment=M.reshape(*lead, C, 3)
    )


@dataclass(frozen=True, eq=False)
class LoadCheck:
    """Static loads over a set of configurations, against the ratings.

    Attributes:
        tau: ``(B, n)`` holding torques.
        rated_torque: ``(n,)``.
        peak_torque: ``(n,)``.
        loads: Connector loads over the batch, arrays ``(B, C, 3)``.
    """

    tau: Array
    rated_torque: Array
    peak_torque: Array
    loads: ConnectorLoads

    @property
    def torque_ratio(self) -> Array:
        """``(B, n)`` ``|tau| / rated``."""
        return np.abs(self.tau) / self.rated_torque  # type: ignore[no-any-return]

    @property
    def within_rated(self) -> NDArray[np.bool_]:
        """``(B,)`` every joint at or below its rated (continuous) torque."""
        return np.all(np.abs(self.tau) <= self.rated_torque, axis=-1)  # type: ignore[no-any-return]

    @property
    def within_peak(self) -> NDArray[np.bool_]:
        """``(B,)`` every joint at or below its peak torque."""
        return np.all(np.abs(self.tau) <= self.peak_torque, axis=-1)  # type: ignore[no-any-return]

    def connector_ratios(self) -> dict[str, Array]:
        """``(B, C)`` load / validated load: ``force`` (total force vs 1000 N), bending, torsion."""
        return {
            "force": self.loads.force_magnitude / CONNECTOR_TENSILE_N,
            "bending": self.loads.bending / CONNECTOR_BENDING_NM,
            "torsion": self.loads.torsion / CONNECTOR_TORSION_NM,
        }

    @property
    def connectors_within(self) -> NDArray[np.bool_]:
        """``(B,)`` every connection within the FEM-validated loads."""
        r = self.connector_ratios()
        ok = np.all((r["force"] <= 1.0) & (r["bending"] <= 1.0) & (r["torsion"] <= 1.0), axis=-1)
        return ok  # type: ignore[no-any-return]

    def connector_safety_factor(self) -> Array:
        """``(B, C)`` estimated safety factor of one fixing wing, ``min_k FoS_k load_k / load``.

        Linear-elastic scaling of the paper's FEM results (the assembled connector has two wings:
        the paper expects at least twice this).
        """
        r = self.connector_ratios()
        with np.errstate(divide="ignore"):
            fos = np.minimum.reduce(
                [
                    CONNECTOR_TENSILE_FOS / r["force"],
                    CONNECTOR_BENDING_FOS / r["bending"],
                    CONNECTOR_TORSION_FOS / r["torsion"],
                ]
            )
        return fos  # type: ignore[no-any-return]


def torque_ratings(model: Model) -> tuple[Array, Array]:
    """``(rated (n,), peak (n,))`` joint torques, by :func:`modman.catalog.joint_rating`.

    The module's actuator data (Table 2); for a module without, the joint's ``effort`` limit as
    rated and :data:`~modman.catalog.FALLBACK_PEAK_RATIO` times it as peak, and infinity without one.
    """
    ratings = [joint_rating(model.assembly.module(j.instance), j.module_joint) for j in model.joints]
    return np.array([r.rated_torque for r in ratings]), np.array([r.peak_torque for r in ratings])


def check_loads(
    model: Model,
    q: ArrayLike,
    *,
    payload_kg: ArrayLike = 0.0,
    payload_com: ArrayLike | None = None,
    gravity: ArrayLike = GRAVITY,
) -> LoadCheck:
    """Holding torques and connector loads of configurations ``q (B, n)`` (or ``(n,)``) vs ratings.

    Rated and peak torques are :func:`torque_ratings`; the connector ratings are the paper's FEM
    loads.

    Raises:
        ConfigurationError: As :func:`gravity_torques`, or ``q`` not ``(n,)`` or ``(B, n)``.
    """
    q2 = np.atleast_2d(model.check_q(q))
    if q2.ndim != 2:
        raise ConfigurationError(f"q must have shape (n,) or (B, n), got {np.shape(q)}")
    kwargs: dict[str, Any] = {"payload_kg": payload_kg, "payload_com": payload_com, "gravity": gravity}
    rated, peak = torque_ratings(model)
    return LoadCheck(
        tau=gravity_torques(model, q2, **kwargs),
        rated_torque=rated,
        peak_torque=peak,
        loads=connector_loads(model, q2, **kwargs),
    )
