"""Targets, masks and options: validation with one-line errors naming what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics
from modman.errors import ConfigurationError, ModmanError, UnknownNameError
from modman.ik import SolverOptions, TaskMask, build_task, solve
from tests.ik.test_solve import DUAL

MODEL = build_model(PAPER_6DOF)
TREE = build_model(DUAL)


def test_masks() -> None:
    assert TaskMask.parse("position+axis") == TaskMask.approach() == TaskMask("axis")
    assert TaskMask.parse("full").rows == 6 and TaskMask.position().rows == 3 and TaskMask("axis").rows == 5
    F = TaskMask.approach((0.0, 0.6, 0.8)).frame()
    np.testing.assert_allclose(F @ F.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(F) == pytest.approx(1.0)
    np.testing.assert_allclose(F[0], [0.0, 0.6, 0.8])
    with pytest.raises(UnknownNameError, match="unknown task mask 'orientation', one of: pose"):
        TaskMask.parse("orientation")
    with pytest.raises(ConfigurationError, match="unit vector"):
        TaskMask.approach((0.0, 0.0, 2.0))
    with pytest.raises(ConfigurationError, match="3 finite numbers"):
        TaskMask.approach((0.0, 1.0))


def test_targets_are_packed_per_end_effector() -> None:
    T = np.tile(np.eye(4), (5, 1, 1))
    task = build_task(TREE, {"ee1": T, "ee0": np.eye(4)}, mask={"ee1": "position"})
    assert task.ee.tolist() == [1, 0] and task.ee_names == ("ee1", "ee0") and task.lead == (5,)
    assert task.T_world_target.shape == (5, 2, 4, 4) and task.rows == 9
    assert task.kinds.tolist() == [1, 0]
    assert build_task(MODEL, np.eye(4)).lead == ()


@pytest.mark.parametrize(
    ("call", "message"),
    [
        (
            lambda: solve(MODEL, np.eye(3)),
            r"target of ee0: expected shape \(4, 4\) or \(B, 4, 4\), got \(3, 3\)",
        ),
        (lambda: solve(MODEL, np.diag([1.0, 2.0, 1.0, 1.0])), "the pose is not a rigid transform"),
        (lambda: solve(MODEL, np.diag([1.0, 1.0, -1.0, 1.0])), "rotation is not orthonormal"),
        (lambda: solve(MODEL, np.tile(np.diag([1.0, 1.0, 1.0, 2.0]), (3, 1, 1))), "pose 0 is not a rigid"),
        (lambda: solve(MODEL, np.full((4, 4), np.nan)), "finite"),
        (lambda: solve(MODEL, "pose"), "numeric 4x4"),
        (lambda: solve(MODEL, np.eye(4), ee="ee3"), "unknown end effector 'ee3', one of: ee0"),
        (lambda: solve(TREE, np.eye(4)), "the model has 2 end effectors"),
        (lambda: solve(TREE, {"ee0": np.eye(4)}, ee="ee0"), "either a mapping"),
        (lambda: solve(TREE, [np.eye(4)], ee=["ee0", "ee1"]), "ee names 2 end effectors"),
        (lambda: solve(TREE, [np.eye(4), np.eye(4)], ee=["ee0", 0]), "targeted twice"),
        (
            lambda: solve(TREE, {"ee0": np.tile(np.eye(4), (2, 1, 1)), "ee1": np.tile(np.eye(4), (3, 1, 1))}),
            "different batch shapes",
        ),
        (
            lambda: solve(TREE, {"ee0": np.eye(4)}, mask={"ee1": "position"}),
            "mask given for ee1, which has no target",
        ),
        (lambda: solve(MODEL, np.eye(4), q0=np.zeros(5)), "expected 6 joint values"),
        (lambda: solve(MODEL, np.tile(np.eye(4), (3, 1, 1)), q0=np.zeros((2, 6))), "q0 must have shape"),
        (lambda: solve(MODEL, np.eye(4), rest=np.zeros((2, 6))), "rest must have shape"),
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(method="lm")),
            "unknown IK method 'lm', one of: dls, nr",
        ),  # type: ignore[arg-type]
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(tol_position=0.0)),
            "tol_position must be a positive number",
        ),
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(restarts=-1)),
            r"restarts must be an integer in \[0, 10000\]",
        ),
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(restarts=10**9)),
            r"restarts must be an integer in \[0, 10000\]",
        ),
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(max_iterations=10**6)),
            r"max_iterations must be an integer in \[1, 10000\]",
        ),
        (
            lambda: solve(MODEL, np.eye(4), options=SolverOptions(max_iterations=2.5)),
            "max_iterations must be an integer",
        ),  # type: ignore[arg-type]
        (lambda: solve(MODEL, np.eye(4), options=SolverOptions(seed=-3)), "seed must be an integer in"),
        (lambda: solve(MODEL, np.eye(4), options={"method": "nr"}), "options must be a SolverOptions"),  # type: ignore[arg-type]
        (lambda: SolverOptions(stall_ratio=2.0), r"stall_ratio must be a number in \(0, 1\]"),
        (lambda: solve(MODEL, np.eye(4, dtype=complex)), "poses must be real, got complex values"),
        (lambda: solve(MODEL, (np.eye(4) + 0j).tolist()), "poses must be real"),
        (
            lambda: solve(MODEL, np.eye(4), rest=[100.0] * 6),
            r"rest of joint m1_j\w* is 100, outside its limits",
        ),
        (lambda: solve(TREE, [np.eye(4)] * 2, ee=np.array([["ee0", "ee1"]])), "1-D sequence"),
        (lambda: solve(TREE, [np.eye(4)] * 2, ee=[np.array(["ee0", "ee1"]), "ee1"]), "unknown end effector"),
        (lambda: solve("abc", np.eye(4)), "module code is five digits"),  # type: ignore[arg-type]
        (lambda: solve(5, np.eye(4)), "expected a Model, an Assembly or connection codes"),  # type: ignore[arg-type]
        (lambda: TaskMask(["pose"]), r"unknown task mask kind \['pose'\]"),  # type: ignore[arg-type]
    ],
)
def test_bad_input_raises_one_line_modman_errors(call, message: str) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ModmanError, match=message) as info:
        call()
    assert "\n" not in str(info.value)


def test_complex_targets_are_refused_without_a_warning() -> None:
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("error")  # numpy's ComplexWarning would be an error here
        with pytest.raises(ConfigurationError, match="poses must be real"):
            build_task(MODEL, np.eye(4) + 0j)
        with pytest.raises(ConfigurationError, match="poses must be real"):
            build_task(MODEL, np.tile(np.eye(4), (3, 1, 1)).astype(np.complex64))


def test_options_follow_the_one_number_rule() -> None:
    """numpy numbers are numbers (stored as float and int); bools and text are not."""
    opts = SolverOptions(tol_position=np.float32(1e-5), max_iterations=np.int64(20), damping=np.float64(1e-8))
    assert type(opts.tol_position) is float and opts.tol_position == pytest.approx(1e-5)
    assert type(opts.max_iterations) is int and opts.max_iterations == 20
    assert opts == SolverOptions(tol_position=float(np.float32(1e-5)), max_iterations=20, damping=1e-8)
    for name, bad in (
        ("tol_position", True),
        ("seed", False),
        ("max_iterations", 30.0),
        ("damping", "1e-9"),
        ("nullspace_gain", -0.1),
        ("stall_ratio", 0.0),
        ("max_step", float("nan")),
        ("restarts", np.float32(3)),
    ):
        with pytest.raises(ConfigurationError, match=name) as info:
            SolverOptions(**{name: bad})
        assert "\n" not in str(info.value)
    with pytest.raises(UnknownNameError, match="unknown IK start 'best', one of: nearest, random"):
        SolverOptions(start="best")  # type: ignore[arg-type]
    with pytest.raises(TypeError):
        SolverOptions("nr")  # type: ignore[misc]  # keyword-only
    T = forward_kinematics(MODEL, MODEL.zero())[0]
    assert bool(solve(MODEL, T, options=opts).success)


def test_end_effectors_as_a_numpy_array() -> None:
    T = forward_kinematics(TREE, TREE.zero())  # (2, 4, 4): ee0, ee1
    by_list = solve(TREE, [T[0], T[1]], ee=["ee1", "ee0"])
    for ee in (np.array(["ee1", "ee0"]), np.array([1, 0])):
        res = solve(TREE, [T[0], T[1]], ee=ee)
        assert res.ee == ("ee1", "ee0") and np.array_equal(res.q, by_list.q)
    assert solve(TREE, T[1], ee=np.array("ee1")).ee == ("ee1",)  # 0-d: one end effector
    assert solve(TREE, T[1], ee=np.int64(1)).ee == ("ee1",)


def test_rest_at_the_limits_is_accepted_and_codes_are_a_model() -> None:
    model = build_model(PAPER_7DOF)
    T = forward_kinematics(model, model.zero())[0]
    assert bool(solve(model, T, rest=model.upper).success)
    with pytest.raises(ConfigurationError, match="outside its limits"):
        solve(model, T, rest=model.upper + 0.5)
    with pytest.raises(ConfigurationError, match="outside its limits"):
        solve(model, T, rest=[100.0] * 7)
    by_codes = solve(PAPER_7DOF, T)
    assert bool(by_codes.success) and np.array_equal(by_codes.q, solve(model, T).q)


def test_empty_batch_and_zero_dof() -> None:
    res = solve(MODEL, np.zeros((0, 4, 4)))
    assert res.q.shape == (0, 6) and res.success.shape == (0,)
    base_only = build_model("00010")
    assert base_only.dof == 0
    T0 = forward_kinematics(base_only, np.zeros(0))[0]
    assert bool(solve(base_only, T0).success)
    T_far = T0.copy()
    T_far[:3, 3] += [1.0, 0.0, 0.0]
    far = solve(base_only, T_far)
    assert not far.success and far.position_error == pytest.approx(1.0)
