"""Compile and cache every numba kernel ahead of use: ``modman compile`` or ``python -m modman.precompile``.

numba compiles a kernel the first time it is called with new argument types and caches the
machine code on disk (``cache=True``: in ``__pycache__`` beside the sources, or under
``NUMBA_CACHE_DIR``). Without this step the first ``modman ik`` after an installation spends tens
of seconds compiling. ``make``'s set-up runs it once (``make demo`` and ``make test`` start with
it), printing one line per step, so no command later pays for compilation.

Each step runs real work through the same entry points the commands use (most steps are the
commands themselves, run in this process with their output discarded), so the kernels are
compiled for exactly the argument types the commands pass. A step that fails is reported and the
others still run. At the end every kernel of the loaded modman modules that no step compiled is
named, so a new kernel without a step does not go unnoticed.

numba checks a cached kernel against its own source file only: a kernel that calls a kernel of
another file (the IK calls the kinematics' ``one_config``) is not recompiled when that file
changes. ``modman compile --fresh`` deletes modman's cached kernels first, for a clean build;
``make`` does that whenever a file with kernels is newer than its last build.
"""

from __future__ import annotations

import hashlib
import json
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

__all__ = ["STEPS", "Step", "clear_cache", "main", "run", "uncompiled_kernels"]

_DESIGN_TASK = """\
schema: modman-design-task/1
name: precompile
base: {xyz: [0.0, 0.0, 0.0], rpy: [0.0, 0.0, 0.0]}
payload_kg: 0.5
inventory: {"000": 1, "211": 1, "221": 1, "111": 1, "004": 1}
goals:
  - {name: a, xyz: [0.45, 0.20, 0.25], axis: [0.0, 0.0, -1.0], tol_position: 0.002, tol_orientation: 0.02}
keep_out:
  - {name: table, min: [0.2, -0.7, -0.8], max: [0.9, 0.7, 0.1]}
search: {max_modules: 5, method: genetic, seed: 0, population: 8, generations: 2}
ik: {restarts: 2, max_iterations: 30}
"""


@dataclass(frozen=True)
class Step:
    """One part of the work: a name for the progress line and what to run in a scratch directory."""

    name: str
    work: Callable[[Path], None]


def _command(*argv: str) -> Callable[[Path], None]:
    """A step that runs ``modman ARGV`` in this process.

    In the arguments, ``{dir}`` is the scratch directory and ``{6dof}``/``{7dof}`` the paper's
    6- and 7-DOF codes.
    """

    def work(tmp: Path) -> None:
        from click.testing import CliRunner

        from modman import PAPER_6DOF, PAPER_7DOF
        from modman.cli import cli

        names = {"{dir}": str(tmp), "{6dof}": PAPER_6DOF, "{7dof}": PAPER_7DOF}
        args = [names.get(a, a).replace("{dir}", str(tmp)) for a in argv]
        result = CliRunner().invoke(cli, args, catch_exceptions=True)
        # exit status 1 is an answer (a target not reached, a rating exceeded); 2 is bad input
        if result.exception is not None and not isinstance(result.exception, SystemExit):
            raise result.exception
        if result.exit_code not in (0, 1):
            tail = " ".join(result.output.split())[-300:]
            raise RuntimeError(f"modman {' '.join(argv)} exited with status {result.exit_code}: {tail}")

    return work


def _kinematics(tmp: Path) -> None:
    from modman import PAPER_6DOF, PAPER_7DOF, build_model
    from modman.kinematics import fk_and_jacobian, forward_kinematics, link_poses

    for codes in (PAPER_6DOF, PAPER_7DOF):
        model = build_model(codes)
        rng = np.random.default_rng(0)
        for shape in ((), (1,), (8192,)):  # one configuration, a small batch, a threaded batch
            q = rng.uniform(model.lower, model.upper, size=(*shape, model.dof))
            forward_kinematics(model, q)
            for frame in ("space", "body"):
                fk_and_jacobian(model, q, frame=frame)
            link_poses(model, q)


def _pid(tmp: Path) -> None:
    """One period of the standalone PID (the fused loops of the later steps do not call it)."""
    from modman import PAPER_6DOF, build_model
    from modman.control import JointPID, PIDGains

    model = build_model(PAPER_6DOF)
    JointPID(PIDGains.for_model(model)).step(np.zeros(model.dof), np.zeros(model.dof))


def _inputs(tmp: Path) -> None:
    """The files of the later steps: reachable IK targets (FK of random configurations), a
    Cartesian line, a small design task."""
    from modman import PAPER_7DOF, build_model
    from modman.kinematics import forward_kinematics

    model = build_model(PAPER_7DOF)
    q = np.random.default_rng(1).uniform(model.lower, model.upper, size=(64, model.dof))
    np.save(tmp / "targets.npy", forward_kinematics(model, q)[:, 0])
    (tmp / "line.json").write_text('{"relative": true, "waypoints": [{"xyz": [0.0, 0.0, -0.05]}]}')
    (tmp / "task.yaml").write_text(_DESIGN_TASK)


def _obstacles(tmp: Path) -> None:
    """``modman plan path`` around a scene with every obstacle kind, and the other queries."""
    from modman import PAPER_6DOF, build_model
    from modman.planning.scene_collision import SceneCollision
    from modman.scene import Mesh, parse_scene

    doc = {"schema": "modman-scene/1", "obstacles": [
        {"name": "table", "type": "box", "min": [0.3, -0.6, -0.05], "max": [0.9, 0.6, 0.1]},
        {"name": "post", "type": "capsule", "from": [0, 0.5, 0], "to": [0, 0.5, 0.9], "radius": 0.04},
        {"name": "ball", "type": "sphere", "center": [0.0, -0.5, 1.0], "radius": 0.08}]}  # fmt: skip
    scene = parse_scene(doc, source="precompile")
    tri = Mesh("plate", "-", np.array([[1.0, 0, 0], [1.0, 1, 0], [1.0, 0, 1]]), np.array([[0, 1, 2]]))
    checker = SceneCollision.for_model(build_model(PAPER_6DOF), type(scene)((*scene.obstacles, tri)))
    q = np.zeros((2, 6))
    checker.distances(q), checker.min_distance(q), checker.in_collision(q), checker.motion_free(q, q + 0.1)
    # the single-pair distances that the checkers' kernels inline, as the library exports them
    from modman.planning._gjk import BOX, CAPSULE, shape_distance, shape_distance3

    a, b = np.zeros(3), np.ones(3)
    shape_distance(a, b, 0.1, CAPSULE, a + 2.0, b + 2.0, 0.1, CAPSULE)
    shape_distance3(a, a, a, 0.1, CAPSULE, a + 1.0, b + 1.0, a, 0.0, BOX)
    (tmp / "scene.json").write_text(json.dumps(doc))


def _design_feasible(tmp: Path) -> None:
    """The design kernels that only a feasible candidate reaches (manipulability, loads,
    keep-out, the Pareto fronts), in this process: an arm evaluated at goals it reaches."""
    from modman import build_model, forward_kinematics
    from modman.design import Candidate, rank, task_from_dict
    from modman.design.evaluate import evaluate_many
    from modman.protocol import parse_chains

    arm = "00010-21111-23111-00101"
    T = forward_kinematics(build_model(arm), np.array([[0.3, 0.5, -0.4, 0.6], [-1.0, 0.2, 0.9, -0.3]]))[:, 0]
    goals = [{"xyz": T[0, :3, 3].tolist(), "axis": T[0, :3, 2].tolist()}, {"xyz": T[1, :3, 3].tolist()}]
    keep_out = [{"name": "floor", "min": [-2, -2, -1], "max": [2, 2, 0.0]}]
    inv = {"000": 1, "211": 1, "231": 1, "001": 1}
    task = task_from_dict({"inventory": inv, "goals": goals, "keep_out": keep_out, "ik": {"restarts": 4}})
    genes = tuple((c.module_id, c.branch, c.offset) for c in parse_chains(arm)[0])
    if not rank(evaluate_many([Candidate(genes)], task)):  # infeasible: the later kernels never ran
        raise RuntimeError(f"{arm} is not feasible at its own goals")


_PATH = ("--from", "-1.2,0.9,0,0,0,0", "--to", "1.2,0.9,0,0,0,0", "--json")
_Q6 = "0.5,0.2,0.3,0.1,0.2,0.3"
_Q7 = "0.67,0.34,0.44,1.66,-0.41,-0.30,-1.27"
STEPS: tuple[Step, ...] = (
    Step("kinematics", _kinematics),
    Step("PID", _pid),
    Step("input files", _inputs),
    Step("IK, one target", _command("ik", "{6dof}", "--target", "0.4,0.1,0.5,0,1,0,0", "--json")),
    Step("IK, a batch", _command("ik", "{7dof}", "--targets", "{dir}/targets.npy", "--json")),
    Step("workspace", _command("workspace", "{6dof}", "--samples", "20000", "--json")),
    Step("joint move", _command("plan", "joint", "{6dof}", "--to", _Q6, "--json")),
    Step(
        "Cartesian line",
        _command("plan", "cartesian", "{7dof}", "--waypoints", "{dir}/line.json", "--from", _Q7, "--json"),
    ),
    Step("obstacle checks", _obstacles),
    Step("path around obstacles", _command("plan", "path", "{6dof}", *_PATH, "--scene", "{dir}/scene.json")),
    Step("statics", _command("loads", "{6dof}", "--json")),
    Step("simulation", _command("simulate", "{6dof}", "--duration", "0.2", "--json")),
    Step("repeatability", _command("repeatability", "--trials", "2", "--json")),
    Step(
        "bus and demo",
        _command(
            "demo",
            "--duration",
            "1",
            "--quick",
            "--no-viewer",
            "--port",
            "0",
            "--stream-port",
            "0",
            "--no-realtime",
        ),
    ),
    Step("design search", _command("design", "{dir}/task.yaml", "--workers", "1", "--json")),
    Step("design, a feasible candidate", _design_feasible),
    Step(
        "design enumeration",
        _command("design", "{dir}/task.yaml", "--workers", "1", "--method", "exhaustive", "--max-modules=3"),
    ),
)


def uncompiled_kernels() -> list[str]:
    """Kernels (numba dispatchers) of the loaded modman modules neither compiled nor cached.

    A kernel loaded from the cache as part of its caller shows no signatures of its own, so the
    cache's index file counts too. Kernels always inlined into their callers are left out.
    """
    from numba.core.registry import CPUDispatcher

    missing = set()
    for name, module in list(sys.modules.items()):
        if not name.startswith("modman.") or module is None:
            continue
        for attr, value in vars(module).items():
            if (
                not isinstance(value, CPUDispatcher)
                or value.py_func.__module__ != name
                or value.signatures
                or value.targetoptions.get("inline", "never") == "always"
            ):
                continue
            stem = Path(value.py_func.__code__.co_filename).stem
            index = f"{stem}.{value.py_func.__qualname__}-*.nbi"
            cache = value.stats.cache_path
            if cache is None or not any(Path(cache).glob(index)):
                missing.add(f"{name}.{attr}")
    return sorted(missing)


def clear_cache() -> int:
    """Delete modman's cached kernels (numba's ``.nbi``/``.nbc`` files); returns how many."""
    import modman

    root = Path(modman.__file__).parent
    folders = [d for d in (root, *root.rglob("*")) if d.is_dir() and d.name != "__pycache__"]
    places = [d / "__pycache__" for d in folders]
    if os.environ.get("NUMBA_CACHE_DIR"):
        # numba's rule for NUMBA_CACHE_DIR: one folder per source folder, named after it and the
        # SHA-1 of its absolute path
        cache = Path(os.environ["NUMBA_CACHE_DIR"])
        for d in folders:
            digest = hashlib.sha1(str(d.resolve()).encode()).hexdigest()
            places.append(cache / f"{d.name}_{digest}")
    removed = 0
    for place in places:
        for pattern in ("*.nbi", "*.nbc"):
            for path in place.glob(pattern):
                path.unlink(missing_ok=True)
                removed += 1
    return removed


def run(*, echo: Callable[[str], Any] = print) -> list[str]:
    """Run every step, one progress line each; returns the names of the steps that failed."""
    start = time.perf_counter()
    echo(
        f"modman: compiling the numba kernels ahead of use, {len(STEPS)} steps"
        " (once per installation; later runs load them from the cache)"
    )
    failed = []
    with tempfile.TemporaryDirectory() as tmp:
        for k, step in enumerate(STEPS, 1):
            t0 = time.perf_counter()
            try:
                step.work(Path(tmp))
                verdict = "done"
            except Exception as exc:  # report, carry on: the other kernels still get compiled
                failed.append(step.name)
                verdict = f"FAILED ({type(exc).__name__}: {' '.join(str(exc).split())[:200]})"
            echo(f"  [{k}/{len(STEPS)}] {step.name}: {verdict}, {time.perf_counter() - t0:.1f} s")
    missing = uncompiled_kernels()
    if missing:
        echo(f"modman: no step compiled {len(missing)} kernels: {', '.join(missing)}")
    echo(f"modman: kernels compiled and cached in {time.perf_counter() - start:.0f} s")
    return failed


def main(argv: list[str] | None = None) -> None:
    """Entry point of ``python -m modman.precompile [--fresh]``: exit status 1 when a step failed."""
    args = sys.argv[1:] if argv is None else argv
    if args not in ([], ["--fresh"]):
        print("usage: python -m modman.precompile [--fresh]", file=sys.stderr)
        sys.exit(2)

    def echo(line: str) -> None:
        print(line, flush=True)

    if args:
        echo(f"modman: deleted {clear_cache()} cached kernel files")
    os.environ.setdefault("MPLBACKEND", "Agg")
    sys.exit(1 if run(echo=echo) else 0)


if __name__ == "__main__":
    main()
