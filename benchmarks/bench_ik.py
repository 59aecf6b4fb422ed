"""Inverse kinematics against pinocchio (a Python CLIK loop) and roboticstoolbox (C++ ik_LM, ik_NR).

The same random reachable targets (FK of random configurations within limits) for the paper's
6-DOF right arm and its 7-DOF variant, exported to URDF for the peers. Every solver's answer,
modman's included, is checked with one independent FK (pinocchio on the URDF): a solve counts as
a success only when the position error is within 1e-6 m, the orientation error within 1e-6 rad
and q within the joint limits, whatever the solver itself reports (checked after the timing).

roboticstoolbox's ``tol`` bounds ``E = 0.5 |e|^2``, not ``|e|``: its default 1e-6 accepts errors
up to ~1.4e-3, so it runs with ``tol=5e-13`` (``|e| <= 1e-6``). rtb's restarts are its own (not
seeded here).

Per-target times are interleaved as in :func:`common.side_by_side`: each solver solves a chunk of
:data:`CHUNK` targets in a row (a loop of single solves, as a planner makes them), then the next
solver the same chunk, the order of the solvers rotating from chunk to chunk. Interleaving target
by target instead puts every call right after another solver's: after the pinocchio loop (5-10 ms
of Python) a call finds its caches evicted, modman's single solve then costs about 130 us instead
of 40 us and ik_LM's 160 us instead of 105 us (measured on this machine). That cold case has a row
of its own (one call right after the pinocchio loop on the same target, modman and ik_LM alike).
The batched modman time is one call for all targets, on all cores.

The overhead row is what a single ``solve`` costs beyond its kernel: per target, the time of
``solve(model, T)`` minus the time of the compiled kernel alone (``modman.ik.compiled.solve_range``
on the same target, its inputs packed and its outputs allocated beforehand; numba's dispatch of
the call is counted as kernel), timed back to back (in alternating order) in a loop of their own,
the median of the differences.
"""

from __future__ import annotations

import statistics
import tempfile
import time
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

import modman
from common import row
from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.export import to_urdf
from modman.ik import SolverOptions, compiled, layout, solve
from modman.ik.seeds import seed_table
from modman.ik.solver import kernel_tree

try:
    import pinocchio as pin
except ImportError:  # pragma: no cover - the peers are dev dependencies
    pin = None
try:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import roboticstoolbox as rtb
        from roboticstoolbox.models.URDF.URDFRobot import URDF_file
except ImportError:  # pragma: no cover
    rtb = None

TOL = 1e-6
CHUNK = 25
"""Targets a solver solves in a row before the next solver takes over (see the module docstring)."""
NR = SolverOptions(method="nr")  # built once, as a caller would


class Checker:
    """One independent FK (pinocchio on the exported URDF) for every solver's answer."""

    def __init__(self, model: modman.Model, urdf_path: Path) -> None:
        self.model = model
        self.pm = pin.buildModelFromUrdf(str(urdf_path))
        self.pd = self.pm.createData()
        self.fid = self.pm.getFrameId("ee0")
        self.order = [self.pm.joints[self.pm.getJointId(name)].idx_q for name in model.joint_names]

    def pin_q(self, q: np.ndarray) -> np.ndarray:
        qp = np.zeros(self.pm.nq)
        qp[self.order] = q
        return qp

    def pose(self, q: np.ndarray) -> np.ndarray:
        pin.forwardKinematics(self.pm, self.pd, self.pin_q(q))
        return np.asarray(pin.updateFramePlacement(self.pm, self.pd, self.fid).homogeneous)

    def ok(self, q: np.ndarray | None, T_target: np.ndarray) -> bool:
        if q is None or not np.all(np.isfinite(q)):
            return False
        T = self.pose(q)
        dp = np.linalg.norm(T[:3, 3] - T_target[:3, 3])
        dw = np.linalg.norm(pin.log3(T[:3, :3].T @ T_target[:3, :3]))
        inside = np.all(q >= self.model.lower) and np.all(q <= self.model.upper)
        return bool(dp <= TOL and dw <= TOL and inside)


def pinocchio_clik(checker: Checker, seed: int) -> Callable[[np.ndarray], np.ndarray | None]:
    """The standard CLIK / damped least-squares loop of pinocchio's examples, from Python.

    Error ``log6(oMf^-1 oMdes)`` in the frame, Jacobian ``-Jlog6 J_local``, step
    ``-J^T (J J^T + damp I)^-1 err`` with pinocchio's ``damp = 1e-12``, full steps (DT = 1), q
    clamped into the limits after each step, 30 steps per attempt and up to 100 random restarts
    within the limits (without the clamp 8% of the 6-DOF targets failed within the limits);
    stops when the pose errors are within tolerance.
    """
    pm, pd, fid = checker.pm, checker.pd, checker.fid
    rng = np.random.default_rng(seed)
    lo, hi = pm.lowerPositionLimit, pm.upperPositionLimit
    damp, iterations, restarts = 1e-12, 30, 100

    def solve_one(T: np.ndarray) -> np.ndarray | None:
        oMdes = pin.SE3(T[:3, :3], T[:3, 3])
        for _ in range(restarts + 1):
            q = rng.uniform(lo, hi)
            for _ in range(iterations):
                pin.forwardKinematics(pm, pd, q)
                oMf = pin.updateFramePlacement(pm, pd, fid)
                dp = np.linalg.norm(oMdes.translation - oMf.translation)
                dw = np.linalg.norm(pin.log3(oMf.rotation.T @ oMdes.rotation))
                if dp <= TOL and dw <= TOL:
                    return q[checker.order]  # type: ignore[no-any-return]
                iMd = oMf.actInv(oMdes)
                err = pin.log(iMd).vector
                J = -pin.Jlog6(iMd.inverse()) @ pin.computeFrameJacobian(pm, pd, q, fid, pin.LOCAL)
                q = pin.integrate(pm, q, -J.T @ np.linalg.solve(J @ J.T + damp * np.eye(6), err))
                q = np.clip(q, lo, hi)
        return None

    return solve_one


def rtb_solver(
    model: modman.Model, urdf_path: Path, method: str
) -> Callable[[np.ndarray], np.ndarray | None]:
    """roboticstoolbox's C++ ``ik_LM`` / ``ik_NR`` on the ETS to ``ee0``, restarts included."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        elinks, name, _ = URDF_file(str(urdf_path))
        robot = rtb.Robot(elinks, name=name)
    ets = robot.ets(end="ee0")
    # the ETS joints must be the model's, in the model's order
    q = np.random.default_rng(0).uniform(model.lower, model.upper, (5, model.dof))
    for qk in q:
        assert np.allclose(ets.fkine(qk).A, forward_kinematics(model, qk)[0], atol=1e-9)
    call = ets.ik_LM if method == "ik_LM" else ets.ik_NR

    def solve_one(T: np.ndarray) -> np.ndarray | None:
        sol = call(T, tol=5e-13)
        return np.asarray(sol.q) if sol.success else None

    return solve_one


def _kernel_alone(model: modman.Model) -> Callable[[np.ndarray], float]:
    """Microseconds of the compiled kernel alone on one target, as ``solve`` runs it (default
    options, nearest starts), inputs packed and outputs allocated before the clock starts."""
    opts = SolverOptions()
    template = layout.pack(kernel_tree(model), np.eye(4)[None, None], options=opts, seeds=seed_table(model))
    out_q, out_f = np.empty((1, model.dof)), np.empty((1, 3))
    out_i = np.empty((1, 3), dtype=np.int64)

    def run(T: np.ndarray) -> float:
        args = (
            layout.pack(kernel_tree(model), T[None, None], options=opts, seeds=seed_table(model)).args[0],
        )
        args += template.args[1:]
        t0 = time.perf_counter()
        compiled.solve_range(0, 1, *args, out_q, out_f, out_i)
        return (time.perf_counter() - t0) * 1e6

    return run


def _timed(fn: Callable[[np.ndarray], Any], T: np.ndarray) -> tuple[Any, float]:
    t0 = time.perf_counter()
    out = fn(T)
    return out, (time.perf_counter() - t0) * 1e6


def run(quick: bool = False) -> list[dict[str, Any]]:
    if pin is None or rtb is None:
        return [row("IK (pinocchio / roboticstoolbox not installed)", 0, float("nan"), "-", None)]
    rows: list[dict[str, Any]] = []
    B = 200 if quick else 1000
    for code, label in ((PAPER_6DOF, "6-DOF"), (PAPER_7DOF, "7-DOF")):
        model = build_model(code)
        rng = np.random.default_rng(2026)
        q_true = rng.uniform(model.lower, model.upper, (B, model.dof))
        T = forward_kinematics(model, q_true)[:, 0]
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "robot.urdf"
            path.write_text(to_urdf(model))
            checker = Checker(model, path)
            peers: dict[str, Callable[[np.ndarray], np.ndarray | None]] = {
                "roboticstoolbox ik_LM": rtb_solver(model, path, "ik_LM"),
                "roboticstoolbox ik_NR": rtb_solver(model, path, "ik_NR"),
                "pinocchio CLIK (Python)": pinocchio_clik(checker, seed=1),
            }
        # the checker agrees with modman's FK, so its verdicts are about the solvers only
        assert all(np.allclose(checker.pose(q_true[b]), T[b], atol=1e-9) for b in range(5))

        def ours(Tb: np.ndarray, model: modman.Model = model) -> np.ndarray:
            return solve(model, Tb).q  # type: ignore[no-any-return]

        def ours_nr(Tb: np.ndarray, model: modman.Model = model) -> np.ndarray:
            return solve(model, Tb, options=NR).q  # type: ignore[no-any-return]

        for opts in (None, NR):  # warm up: compile or load the kernels, serial and parallel
            solve(model, T[:10], options=opts)
            solve(model, T[0], options=opts)
        kernel = _kernel_alone(model)
        solvers = [("modman", ours), ("modman nr", ours_nr), *peers.items()]
        times: dict[str, list[float]] = {name: [] for name, _ in solvers}
        solved: dict[str, int] = dict.fromkeys(times, 0)
        for c, lo in enumerate(range(0, B, CHUNK)):
            chunk = range(lo, min(lo + CHUNK, B))
            k = c % len(solvers)  # the order of the solvers rotates from chunk to chunk
            for name, fn in solvers[k:] + solvers[:k]:
                answers = []
                for b in chunk:
                    q, us = _timed(fn, T[b])
                    times[name].append(us)
                    answers.append(q)
                # verdicts after the chunk: pinocchio's FK would evict the solver's caches
                solved[name] += sum(checker.ok(q, T[b]) for q, b in zip(answers, chunk, strict=True))
        # one call right after 5-10 ms of other Python (the pinocchio loop on the same target):
        # what a single solve costs with cold caches, for modman and ik_LM alike
        cold: dict[str, list[float]] = {"modman": [], "roboticstoolbox ik_LM": []}
        clik, lm = peers["pinocchio CLIK (Python)"], peers["roboticstoolbox ik_LM"]
        for b in range(0, B, 5):
            for name, fn in (("modman", ours), ("roboticstoolbox ik_LM", lm))[:: 1 if b % 2 else -1]:
                clik(T[b])
                cold[name].append(_timed(fn, T[b])[1])
        # the call minus its kernel, back to back on each target (the order alternating)
        overhead: list[float] = []
        call_us: list[float] = []
        for b in range(B):
            if b % 2:
                k_us = kernel(T[b])
                _, c_us = _timed(ours, T[b])
            else:
                _, c_us = _timed(ours, T[b])
                k_us = kernel(T[b])
            overhead.append(c_us - k_us)
            call_us.append(c_us)
        batch_us = []
        for _ in range(3 if quick else 5):
            t0 = time.perf_counter()
            res = solve(model, T)
            batch_us.append((time.perf_counter() - t0) * 1e6 / B)
        batch_ok = sum(checker.ok(res.q[b], T[b]) for b in range(B))
        ours_med = statistics.median(times["modman"])
        ours_mean = statistics.fmean(times["modman"])
        rate = {k: v / B for k, v in solved.items()}
        for name in peers:
            peer_med = statistics.median(times[name])
            peer_mean = statistics.fmean(times[name])
            short = {"roboticstoolbox ik_LM": "ik_LM", "roboticstoolbox ik_NR": "ik_NR"}.get(
                name, "pinocchio"
            )
            success = f"modman {rate['modman']:.1%}, {short} {rate[name]:.1%}"
            extra = {"modman_success": rate["modman"], "peer_success": rate[name], "targets": B}
            rows.append(
                row(
                    f"IK single target, median ({label})",
                    B,
                    ours_med,
                    name,
                    peer_med,
                    success=success,
                    **extra,
                )
            )
            rows.append(
                row(
                    f"IK single target, mean ({label})",
                    B,
                    ours_mean,
                    name,
                    peer_mean,
                    success=success,
                    **extra,
                )
            )
        rows.append(
            row(
                f"IK single target, call overhead (call minus its kernel), median ({label})",
                B,
                statistics.median(overhead),
                "-",
                None,
                call_us=statistics.median(call_us),
                kernel_us=statistics.median(call_us) - statistics.median(overhead),
            )
        )
        rows.append(
            row(
                f"IK single target after 5-10 ms of other Python (cold caches), median ({label})",
                len(cold["modman"]),
                statistics.median(cold["modman"]),
                "roboticstoolbox ik_LM (cold caches too)",
                statistics.median(cold["roboticstoolbox ik_LM"]),
            )
        )
        nr_rate = solved["modman nr"] / B
        rows.append(
            row(
                f"IK single target, method nr, median ({label})",
                B,
                statistics.median(times["modman nr"]),
                "roboticstoolbox ik_NR",
                statistics.median(times["roboticstoolbox ik_NR"]),
                success=f"modman nr {nr_rate:.1%}, ik_NR {rate['roboticstoolbox ik_NR']:.1%}",
                modman_success=nr_rate,
                peer_success=rate["roboticstoolbox ik_NR"],
                targets=B,
            )
        )
        lm_mean = statistics.fmean(times["roboticstoolbox ik_LM"])
        success = f"modman {batch_ok / B:.1%}, ik_LM {rate['roboticstoolbox ik_LM']:.1%}"
        rows.append(
            row(
                f"IK batched, mean per target ({label})",
                B,
                statistics.median(batch_us),
                "roboticstoolbox ik_LM (mean, one target at a time)",
                lm_mean,
                success=success,
                modman_success=batch_ok / B,
                peer_success=rate["roboticstoolbox ik_LM"],
                targets=B,
                iterations_mean=float(np.mean(res.iterations)),
                attempts_mean=float(np.mean(res.attempts)),
            )
        )
    return rows
