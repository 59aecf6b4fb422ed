"""Sampled joint trajectories, and the plan files ``modman simulate --plan`` reads.

A plan file is JSON ``{"t": [...], "q": [[...], ...]}`` (optionally ``"qd"`` and ``"joints"``, the
joint names in column order, checked against the model), or an ``.npz`` archive with arrays ``t``
and ``q`` (optionally ``qd``). Times start anywhere and are shifted to start at 0; positions are
interpolated linearly between samples, and velocities too when given (else finite differences).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from modman.errors import ConfigurationError
from modman.fileschema import read_text
from modman.model import Model
from modman.planning._trajectory import KnotArrays
from modman.typing import Array

__all__ = ["SampledTrajectory", "load_plan"]


@dataclass(frozen=True, eq=False)
class SampledTrajectory(KnotArrays):
    """A joint trajectory given by samples.

    Attributes:
        t: ``(T,)`` strictly increasing times, ``t[0] = 0`` (s).
        q: ``(T, n)`` positions.
        qd: ``(T, n)`` velocities.
    """

    t: Array
    q: Array
    qd: Array

    def __post_init__(self) -> None:
        t = np.asarray(self.t, dtype=np.float64)
        q = np.asarray(self.q, dtype=np.float64)
        qd = np.asarray(self.qd, dtype=np.float64)
        if t.ndim != 1 or len(t) < 2 or q.shape[:1] != t.shape or q.ndim != 2 or qd.shape != q.shape:
            raise ConfigurationError(
                f"a sampled trajectory needs t (T,) with T >= 2 and q, qd (T, n); got {t.shape}, {q.shape}"
            )
        if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
            raise ConfigurationError("a sampled trajectory must hold finite numbers")
        if np.any(np.diff(t) <= 0):
            raise ConfigurationError("sample times must be strictly increasing")
        for name, arr in (("t", t - t[0]), ("q", q), ("qd", qd)):
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @classmethod
    def from_samples(cls, t: ArrayLike, q: ArrayLike, qd: ArrayLike | None = None) -> SampledTrajectory:
        """From times and positions; velocities by finite differences when not given."""
        tt = np.asarray(t, dtype=np.float64)
        qq = np.asarray(q, dtype=np.float64)
        if qd is None:
            if tt.ndim != 1 or len(tt) < 2 or qq.ndim != 2 or len(qq) != len(tt):
                raise ConfigurationError(
                    f"need t (T,) with T >= 2 and q (T, n), got {tt.shape} and {qq.shape}"
                )
            vel = np.gradient(qq, tt, axis=0)
        else:
            vel = np.asarray(qd, dtype=np.float64)
        return cls(t=tt, q=qq, qd=vel)

    def sample(self, t: ArrayLike) -> tuple[Array, Array, Array]:
        """``(q, qd, qdd)`` at times ``t`` (scalar or ``(T,)``); the end points outside the range."""
        tt = np.atleast_1d(np.asarray(t, dtype=np.float64))
        q = np.stack([np.interp(tt, self.t, self.q[:, j]) for j in range(self.dof)], axis=-1)
        qd = np.stack([np.interp(tt, self.t, self.qd[:, j]) for j in range(self.dof)], axis=-1)
        outside = (tt < 0.0) | (tt > self.t[-1])
        qd[outside] = 0.0
        qdd = np.zeros_like(q)
        if np.ndim(t) == 0:
            return q[0], qd[0], qdd[0]
        return q, qd, qdd


def load_plan(path: str | Path, model: Model) -> SampledTrajectory:
    """Read a plan file for ``model`` (see the module docstring).

    Raises:
        ConfigurationError: Unreadable file, missing keys, wrong shapes, or joint names that are
            not the model's.
    """
    p = Path(path)
    where = f"--plan: {str(p)!r}"
    data: dict[str, Any]
    try:
        if p.suffix.lower() == ".npz":
            with np.load(p, allow_pickle=False) as archive:
                data = {k: archive[k] for k in archive.files}
        else:  # the bounded reader: a regular file of at most 16 MiB, UTF-8
            data = json.loads(read_text(p, "--plan file", error=ConfigurationError))
    except FileNotFoundError:
        raise ConfigurationError(f"{where} does not exist") from None
    except (OSError, ValueError) as exc:
        raise ConfigurationError(f"{where} is not a readable plan ({exc})") from None
    if not isinstance(data, dict) or "t" not in data or "q" not in data:
        raise ConfigurationError(f"{where} needs keys 't' and 'q'")
    names = data.get("joints")
    if names is not None and list(names) != list(model.joint_names):
        raise ConfigurationError(
            f"{where}: its joints {[str(n) for n in names]} are not the model's {list(model.joint_names)}"
        )
    try:
        traj = SampledTrajectory.from_samples(data["t"], data["q"], data.get("qd"))
    except (ConfigurationError, TypeError, ValueError) as exc:
        raise ConfigurationError(f"{where}: {exc}") from None
    if traj.dof != model.dof:
        raise ConfigurationError(f"{where} has {traj.dof} joints, the model {model.codes} has {model.dof}")
    return traj
