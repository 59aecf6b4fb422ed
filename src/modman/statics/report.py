"""Load verdicts: can an assembly hold its poses and payload, and where does it fail?

A :class:`LoadReport` reads a :class:`~modman.statics.LoadCheck` joint by joint and connection
by connection. The rules live here, not in a user interface:

* a joint is ``ok`` when its holding torque is within the rated (continuous) torque in every pose,
  ``peak only`` when above rated somewhere but within peak (it holds that pose only briefly), and
  ``fails`` when above peak somewhere;
* a connection is within its rating when the total force, bending and torsion stay within the
  loads the paper's FEM analysis validated, in every pose;
* the assembly ``holds`` when every pose is within the rated torques and every connection within
  its rating, and ``holds_at_peak`` with the peak torques instead.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass
from typing import Any, Literal

import numpy as np
from numpy.typing import NDArray

from modman.model import Model
from modman.statics import (
    CONNECTOR_BENDING_NM,
    CONNECTOR_TENSILE_N,
    CONNECTOR_TORSION_NM,
    LoadCheck,
)

__all__ = ["ConnectorVerdict", "JointVerdict", "LoadReport", "Verdict", "load_report"]

Verdict = Literal["ok", "peak only", "fails"]


@dataclass(frozen=True)
class JointVerdict:
    """One joint over all poses.

    Attributes:
        joint: Model joint name.
        max_torque: Largest ``|tau|`` (Nm or N).
        rated_torque: Rated (continuous) torque, ``None`` when the joint has no rating.
        peak_torque: Peak torque, ``None`` when the joint has no rating.
        max_ratio_rated: ``max |tau| / rated``, ``None`` without a rating.
        within_rated_fraction: Fraction of the poses within the rated torque.
        verdict: ``ok``, ``peak only`` or ``fails``.
        worst_q: The pose of ``max_torque``.
    """

    joint: str
    max_torque: float
    rated_torque: float | None
    peak_torque: float | None
    max_ratio_rated: float | None
    within_rated_fraction: float
    verdict: Verdict
    worst_q: list[float]


@dataclass(frozen=True)
class ConnectorVerdict:
    """One module connection over all poses (loads in the connector frame).

    Attributes:
        parent: Parent instance.
        child: Child instance.
        modules: ``"parent ID->child ID"``.
        max_force_n: Largest total force.
        max_tension_n: Largest tension (``F_z``).
        max_bending_nm: Largest bending moment.
        max_torsion_nm: Largest torsion.
        max_ratio: Largest load / validated load over force, bending and torsion.
        min_safety_factor: Smallest estimated safety factor of one fixing wing.
        within_validated: Every load within the validated one in every pose.
        worst_q: The pose of ``min_safety_factor``.
    """

    parent: int
    child: int
    modules: str
    max_force_n: float
    max_tension_n: float
    max_bending_nm: float
    max_torsion_nm: float
    max_ratio: float
    min_safety_factor: float
    within_validated: bool
    worst_q: list[float]


@dataclass(frozen=True)
class LoadReport:
    """The verdicts of a :class:`~modman.statics.LoadCheck` (see the module docstring).

    Attributes:
        codes: The assembly.
        configurations: Number of poses checked.
        holds: Every pose within rated torques and validated connector loads.
        holds_at_peak: The same with the peak torques.
        within_rated_fraction: Fraction of the poses with every joint within rated torque.
        within_peak_fraction: Fraction of the poses with every joint within peak torque.
        joints: One verdict per model joint.
        connectors: One verdict per module connection.
    """

    codes: str
    configurations: int
    holds: bool
    holds_at_peak: bool
    within_rated_fraction: float
    within_peak_fraction: float
    joints: tuple[JointVerdict, ...]
    connectors: tuple[ConnectorVerdict, ...]

    def to_dict(self) -> dict[str, Any]:
        """The report as plain JSON values (the connector ratings included)."""
        doc = asdict(self)
        doc["joints"] = [asdict(j) for j in self.joints]
        doc["connectors"] = [asdict(c) for c in self.connectors]
        doc["connector_ratings"] = {
            "tensile_n": CONNECTOR_TENSILE_N,
            "bending_nm": CONNECTOR_BENDING_NM,
            "torsion_nm": CONNECTOR_TORSION_NM,
        }
        return doc


def _finite(x: float) -> float | None:
    return x if math.isfinite(x) else None


def load_report(model: Model, q: NDArray[np.float64], check: LoadCheck) -> LoadReport:
    """The verdicts of ``check``, computed for ``model`` over the configurations ``q (B, n)``."""
    ratio = check.torque_ratio
    joints = []
    for j, name in enumerate(model.joint_names):
        tau = np.abs(check.tau[:, j])
        worst = int(np.argmax(tau))
        rated, peak = float(check.rated_torque[j]), float(check.peak_torque[j])
        verdict: Verdict = "ok" if tau[worst] <= rated else ("peak only" if tau[worst] <= peak else "fails")
        joints.append(
            JointVerdict(
                joint=name,
                max_torque=float(tau[worst]),
                rated_torque=_finite(rated),
                peak_torque=_finite(peak),
                max_ratio_rated=float(ratio[worst, j]) if math.isfinite(rated) else None,
                within_rated_fraction=float(np.mean(tau <= rated)),
                verdict=verdict,
                worst_q=q[worst].tolist(),
            )
        )
    loads = check.loads
    ratios = check.connector_ratios()
    fos = check.connector_safety_factor()
    connectors = []
    for c, (parent, child) in enumerate(loads.connections):
        worst = int(np.argmin(fos[:, c]))
        connectors.append(
            ConnectorVerdict(
                parent=parent,
                child=child,
                modules=f"{model.assembly.module(parent).id}->{model.assembly.module(child).id}",
                max_force_n=float(loads.force_magnitude[:, c].max()),
                max_tension_n=float(loads.tension[:, c].max()),
                max_bending_nm=float(loads.bending[:, c].max()),
                max_torsion_nm=float(loads.torsion[:, c].max()),
                max_ratio=float(max(r[:, c].max() for r in ratios.values())),
                min_safety_factor=float(fos[worst, c]),
                within_validated=bool(all(r[:, c].max() <= 1.0 for r in ratios.values())),
                worst_q=q[worst].tolist(),
            )
        )
    return LoadReport(
        codes=model.codes,
        configurations=len(q),
        holds=bool(np.all(check.within_rated) and np.all(check.connectors_within)),
        holds_at_peak=bool(np.all(check.within_peak) and np.all(check.connectors_within)),
        within_rated_fraction=float(np.mean(check.within_rated)),
        within_peak_fraction=float(np.mean(check.within_peak)),
        joints=tuple(joints),
        connectors=tuple(connectors),
    )
