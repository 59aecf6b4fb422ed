"""The declarative file-schema pattern (modman.fileschema) on a toy format, as other readers use it."""

from __future__ import annotations

from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from modman.errors import ConfigurationError
from modman.fileschema import Finite, Index, Name, NonEmpty, Positive, Schema, Vec3, convert


class Goal(Schema, frozen=True):
    label: ClassVar[tuple[str, ...]] = ("goal {name!r}", "goal {index}")
    name: Name
    xyz: Vec3
    tol: Positive = 1e-3
    mode: Literal["pose", "position"] = "pose"

    def __post_init__(self) -> None:
        if self.mode == "position" and self.tol > 1:
            raise ValueError("'tol' of a position goal must be at most 1 m")


class Task(Schema, frozen=True):
    goals: NonEmpty[list[Goal]]
    schema: Literal["toy/1"] = "toy/1"
    seed: Index = 0
    scale: Finite = 1.0


def task(**over: Any) -> dict[str, Any]:
    return {"goals": [{"name": "pick", "xyz": [0, 0, 1]}, {"name": "place", "xyz": [1, 0, 0]}], **over}


def read(data: Any) -> Task:
    return convert(data, Task, "t.yaml", error=ConfigurationError)


def test_good_file_converts_with_defaults() -> None:
    t = read(task(seed=np.int64(3)))
    assert t.seed == 3 and t.goals[1].xyz == (1.0, 0.0, 0.0) and t.goals[0].tol == 1e-3


@pytest.mark.parametrize(
    ("data", "message"),
    [
        (task(goals=[]), r"t.yaml: 'goals' must be a non-empty list, got \[\]"),
        (task(seed=-1), r"t.yaml: 'seed' must be a non-negative integer, got -1"),
        (task(seed=2.0), r"t.yaml: 'seed' must be a non-negative integer, got 2.0"),
        (task(scale=float("inf")), r"t.yaml: 'scale' must be a finite number, got inf"),
        (task(extra=1), r"t.yaml: unknown key 'extra', one of: goals, schema, seed, scale"),
        (task(schema="toy/2"), r"t.yaml: 'schema' 'toy/2' is not one of: toy/1"),
        ({}, r"t.yaml: missing key 'goals'"),
        ([], r"t.yaml: must be a mapping with keys goals, schema, seed, scale, got \[\]"),
        (
            task(goals=[{"name": "pick", "xyz": [0, 0]}]),
            r"t.yaml, goal 'pick': 'xyz' must be a list of 3 numbers",
        ),
        (
            task(goals=[{"name": "pick", "xyz": [0, 0, "1"]}]),
            r"t.yaml, goal 'pick': 'xyz' must be a finite number, got '1'",
        ),
        (
            task(goals=[{"name": "a b", "xyz": [0, 0, 0]}]),
            r"t.yaml, goal 'a b': 'name' must be a non-empty name",
        ),
        (task(goals=[{"xyz": [0, 0, 0]}]), r"t.yaml, goal 0: missing key 'name'"),
        (task(goals=[{"name": 3, "xyz": [0, 0, 0]}]), r"t.yaml, goal 0: 'name' must be a non-empty name"),
        (
            task(goals=[{"name": "g", "xyz": [0, 0, 0], "tol": 0}]),
            r"t.yaml, goal 'g': 'tol' must be a positive number, got 0",
        ),
        (
            task(goals=[{"name": "g", "xyz": [0, 0, 0], "mode": "position", "tol": 2}]),
            r"t.yaml, goal 'g': 'tol' of a position goal must be at most 1 m",
        ),
        (
            task(goals=[{"name": "g", "xyz": [0, 0, 0], "mode": "x"}]),
            r"t.yaml, goal 'g': 'mode' 'x' is not one of: pose, position",
        ),
    ],
)
def test_errors_are_one_line_naming_file_place_and_key(data: Any, message: str) -> None:
    with pytest.raises(ConfigurationError, match="^" + message) as info:
        read(data)
    assert "\n" not in str(info.value)


@given(
    st.recursive(
        st.none() | st.booleans() | st.integers() | st.floats() | st.text(max_size=4),
        lambda c: st.lists(c, max_size=3) | st.dictionaries(st.text(max_size=5), c, max_size=3),
        max_leaves=12,
    )
)
def test_any_input_converts_or_raises_one_line_errors(data: Any) -> None:
    try:
        read(data)
    except ConfigurationError as exc:
        assert str(exc).startswith("t.yaml") and "\n" not in str(exc)


def test_read_text_refuses_devices_fifos_directories_and_huge_files(tmp_path: Path) -> None:
    import os

    from modman.errors import CatalogError
    from modman.fileschema import MAX_FILE_BYTES, read_text

    fifo = tmp_path / "fifo.yaml"
    os.mkfifo(fifo)  # opening it would block until a writer came: it must not be opened
    for path, message in [
        ("/dev/zero", "not a regular file"),
        (fifo, "not a regular file"),
        (tmp_path, "not a regular file"),
        (tmp_path / "none.yaml", "does not exist"),
    ]:
        with pytest.raises(CatalogError, match=f"^catalog .*{message}|^cannot read catalog .*{message}"):
            read_text(path, "catalog", error=CatalogError)
    big = tmp_path / "big.yaml"
    with open(big, "wb") as f:
        f.truncate(MAX_FILE_BYTES + 1)  # sparse: costs no disk
    with pytest.raises(CatalogError, match=f"more than the {MAX_FILE_BYTES:,} read"):
        read_text(big, "catalog", error=CatalogError)
    bad = tmp_path / "bad.yaml"
    bad.write_bytes(b"modules: \xff")
    with pytest.raises(CatalogError, match=r"not UTF-8 text \(byte 9\)"):
        read_text(bad, "catalog", error=CatalogError)
    good = tmp_path / "good.yaml"
    good.write_text("schema: x\n")
    assert read_text(good, "catalog", error=CatalogError) == "schema: x\n"
