"""IK answers checked by the peers: pinocchio's FK on the exported URDF, and roboticstoolbox.

What the solver reports is checked by what it must satisfy, computed outside modman: the poses
that pinocchio reaches with the answer are within tolerance of the targets, the answer is within
the URDF's joint limits, and the reported errors are pinocchio's.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from modman import PAPER_7DOF, build_model, forward_kinematics
from modman.catalog import builtin_catalog, load_catalog
from modman.export import to_urdf
from modman.ik import SolverOptions, solve
from modman.model import Model
from tests.conftest import DATA
from tests.strategies import assemblies

TEST_CATALOG = load_catalog(DATA / "test_catalog.yaml")


class Pinocchio:
    """FK and joint limits of a model by pinocchio, from its URDF."""

    def __init__(self, model: Model) -> None:
        self.pm = pin.buildModelFromXML(to_urdf(model))
        self.pd = self.pm.createData()
        self.order = [self.pm.joints[self.pm.getJointId(name)].idx_q for name in model.joint_names]
        self.frames = [self.pm.getFrameId(ee) for ee in model.end_effectors]

    def poses(self, q: np.ndarray) -> np.ndarray:
        """``(B, n_ee, 4, 4)`` end-effector poses of ``q (B, n)``."""
        out = np.empty((len(q), len(self.frames), 4, 4))
        for b, qb in enumerate(q):
            qp = np.zeros(self.pm.nq)
            qp[self.order] = qb
            pin.forwardKinematics(self.pm, self.pd, qp)
            for e, fid in enumerate(self.frames):
                out[b, e] = pin.updateFramePlacement(self.pm, self.pd, fid).homogeneous
        return out

    def within_limits(self, q: np.ndarray) -> np.ndarray:
        lo = self.pm.lowerPositionLimit[self.order]
        hi = self.pm.upperPositionLimit[self.order]
        return np.all((q >= lo - 1e-12) & (q <= hi + 1e-12), axis=-1)


def errors(T: np.ndarray, T_target: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Position (m) and orientation (rad, pinocchio's ``log3``) errors, ``(...)``."""
    dp = np.linalg.norm(T[..., :3, 3] - T_target[..., :3, 3], axis=-1)
    R = np.swapaxes(T[..., :3, :3], -1, -2) @ T_target[..., :3, :3]
    dw = np.array([np.linalg.norm(pin.log3(r)) for r in R.reshape(-1, 3, 3)]).reshape(dp.shape)
    return dp, dw


@settings(max_examples=25, deadline=None)
@given(data=st.data())
def test_answers_reach_the_targets_by_pinocchio(data: st.DataObject) -> None:
    catalog = data.draw(st.sampled_from([TEST_CATALOG, builtin_catalog()]))
    model = build_model(data.draw(assemblies(catalog, max_modules=6)))
    rng = np.random.default_rng(data.draw(st.integers(0, 2**31)))
    tol = data.draw(st.sampled_from([1e-6, 1e-9]))
    method = data.draw(st.sampled_from(["dls", "nr"]))
    peer = Pinocchio(model)
    q_true = rng.uniform(model.lower, model.upper, (6, model.dof))
    T = peer.poses(q_true)  # the targets: pinocchio's poses of random configurations
    T[:2, 0, :3, 3] += rng.normal(0.0, 0.5, (2, 3))  # two of them perhaps out of reach
    targets = {ee: T[:, e] for e, ee in enumerate(model.end_effectors)}
    opts = SolverOptions(method=method, tol_position=tol, tol_orientation=tol)
    res = solve(model, targets, options=opts)
    dp, dw = errors(peer.poses(res.q), T)  # (6, n_ee)
    ok = res.success
    assert np.all(dp[ok] <= tol * (1 + 1e-6)) and np.all(dw[ok] <= tol * (1 + 1e-6) + 1e-12)
    assert peer.within_limits(res.q[ok]).all()
    # the reported errors are pinocchio's, solved or not (the largest over the end effectors)
    np.testing.assert_allclose(res.position_error, dp.max(axis=1), atol=1e-9)
    np.testing.assert_allclose(res.orientation_error, dw.max(axis=1), atol=1e-7)
    if method == "dls":  # the robust default: the reachable targets are all solved
        assert ok[2:].all(), (model.codes, res)


def test_as_good_as_roboticstoolbox_ik_lm() -> None:
    """On the paper's 7-DOF arm, every target ik_LM solves (1e-6, within limits) modman solves."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        rtb = pytest.importorskip("roboticstoolbox")
        from roboticstoolbox.models.URDF.URDFRobot import URDF_file
    model = build_model(PAPER_7DOF)
    peer = Pinocchio(model)
    rng = np.random.default_rng(7)
    T = forward_kinematics(model, rng.uniform(model.lower, model.upper, (40, 7)))[:, 0]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "arm.urdf"
        path.write_text(to_urdf(model))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            elinks, name, _ = URDF_file(str(path))
            ets = rtb.Robot(elinks, name=name).ets(end="ee0")
    lm = np.zeros(40, dtype=bool)
    for b in range(40):
        sol = ets.ik_LM(T[b], tol=5e-13)  # tol bounds |e|^2 / 2: |e| <= 1e-6
        if sol.success:
            dp, dw = errors(peer.poses(np.asarray(sol.q)[None])[:, 0], T[b])
            lm[b] = dp[0] <= 1e-6 and dw[0] <= 1e-6 and peer.within_limits(np.asarray(sol.q)).item()
    res = solve(model, T)
    dp, dw = errors(peer.poses(res.q)[:, 0], T)
    ours = (dp <= 1e-6) & (dw <= 1e-6) & peer.within_limits(res.q)
    np.testing.assert_array_equal(ours, res.success)
    assert lm.mean() >= 0.9  # the peer works on this arm
    assert ours[lm].all() and ours.all()
