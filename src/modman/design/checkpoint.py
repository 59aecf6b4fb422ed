"""Checkpoints of an exhaustive search: finished partitions appended to an SQLite file.

**Why SQLite (decision).** It is in the standard library (no new dependency), every append is
one transaction that either is in the file or is not (a search killed by SIGKILL mid-write leaves
the file as it was after the last commit: SQLite's journal rolls the torn transaction back on the
next open), and a partition is one row keyed by its name, so a resumed search asks for exactly
the partitions that are missing. Parquet (pyarrow) appends by writing whole new files and has no
transaction across them. The journal is WAL with ``synchronous=NORMAL``: a commit survives the
death of the process; only a power loss may drop the last few, which a resume then recomputes.

The rows hold the evaluations as msgpack (:mod:`msgspec`), never pickle, so opening a checkpoint
runs no code from the file. A checkpoint belongs to one search: its ``meta`` row holds the task,
the catalog's digest, the partition plan's digest and the format, and resuming with anything else
is refused.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import Any

import msgspec

from modman.design.errors import DesignError
from modman.design.evaluate import Evaluation

__all__ = ["FORMAT", "Checkpoint", "decode", "encode"]

FORMAT = "modman-design-checkpoint/1"


def _f(x: float) -> float | None:
    return None if math.isnan(x) else float(x)


def _unf(x: float | None) -> float:
    return math.nan if x is None else float(x)


def encode(evals: Iterable[Evaluation]) -> bytes:
    """The evaluations as msgpack rows (lossless: float64, infinities, NaN as nil)."""
    rows = [_row(e) for e in evals]
    return msgspec.msgpack.encode(rows)


def _row(e: Evaluation) -> tuple[Any, ...]:
    return (
        [list(g) for g in e.genes], e.multiplicity, e.feasible, e.failed, e.reason, e.mass, e.dof,
        e.modules, _f(e.min_manipulability), _f(e.torque_margin), _f(e.connector_margin),
        [list(r) for r in e.q], e.seconds,
    )  # fmt: skip


def decode(blob: bytes) -> list[Evaluation]:
    """The evaluations of :func:`encode`."""
    out = []
    for r in msgspec.msgpack.decode(blob):
        out.append(
            Evaluation(
                genes=tuple((str(m), int(s), int(d)) for m, s, d in r[0]),
                multiplicity=int(r[1]),
                feasible=bool(r[2]),
                failed=r[3],
                reason=r[4],
                mass=float(r[5]),
                dof=int(r[6]),
                modules=int(r[7]),
                min_manipulability=_unf(r[8]),
                torque_margin=_unf(r[9]),
                connector_margin=_unf(r[10]),
                q=tuple(tuple(float(x) for x in row) for row in r[11]),
                seconds={str(k): float(v) for k, v in r[12].items()},
            )
        )
    return out


class Checkpoint:
    """An open checkpoint file (see the module docstring).

    Args:
        path: The file; created when missing.
        identity: What the search is (task, catalog digest, plan digest): must match the file's.
        resume: False: the file must not exist yet (a new search never overwrites one).

    Raises:
        DesignError: The file exists and ``resume`` is False, it is not a checkpoint, or it
            belongs to another search.
    """

    def __init__(self, path: str | os.PathLike[str], identity: dict[str, Any], *, resume: bool) -> None:
        self.path = Path(path)
        if self.path.exists() and not resume:
            raise DesignError(f"{self.path}: checkpoint file exists; continue it with --resume {self.path}")
        if resume and self.path.exists() and not self.path.is_file():
            raise DesignError(f"{self.path}: not a regular file")
        want = json.dumps({"format": FORMAT, **identity}, sort_keys=True)
        try:
            self.db = sqlite3.connect(self.path, timeout=30.0, isolation_level=None)
            self.db.execute("PRAGMA journal_mode=WAL")
            self.db.execute("PRAGMA synchronous=NORMAL")
            self.db.execute("CREATE TABLE IF NOT EXISTS meta (k TEXT PRIMARY KEY, v TEXT NOT NULL)")
            self.db.execute("CREATE TABLE IF NOT EXISTS part (k TEXT PRIMARY KEY, evals BLOB NOT NULL)")
            row = self.db.execute("SELECT v FROM meta WHERE k = 'identity'").fetchone()
            if row is None:
                self.db.execute("INSERT INTO meta VALUES ('identity', ?)", (want,))
            elif row[0] != want:
                self.db.close()
                raise DesignError(
                    f"{self.path}: checkpoint of another search (task, catalog, modules or plan differ)"
                )
        except sqlite3.DatabaseError as exc:
            raise DesignError(f"{self.path}: not a modman checkpoint ({exc})") from None

    def done(self) -> dict[str, list[Evaluation]]:
        """Every finished partition's evaluations, by partition key (all in memory at once:
        :meth:`rows` reads one partition at a time)."""
        return dict(self.rows())

    def rows(self) -> Iterator[tuple[str, list[Evaluation]]]:
        """Each finished partition's key and evaluations, one partition at a time.

        Raises:
            DesignError: A row that does not decode.
        """
        try:
            for k, v in self.db.execute("SELECT k, evals FROM part ORDER BY k"):
                yield k, decode(v)
        except (sqlite3.DatabaseError, msgspec.DecodeError, ValueError, TypeError, IndexError) as exc:
            raise DesignError(f"{self.path}: damaged checkpoint row ({exc})") from None

    def add(self, results: Iterable[tuple[str, list[Evaluation]]]) -> None:
        """Append finished partitions in one transaction."""
        rows = [(k, encode(v)) for k, v in results]
        with self.db:
            self.db.execute("BEGIN IMMEDIATE")
            self.db.executemany("INSERT OR REPLACE INTO part VALUES (?, ?)", rows)

    def close(self) -> None:
        """Close the file."""
        self.db.close()
