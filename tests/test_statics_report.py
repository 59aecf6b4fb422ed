"""The load verdicts of modman.statics.report on checks whose answers are known by construction."""

from __future__ import annotations

import json

import numpy as np

from modman import PAPER_6DOF, build_model
from modman.statics import ConnectorLoads, LoadCheck, check_loads
from modman.statics.report import load_report

MODEL = build_model("00010-21114-00101")  # base, large A (2 joints), dummy end effector


def _check(tau: list[list[float]], force_z: float = 10.0, torsion: float = 1.0) -> LoadCheck:
    B = len(tau)
    force = np.zeros((B, 2, 3))
    force[..., 2] = force_z
    moment = np.zeros((B, 2, 3))
    moment[..., 2] = torsion
    return LoadCheck(
        tau=np.array(tau),
        rated_torque=np.array([10.0, np.inf]),
        peak_torque=np.array([20.0, np.inf]),
        loads=ConnectorLoads(connections=((0, 1), (1, 2)), force=force, moment=moment),
    )


def test_verdicts_follow_rated_and_peak() -> None:
    q = np.zeros((3, 2))
    report = load_report(MODEL, q, _check([[5.0, 1e3], [-15.0, 0.0], [9.0, 0.0]]))
    j0, j1 = report.joints
    assert (j0.verdict, j0.max_torque, j0.max_ratio_rated) == ("peak only", 15.0, 1.5)
    assert j0.within_rated_fraction == 2 / 3
    # a joint without a rating never fails, and reports no rating
    assert (j1.verdict, j1.rated_torque, j1.peak_torque, j1.max_ratio_rated) == ("ok", None, None, None)
    assert not report.holds and report.holds_at_peak
    report = load_report(MODEL, q, _check([[5.0, 0.0], [-25.0, 0.0], [9.0, 0.0]]))
    assert report.joints[0].verdict == "fails" and not report.holds_at_peak
    assert report.within_peak_fraction == 2 / 3


def test_connector_over_its_rating_breaks_holds() -> None:
    q = np.zeros((1, 2))
    ok = load_report(MODEL, q, _check([[1.0, 0.0]]))
    assert ok.holds and all(c.within_validated for c in ok.connectors)
    assert ok.connectors[0].max_ratio == 10.0 / 1000.0
    assert ok.connectors[0].modules == "000->211"
    over = load_report(MODEL, q, _check([[1.0, 0.0]], torsion=320.0))  # twice the 160 Nm of Fig. 2c
    assert not over.holds and not over.holds_at_peak
    assert over.connectors[1].max_ratio == 2.0 and not over.connectors[1].within_validated


def test_report_is_plain_json_with_the_documented_keys() -> None:
    model = build_model(PAPER_6DOF)
    q = np.zeros((2, 6))
    doc = load_report(model, q, check_loads(model, q, payload_kg=1.0)).to_dict()
    again = json.loads(json.dumps(doc, allow_nan=False))
    assert set(again) == {
        "codes", "configurations", "holds", "holds_at_peak", "within_rated_fraction",
        "within_peak_fraction", "joints", "connectors", "connector_ratings",
    }  # fmt: skip
    assert again["connector_ratings"] == {"tensile_n": 1000.0, "bending_nm": 160.0, "torsion_nm": 160.0}
    assert len(again["joints"]) == 6 and again["joints"][0]["joint"] == model.joint_names[0]
