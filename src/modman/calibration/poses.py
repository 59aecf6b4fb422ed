"""Which configurations to measure: candidates within limits and free of self-collision, and a
D-optimal choice among them.

Observability index: **O1**, the product of the singular values of the identification Jacobian
(over the identifiable parameters), reported as its geometric mean ``(prod s_i)^(1/p)``
(Borm and Menq's O1 without the ``sqrt(m)``). We maximise it because it is ``sqrt(det(J^T J))``:
the inverse volume of the parameters' confidence ellipsoid (D-optimality); it does not depend on
the parameters' units (scaling a column scales it by a constant), which the minimum singular
value (O3) does (radians against metres); and ``log det`` grows by a closed form when a
measurement is added, ``log det(I_3 + J_i M^-1 J_i^T)``, so a greedy choice followed by exchange
passes (Fedorov) is cheap. O3, the smallest singular value of the column-normalised Jacobian, is
reported beside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from modman.calibration.errormodel import CalibrationError, ErrorModel
from modman.calibration.files import Measurements
from modman.model import Model, build_model
from modman.typing import Array

__all__ = ["PoseProposal", "observability", "propose_poses", "random_configurations"]


MAX_POSES = 1_000
"""Most poses proposed (OUR CHOICE: bounds the work, about 15 s at the bound)."""
MAX_CANDIDATES = 10_000
"""Most candidate configurations drawn (OUR CHOICE: bounds the memory, about 100 MB)."""


def random_configurations(model: Model, count: int, *, seed: int = 0, margin: float = 0.05) -> Array:
    """``count`` configurations uniform within the joint limits (shrunk by ``margin`` of each range,
    OUR CHOICE 5%: away from the stops) and free of self-collision.

    Raises:
        CalibrationError: Not enough collision-free configurations in 50 draws of ``count``.
    """
    from modman.planning import collision_model

    if not 1 <= count <= MAX_CANDIDATES:
        raise CalibrationError(f"the number of configurations must be 1 to {MAX_CANDIDATES:,}, got {count}")
    rng = np.random.default_rng(seed)
    lo, hi = model.lower, model.upper
    span = hi - lo
    lo, hi = lo + margin * span, hi - margin * span
    cm = collision_model(model)
    out: list[Array] = []
    have = 0
    for _ in range(50):
        q = rng.uniform(lo, hi, size=(count, model.dof))
        q = q[~cm.in_collision(q)]
        out.append(q)
        have += len(q)
        if have >= count:
            return np.concatenate(out)[:count]
    raise CalibrationError(
        f"found only {have} collision-free configurations of {model.codes} in {50 * count} draws"
    )


@dataclass(frozen=True, eq=False)
class PoseProposal:
    """Proposed configurations.

    Attributes:
        q: ``(N, n)`` configurations to measure.
        o1: Geometric mean of the singular values (the index maximised).
        o3: Smallest singular value of the column-normalised Jacobian.
        o1_random: O1 of as many random candidates, for comparison.
        identifiable: Number of identifiable parameters.
    """

    q: Array
    o1: float
    o3: float
    o1_random: float
    identifiable: int


def _jacobian_rows(em: ErrorModel, q: Array, full_pose: bool) -> Array:
    """``(B, rows, P)`` per-configuration identification Jacobians at the nominal geometry
    (unit weights: O1's choice does not depend on column scaling)."""
    _, _, dp, dR = em.jacobian(np.zeros(em.size), q, rotations=full_pose)
    if not full_pose:
        return dp
    return np.concatenate([dp, dR.reshape(len(q), 9, -1) / math.sqrt(2.0) * 0.1], axis=1)


def observability(J: Array) -> tuple[float, float]:
    """``(O1, O3)`` of a stacked Jacobian ``(m, p)``: geometric mean of its singular values (the
    columns as given), smallest singular value of the unit-column form."""
    s = np.linalg.svd(J, compute_uv=False)
    o1 = float(np.exp(np.mean(np.log(np.maximum(s, 1e-300)))))
    norms = np.linalg.norm(J, axis=0)
    s3 = np.linalg.svd(J / np.where(norms > 0, norms, 1.0), compute_uv=False)
    return o1, float(s3[-1])


def propose_poses(
    model: Model,
    count: int,
    *,
    candidates: int | None = None,
    full_pose: bool = False,
    seed: int = 0,
) -> PoseProposal:
    """Choose ``count`` configurations that maximise O1 among random collision-free candidates.

    Greedy: start from the identity-regularised information matrix, add the candidate with the
    largest ``log det(I + J_i M^-1 J_i^T)``; then exchange passes swap a chosen pose for a
    candidate while ``log det`` grows (at most 3 passes, OUR CHOICE).

    Args:
        model: The nominal model (a single chain).
        count: How many poses.
        candidates: How many candidates to draw (default ``max(10 count, 500)``, at most
            :data:`MAX_CANDIDATES`, OUR CHOICE).
        full_pose: Whether the device measures frames (else points).
        seed: Seeds the candidates.
    """
    from modman.calibration.identify import identifiable

    nominal = build_model(model.assembly)
    em = ErrorModel.of(nominal, tool="frame" if full_pose else "point")
    if not 1 <= count <= MAX_POSES:
        raise CalibrationError(f"the number of poses must be 1 to {MAX_POSES:,}, got {count}")
    n_cand = candidates if candidates is not None else min(max(10 * count, 500), MAX_CANDIDATES)
    if not count <= n_cand <= MAX_CANDIDATES:
        raise CalibrationError(
            f"candidates must be {count} to {MAX_CANDIDATES:,} for {count} poses, got {n_cand}"
        )
    q = random_configurations(nominal, n_cand, seed=seed)
    Jr = _jacobian_rows(em, q, full_pose)
    free, _ = identifiable(Jr.reshape(-1, em.size), em.preference(), 1e-6)
    if count * Jr.shape[1] < len(free):
        raise CalibrationError(
            f"{count} poses give {count * Jr.shape[1]} equations, fewer than the {len(free)} identifiable "
            f"parameters of {model.codes}: propose at least {len(free) // Jr.shape[1] + 1}"
        )
    J = Jr[:, :, free]
    J = J / np.linalg.norm(J.reshape(-1, len(free)), axis=0)  # unit columns: a well-scaled M
    eps = 1e-6 * np.einsum("bij,bij->", J, J) / len(free)
    M = eps * np.eye(len(free))
    chosen: list[int] = []
    avail = np.ones(n_cand, dtype=bool)
    for _ in range(count):
        Minv = np.linalg.inv(M)
        gain = _gains(J, Minv)
        gain[~avail] = -np.inf
        i = int(np.argmax(gain))
        chosen.append(i)
        avail[i] = False
        M = M + J[i].T @ J[i]
    passes = 3 if count * n_cand <= 2_000_000 else 0  # exchange only where it is quick
    for _pass in range(passes):  # exchange: remove one, add the best, while log det grows
        improved = False
        for slot in range(count):
            i = chosen[slot]
            M_minus = M - J[i].T @ J[i]
            Minv = np.linalg.inv(M_minus)
            gain = _gains(J, Minv)
            gain[~avail] = -np.inf
            best = int(np.argmax(gain))
            if gain[best] > _gains(J[i : i + 1], Minv)[0] + 1e-9:
                avail[i], avail[best] = True, False
                chosen[slot] = best
                M = M_minus + J[best].T @ J[best]
                improved = True
        if not improved:
            break
    sel = np.array(chosen)
    o1, o3 = observability(J[sel].reshape(-1, len(free)))
    o1_rand, _ = observability(J[:count].reshape(-1, len(free)))  # the first count: random ones
    return PoseProposal(q=q[sel], o1=o1, o3=o3, o1_random=o1_rand, identifiable=len(free))


def _gains(J: Array, Minv: Array) -> Array:
    """``log det(I + J_i M^-1 J_i^T)`` for every candidate ``i``."""
    S = (J @ Minv) @ J.transpose(0, 2, 1) + np.eye(J.shape[1])
    sign, logdet = np.linalg.slogdet(S)
    return np.where(sign > 0, logdet, -np.inf)  # type: ignore[no-any-return]


def measurements_at(q: Array, p: Array, source: str = "<poses>") -> Measurements:
    """Position measurements from arrays (a convenience for scripts)."""
    return Measurements(q, p, None, source)
