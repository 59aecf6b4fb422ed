"""Core kinematics: model build, FK + body Jacobian single and batched, against pinocchio.

pinocchio (pin) runs on the URDF that modman exports, as a Python loop of ``forwardKinematics``
+ ``updateFramePlacement`` + ``computeFrameJacobian(LOCAL)`` returning arrays: the fastest
correct call pattern we found (``framesForwardKinematics`` updates all 32 frames and costs
more; ``computeFrameJacobian`` alone does not refresh the placements). Every peer result is
checked against modman before timing.
"""

from __future__ import annotations

import tempfile
from pathlib import Path
from typing import Any

import numpy as np
import pinocchio as pin

import modman
from common import row, side_by_side
from modman import PAPER_6DOF, PAPER_7DOF, build_model, fk_and_jacobian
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

    def pin_fk_jac(qp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        pin.forwardKinematics(pm, pd, qp)
        T = pin.updateFramePlacement(pm, pd, fid).homogeneous
        return T, pin.computeFrameJacobian(pm, pd, qp, fid, pin.LOCAL)

    # agree before timing: pinocchio's LOCAL Jacobian is (v, w); modman's body Jacobian is (w, v)
    for q_check in rng.uniform(model.lower, model.upper, size=(20, model.dof)):
        qp_check = np.zeros(pm.nq)
        qp_check[order] = q_check
        T_ours, J_ours = fk_and_jacobian(model, q_check, frame="body")
        T_pin, J_pin = pin_fk_jac(qp_check)
        assert np.allclose(T_ours[0], T_pin, atol=1e-9)
        assert np.allclose(J_ours[0], np.vstack([J_pin[3:], J_pin[:3]])[:, order], atol=1e-9)

    ours, peer = side_by_side(
        lambda: fk_and_jacobian(model, q1, frame="body"),
        lambda: pin_fk_jac(qp1),
        calls=20000,
        repeats=reps,
    )
    rows.append(row("FK + body Jacobian, one configuration (7-DOF)", 1, ours, "pinocchio", peer))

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
