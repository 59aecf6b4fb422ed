"""The calibration's error model: local product-of-exponentials corrections (Chen and Yang 1997).

A calibration changes three things of the model of :mod:`modman.model`, and nothing else:

* **per model joint** ``j`` (on node ``k``), a correction ``D_j`` of its local frame, the link
  frame just before the joint: ``X_k -> X_k @ D_j``. The joint's screw stays ``S_k`` in that frame,
  so ``D_j`` moves and tilts the axis (connector mating, machining) and turns its zero (a zero
  offset), which is the local POE error model of Chen and Yang, 6 parameters per dyad;
* **the base**: ``T_world_base -> T_world_base @ T_device_base``, the robot in the measuring
  device's frame (a laser tracker's), so that poses of a calibrated model are what the device
  measures;
* **the tool**: ``ee_X -> frame @ T_tool @ T_ee_tool``, from the catalog's end frame to the
  measured point (``tool: point``, a translation only) or frame (``tool: frame``).

Parameters. ``D_j`` is written in the joint's axis frame ``G_j`` (z along the axis,
:func:`modman.placement.axis_frames`): ``D_j = G_j E(r, t) G_j^-1`` with ``E(r, t) = [exp(r), t]``,
``r`` a rotation vector and ``t`` a translation (6 parameters ``rx ry rz tx ty tz``). In that frame
the two directions that commute with the joint's motion, ``rz`` and ``tz`` (a prismatic joint's
``tx ty tz rz``), can be moved through the joint into the next frame: they are the parameters a
QR of the identification Jacobian finds unidentifiable. The base correction is written in the first
joint's axis frame at ``q = 0`` (``T_device_base = B0 H E(r, t) H^-1`` with ``B0`` the initial
registration and ``H`` that frame in the base), so that the base's own unidentifiable pair is
also ``rz tz`` (a turn about, a shift along the first axis: a zero offset of joint 1). The tool
point has ``tx ty tz`` in the end frame; a tool frame ``rx ry rz tx ty tz``
(``T_tool = T0 E(r, t)``).

Derivatives. For a parameter block applied at a frame ``A`` (the frame just after its ``E``), a
local perturbation ``E -> E [exp(dw), dv]`` moves a point ``p`` (world) by
``dp = (R_A dw) x (p - o_A) + R_A dv`` and a rotation by ``dR = [R_A dw] R``. With ``dr`` and
``dt`` of ``E(r, t)``: ``dw = J_r(r) dr`` (the right Jacobian of SO(3)'s exponential) and
``dv = exp(r)^T dt``. That is :meth:`ErrorModel.jacobian`; a test checks it against finite
differences.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
from numpy.typing import NDArray

from modman import so3
from modman._attributes import Attribute
from modman.errors import ModmanError
from modman.typing import Array

if TYPE_CHECKING:
    from modman.assembly import Assembly
    from modman.model import Model

__all__ = [
    "BLOCK",
    "Calibration",
    "CalibrationError",
    "ErrorModel",
    "right_jacobian",
]

ToolKind = Literal["point", "frame"]

BLOCK = ("rx", "ry", "rz", "tx", "ty", "tz")
"""The six parameters of a frame correction ``E(r, t)``, in parameter-vector order."""
_PREFER = (0, 1, 3, 4, 2, 5)
"""Within a block, the order the identifiability QR keeps them in: ``rx ry tx ty`` before the two
that commute with a revolute joint's motion (``rz tz``), so that those are the ones found fixed."""


class CalibrationError(ModmanError):
    """Bad calibration input: a measurement or calibration file, too few measurements, a
    calibration that does not belong to the model."""


def _ro(a: Any) -> Array:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


def right_jacobian(r: Array) -> Array:
    """``J_r(r)`` of SO(3): ``exp(r + dr) = exp(r) exp(J_r(r) dr)`` to first order.

    ``J_r = I - (1 - cos a)/a^2 [r] + (a - sin a)/a^3 [r]^2`` with ``a = |r|`` (Taylor terms near 0).
    """
    a = float(np.linalg.norm(r))
    K = so3.hat(r)
    if a < 1e-6:
        c1, c2 = 0.5 - a * a / 24.0, 1.0 / 6.0 - a * a / 120.0
    else:
        c1, c2 = (1.0 - np.cos(a)) / a**2, (a - np.sin(a)) / a**3
    return np.eye(3) - c1 * K + c2 * (K @ K)  # type: ignore[no-any-return]


def _E(p: Array) -> Array:
    """``E(r, t) = [exp(r), t]`` of a 6-block ``(rx, ry, rz, tx, ty, tz)``."""
    T = np.eye(4)
    T[:3, :3] = so3.exp(p[:3])
    T[:3, 3] = p[3:]
    return T


def _inv(T: Array) -> Array:
    out = np.eye(4)
    out[:3, :3] = T[:3, :3].T
    out[:3, 3] = -T[:3, :3].T @ T[:3, 3]
    return out


@dataclass(frozen=True, eq=False)
class Calibration:
    """An identified geometry of one assembly, applied by ``build_model(..., calibration=...)``.

    Attributes:
        codes: Connection codes of the assembly it was identified on.
        joint_names: The model's joint names, in model order.
        joint_corrections: ``(n, 4, 4)`` ``D_j``: the joint's local frame becomes ``X_k @ D_j``.
        T_device_base: ``(4, 4)`` the base in the measuring device's frame.
        T_tool: ``(4, 4)`` the catalog's end frame -> the measured point (identity rotation) or frame.
        tool: ``"point"`` (position measurements) or ``"frame"`` (full poses).
        fixed: Names of the parameters found unidentifiable and fixed at zero.
        report: Residual statistics and parameter uncertainties (as written to the file).
    """

    codes: str
    joint_names: tuple[str, ...]
    joint_corrections: Array
    T_device_base: Array
    T_tool: Array
    tool: ToolKind = "point"
    fixed: tuple[str, ...] = ()
    report: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "joint_corrections", _ro(self.joint_corrections))
        object.__setattr__(self, "T_device_base", _ro(self.T_device_base))
        object.__setattr__(self, "T_tool", _ro(self.T_tool))
        object.__setattr__(self, "report", MappingProxyType(dict(self.report)))
        if self.joint_corrections.shape != (len(self.joint_names), 4, 4):
            raise CalibrationError(
                f"calibration of {self.codes}: {len(self.joint_names)} joints but joint corrections "
                f"of shape {self.joint_corrections.shape}"
            )

    def check(self, codes: str, joint_names: tuple[str, ...], n_ee: int) -> None:
        """Refuse to apply this calibration to another assembly than its own.

        Raises:
            CalibrationError: Other codes, other joints, or a tree (one tool per calibration).
        """
        if codes != self.codes:
            raise CalibrationError(f"the calibration is for {self.codes}, not for {codes}")
        if joint_names != self.joint_names or n_ee != 1:
            raise CalibrationError(
                f"the calibration of {self.codes} names joints {', '.join(self.joint_names)}, "
                f"the model has {', '.join(joint_names)} and {n_ee} end effectors"
            )

    def correct_nodes(self, node_joint: NDArray[np.int64], node_X: Array) -> Array:
        """``node_X`` with each joint node's local frame corrected: ``X_k @ D_j``."""
        out = np.array(node_X, dtype=np.float64)
        for k in np.flatnonzero(node_joint >= 0):
            out[k] = out[k] @ self.joint_corrections[node_joint[k]]
        return out


def as_calibration(calibration: object) -> Calibration:
    """A :class:`Calibration` as is, or one read from a ``modman-calibration/1`` file path.

    Raises:
        CalibrationError: Something else, or a bad file.
    """
    import os

    if isinstance(calibration, Calibration):
        return calibration
    if isinstance(calibration, str | os.PathLike):
        from modman.calibration.files import load_calibration

        return load_calibration(calibration)
    raise CalibrationError(
        "calibration must be a Calibration or a modman-calibration/1 file path, "
        f"got {type(calibration).__name__}"
    )


@dataclass(frozen=True, eq=False)
class ErrorModel:
    """The parameterised geometry of one assembly: parameter vector -> :class:`Calibration`.

    Parameter vector: 6 per model joint (``BLOCK``, in model order), 6 for the base, then 3 for a
    tool point or 6 for a tool frame. Parameters are zero at the nominal geometry with the initial
    registration ``B0`` and tool ``T0_tool``.

    Attributes:
        assembly: The assembly (its nominal geometry is the catalog's).
        tool: ``"point"`` or ``"frame"``.
        B0: ``(4, 4)`` initial base pose in the device frame.
        T0_tool: ``(4, 4)`` initial tool (end frame -> measured point or frame).
        G: ``(n, 4, 4)`` each joint's axis frame in its local (node) frame.
        H: ``(4, 4)`` the first joint's axis frame in the base frame at ``q = 0``.
        joint_node: ``(n,)`` the node each joint moves.
        names: Parameter names, ``m1_j1.rx`` ... ``base.tz``, ``tool.tx`` ...
    """

    assembly: Assembly
    tool: ToolKind
    B0: Array
    T0_tool: Array
    G: Array
    H: Array
    joint_node: NDArray[np.int64]
    prismatic: NDArray[np.bool_]
    names: tuple[str, ...]
    joint_names: tuple[str, ...]

    @classmethod
    def of(
        cls, model: Model, *, tool: ToolKind = "point", B0: Array | None = None, T0_tool: Array | None = None
    ) -> ErrorModel:
        """The error model of ``model``'s assembly (built without calibration, identity base).

        Raises:
            CalibrationError: A tree (several end effectors) or a model without joints.
        """
        from modman.kinematics import link_poses
        from modman.model import axis_frames

        if len(model.end_effectors) != 1:
            raise CalibrationError(
                f"calibration needs a single chain (one end effector), {model.codes} has "
                f"{len(model.end_effectors)}"
            )
        if model.dof == 0:
            raise CalibrationError(f"{model.codes} has no joints: there is nothing to calibrate")
        n = model.dof
        node = np.empty(n, dtype=np.int64)
        js = np.flatnonzero(model.node_joint >= 0)
        node[model.node_joint[js]] = js
        G = axis_frames(model.node_screw[node])
        T0 = link_poses(model, np.zeros(n), backend="numpy")
        H = _inv(model.T_world_base) @ T0[node[0]] @ G[0]
        names = [f"{j.name}.{c}" for j in model.joints for c in BLOCK]
        names += [f"base.{c}" for c in BLOCK]
        names += [f"tool.{c}" for c in (BLOCK if tool == "frame" else BLOCK[3:])]
        return cls(
            assembly=model.assembly,
            tool=tool,
            B0=_ro(np.eye(4) if B0 is None else B0),
            T0_tool=_ro(np.eye(4) if T0_tool is None else T0_tool),
            G=_ro(G),
            H=_ro(H),
            joint_node=node,
            prismatic=np.array([j.type == "prismatic" for j in model.joints]),
            names=tuple(names),
            joint_names=model.joint_names,
        )

    n = Attribute[int](lambda self: len(self.joint_node), "Number of model joints.")
    size = Attribute[int](lambda self: len(self.names), "Number of parameters.")

    def with_start(self, B0: Array, T0_tool: Array) -> ErrorModel:
        """The same parameterisation around another initial base and tool."""
        from dataclasses import replace

        return replace(self, B0=_ro(B0), T0_tool=_ro(T0_tool))

    def preference(self) -> NDArray[np.int64]:
        """Parameter indices in the order the identifiability QR keeps them: the tool, the joints
        from the tip to the second, the base, the first joint (see the module docstring: a joint's
        ``rz tz`` then depend on the frames after it, the first joint's on the base)."""
        n = self.n
        order: list[int] = list(range(6 * n + 6, self.size))
        for j in [*range(n - 1, 0, -1), n, 0]:  # n: the base block
            order += [6 * j + c for c in _PREFER]
        return np.array(order, dtype=np.int64)

    def calibration(self, theta: Array, **kwargs: Any) -> Calibration:
        """The :class:`Calibration` at parameters ``theta`` (``kwargs``: ``fixed``, ``report``)."""
        n = self.n
        D = np.empty((n, 4, 4))
        for j in range(n):
            D[j] = self.G[j] @ _E(theta[6 * j : 6 * j + 6]) @ _inv(self.G[j])
        base = self.B0 @ self.H @ _E(theta[6 * n : 6 * n + 6]) @ _inv(self.H)
        tool_p = theta[6 * n + 6 :]
        tool = self.T0_tool @ (_E(tool_p) if self.tool == "frame" else _E(np.r_[0.0, 0.0, 0.0, tool_p]))
        return Calibration(
            codes=self.assembly.codes(),
            joint_names=self.joint_names,
            joint_corrections=D,
            T_device_base=base,
            T_tool=tool,
            tool=self.tool,
            **kwargs,
        )

    def model(self, theta: Array) -> Model:
        """The calibrated model at parameters ``theta``."""
        from modman.model import build_model

        return build_model(self.assembly, calibration=self.calibration(theta))

    def predict(self, theta: Array, q: Array) -> tuple[Array, Array]:
        """Predicted measurements ``(p (B, 3), R (B, 3, 3))`` in the device frame."""
        from modman.kinematics import forward_kinematics

        T = forward_kinematics(self.model(theta), q)[:, 0]
        return T[:, :3, 3], T[:, :3, :3]

    def jacobian(
        self, theta: Array, q: Array, *, rotations: bool = True
    ) -> tuple[Array, Array, Array, Array]:
        """Predictions and their derivatives with respect to every parameter.

        Args:
            theta: ``(P,)`` parameters.
            q: ``(B, n)`` joint readings.
            rotations: Also the rotations' derivatives (else ``dR`` is ``(B, 3, 3, 0)``: position
                measurements need none, and it is 3 times the memory of ``dp``).

        Returns:
            ``(p (B, 3), R (B, 3, 3), dp (B, 3, P), dR (B, 3, 3, P))``.
        """
        from modman.kinematics import link_poses

        model = self.model(theta)
        L = link_poses(model, q)
        T = L[:, model.ee_node[0]] @ model.ee_X[0]
        p, R = T[:, :3, 3], T[:, :3, :3]
        B, n = len(q), self.n
        dp = np.zeros((B, 3, self.size))
        dR = np.zeros((B, 3, 3, self.size if rotations else 0))

        def block(A: Array, r: Array, cols: slice, rot: bool = True) -> None:
            """Derivatives of the block at frames ``A (B, 4, 4)`` with rotation vector ``r``."""
            RA = A[:, :3, :3]
            RE = so3.exp(r)
            dt = RA @ RE.T  # dp/dt
            if not rot:
                dp[:, :, cols] = dt
                return
            w = RA @ right_jacobian(r)  # (B, 3, 3): world rotation per unit dr
            d = p - A[:, :3, 3]
            dp[:, :, cols] = np.concatenate([-so3.hat(d) @ w, dt], axis=2)
            if not rotations:
                return
            # dR = [w_c] R for each rotation column c
            dR[..., cols.start : cols.start + 3] = np.einsum("bijc,bjk->bikc", _hat_cols(w), R)

        for j in range(n):
            k = self.joint_node[j]
            Zinv = np.broadcast_to(np.eye(4), (B, 4, 4)).copy()
            if self.prismatic[j]:
                Zinv[:, 2, 3] = -q[:, j]
            else:
                c, s = np.cos(q[:, j]), np.sin(q[:, j])
                Zinv[:, 0, 0], Zinv[:, 0, 1], Zinv[:, 1, 0], Zinv[:, 1, 1] = c, s, -s, c
            A = L[:, k] @ self.G[j] @ Zinv
            block(A, theta[6 * j : 6 * j + 3], slice(6 * j, 6 * j + 6))
        b = 6 * n
        Ab = self.B0 @ self.H @ _E(theta[b : b + 6])
        # the base frame is the same for every measurement; with a user T_world_base it would be
        # on the left, but identification builds with the identity
        block(np.broadcast_to(Ab, (B, 4, 4)), theta[b : b + 3], slice(b, b + 6))
        if self.tool == "frame":
            block(T, theta[b + 6 : b + 9], slice(b + 6, b + 12))
        else:
            block(T, np.zeros(3), slice(b + 6, b + 9), rot=False)
        return p, R, dp, dR


def _hat_cols(w: Array) -> Array:
    """``(B, 3, 3, 3)``: ``[w[:, :, c]]`` for each column ``c`` of ``w (B, 3, 3)`` on the last axis."""
    return np.moveaxis(so3.hat(np.moveaxis(w, 2, 1)), 1, 3)
