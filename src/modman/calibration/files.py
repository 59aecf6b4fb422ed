"""Calibration files: measurements (CSV), proposed poses (CSV) and ``modman-calibration/1`` (YAML).

Measurements, one row per measurement, comma separated, ``#`` starts a comment line::

    # q_1 .. q_n (rad or m, model joint order), x, y, z (m, device frame)[, qw, qx, qy, qz]
    0.1,0.2,-0.3,0.4,0.5,0.6,0.7,1.2034,0.1177,0.9521

Every row has ``n + 3`` (positions, a laser tracker) or ``n + 7`` (full poses) numbers, the same
count on every row. The calibration file (written by ``modman calibrate``)::

    schema: modman-calibration/1
    codes: 00010-21114-...           # the assembly it applies to
    tool: point                      # point (positions) or frame (full poses)
    base: {xyz: [...], quat_wxyz: [...]}      # the base in the device frame
    tool_offset: {xyz: [...], quat_wxyz: [...]}  # the catalog's end frame -> measured point/frame
    joints:                          # per joint: X_k -> X_k @ D (its local frame, before the joint)
      m1_j1: {xyz: [...], quat_wxyz: [...]}
    fixed: [m1_j1.rz, ...]           # parameters found unidentifiable
    statistics: {...}                # residuals before/after, uncertainties (informational)
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

import msgspec
import numpy as np
from numpy.typing import NDArray

from modman import so3
from modman.calibration.errormodel import Calibration, CalibrationError
from modman.fileschema import Schema, convert, read_text
from modman.typing import Array
from modman.validate import pose_from_mapping

__all__ = [
    "SCHEMA",
    "Measurements",
    "load_calibration",
    "read_measurements",
    "read_poses",
    "save_calibration",
    "write_measurements",
    "write_poses",
]

SCHEMA = "modman-calibration/1"
MAX_ROWS = 20_000
"""Most measurement rows a file may hold (OUR CHOICE: a calibration uses tens to hundreds; the
identification's Jacobian of 20,000 full poses takes about 90 MB)."""


@dataclass(frozen=True, eq=False)
class Measurements:
    """Joint readings and what the device measured.

    Attributes:
        q: ``(B, n)`` joint readings (model order).
        p: ``(B, 3)`` measured positions (m, device frame).
        R: ``(B, 3, 3)`` measured orientations, or ``None`` for positions only.
        source: Where they come from (a file name), for messages.
        lines: ``(B,)`` the line of each row in the source (1-based), or ``None``.
    """

    q: Array
    p: Array
    R: Array | None = None
    source: str = "<measurements>"
    lines: NDArray[np.int64] | None = None

    def __post_init__(self) -> None:
        q = np.array(self.q, dtype=np.float64)
        p = np.array(self.p, dtype=np.float64)
        if q.ndim != 2 or p.shape != (len(q), 3):
            raise CalibrationError(
                f"{self.source}: q must be (B, n) and p (B, 3), got {q.shape} and {p.shape}"
            )
        if not (np.isfinite(q).all() and np.isfinite(p).all()):
            raise CalibrationError(f"{self.source}: measurements must be finite (no NaN or inf)")
        arrays = [q, p]
        if self.R is not None:
            R = np.array(self.R, dtype=np.float64)
            if R.shape != (len(q), 3, 3):
                raise CalibrationError(f"{self.source}: R must be (B, 3, 3), got {R.shape}")
            arrays.append(R)
            object.__setattr__(self, "R", R)
        object.__setattr__(self, "q", q)
        object.__setattr__(self, "p", p)
        for a in arrays:
            a.setflags(write=False)

    def __len__(self) -> int:
        return len(self.q)

    def subset(self, index: NDArray[np.int64]) -> Measurements:
        """The measurements at ``index``."""
        return Measurements(
            self.q[index],
            self.p[index],
            None if self.R is None else self.R[index],
            self.source,
            None if self.lines is None else self.lines[index],
        )

    def line_of(self, i: int) -> int:
        """The source line of measurement ``i`` (its 1-based row number without a file)."""
        return int(self.lines[i]) if self.lines is not None else i + 1

    def split(self, holdout: float, seed: int = 0) -> tuple[Measurements, Measurements | None]:
        """``(training, held-out)``: a random share ``holdout`` held out (``None`` when 0)."""
        if holdout <= 0:
            return self, None
        rng = np.random.default_rng(seed)
        order = rng.permutation(len(self))
        k = round(holdout * len(self))
        if k < 1 or k >= len(self):
            raise CalibrationError(
                f"{self.source}: --holdout {holdout:g} of {len(self)} measurements leaves none to "
                "train on or none to hold out"
            )
        return self.subset(np.sort(order[k:])), self.subset(np.sort(order[:k]))


def _rows(path: str | os.PathLike[str], what: str) -> tuple[str, list[tuple[int, list[float]]]]:
    """Numeric rows of a comma-separated file, with their line numbers; ``#`` lines skipped."""
    name = Path(path).name
    text = read_text(path, what, error=CalibrationError)
    rows: list[tuple[int, list[float]]] = []
    width = None
    for no, line in enumerate(text.splitlines(), start=1):
        s = line.strip()
        if not s or s.startswith("#"):
            continue
        cells = [c.strip() for c in s.split(",")]
        values = []
        for c, cell in enumerate(cells, start=1):
            try:
                v = float(cell)
            except ValueError:
                raise CalibrationError(
                    f"{name}, line {no}, column {c}: {cell[:40]!r} is not a number"
                ) from None
            if not math.isfinite(v):
                raise CalibrationError(f"{name}, line {no}, column {c}: {cell!r} is not a finite number")
            values.append(v)
        if width is None:
            width = len(values)
        elif len(values) != width:
            raise CalibrationError(f"{name}, line {no}: {len(values)} columns, the rows before have {width}")
        rows.append((no, values))
        if len(rows) > MAX_ROWS:
            raise CalibrationError(f"{name}: more than {MAX_ROWS:,} rows")
    if not rows:
        raise CalibrationError(f"{name}: no measurement rows (only comments or blank lines)")
    return name, rows


def read_measurements(path: str | os.PathLike[str], dof: int) -> Measurements:
    """Read a measurement CSV for a model with ``dof`` joints.

    Raises:
        CalibrationError: Unreadable, not numbers, NaN, rows of different lengths, a column count
            that is neither ``dof + 3`` nor ``dof + 7`` (names the file and the line), or a
            quaternion that is not unit length within 1e-3.
    """
    name, rows = _rows(path, "measurement file")
    width = len(rows[0][1])
    if width not in (dof + 3, dof + 7):
        raise CalibrationError(
            f"{name}, line {rows[0][0]}: {width} columns, expected {dof + 3} (q_1..q_{dof},x,y,z) "
            f"or {dof + 7} (with qw,qx,qy,qz) for a model with {dof} joints"
        )
    a = np.array([r for _, r in rows])
    lines = np.array([no for no, _ in rows], dtype=np.int64)
    R = None
    if width == dof + 7:
        quat = a[:, dof + 3 :]
        norm = np.linalg.norm(quat, axis=1)
        bad = np.flatnonzero(np.abs(norm - 1.0) > 1e-3)
        if len(bad):
            raise CalibrationError(
                f"{name}, line {lines[bad[0]]}: the quaternion (qw, qx, qy, qz) must be unit length "
                f"within 0.001, has length {norm[bad[0]]:.6g}"
            )
        R = so3.from_quaternion(quat / norm[:, None])
    return Measurements(a[:, :dof], a[:, dof : dof + 3], R, name, lines)


def write_measurements(path: str | os.PathLike[str], m: Measurements, *, header: str = "") -> None:
    """Write measurements as CSV (full precision), a ``#`` header naming the columns."""
    n = m.q.shape[1]
    cols = [f"q_{i + 1}" for i in range(n)] + ["x", "y", "z"]
    data = [m.q, m.p]
    if m.R is not None:
        cols += ["qw", "qx", "qy", "qz"]
        data.append(so3.to_quaternion(m.R))
    _write_csv(path, np.concatenate(data, axis=1), cols, header)


def write_poses(path: str | os.PathLike[str], q: Array, *, header: str = "") -> None:
    """Write joint configurations (one per row) as CSV, for the measurements to be taken."""
    _write_csv(path, q, [f"q_{i + 1}" for i in range(q.shape[1])], header)


def read_poses(path: str | os.PathLike[str], dof: int) -> Array:
    """Read a poses CSV (``dof`` joint values per row)."""
    name, rows = _rows(path, "poses file")
    if len(rows[0][1]) != dof:
        raise CalibrationError(f"{name}, line {rows[0][0]}: {len(rows[0][1])} columns, expected {dof}")
    return np.array([r for _, r in rows])


def _write_csv(path: str | os.PathLike[str], a: Array, cols: list[str], header: str) -> None:
    lines = [f"# {h}" for h in header.splitlines() if h] + ["# " + ",".join(cols)]
    lines += [",".join(repr(float(v)) for v in row) for row in a]
    try:
        Path(path).write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


# --- modman-calibration/1 -------------------------------------------------------------------


class _File(Schema, frozen=True):
    schema: Literal["modman-calibration/1"]
    codes: str
    base: dict[str, Any]
    tool_offset: dict[str, Any]
    joints: dict[str, dict[str, Any]]
    tool: Literal["point", "frame"] = "point"
    fixed: tuple[str, ...] = ()
    statistics: dict[str, Any] = msgspec.field(default_factory=dict)


def _pose_dict(T: Array) -> dict[str, list[float]]:
    return {
        "xyz": [float(v) for v in T[:3, 3]],
        "quat_wxyz": [float(v) for v in so3.to_quaternion(T[:3, :3])],
    }


def save_calibration(path: str | os.PathLike[str], cal: Calibration) -> None:
    """Write ``cal`` as a ``modman-calibration/1`` YAML file (numbers at full precision)."""
    import yaml

    doc = {
        "schema": SCHEMA,
        "codes": cal.codes,
        "tool": cal.tool,
        "base": _pose_dict(cal.T_device_base),
        "tool_offset": _pose_dict(cal.T_tool),
        "joints": {
            name: _pose_dict(D) for name, D in zip(cal.joint_names, cal.joint_corrections, strict=True)
        },
        "fixed": list(cal.fixed),
        "statistics": _plain(cal.report),
    }
    text = "# modman calibration: the identified geometry of one assembly (modman calibrate)\n"
    text += yaml.safe_dump(doc, sort_keys=False, default_flow_style=None, width=120)
    try:
        Path(path).write_text(text, encoding="utf-8")
    except OSError as exc:
        raise CalibrationError(f"cannot write {str(path)!r}: {exc.strerror or exc}") from None


def _plain(x: Any) -> Any:
    if isinstance(x, Mapping):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    return x


def load_calibration(path: str | os.PathLike[str]) -> Calibration:
    """Read a ``modman-calibration/1`` file.

    Raises:
        CalibrationError: Unreadable, not YAML, a missing or unknown key, a bad pose (names the
            file and the key).
    """
    from modman.catalog.loader import read_yaml
    from modman.errors import CatalogError

    name = Path(path).name
    text = read_text(path, "calibration file", error=CalibrationError)
    try:
        data = read_yaml(text, name)
    except CatalogError as exc:
        raise CalibrationError(str(exc)) from None
    f = convert(data, _File, name, error=CalibrationError)

    def pose(entry: object, where: str) -> Array:
        return pose_from_mapping(entry, f"{name}, {where}", error=CalibrationError, require_orientation=True)[
            0
        ]

    names = tuple(f.joints)
    D = np.array([pose(f.joints[j], f"joint {j!r}") for j in names]).reshape(-1, 4, 4)
    tool = pose(f.tool_offset, "'tool_offset'")
    return Calibration(
        codes=f.codes,
        joint_names=names,
        joint_corrections=D,
        T_device_base=pose(f.base, "'base'"),
        T_tool=tool,
        tool=f.tool,
        fixed=tuple(f.fixed),
        report=f.statistics,
    )
