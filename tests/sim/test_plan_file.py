"""Sampled trajectories and plan files."""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, build_model
from modman.errors import ConfigurationError
from modman.sim.plan_file import SampledTrajectory, load_plan


def test_interpolation_and_end_points() -> None:
    traj = SampledTrajectory.from_samples([1.0, 2.0, 3.0], [[0.0, 1.0], [1.0, 3.0], [3.0, 3.0]])
    assert traj.duration == 2.0 and traj.dof == 2
    q, qd, _ = traj.sample(np.array([-1.0, 0.0, 0.5, 1.5, 2.0, 9.0]))
    np.testing.assert_allclose(q[:, 0], [0.0, 0.0, 0.5, 2.0, 3.0, 3.0])
    np.testing.assert_allclose(q[:, 1], [1.0, 1.0, 2.0, 3.0, 3.0, 3.0])
    np.testing.assert_allclose(qd[[0, 5]], 0.0)  # at rest outside the samples
    # finite differences: one-sided (1, 2) at t = 0, central (1.5, 1) at t = 1; halfway between
    np.testing.assert_allclose(qd[2], [1.25, 1.5])
    q1, _, _ = traj.sample(0.25)
    np.testing.assert_allclose(q1, [0.25, 1.5])


def test_plan_files(tmp_path: Path) -> None:
    model = build_model(PAPER_6DOF)
    path = tmp_path / "p.json"
    path.write_text(json.dumps({"t": [0, 1], "q": [[0] * 6, [0.1] * 6], "qd": [[0] * 6, [0] * 6]}))
    assert load_plan(path, model).duration == 1.0
    path.write_text(json.dumps({"t": [0, 1], "q": [[0] * 5, [0.1] * 5]}))
    with pytest.raises(ConfigurationError, match="has 5 joints"):
        load_plan(path, model)
    path.write_text(json.dumps({"t": [0, 1], "q": [[0] * 6, [0.1] * 6], "joints": ["a"] * 6}))
    with pytest.raises(ConfigurationError, match="not the model's"):
        load_plan(path, model)
    path.write_text(json.dumps({"t": [1, 0], "q": [[0] * 6, [0.1] * 6]}))
    with pytest.raises(ConfigurationError, match="strictly increasing"):
        load_plan(path, model)
    path.write_text("{not json")
    with pytest.raises(ConfigurationError, match="not a readable plan"):
        load_plan(path, model)
    path.write_text(json.dumps({"q": []}))
    with pytest.raises(ConfigurationError, match="needs keys"):
        load_plan(path, model)


def test_plan_files_are_read_by_the_bounded_reader(tmp_path: Path) -> None:
    # a directory, a FIFO (opening it would wait for a writer) and a file over 16 MiB are refused
    # before anything is parsed, with the --plan file named
    model = build_model(PAPER_6DOF)
    with pytest.raises(ConfigurationError, match=r"--plan file .*not a regular file"):
        load_plan(tmp_path, model)
    fifo = tmp_path / "plan.json"
    os.mkfifo(fifo)
    with pytest.raises(ConfigurationError, match=r"--plan file .*not a regular file"):
        load_plan(fifo, model)
    big = tmp_path / "big.json"
    with open(big, "wb") as f:
        f.truncate((16 << 20) + 1)
    with pytest.raises(ConfigurationError, match=r"--plan file .*more than the 16,777,216"):
        load_plan(big, model)
    with pytest.raises(ConfigurationError, match=r"--plan file .*does not exist"):
        load_plan(tmp_path / "missing.json", model)
