"""The task file: a valid file loads, and every kind of bad input names what and where."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest

from modman.design import TaskError, load_task, task_from_dict

EXAMPLES = Path(__file__).parent.parent.parent / "examples"


def task_data(**changes: Any) -> dict[str, Any]:
    data: dict[str, Any] = {
        "schema": "modman-design-task/1",
        "name": "t",
        "inventory": {"000": 1, "211": 1, "231": 1, "001": 1},
        "goals": [
            {"name": "a", "xyz": [0.3, 0.0, 0.5], "quat_wxyz": [0.0, 1.0, 0.0, 0.0]},
            {"name": "b", "xyz": [0.2, 0.2, 0.4]},
        ],
    }
    data.update(changes)
    return data


def test_a_valid_task_loads_with_defaults() -> None:
    task = task_from_dict(task_data(payload_kg=0.5, base={"xyz": [0, 0, 0.7], "rpy": [0, 0, 0]}))
    assert task.goals[0].rotation is not None and task.goals[1].position_only
    # quat (0, 1, 0, 0) is a half turn about x: the tool z axis points down
    np.testing.assert_allclose(task.goals[0].rotation[:, 2], [0, 0, -1], atol=1e-15)
    assert task.goals[0].tol_position == 1e-3 and task.goals[0].tol_orientation == 1e-2
    np.testing.assert_allclose(task.T_world_base[:3, 3], [0, 0, 0.7])
    assert dict(task.inventory) == {"000": 1, "211": 1, "231": 1, "001": 1}
    assert task.payload_kg == 0.5 and task.search.max_modules == 7 and not task.position_only
    assert task.with_search(max_modules=4).search.max_modules == 4


def test_poses_follow_the_one_quaternion_rule() -> None:
    """Task files read poses like every other file (modman.validate): w first, unit length within
    1e-3, normalised; a base may give only a rotation."""
    # a quarter turn about z, its length off by 5e-4: inside the rule, so accepted and normalised
    h = np.sqrt(0.5) * 1.0005
    goals = [{"xyz": [0.1, 0.2, 0.3], "quat_wxyz": [h, 0.0, 0.0, h]}]
    task = task_from_dict(task_data(goals=goals, base={"rpy": [0.0, 0.0, np.pi]}))
    R = task.goals[0].rotation
    assert R is not None
    np.testing.assert_allclose(R, [[0, -1, 0], [1, 0, 0], [0, 0, 1]], atol=1e-12)  # Rz(90 deg)
    np.testing.assert_allclose(task.goals[0].position, [0.1, 0.2, 0.3])
    np.testing.assert_allclose(task.T_world_base[:3, :3], np.diag([-1.0, -1.0, 1.0]), atol=1e-12)
    np.testing.assert_allclose(task.T_world_base[:3, 3], [0, 0, 0])
    # outside it: refused, naming the goal and the key
    with pytest.raises(
        TaskError, match=r"goals\[0\] \('goal0'\), 'quat_wxyz': .*within 0.001, has length 1.002"
    ):
        task_from_dict(task_data(goals=[{"xyz": [0, 0, 1], "quat_wxyz": [1.002, 0, 0, 0]}]))


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"inventory": {"000": 1, "999": 1, "001": 1}}, "unknown module ID '999'"),
        ({"inventory": {"000": 1, 2: 1, "001": 1}}, "must be a quoted three-digit string"),
        ({"inventory": {"000": 1, "211": 0, "001": 1}}, "'count of 211' must be positive, got 0"),
        ({"inventory": {"000": 1, "211": -2, "001": 1}}, "must be positive, got -2"),
        ({"inventory": {"000": 1, "211": 1.5, "001": 1}}, "must be an integer"),
        ({"inventory": {"211": 1, "001": 1}}, "holds no base module"),
        ({"inventory": {"000": 1, "211": 1}}, "holds no end effector module"),
        (
            {"goals": [{"xyz": [0, 0, 1], "quat_wxyz": [1, 1, 0, 0]}]},
            "goals[0] ('goal0'), 'quat_wxyz': the quaternion (qw, qx, qy, qz) must be unit length",
        ),
        ({"goals": [{"xyz": [0, 0, 1], "rpy": [0, 0, 0], "tol_position": 0}]}, "impossible tolerance"),
        ({"goals": [{"xyz": [0, 0, 1], "rpy": [0, 0, 0], "tol_position": -1e-3}]}, "impossible tolerance"),
        ({"goals": [{"xyz": [0, 0, 1], "rpy": [0, 0, 0], "tol_orientation": 1e-12}]}, "impossible tolerance"),
        ({"goals": [{"xyz": [0, 0, 1], "rpy": [0, 0, 0], "tol_orientation": 4.0}]}, "at most 3.14159 rad"),
        ({"goals": [{"xyz": [0, 0, 1], "tol_orientation": 0.1}]}, "position-only goal"),
        ({"goals": [{"xyz": [0, 0]}]}, "'xyz' must have shape (3,), got (2,)"),
        ({"goals": [{"xyz": [0, 0, "x"]}]}, "'xyz' must be real numbers"),
        ({"goals": []}, "'goals' must be a non-empty list"),
        ({"goals": [{"xyz": [0, 0, 1], "frame": 1}]}, "unknown key 'frame'"),
        ({"keep_out": [{"min": [0, 0, 0], "max": [1, -1, 1]}]}, "'min' must be below 'max'"),
        ({"payload_kg": -1}, "'payload_kg' must be >= 0"),
        ({"search": {"max_modules": 0}}, "'max_modules' must be >= 2"),
        ({"search": {"method": "annealing"}}, "unknown method 'annealing'"),
        ({"schema": "other/1"}, "unsupported 'schema'"),
        ({"colour": "red"}, "unknown key 'colour'"),
        # the bounds of modman.ik, named in the task file's terms at load time
        ({"ik": {"restarts": 10**9}}, "ik: 'restarts' must be at most 10000, got 1000000000"),
        ({"ik": {"max_iterations": 10_001}}, "ik: 'max_iterations' must be at most 10000, got 10001"),
        ({"ik": {"restarts": 10**5000}}, "'restarts' must be at most 10000, got an integer of"),
    ],
)
def test_bad_tasks_name_what_and_where(changes: dict[str, Any], message: str) -> None:
    with pytest.raises(TaskError) as info:
        task_from_dict(task_data(**changes), source="t.yaml")
    assert message in str(info.value)
    assert str(info.value).startswith("t.yaml") and "\n" not in str(info.value)


def test_files(tmp_path: Path) -> None:
    with pytest.raises(TaskError, match="does not exist"):
        load_task(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("inventory: [1, 2\n")
    with pytest.raises(TaskError, match=r"bad\.yaml: not valid YAML"):
        load_task(bad)
    for path in sorted(EXAMPLES.glob("*_design_*.yaml")):
        assert load_task(path).goals
    for not_a_path in (5, None, ["t.yaml"]):
        with pytest.raises(TaskError, match="load_task needs the path of a task file"):
            load_task(not_a_path)  # type: ignore[arg-type]


def test_ik_options_at_their_bounds_load() -> None:
    task = task_from_dict(task_data(ik={"restarts": 10_000, "max_iterations": 10_000}))
    assert task.ik.restarts == 10_000 and task.ik.max_iterations == 10_000
