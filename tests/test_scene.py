"""Scenes (``modman-scene/1``): reading, the errors, the design task's boxes, MuJoCo geoms."""

from __future__ import annotations

import json
from pathlib import Path

import mujoco
import numpy as np
import pytest
import trimesh

from modman.errors import UnknownNameError
from modman.scene import Box, Capsule, Mesh, Scene, SceneError, Sphere, parse_box, parse_scene, read_scene
from modman.sim.scene import add_scene_to_spec

CELL = """\
schema: modman-scene/1
obstacles:
  - {name: table, type: box, min: [0.3, -0.6, -0.05], max: [1.0, 0.6, 0.0]}
  - {name: ball, type: sphere, center: [0.5, 0.0, 0.4], radius: 0.05}
  - {name: post, type: capsule, from: [0.4, 0.3, 0.0], to: [0.4, 0.3, 0.6], radius: 0.03}
  - {name: fixture, type: mesh, path: parts/fixture.stl, xyz: [1.0, 0.0, 0.5],
     rpy: [0, 0, 1.5707963267948966]}
"""


@pytest.fixture()
def cell(tmp_path: Path) -> Path:
    (tmp_path / "parts").mkdir()
    trimesh.creation.box(extents=[0.1, 0.2, 0.3]).export(tmp_path / "parts" / "fixture.stl")
    path = tmp_path / "cell.yaml"
    path.write_text(CELL)
    return path


def test_read_scene_every_type(cell: Path) -> None:
    scene = read_scene(cell)
    assert scene.names == ("table", "ball", "post", "fixture")
    table, ball, post, fixture = scene.obstacles
    assert isinstance(table, Box) and table.lower.tolist() == [0.3, -0.6, -0.05]
    assert table.center.tolist() == pytest.approx([0.65, 0.0, -0.025])
    assert isinstance(ball, Sphere) and ball.radius == 0.05
    assert isinstance(post, Capsule) and post.end.tolist() == [0.4, 0.3, 0.6]
    assert isinstance(fixture, Mesh) and fixture.faces.shape == (12, 3)
    # the 0.1 x 0.2 x 0.3 box turned by 90 degrees about z and moved: extents swap in x and y
    lo, hi = fixture.vertices.min(axis=0), fixture.vertices.max(axis=0)
    assert lo == pytest.approx([0.9, -0.05, 0.35], abs=1e-6)
    assert hi == pytest.approx([1.1, 0.05, 0.65], abs=1e-6)
    assert not table.lower.flags.writeable and not fixture.vertices.flags.writeable
    assert scene.by_name("post") is post


def test_json_scene_and_the_same_result(cell: Path, tmp_path: Path) -> None:
    doc = {
        "schema": "modman-scene/1",
        "obstacles": [{"name": "b", "type": "sphere", "center": [0, 0, 1], "radius": 1}],
    }
    path = tmp_path / "s.json"
    path.write_text(json.dumps(doc))
    scene = read_scene(path)
    assert isinstance(scene.obstacles[0], Sphere) and scene.obstacles[0].center.tolist() == [0, 0, 1]


def test_by_name_lists_the_names(cell: Path) -> None:
    with pytest.raises(UnknownNameError, match="no obstacle 'shelf', one of: table, ball, post, fixture"):
        read_scene(cell).by_name("shelf")


@pytest.mark.parametrize(
    ("obstacle", "message"),
    [
        (
            {"name": "a", "type": "cone"},
            "x.yaml, obstacle 'a': 'type' 'cone' is not one of: box, sphere, capsule, mesh",
        ),
        ({"type": "box", "min": [0, 0, 0], "max": [1, 1, 1]}, "x.yaml, obstacle 0: missing key 'name'"),
        (
            {"name": "a", "type": "box", "min": [0, 0, 0], "max": [1, 1, 0]},
            "'min' must be below 'max' on every axis",
        ),
        (
            {"name": "a", "type": "box", "min": [0, 0], "max": [1, 1, 1]},
            "obstacle 'a': 'min' must be a list of 3 numbers",
        ),
        (
            {"name": "a", "type": "sphere", "center": [0, 0, 0], "radius": -1},
            "'radius' must be a positive number",
        ),
        ({"name": "a", "type": "capsule", "from": [0, 0, 0], "radius": 1}, "obstacle 'a': missing key 'to'"),
        ({"name": "a", "type": "sphere", "center": [0, 0, 0], "radius": 1, "rgb": 1}, "unknown key 'rgb'"),
        (
            {"name": "a b", "type": "sphere", "center": [0, 0, 0], "radius": 1},
            "'name' must be a non-empty name",
        ),
        ({"name": "m", "type": "mesh", "path": "none.stl"}, "obstacle 'm': mesh file"),
    ],
)
def test_bad_obstacles_name_the_file_obstacle_and_key(obstacle: dict[str, object], message: str) -> None:
    with pytest.raises(SceneError) as info:
        parse_scene({"schema": "modman-scene/1", "obstacles": [obstacle]}, source="x.yaml")
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_bad_documents(tmp_path: Path) -> None:
    with pytest.raises(SceneError, match="'schema' 'modman-scene/2' is not one of: modman-scene/1"):
        parse_scene({"schema": "modman-scene/2"}, source="x.yaml")
    twice = {"name": "a", "type": "sphere", "center": [0, 0, 0], "radius": 1}
    with pytest.raises(SceneError, match="obstacle 'a': the name is used twice"):
        parse_scene({"schema": "modman-scene/1", "obstacles": [twice, twice]}, source="x.yaml")
    with pytest.raises(SceneError, match="does not exist"):
        read_scene(tmp_path / "missing.yaml")
    with pytest.raises(SceneError, match="not a regular file"):
        read_scene(tmp_path)
    (tmp_path / "bad.yaml").write_text("schema: [")
    with pytest.raises(SceneError, match=r"bad\.yaml: not valid YAML"):
        read_scene(tmp_path / "bad.yaml")
    (tmp_path / "broken.stl").write_bytes(b"\x00" * 10)
    doc = {"schema": "modman-scene/1", "obstacles": [{"name": "m", "type": "mesh", "path": "broken.stl"}]}
    with pytest.raises(SceneError, match="obstacle 'm'"):
        parse_scene(doc, source="x.yaml", base=tmp_path)


def test_scene_dataclass_refuses_duplicates() -> None:
    a = Sphere("a", np.zeros(3), 1.0)
    with pytest.raises(SceneError, match="name 'a' is used twice"):
        Scene((a, a))


def test_parse_box_for_the_design_task() -> None:
    box = parse_box({"min": [0, 0, 0], "max": [1, 2, 3]}, where="t.yaml, keep_out[0]", default_name="box0")
    assert box.name == "box0" and box.upper.tolist() == [1, 2, 3]
    assert parse_box({"name": "t", "type": "box", "min": [0, 0, 0], "max": [1, 1, 1]}, where="w").name == "t"
    with pytest.raises(SceneError, match=r"t\.yaml, keep_out\[0\]: unknown key 'foo'"):
        parse_box(
            {"min": [0, 0, 0], "max": [1, 1, 1], "foo": 1}, where="t.yaml, keep_out[0]", default_name="b"
        )
    with pytest.raises(SceneError, match="'type' 'sphere' is not one of: box"):
        parse_box({"type": "sphere", "min": [0, 0, 0], "max": [1, 1, 1]}, where="w", default_name="b")


def test_design_task_reads_keep_out_with_the_scene_rule(tmp_path: Path) -> None:
    from modman.design.task import TaskError, load_task

    text = """\
schema: modman-design-task/1
inventory: {"000": 1, "211": 1, "001": 1}
goals: [{name: a, xyz: [0.3, 0.0, 0.3]}]
keep_out:
  - {min: [0.2, -0.6, -0.05], max: [0.9, 0.6, 0.0]}
  - {name: wall, type: box, min: [-1, 0.5, 0], max: [1, 0.6, 1]}
"""
    path = tmp_path / "task.yaml"
    path.write_text(text)
    task = load_task(path)
    assert [b.name for b in task.keep_out] == ["box0", "wall"]
    assert task.keep_out[1].upper.tolist() == [1, 0.6, 1]
    path.write_text(text.replace("max: [0.9, 0.6, 0.0]", "max: [0.9, 0.6, -0.1]"))
    with pytest.raises(TaskError, match=r"task.yaml, keep_out\[0\]: 'min' must be below 'max'"):
        load_task(path)


def test_add_scene_to_spec_makes_named_static_geoms(cell: Path) -> None:
    scene = read_scene(cell)
    spec = mujoco.MjSpec()
    add_scene_to_spec(spec, scene)
    m = spec.compile()
    d = mujoco.MjData(m)
    mujoco.mj_forward(m, d)
    names = [m.geom(i).name for i in range(m.ngeom)]
    assert names == list(scene.names)
    table = m.geom("table")
    assert table.type[0] == mujoco.mjtGeom.mjGEOM_BOX
    assert d.geom("table").xpos == pytest.approx([0.65, 0.0, -0.025])
    assert table.size == pytest.approx([0.35, 0.6, 0.025])
    assert m.geom("post").size[:2] == pytest.approx([0.03, 0.3])  # radius, half length
    assert all(m.geom(i).contype[0] == 0 and m.geom(i).conaffinity[0] == 1 for i in range(m.ngeom))
    # the mesh's own bounds in MuJoCo's world frame
    mesh = m.geom("fixture")
    assert mesh.type[0] == mujoco.mjtGeom.mjGEOM_MESH
    assert d.geom("fixture").xpos == pytest.approx([1.0, 0.0, 0.5], abs=1e-6)
