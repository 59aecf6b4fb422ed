"""The exports carry the viewer's meshes as visuals and capsules as collisions, and load everywhere.

URDF: written with its STL files (relative paths), loaded by pinocchio (kinematics and geometry
models), yourdfpy (with the meshes) and MuJoCo. MJCF: inline mesh assets and capsules, compiled
by MuJoCo. Everything is compared with modman's own meshes at ``link_poses``.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, link_poses
from modman.catalog.geometry import Cylinder
from modman.export import to_mjcf, to_urdf
from modman.export.urdf import write_urdf
from modman.meshes import link_color, model_meshes
from modman.model import Model
from tests.test_assembly import DUAL

pin = pytest.importorskip("pinocchio")
yourdfpy = pytest.importorskip("yourdfpy")
mujoco = pytest.importorskip("mujoco")
pytest.importorskip("trimesh")

ARMS = [PAPER_6DOF, PAPER_7DOF, DUAL]


def world_meshes(model: Model, q: np.ndarray) -> dict[str, np.ndarray]:
    """modman's mesh vertices of every link element, in the world at ``q`` (what the viewer draws)."""
    T = link_poses(model, q)
    out = {}
    for k, mesh in enumerate(model_meshes(model)):
        if mesh is not None:
            v = np.asarray(mesh.vertices)
            out[model.links[k].name] = v @ T[k, :3, :3].T + T[k, :3, 3]
    return out


def same_points(a: np.ndarray, b: np.ndarray, atol: float) -> None:
    """Every point of ``a`` has one of ``b`` within ``atol`` and vice versa (order aside)."""
    d = np.linalg.norm(a[:, None, :] - b[None, :, :], axis=-1)
    assert d.min(axis=1).max() < atol and d.min(axis=0).max() < atol


def geom_world_vertices(mj: object, data: object, g: int) -> np.ndarray:
    m = mj  # MuJoCo re-centres a mesh on its inertial frame and moves the geom to compensate
    mesh = m.geom_dataid[g]  # type: ignore[attr-defined]
    start, count = m.mesh_vertadr[mesh], m.mesh_vertnum[mesh]  # type: ignore[attr-defined]
    v = np.asarray(m.mesh_vert[start : start + count], dtype=np.float64)  # type: ignore[attr-defined]
    R = data.geom_xmat[g].reshape(3, 3)  # type: ignore[attr-defined]
    return v @ R.T + data.geom_xpos[g]  # type: ignore[attr-defined,no-any-return]


def set_qpos(mj: object, data: object, model: Model, q: np.ndarray) -> None:
    for k, name in enumerate(model.joint_names):
        jid = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_JOINT, name)
        data.qpos[mj.jnt_qposadr[jid]] = q[k]  # type: ignore[attr-defined]
    mujoco.mj_forward(mj, data)


def match_mesh_geoms(mj: object, data: object, ours: dict[str, np.ndarray], atol: float) -> dict[str, int]:
    """The MuJoCo mesh geom drawing each of our link meshes (bodies may be fused: matched by shape)."""
    found: dict[str, int] = {}
    for g in np.flatnonzero(mj.geom_type == mujoco.mjtGeom.mjGEOM_MESH):  # type: ignore[attr-defined]
        world = geom_world_vertices(mj, data, int(g))
        hits = []
        for link, v in ours.items():
            d = np.linalg.norm(world[:, None, :] - v[None, :, :], axis=-1)
            if d.min(axis=1).max() < atol and d.min(axis=0).max() < atol:
                hits.append(link)
        assert len(hits) == 1, f"mesh geom {g} matches {hits}"
        assert hits[0] not in found
        found[hits[0]] = int(g)
    return found


@pytest.mark.parametrize("codes", ARMS)
def test_urdf_with_mesh_files_loads_in_pinocchio_yourdfpy_and_mujoco(codes: str, tmp_path: Path) -> None:
    model = build_model(codes)
    path = write_urdf(model, tmp_path / "robot.urdf")
    files = sorted(p.name for p in (tmp_path / "robot_meshes").iterdir())
    asm = model.assembly
    expected = {
        f"{asm.module(link.instance).id}_{asm.module(link.instance).links[link.module_link]}.stl"
        for link, mesh in zip(model.links, model_meshes(model), strict=True)
        if mesh is not None
    }
    assert set(files) == expected  # one file per module and link, shared by instances
    root = ET.parse(path).getroot()
    names = [m.get("filename", "") for m in root.iter("mesh")]
    assert names and all(n.startswith("robot_meshes/") and "://" not in n for n in names)
    assert len(names) == sum(mesh is not None for mesh in model_meshes(model))

    rng = np.random.default_rng(3)
    qs = rng.uniform(model.lower, model.upper, (4, model.dof))
    # pinocchio: the kinematics, and its geometry models find every mesh (package_dirs: the folder)
    pm, _, visual = pin.buildModelsFromUrdf(str(path), package_dirs=[str(tmp_path)])
    assert visual.ngeoms == len(names)
    assert all(Path(g.meshPath).is_file() for g in visual.geometryObjects)
    pdata = pm.createData()
    # yourdfpy with the meshes loaded: the scene draws modman's meshes where the viewer does
    robot = yourdfpy.URDF.load(str(path), load_meshes=True, build_scene_graph=True)
    for q in qs:
        T = forward_kinematics(model, q)
        q_pin = np.zeros(pm.nq)
        for k, name in enumerate(model.joint_names):
            q_pin[pm.joints[pm.getJointId(name)].idx_q] = q[k]
        pin.framesForwardKinematics(pm, pdata, q_pin)
        robot.update_cfg({name: q[k] for k, name in enumerate(model.joint_names)})
        for e, ee in enumerate(model.end_effectors):
            np.testing.assert_allclose(pdata.oMf[pm.getFrameId(ee)].homogeneous, T[e], atol=1e-9)
            np.testing.assert_allclose(robot.get_transform(ee), T[e], atol=1e-9)
        ours = world_meshes(model, q)
        scene = robot.scene
        drawn = 0
        for node in scene.graph.nodes_geometry:
            T_node, geometry = scene.graph[node]
            link = scene.graph.transforms.parents[node]  # the visual hangs from its link
            v = np.asarray(scene.geometry[geometry].vertices)
            world = v @ T_node[:3, :3].T + T_node[:3, 3]
            same_points(world, ours[link], atol=1e-6)  # STL stores float32
            drawn += 1
        assert drawn == len(ours)
    # MuJoCo compiles it with the meshes (visual) and the capsules (collision)
    mj = mujoco.MjModel.from_xml_path(str(path))
    assert mj.nmesh == len(files) and mj.nq == model.dof
    data = mujoco.MjData(mj)
    set_qpos(mj, data, model, qs[0])
    ours = world_meshes(model, qs[0])
    geoms = match_mesh_geoms(mj, data, ours, atol=1e-5)  # float32 vertices
    assert set(geoms) == set(ours)
    assert all(mj.geom_contype[g] == 0 and mj.geom_conaffinity[g] == 0 for g in geoms.values())  # visual


@pytest.mark.parametrize("codes", [PAPER_6DOF, DUAL])
def test_collisions_are_capsules(codes: str) -> None:
    """Per catalog cylinder: the cylinder and a sphere of its radius on each end (URDF); a capsule (MJCF)."""
    model = build_model(codes)
    q = np.random.default_rng(0).uniform(model.lower, model.upper)
    T = link_poses(model, q)
    urdf = mujoco.MjModel.from_xml_string(to_urdf(model))  # collision elements only (MuJoCo's default)
    mjcf = mujoco.MjModel.from_xml_string(to_mjcf(model))
    checked = 0
    for mj in (urdf, mjcf):
        data = mujoco.MjData(mj)
        set_qpos(mj, data, model, q)
        for k, link in enumerate(model.links):
            spec = model.assembly.module(link.instance)
            for shape in spec.geometry.get(spec.links[link.module_link], ()):
                if not isinstance(shape, Cylinder):
                    continue
                a = T[k, :3, :3] @ np.asarray(shape.start) + T[k, :3, 3]
                b = T[k, :3, :3] @ np.asarray(shape.end) + T[k, :3, 3]

                def geom_at(
                    p: np.ndarray, kind: int, radius: float, mj: object = mj, data: object = data
                ) -> int:
                    near = np.linalg.norm(data.geom_xpos - p, axis=1) < 1e-9  # type: ignore[attr-defined]
                    hits = [
                        g
                        for g in np.flatnonzero(near)
                        if mj.geom_type[g] == kind and abs(mj.geom_size[g, 0] - radius) < 1e-12  # type: ignore[attr-defined]
                    ]
                    assert hits, f"no geom of type {kind} at {p}"
                    return int(hits[0])

                r = shape.radius
                if mj is urdf:
                    g = geom_at((a + b) / 2, mujoco.mjtGeom.mjGEOM_CYLINDER, r)
                    assert urdf.geom_size[g, 1] == pytest.approx(shape.length / 2, abs=1e-12)
                    geom_at(a, mujoco.mjtGeom.mjGEOM_SPHERE, r)
                    geom_at(b, mujoco.mjtGeom.mjGEOM_SPHERE, r)
                else:
                    g = geom_at((a + b) / 2, mujoco.mjtGeom.mjGEOM_CAPSULE, r)
                    assert mjcf.geom_size[g, 1] == pytest.approx(shape.length / 2, abs=1e-12)
                    axis = data.geom_xmat[g].reshape(3, 3)[:, 2]
                    assert abs(abs(axis @ (b - a)) / shape.length - 1.0) < 1e-9
                checked += 1
    assert checked > 2 * len(model.links)


@pytest.mark.parametrize("codes", ARMS)
def test_mjcf_carries_the_viewers_meshes_inline(codes: str) -> None:
    model = build_model(codes)
    text = to_mjcf(model)
    assert "file=" not in text  # no mesh files: vertex and face data in the document
    mj = mujoco.MjModel.from_xml_string(text)
    data = mujoco.MjData(mj)
    q = np.random.default_rng(1).uniform(model.lower, model.upper)
    set_qpos(mj, data, model, q)
    ours = world_meshes(model, q)
    geoms = match_mesh_geoms(mj, data, ours, atol=1e-5)
    assert set(geoms) == set(ours)
    colors = {
        link.name: link_color(model.assembly.module(link.instance), link.module_link) for link in model.links
    }
    for body, g in geoms.items():
        assert mujoco.mj_id2name(mj, mujoco.mjtObj.mjOBJ_GEOM, g) == f"{body}_visual"
        np.testing.assert_allclose(mj.geom_rgba[g], [*np.array(colors[body]) / 255.0, 1.0], atol=1e-6)
        assert mj.geom_group[g] == 2 and mj.geom_contype[g] == 0
    capsules = mj.geom_type != mujoco.mjtGeom.mjGEOM_MESH
    assert (mj.geom_group[capsules] == 3).all() and (mj.geom_contype[capsules] == 1).all()
    assert (mj.geom_conaffinity == 0).all()  # nothing of the robot collides with itself


def test_collision_capsules_touch_the_world_not_each_other() -> None:
    """A box dropped on the arm in MuJoCo rests on its capsules; the arm's own geoms never make contacts."""
    model = build_model(PAPER_6DOF)
    spec = mujoco.MjSpec.from_string(to_mjcf(model))
    box = spec.worldbody.add_body(
        name="box", pos=[0.0, 0.0, 1.6], mass=0.5, inertia=[1e-3] * 3, explicitinertial=True
    )
    box.add_freejoint()
    box.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.05, 0.05, 0.05])  # MuJoCo's default contacts
    mj = spec.compile()
    data = mujoco.MjData(mj)
    box_id = mujoco.mj_name2id(mj, mujoco.mjtObj.mjOBJ_BODY, "box")
    fell = 0
    for _ in range(1500):  # the arm stands straight up (q = 0, brakes: no actuation); 1.5 s
        data.qvel[: model.dof] = 0.0
        data.qpos[: model.dof] = 0.0
        mujoco.mj_step(mj, data)
        fell += data.ncon
    bodies = {(mj.geom_bodyid[c.geom1], mj.geom_bodyid[c.geom2]) for c in data.contact[: data.ncon]}
    assert data.ncon > 0 and all(box_id in pair for pair in bodies)  # contacts only with the box
    assert 1.4 < data.xpos[box_id][2] < 1.6  # it rests on the tool, 1.405 m up, not fallen through


def test_standalone_urdf_and_no_visuals() -> None:
    model = build_model(PAPER_6DOF)
    text = to_urdf(model)
    assert "<mesh" not in text and "<mujoco>" not in text  # one file, nothing to find on disk
    root = ET.fromstring(text)
    assert root.findall("link/visual/geometry/cylinder") and root.findall("link/visual/material/color")
    bare = ET.fromstring(to_urdf(model, visuals=False))
    assert not bare.findall("link/visual") and not bare.findall("link/collision")
    assert not ET.fromstring(to_mjcf(model, visuals=False)).findall(".//body/geom")
    assert not ET.fromstring(to_mjcf(model, meshes=False)).findall("asset")


def test_write_urdf_errors_and_no_meshes(tmp_path: Path) -> None:
    from modman.errors import ModmanError

    model = build_model(PAPER_6DOF)
    with pytest.raises(ModmanError, match="does not exist"):
        write_urdf(model, tmp_path / "missing" / "robot.urdf")
    assert not (tmp_path / "missing").exists()
    path = write_urdf(model, tmp_path / "plain.urdf", meshes=False)
    assert "<mesh" not in path.read_text() and not (tmp_path / "plain_meshes").exists()


def test_cli_urdf_and_mjcf_options(capsys: pytest.CaptureFixture[str], tmp_path: Path) -> None:
    from tests.cli.test_cli import run

    code, _, err = run(capsys, "urdf", PAPER_6DOF, "-o", str(tmp_path / "arm.urdf"))
    assert code == 0 and "13 meshes in" in err
    assert len(list((tmp_path / "arm_meshes").glob("*.stl"))) == 13
    assert "arm_meshes/211_l0.stl" in (tmp_path / "arm.urdf").read_text()
    code, _, _ = run(capsys, "urdf", PAPER_6DOF, "-o", str(tmp_path / "flat.urdf"), "--no-meshes")
    assert code == 0 and not (tmp_path / "flat_meshes").exists()
    assert "<cylinder" in (tmp_path / "flat.urdf").read_text()
    code, _, _ = run(capsys, "urdf", PAPER_6DOF, "-o", str(tmp_path / "bare.urdf"), "--no-visuals")
    assert code == 0 and "<visual" not in (tmp_path / "bare.urdf").read_text()
    code, _, err = run(capsys, "urdf", PAPER_6DOF, "-o", str(tmp_path / "no" / "such.urdf"))
    assert code == 2 and err.startswith("error: ") and "does not exist" in err
    for flags, meshes in (((), 13), (("--no-meshes",), 0)):
        out = tmp_path / "arm.xml"
        assert run(capsys, "mjcf", PAPER_6DOF, "-o", str(out), *flags)[0] == 0
        assert mujoco.MjModel.from_xml_path(str(out)).nmesh == meshes
