"""Planning: trapezoidal moves against ruckig, Cartesian paths against roboticstoolbox's IK.

- Trapezoid: planning one synchronised 7-DOF move, and sampling it at 1 kHz, against ruckig
  (time synchronisation, infinite jerk: the same time-optimal problem). Both durations are
  recorded (``duration_ratio`` = ours / ruckig's), and ruckig's with a jerk limit for reference.
- Cartesian: planning time per metre of path on the paper's 7-DOF arm (1 mm IK samples): spline,
  IK, singularity/limit/step checks, timing and the joint trajectory; a second row adds the
  accuracy report the plan computes when first read (FK of the executed trajectory at 1 kHz). The
  peer is roboticstoolbox's compiled ``ik_LM`` solving the same samples in sequence, each seeded
  with the previous solution, on the URDF modman exports: the IK alone, no spline, timing or
  checks. Its solutions are checked to reach the poses before timing.
"""

from __future__ import annotations

import os
import tempfile
from typing import Any

import numpy as np
import roboticstoolbox as rtb
from ruckig import InputParameter, Result, Ruckig, Synchronization, Trajectory

from common import row, side_by_side
from modman import PAPER_7DOF, build_model, forward_kinematics
from modman.export import to_urdf
from modman.planning import CartesianOptions, plan_cartesian, plan_joint_move
from modman.planning.trapezoid import joint_limits


def _ruckig(
    q0: np.ndarray, q1: np.ndarray, v: np.ndarray, a: np.ndarray, jerk: float
) -> tuple[Any, Any, Any]:
    n = len(q0)
    inp = InputParameter(n)
    inp.current_position, inp.target_position = q0.tolist(), q1.tolist()
    inp.max_velocity, inp.max_acceleration = v.tolist(), a.tolist()
    inp.max_jerk = [jerk] * n
    inp.synchronization = Synchronization.Time
    return Ruckig(n), inp, Trajectory(n)


def run(quick: bool = False) -> list[dict[str, Any]]:
    rows: list[dict[str, Any]] = []
    reps = 3 if quick else 7
    model = build_model(PAPER_7DOF)
    v, a = joint_limits(model)
    rng = np.random.default_rng(0)
    q0, q1 = rng.uniform(model.lower, model.upper, (2, model.dof)) * 0.8

    otg, inp, traj = _ruckig(q0, q1, v, a, float("inf"))
    assert otg.calculate(inp, traj) == Result.Working
    ours_traj = plan_joint_move(q0, q1, v_max=v, a_max=a)
    assert abs(ours_traj.duration - traj.duration) < 1e-6 * traj.duration
    jerk_otg, jerk_inp, jerk_traj = _ruckig(q0, q1, v, a, 50.0)
    jerk_otg.calculate(jerk_inp, jerk_traj)
    ours, peer = side_by_side(
        lambda: plan_joint_move(q0, q1, v_max=v, a_max=a),
        lambda: otg.calculate(inp, traj),
        calls=2000,
        repeats=reps,
    )
    rows.append(
        row(
            "trapezoidal move, plan (7-DOF, time-synchronised)",
            1,
            ours,
            "ruckig 0.19, infinite jerk",
            peer,
            duration_s=ours_traj.duration,
            duration_ratio=ours_traj.duration / traj.duration,
            ruckig_jerk50_duration_s=jerk_traj.duration,
        )
    )
    times = ours_traj.times(1000.0)

    def ruckig_samples() -> None:
        for t in times:
            traj.at_time(t)

    ours, peer = side_by_side(
        lambda: ours_traj.sampled(1000.0), ruckig_samples, calls=20, repeats=reps, per=len(times)
    )
    rows.append(
        row("trapezoidal move, sample at 1 kHz, per sample", len(times), ours, "ruckig at_time", peer)
    )

    # --- Cartesian: a 0.4 m curve at constant orientation ------------------------------------
    q_start = np.array([0.0, 0.5, 0.0, 1.2, 0.0, 0.8, 0.0])
    p0 = forward_kinematics(model, q_start)[0, :3, 3]
    waypoints = p0 + np.array([[0.1, 0.0, 0.0], [0.1, 0.15, 0.0], [0.0, 0.15, -0.1]])
    no_check = CartesianOptions(check_collisions=False)
    plan = plan_cartesian(model, q_start, waypoints, options=no_check)
    metres = plan.position_length
    path = plan.path
    p_ref, R_ref = path.poses(plan.s)
    targets = np.zeros((len(plan.s), 4, 4))
    targets[:, :3, :3], targets[:, :3, 3], targets[:, 3, 3] = R_ref, p_ref, 1.0

    with tempfile.TemporaryDirectory() as tmp:
        urdf = os.path.join(tmp, "robot.urdf")
        with open(urdf, "w") as f:
            f.write(to_urdf(model))
        robot = rtb.Robot.URDF(urdf)  # deprecated in rtb 1.5 but the documented loader
    for q in rng.uniform(model.lower, model.upper, (5, model.dof)):
        assert np.allclose(robot.fkine(q, end="ee0").A, forward_kinematics(model, q)[0], atol=1e-9)

    def rtb_path() -> np.ndarray:
        q = q_start.copy()
        out = np.empty((len(targets), model.dof))
        for k, T in enumerate(targets):
            q = robot.ik_LM(T, q0=q, end="ee0", tol=1e-16).q
            out[k] = q
        return out

    # its tolerance is on 0.5 e^T e: 1e-16 asks for |e| ~ 1.4e-8, about what modman's Newton reaches
    solved = rtb_path()
    peer_error = float(np.abs(forward_kinematics(model, solved)[:, 0, :3, 3] - p_ref).max())
    assert peer_error < 1e-6

    calls = 1 if quick else 3
    ours, peer = side_by_side(
        lambda: plan_cartesian(model, q_start, waypoints, options=no_check),
        rtb_path,
        calls=calls,
        repeats=reps,
        per=1,
    )
    rows.append(
        row(
            "Cartesian path, plan per metre (7-DOF, 1 mm IK samples; peer: IK only)",
            len(plan.s),
            ours / metres,
            "roboticstoolbox ik_LM loop",
            peer / metres,
            max_deviation_mm=plan.max_deviation_mm,
            peer_max_position_error_mm=peer_error * 1000.0,
            path_m=metres,
        )
    )

    def with_report() -> float:
        # the accuracy report (1 kHz FK of the executed trajectory) is computed when first read
        return plan_cartesian(model, q_start, waypoints, options=no_check).max_deviation_mm

    ours, peer = side_by_side(with_report, rtb_path, calls=calls, repeats=reps, per=1)
    rows.append(
        row(
            "Cartesian path, plan + its 1 kHz accuracy report, per metre",
            len(plan.s),
            ours / metres,
            "roboticstoolbox ik_LM loop",
            peer / metres,
        )
    )
    (with_checks,) = side_by_side(
        lambda: plan_cartesian(model, q_start, waypoints), lambda: None, calls=calls, repeats=reps
    )[:1]
    rows.append(
        row(
            "Cartesian path, plan per metre, with the collision check",
            len(plan.s),
            with_checks / metres,
            "-",
            None,
        )
    )
    return rows
