"""The error model: its analytic Jacobian against finite differences, and the identifiable
parameters against the closed-form count of He et al. (T-RO 2010): 4 r + 2 p + 6 for full poses
(r revolute, p prismatic joints), 3 fewer for positions only."""

from __future__ import annotations

import numpy as np
import pytest

import modman
from modman.calibration import ErrorModel
from modman.calibration.identify import identifiable
from modman.catalog import load_catalog
from tests.conftest import DATA

SKEW = "90010-90111-90211-90801"  # turntable base joint, skew revolute, tilted prismatic slider


def _models() -> list[modman.Model]:
    test = load_catalog(DATA / "test_catalog.yaml")
    return [modman.build_model(modman.PAPER_7DOF), modman.build_model(SKEW, catalog=test)]


@pytest.mark.parametrize("tool", ["point", "frame"])
@pytest.mark.parametrize("which", [0, 1])
def test_jacobian_matches_central_differences(tool: str, which: int) -> None:
    model = _models()[which]
    em = ErrorModel.of(model, tool=tool)  # type: ignore[arg-type]
    rng = np.random.default_rng(7)
    theta = rng.normal(0.0, 0.02, em.size)  # away from zero: J_r(r) and exp(r)^T matter
    q = rng.uniform(model.lower, model.upper, size=(5, model.dof))
    p, R, dp, dR = em.jacobian(theta, q)
    h = 1e-6
    for i in range(em.size):
        e = np.zeros(em.size)
        e[i] = h
        pp, Rp = em.predict(theta + e, q)
        pm, Rm = em.predict(theta - e, q)
        np.testing.assert_allclose(dp[..., i], (pp - pm) / (2 * h), atol=2e-7, err_msg=em.names[i])
        np.testing.assert_allclose(dR[..., i], (Rp - Rm) / (2 * h), atol=2e-7, err_msg=em.names[i])
    p0, R0 = em.predict(theta, q)
    np.testing.assert_allclose(p, p0, atol=1e-12)
    np.testing.assert_allclose(R, R0, atol=1e-12)


@pytest.mark.parametrize("tool", ["point", "frame"])
@pytest.mark.parametrize("which", [0, 1])
def test_identifiable_count_is_he_et_al(tool: str, which: int) -> None:
    model = _models()[which]
    em = ErrorModel.of(model, tool=tool)  # type: ignore[arg-type]
    q = np.random.default_rng(3).uniform(model.lower, model.upper, size=(40, model.dof))
    _, _, dp, dR = em.jacobian(np.zeros(em.size), q)
    J = (
        dp.reshape(-1, em.size)
        if tool == "point"
        else np.concatenate([dp.reshape(-1, em.size), dR.reshape(-1, em.size)])
    )
    keep, _ = identifiable(J, em.preference(), 1e-6)
    r = sum(j.type == "revolute" for j in model.joints)
    p = model.dof - r
    assert len(keep) == 4 * r + 2 * p + 6 - (3 if tool == "point" else 0)
    # the rank is the Jacobian's own (SVD), not an artefact of the ordering
    s = np.linalg.svd(J / np.linalg.norm(J, axis=0), compute_uv=False)
    assert int(np.sum(s > 1e-8 * s[0])) == len(keep)
    fixed = {em.names[i] for i in np.setdiff1d(np.arange(em.size), keep)}
    first = model.joint_names[0]
    assert {f"{first}.{c}" for c in ("rx", "ry", "rz", "tx", "ty", "tz")} <= fixed


def test_zero_parameters_reproduce_the_nominal_model() -> None:
    model = _models()[0]
    em = ErrorModel.of(model)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, size=(4, model.dof))
    p, R = em.predict(np.zeros(em.size), q)
    T = modman.forward_kinematics(model, q)[:, 0]
    np.testing.assert_allclose(p, T[:, :3, 3], atol=1e-12)
    np.testing.assert_allclose(R, T[:, :3, :3], atol=1e-12)
