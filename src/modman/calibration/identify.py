"""Identification: the error model's parameters from measured positions or poses.

Steps (:func:`identify`):

1. **Registration** (the "before" state): the catalog geometry with only the base (device frame)
   and the tool fitted: Kabsch on the positions (:meth:`scipy.spatial.transform.Rotation.align_vectors`)
   as the start, then Levenberg-Marquardt over the base and tool parameters. Its errors are the
   errors *before* calibration: what a user gets by registering the tracker to the robot.
2. **Identifiability**: the weighted identification Jacobian at that state, its columns scaled to
   unit norm, is factored by QR (:func:`scipy.linalg.qr`, no pivoting) in a fixed order of
   preference (:meth:`ErrorModel.preference`: the tool, the joints from the tip, the base, the
   first joint). A column whose ``|R_ii|`` is below ``rank_tol`` lies (numerically) in the span of
   the columns kept before it: its parameter is unidentifiable from these measurements and is
   fixed at zero (reported). With positions only, a revolute joint keeps 4 of its 6 parameters,
   and the chain ``4 n + 3`` (``4 n + 6`` with full poses): the count of He et al. (T-RO 2010).
3. **Levenberg-Marquardt** (:func:`scipy.optimize.least_squares`, ``method="lm"``) over the
   identifiable parameters with the analytic Jacobian of :meth:`ErrorModel.jacobian`. Residuals are
   weighted by the measurement noise: position error / ``position_sigma``, orientation as
   ``(R_pred - R_meas) / (sqrt(2) rotation_sigma)`` (its norm is the angle for small errors).
4. **Outliers**: a measurement whose error is above ``outlier_sigma`` times the robust noise scale
   (the median error over the median of a chi distribution with 3 degrees of freedom, 1.538) is
   dropped and the fit repeated, at most ``outlier_rounds`` times and ``max_outlier_fraction`` of
   the measurements; their indices are reported.

Uncertainties are the square roots of the diagonal of ``s^2 (J^T J)^-1`` at the solution, with
``s^2`` the weighted residual sum of squares over its degrees of freedom.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
import scipy.linalg
from numpy.typing import NDArray
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation

from modman import validate
from modman.calibration.errormodel import Calibration, CalibrationError, ErrorModel
from modman.calibration.files import Measurements
from modman.model import Model, build_model
from modman.typing import Array

__all__ = ["CalibrationOptions", "CalibrationResult", "ErrorStats", "errors_of", "identify"]


CHI3_MEDIAN = 1.5382
"""Median of a chi distribution with 3 degrees of freedom: |e| of 3-D Gaussian noise of unit sigma."""


@dataclass(frozen=True, kw_only=True)
class CalibrationOptions:
    """How to identify (all values OUR CHOICE, see each).

    Attributes:
        position_sigma: Position noise of the device (m), the weight of position residuals. OUR
            CHOICE: 1e-5 (a laser tracker's 0.01 mm).
        rotation_sigma: Orientation noise (rad) of full-pose measurements. OUR CHOICE: 1e-4.
        rank_tol: ``|R_ii|`` of the unit-column QR below which a parameter is unidentifiable. OUR
            CHOICE: 1e-6 (exact dependencies give about 1e-13; kept columns were above 1e-3 on
            60 random poses of the paper's arms).
        outlier_sigma: Errors beyond this many robust sigmas are outliers. OUR CHOICE: 5 (a
            3-D Gaussian exceeds it with probability 1.5e-5).
        outlier_rounds: Fits after dropping outliers, at most. OUR CHOICE: 3.
        max_outlier_fraction: Never drop more than this share of the measurements. OUR CHOICE: 0.2.
        max_nfev: Bound on residual evaluations per fit. OUR CHOICE: 200.
        jacobian: ``"analytic"`` (:meth:`ErrorModel.jacobian`), or scipy's finite differences
            ``"2-point"`` (for comparison: the benchmark's peer).
    """

    position_sigma: float = validate.number_field(1e-5, low=0.0, low_open=True)
    rotation_sigma: float = validate.number_field(1e-4, low=0.0, low_open=True)
    rank_tol: float = validate.number_field(1e-6, low=0.0, low_open=True)
    outlier_sigma: float = validate.number_field(5.0, low=0.0, low_open=True)
    outlier_rounds: int = validate.integer_field(3, low=0, high=100)
    max_outlier_fraction: float = validate.number_field(0.2, low=0.0, high=0.5)
    max_nfev: int = validate.integer_field(200, low=1, high=100_000)
    jacobian: Literal["analytic", "2-point"] = "analytic"

    def __post_init__(self) -> None:
        validate.choice(self.jacobian, "jacobian", ("analytic", "2-point"))
        validate.check_fields(self)


@dataclass(frozen=True)
class ErrorStats:
    """Errors of a model on measurements.

    Attributes:
        count: Number of measurements.
        rms: Root mean square of the position error norms (m).
        max: Largest position error norm (m).
        mean: Mean position error norm (m).
        rms_angle: RMS orientation error (rad), full poses only (else ``None``).
    """

    count: int
    rms: float
    max: float
    mean: float
    rms_angle: float | None = None

    def as_dict(self) -> dict[str, Any]:
        """Millimetres and degrees, for files and JSON."""
        out: dict[str, Any] = {
            "count": self.count,
            "rms_mm": self.rms * 1e3,
            "max_mm": self.max * 1e3,
            "mean_mm": self.mean * 1e3,
        }
        if self.rms_angle is not None:
            out["rms_deg"] = math.degrees(self.rms_angle)
        return out


def errors_of(model: Model, m: Measurements) -> tuple[Array, Array | None]:
    """Per measurement: position error norms (m) and, for full poses, angles (rad) of ``model``."""
    from modman.kinematics import forward_kinematics

    T = forward_kinematics(model, m.q)[:, 0]
    e = np.linalg.norm(T[:, :3, 3] - m.p, axis=1)
    if m.R is None:
        return e, None
    dR = np.einsum("bji,bjk->bik", T[:, :3, :3], m.R)
    ang = np.linalg.norm(Rotation.from_matrix(dR).as_rotvec(), axis=1)
    return e, ang


def stats_of(model: Model, m: Measurements) -> ErrorStats:
    """:class:`ErrorStats` of ``model`` on ``m``."""
    e, ang = errors_of(model, m)
    rms_angle = None if ang is None else float(np.sqrt(np.mean(ang**2)))
    return ErrorStats(len(e), float(np.sqrt(np.mean(e**2))), float(e.max()), float(e.mean()), rms_angle)


@dataclass(frozen=True, eq=False)
class CalibrationResult:
    """What :func:`identify` found.

    Attributes:
        calibration: The identified :class:`Calibration` (``build_model(..., calibration=...)``).
        model: The calibrated model.
        before: The registered catalog geometry (base and tool fitted only).
        before_train, after_train: Errors on the training measurements used.
        parameters: Names of the identified parameters.
        values: Their values (rad, m).
        std: Their standard deviations (rad, m).
        fixed: Parameters found unidentifiable, fixed at zero.
        condition: Condition number of the identification Jacobian (identified parameters,
            columns scaled to unit norm).
        outliers: Indices (into the training measurements) dropped as outliers.
        nfev: Residual evaluations of the final fit.
    """

    calibration: Calibration
    model: Model
    before: Model
    before_train: ErrorStats
    after_train: ErrorStats
    parameters: tuple[str, ...]
    values: Array
    std: Array
    fixed: tuple[str, ...]
    condition: float
    outliers: tuple[int, ...]
    nfev: int
    extra: dict[str, Any] = field(default_factory=dict)


def _registration(asm_model: Model, m: Measurements) -> tuple[Array, Array]:
    """Kabsch: the base in the device frame that best maps the catalog's positions onto the measured
    ones (tool at the end frame), and for full poses the mean tool rotation."""
    from modman.kinematics import forward_kinematics

    T = forward_kinematics(asm_model, m.q)[:, 0]
    p = T[:, :3, 3]
    pc, mc = p.mean(axis=0), m.p.mean(axis=0)
    spread = np.linalg.svd(p - pc, compute_uv=False)
    if len(p) < 3 or spread[1] < 1e-6 * max(spread[0], 1e-12):
        raise CalibrationError(
            "the measured configurations put the end effector on one line: cannot register"
        )
    rot, _ = Rotation.align_vectors(m.p - mc, p - pc)
    B0 = np.eye(4)
    B0[:3, :3] = rot.as_matrix()
    B0[:3, 3] = mc - rot.as_matrix() @ pc
    T0_tool = np.eye(4)
    if m.R is not None:  # R_meas = R_B0 R_ee R_tool: the mean of R_ee^T R_B0^T R_meas
        rel = np.einsum("bji,jk,bkl->bil", T[:, :3, :3], B0[:3, :3].T, m.R)
        T0_tool[:3, :3] = Rotation.from_matrix(rel).mean().as_matrix()
    return B0, T0_tool


class _Problem:
    """Weighted residuals and their Jacobian over a subset of the parameters."""

    def __init__(self, em: ErrorModel, m: Measurements, free: NDArray[np.int64], opts: CalibrationOptions):
        self.em, self.m, self.free, self.opts = em, m, free, opts
        self.theta = np.zeros(em.size)
        self._cache: tuple[bytes, tuple[Array, Array, Array, Array]] | None = None

    def full(self, x: Array) -> Array:
        th = self.theta.copy()
        th[self.free] = x
        return th

    def _eval(self, x: Array) -> tuple[Array, Array, Array, Array]:
        key = x.tobytes()
        if self._cache is None or self._cache[0] != key:
            self._cache = (key, self.em.jacobian(self.full(x), self.m.q, rotations=self.m.R is not None))
        return self._cache[1]

    def residuals(self, x: Array) -> Array:
        p, R, _, _ = self._eval(x)
        r = [((p - self.m.p) / self.opts.position_sigma).ravel()]
        if self.m.R is not None:
            r.append(((R - self.m.R) / (math.sqrt(2.0) * self.opts.rotation_sigma)).ravel())
        return np.concatenate(r)

    def jac(self, x: Array) -> Array:
        _, _, dp, dR = self._eval(x)
        J = [dp[..., self.free].reshape(-1, len(self.free)) / self.opts.position_sigma]
        if self.m.R is not None:
            J.append(
                dR[..., self.free].reshape(-1, len(self.free)) / (math.sqrt(2.0) * self.opts.rotation_sigma)
            )
        return np.concatenate(J)

    def solve(self, x0: Array) -> Any:
        jac = self.jac if self.opts.jacobian == "analytic" else self.opts.jacobian
        return least_squares(
            self.residuals, x0, jac=jac, method="lm", x_scale="jac", max_nfev=self.opts.max_nfev
        )


def identifiable(J: Array, order: NDArray[np.int64], tol: float) -> tuple[NDArray[np.int64], Array]:
    """Parameter indices kept by the ordered QR of ``J`` (columns scaled to unit norm), and ``|R_ii|``
    of every parameter (in parameter order)."""
    norms = np.linalg.norm(J, axis=0)
    Jn = J[:, order] / np.where(norms[order] > 0, norms[order], 1.0)
    R = scipy.linalg.qr(Jn, mode="r", check_finite=False)[0]
    k = min(R.shape)
    diag = np.zeros(len(order))
    diag[:k] = np.abs(np.diag(R[:k, :k]))
    diag[norms[order] == 0] = 0.0
    out = np.empty(len(order))
    out[order] = diag
    keep = np.sort(order[diag > tol])
    return keep, out


def identify(
    model: Model | str,
    measurements: Measurements,
    *,
    options: CalibrationOptions | None = None,
) -> CalibrationResult:
    """Identify the assembled robot's geometry from measurements (module docstring: the steps).

    Args:
        model: The nominal model (built without calibration), or its connection codes.
        measurements: Joint readings and measured positions (or poses) in the device's frame.
        options: Weights, tolerances, outlier rules.

    Returns:
        The :class:`CalibrationResult`.

    Raises:
        CalibrationError: A tree, codes that do not match the measurements, fewer measurement
            equations than identifiable parameters, or degenerate configurations.
    """
    opts = options or CalibrationOptions()
    nominal = build_model(model) if isinstance(model, str) else model
    if not isinstance(measurements, Measurements):
        raise CalibrationError(f"measurements must be Measurements, got {type(measurements).__name__}")
    if measurements.q.shape[1] != nominal.dof:
        raise CalibrationError(
            f"{measurements.source}: {measurements.q.shape[1]} joint readings per row, "
            f"{nominal.codes} has {nominal.dof} joints"
        )
    base_model = build_model(nominal.assembly)  # identity base, no tool: the error model's nominal
    em = ErrorModel.of(base_model, tool="frame" if measurements.R is not None else "point")
    B0, T0_tool = _registration(base_model, measurements)
    em = em.with_start(B0, T0_tool)
    need = structural_count(em)
    rows = 3 if measurements.R is None else 12
    if rows * len(measurements) < need + 1:
        raise CalibrationError(
            f"{measurements.source}: {len(measurements)} measurements give {rows * len(measurements)} "
            f"equations, fewer than the {need} identifiable parameters of {nominal.codes} need "
            f"(at least {need // (3 if measurements.R is None else 6) + 1} measurements; twice that is usual)"
        )

    n = em.n
    reg_free = np.arange(6 * n, em.size)
    kept = np.arange(len(measurements))
    outliers: list[int] = []
    for _round in range(opts.outlier_rounds + 1):
        m = measurements.subset(kept)
        # 1. registration (the "before" state)
        reg = _Problem(em, m, reg_free, opts)
        sol = reg.solve(np.zeros(len(reg_free)))
        theta_reg = reg.full(sol.x)
        # 2. identifiability at that state
        full = _Problem(em, m, np.arange(em.size), opts)
        J = full.jac(theta_reg)
        free, diag = identifiable(J, em.preference(), opts.rank_tol)
        # 3. LM over the identifiable parameters
        prob = _Problem(em, m, free, opts)
        prob.theta = theta_reg.copy()  # fixed parameters keep their registered values (joints: 0)
        sol = prob.solve(theta_reg[free])
        theta = prob.full(sol.x)
        # 4. outliers
        cal_model = em.model(theta)
        e, ang = errors_of(cal_model, m)
        score = e / opts.position_sigma
        if ang is not None:
            score = np.hypot(score, ang / opts.rotation_sigma)
        scale = float(np.median(score)) / CHI3_MEDIAN
        bad = np.flatnonzero(score > opts.outlier_sigma * max(scale, 1e-12))
        budget = int(opts.max_outlier_fraction * len(measurements)) - len(outliers)
        if len(bad) == 0 or budget <= 0 or _round == opts.outlier_rounds:
            break
        worst = bad[np.argsort(score[bad])[::-1][:budget]]
        outliers += [int(kept[i]) for i in worst]
        kept = np.setdiff1d(kept, kept[worst])

    Jf = prob.jac(sol.x)
    res = prob.residuals(sol.x)
    dof = max(len(res) - len(free), 1)
    s2 = float(res @ res) / dof
    norms = np.linalg.norm(Jf, axis=0)
    sv = np.linalg.svd(Jf / norms, compute_uv=False)
    condition = float(sv[0] / sv[-1]) if sv[-1] > 0 else math.inf
    try:
        cov = s2 * np.linalg.inv(Jf.T @ Jf)
        std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    except np.linalg.LinAlgError:
        std = np.full(len(free), math.inf)
    fixed_idx = np.setdiff1d(np.arange(em.size), free)
    fixed = tuple(em.names[i] for i in fixed_idx)
    before = em.model(theta_reg)
    before_train, after_train = stats_of(before, m), stats_of(cal_model, m)
    report = {
        "measurements": len(measurements),
        "used": len(m),
        "outliers": [measurements.line_of(i) for i in sorted(outliers)],
        "identified": len(free),
        "condition": condition,
        "before_train": before_train.as_dict(),
        "after_train": after_train.as_dict(),
        "parameters": {
            em.names[i]: {"value": float(theta[i]), "std": float(s)} for i, s in zip(free, std, strict=True)
        },
    }
    calibration = em.calibration(theta, fixed=fixed, report=report)
    return CalibrationResult(
        calibration=calibration,
        model=build_model(nominal.assembly, calibration=calibration),
        before=before,
        before_train=before_train,
        after_train=after_train,
        parameters=tuple(em.names[i] for i in free),
        values=theta[free],
        std=std,
        fixed=fixed,
        condition=condition,
        outliers=tuple(sorted(outliers)),
        nfev=int(sol.nfev),
        extra={"qr_diag": diag},
    )


def structural_count(em: ErrorModel, samples: int = 48, seed: int = 0) -> int:
    """Number of parameters identifiable from ``samples`` random configurations within the limits
    (the structural count: what enough well-spread measurements identify)."""
    model = build_model(em.assembly)
    rng = np.random.default_rng(seed)
    q = rng.uniform(model.lower, model.upper, size=(samples, model.dof))
    p, R = em.predict(np.zeros(em.size), q)
    m = Measurements(q=q, p=p, R=R if em.tool == "frame" else None, source="<random>")
    J = _Problem(em, m, np.arange(em.size), CalibrationOptions()).jac(np.zeros(em.size))
    keep, _ = identifiable(J, em.preference(), CalibrationOptions().rank_tol)
    return len(keep)


@dataclass(frozen=True, eq=False)
class CalibrationRun:
    """:func:`identify` on a training share, scored on the held-out rest.

    Attributes:
        result: The identification on the training measurements.
        train: The training measurements.
        holdout: The held-out measurements, or ``None``.
        before_holdout, after_holdout: Errors on them before and after (``None`` without).
    """

    result: CalibrationResult
    train: Measurements
    holdout: Measurements | None
    before_holdout: ErrorStats | None
    after_holdout: ErrorStats | None

    @property
    def calibration(self) -> Calibration:
        """The calibration, its report with the held-out statistics."""
        return self.result.calibration

    def document(self) -> dict[str, Any]:
        """The run as a JSON document (millimetres, degrees)."""
        r = self.result
        return {
            "codes": r.calibration.codes,
            "measurements": r.calibration.report["measurements"]
            + (0 if self.holdout is None else len(self.holdout)),
            "train": {"before": r.before_train.as_dict(), "after": r.after_train.as_dict()},
            "holdout": None
            if self.before_holdout is None or self.after_holdout is None
            else {"before": self.before_holdout.as_dict(), "after": self.after_holdout.as_dict()},
            "outlier_lines": r.calibration.report["outliers"],
            "identified": len(r.parameters),
            "fixed": list(r.fixed),
            "condition": r.condition,
            "parameters": dict(r.calibration.report["parameters"]),
        }


def calibrate(
    model: Model | str,
    measurements: Measurements,
    *,
    holdout: float = 0.0,
    seed: int = 0,
    options: CalibrationOptions | None = None,
) -> CalibrationRun:
    """Hold out a random share ``holdout`` of the measurements (seeded), identify on the rest and
    score both sets before and after; the calibration's report gets the held-out statistics."""
    from dataclasses import replace

    holdout = validate.number(holdout, "holdout", low=0.0, high=0.9)
    train, held = measurements.split(holdout, seed)
    res = identify(model, train, options=options)
    bh = ah = None
    if held is not None:
        bh, ah = stats_of(res.before, held), stats_of(res.model, held)
        report = {**res.calibration.report, "before_holdout": bh.as_dict(), "after_holdout": ah.as_dict()}
        cal = replace(res.calibration, report=report)
        res = replace(res, calibration=cal)
    return CalibrationRun(res, train, held, bh, ah)
