"""Core kinematics: model build, FK and FK + body Jacobian single and batched, against pinocchio.

pinocchio (pin) runs on the URDF that modman exports, with its ``Data`` preallocated once. Its
timed single calls return arrays, as modman's do:

- FK: ``forwardKinematics`` + ``updateFramePlacement(ee).homogeneous`` (a new 4x4 array);
  ``framesForwardKinematics`` updates all 32 frames and costs more.
- FK + body Jacobian: the faster, measured here before timing, of ``forwardKinematics`` +
  ``updateFramePlacement`` + ``computeFrameJacobian(LOCAL)`` and ``computeJointJacobians`` +
  ``updateFramePlacement`` + ``getFrameJacobian(LOCAL)`` (each returns a new 6x7 array).

modman's single calls are timed twice: returning new arrays, as pinocchio's, and writing into
preallocated ``out=`` arrays (the counterpart of pinocchio's preallocated ``Data``). The
"overhead" rows are a single call minus its kernel: the kernel's time is the serial batch kernel's
per configuration over 1,000 copies of the same configuration, where its call cost is spread
out; what is left is validation, allocation and numba's dispatch. Every peer result is checked
against modman before timing.
"""

from __future__ import annotations

import statistics
import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import modman
from common import per_call_us, row, side_by_side
from modman import PAPER_6DOF, PAPER_7DOF, build_model, fk_and_jacobian, forward_kinematics
from modman.export import to_urdf


def _pinocchio(model: modman.Model) -> tuple[Any, Any, int, list[int]]:
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "robot.urdf"
        path.write_text(to_urdf(model))
        pm = pin.buildModelFromUrdf(str(path))
    order = [pm.joints[pm.getJointId(name)].idx_q for name in model.joint_names]
    return pm, pm.createData(), pm.getFrameId("ee0"), order


def run(quick: bool = False) -> list[dict[str, Any]]:
    rows = []
    reps = 3 if quick else 7
    catalog = modman.builtin_catalog()
    urdf6 = to_urdf(build_model(PAPER_6DOF))

    ours, peer = side_by_side(
        lambda: build_model(PAPER_6DOF, catalog=catalog),
        lambda: pin.buildModelFromXML(urdf6),
        calls=200,
        repeats=reps,
    )
    rows.append(row("model build, 7-module code (pin: from URDF text)", 1, ours, "pinocchio", peer))

    model = build_model(PAPER_7DOF)
    pm, pd, fid, order = _pinocchio(model)
    rng = np.random.default_rng(0)
    q1 = rng.uniform(model.lower, model.upper)
    qp1 = np.zeros(pm.nq)
    qp1[order] = q1

    def pin_fk(qp: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(pm, pd, qp)
        return pin.updateFramePlacement(pm, pd, fid).homogeneous

    def pin_fk_jac_compute(qp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.forwardKinematics(pm, pd, qp)
        T = pin.updateFramePlacement(pm, pd, fid).homogeneous
        return T, pin.computeFrameJacobian(pm, pd, qp, fid, pin.LOCAL)

    def pin_fk_jac_get(qp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.computeJointJacobians(pm, pd, qp)  # forward kinematics included
        T = pin.updateFramePlacement(pm, pd, fid).homogeneous
        return T, pin.getFrameJacobian(pm, pd, fid, pin.LOCAL)

    # agree before timing: pinocchio's LOCAL Jacobian is (v, w); modman's body Jacobian is (w, v)
    for q_check in rng.uniform(model.lower, model.upper, size=(20, model.dof)):
        qp_check = np.zeros(pm.nq)
        qp_check[order] = q_check
        T_ours, J_ours = fk_and_jacobian(model, q_check, frame="body")
        assert np.allclose(forward_kinematics(model, q_check)[0], T_ours[0], atol=1e-12)
        for pin_pattern in (pin_fk_jac_compute, pin_fk_jac_get):
            T_pin, J_pin = pin_pattern(qp_check)
            assert np.allclose(T_ours[0], T_pin, atol=1e-9)
            assert np.allclose(J_ours[0], np.vstack([J_pin[3:], J_pin[:3]])[:, order], atol=1e-9)
        assert np.allclose(pin_fk(qp_check), T_pin, atol=1e-12)
    pin_fk_jac = min(
        (pin_fk_jac_compute, pin_fk_jac_get),
        key=lambda f: min(per_call_us(lambda: f(qp1), calls=5000, repeats=reps)),
    )

    t = model.tree
    T_out, J_out = np.empty((t.n_ee, 4, 4)), np.empty((t.n_ee, 6, model.dof))
    calls = 20000
    fk_new, pin_fk_us = side_by_side(
        lambda: forward_kinematics(model, q1), lambda: pin_fk(qp1), calls=calls, repeats=reps
    )
    rows.append(row("FK, one configuration (7-DOF)", 1, fk_new, "pinocchio", pin_fk_us))
    fk_out, pin_fk_us = side_by_side(
        lambda: forward_kinematics(model, q1, out=T_out), lambda: pin_fk(qp1), calls=calls, repeats=reps
    )
    rows.append(row("FK, one configuration, out= (7-DOF)", 1, fk_out, "pinocchio", pin_fk_us))
    fkj_new, pin_fkj_us = side_by_side(
        lambda: fk_and_jacobian(model, q1, frame="body"), lambda: pin_fk_jac(qp1), calls=calls, repeats=reps
    )
    rows.append(row("FK + body Jacobian, one configuration (7-DOF)", 1, fkj_new, "pinocchio", pin_fkj_us))
    fkj_out, pin_fkj_us = side_by_side(
        lambda: fk_and_jacobian(model, q1, frame="body", out=(T_out, J_out)),
        lambda: pin_fk_jac(qp1),
        calls=calls,
        repeats=reps,
    )
    rows.append(
        row("FK + body Jacobian, one configuration, out= (7-DOF)", 1, fkj_out, "pinocchio", pin_fkj_us)
    )

    # the kernels alone, per configuration, their call cost spread over a batch of copies
    from modman.kinematics import compiled

    B = 1000
    qB = np.ascontiguousarray(np.broadcast_to(q1, (B, model.dof)))
    TB, JB = np.empty((B, t.n_ee, 16)), np.empty((B, t.n_ee, 6, model.dof))
    for mode, name, call in ((0, "FK", fk_new), (2, "FK + body Jacobian", fkj_new)):
        kernel = (
            statistics.median(
                per_call_us(
                    lambda m=mode: compiled.fk_jac(qB, t.idx, t.Cs, m, TB, JB), calls=200, repeats=reps
                )
            )
            / B
        )
        rows.append(
            row(
                f"{name}, one configuration, overhead (call minus kernel)",
                1,
                call - kernel,
                "-",
                None,
                kernel_us=kernel,
            )
        )

    for B in (10_000, 100_000):
        q = rng.uniform(model.lower, model.upper, size=(B, model.dof))
        qp = np.zeros((B, pm.nq))
        qp[:, order] = q

        def pin_loop(qp: np.ndarray = qp) -> None:
            for k in range(len(qp)):
                pin_fk_jac(qp[k])

        ours, peer = side_by_side(
            lambda q=q: fk_and_jacobian(model, q, frame="body"),
            pin_loop,
            calls=1,
            repeats=reps if B == 10_000 else max(3, reps // 2),
            per=B,
        )
        rows.append(
            row("FK + body Jacobian, batched, per configuration (7-DOF)", B, ours, "pinocchio loop", peer)
        )
    return rows
