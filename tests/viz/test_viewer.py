"""The viewer without a browser: what it puts in the viser scene and panel, in both modes."""

from __future__ import annotations

import socket
import subprocess
import sys
import xml.etree.ElementTree as ET
from collections.abc import Callable, Iterator

import numpy as np
import pytest

from modman import PAPER_6DOF, PAPER_7DOF, build_model, forward_kinematics, link_poses, so3
from modman.errors import ConfigurationError, ModmanError, UnknownModuleError, UnknownNameError
from modman.stream import ManualSource, StreamServer
from modman.viz.cloud import workspace_cloud
from modman.viz.configurator import Slot
from modman.viz.history import TimeSeries
from tests.waiting import wait_until as _wait

viser = pytest.importorskip("viser")
from modman.viz import Viewer  # noqa: E402
from modman.viz.scene import RobotScene  # noqa: E402

TIMEOUT = 10.0


def wait_until(condition: Callable[[], bool], timeout: float = TIMEOUT) -> bool:
    return _wait(condition, timeout)


@pytest.fixture(scope="module")
def viewer() -> Iterator[Viewer]:
    with Viewer(PAPER_6DOF, port=0) as v:
        yield v


def _node_poses(nodes: tuple) -> np.ndarray:
    T = np.tile(np.eye(4), (len(nodes), 1, 1))
    for k, node in enumerate(nodes):
        T[k, :3, :3] = so3.from_quaternion(node.wxyz)
        T[k, :3, 3] = node.position
    return T


def test_serves_on_localhost_only(viewer: Viewer) -> None:
    assert viewer.host == "127.0.0.1" and viewer.url == f"http://127.0.0.1:{viewer.port}"
    assert viewer.mode == "standalone" and viewer.stream is None


def test_each_link_element_is_a_mesh_at_its_eq6_pose(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    q = np.array([0.4, -0.7, 0.3, 1.1, -0.4, 0.9])
    viewer.set_q(q)
    model = viewer.model
    assert model is not None and len(viewer.scene.link_nodes) == len(model.links) == 13
    assert len(viewer.scene.mesh_nodes) == 13
    np.testing.assert_allclose(_node_poses(viewer.scene.link_nodes), link_poses(model, q), atol=1e-6)
    np.testing.assert_allclose(_node_poses(viewer.scene.ee_nodes), forward_kinematics(model, q), atol=1e-6)
    np.testing.assert_allclose([s.value for s in viewer.sliders.handles], q)  # type: ignore[union-attr]


def test_sliders_move_the_robot(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    sliders = viewer.sliders
    assert sliders is not None and sliders.handles[0].label == "m1_j1 (rad)"
    sliders.handles[2].value = 0.8  # what a browser's slider move does
    assert viewer.q[2] == pytest.approx(0.8)
    np.testing.assert_allclose(
        _node_poses(viewer.scene.link_nodes),
        link_poses(viewer.model, viewer.q),
        atol=1e-6,  # type: ignore[arg-type]
    )


def test_panel_shows_codes_and_module_tree(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    assert PAPER_6DOF in viewer.robot_panel.summary.content and "6 DOF" in viewer.robot_panel.summary.content
    tree = viewer.robot_panel.tree.content
    assert tree.count("\n") == 6 and "`231` joint_small_a" in tree and "→ ee0" in tree


def test_configurator_click_then_offset_rebuilds_at_once(viewer: Viewer) -> None:
    viewer.set_codes("00010-21114-00212-22214-00512-23112")  # the small joint's distal port is free
    markers = viewer.scene.free_port_nodes
    assert list(markers) == [(5, 1)] and all(m.visible for m in markers.values())
    panel = viewer.configurator
    panel.module.value = "001 dummy_end_effector"
    panel.clicked(Slot(5, 1))  # the green marker's click handler
    assert viewer.model is not None and viewer.model.codes == PAPER_6DOF
    assert viewer.scene.free_port_nodes == {}
    panel.offset.value = "180°"  # re-mounts the module just attached
    assert viewer.model.codes == "00010-21114-00212-22214-00512-23112-00103"
    assert viewer.robot_panel.codes.value == viewer.model.codes
    assert len(viewer.scene.link_nodes) == 13


def test_configurator_insert_remove_undo_through_the_widgets(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    panel = viewer.configurator
    panel.module.value = "111 joint_1dof_large"
    panel.offset.value = "0°"
    panel.slot.value = "m1 211 joint_large_a: port 1 (distal), insert before m2 002"
    panel.attach.value = True  # a click
    assert viewer.model is not None and viewer.model.codes == PAPER_7DOF and viewer.model.dof == 7
    assert len(viewer.sliders.handles) == 7  # type: ignore[union-attr]
    panel.target.value = "m2 111 joint_1dof_large"
    panel.remove.value = True  # unplugging a module takes what hangs from it along
    assert viewer.model.codes == "00010-21114"
    panel.undo.value = True
    assert viewer.model.codes == PAPER_7DOF


def test_bad_codes_and_edits_show_an_error_and_keep_the_robot(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    with pytest.raises(ModmanError):
        viewer.set_codes("00010-99914")
    viewer.robot_panel.codes.value = "00010-21134-00101"
    viewer.robot_panel.apply.value = True
    assert viewer.model is not None and viewer.model.codes == PAPER_6DOF
    assert viewer.robot_panel.message.content.startswith("**error:** chain 1, module 2")
    viewer.configurator.module.value = "004 gripper"
    viewer.configurator.clicked(Slot(2, 1))  # insert an end effector mid-arm: refused
    assert "no second port" in viewer.robot_panel.message.content and viewer.model.codes == PAPER_6DOF
    with pytest.raises(ConfigurationError):
        viewer.set_q(np.zeros(5))


def test_display_toggles(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    scene = viewer.scene
    ports = sum(len(viewer.model.assembly.module(i).ports) for i in range(7))  # type: ignore[union-attr]
    assert len(scene.port_nodes) == ports == 12 and not any(p.visible for p in scene.port_nodes)
    viewer.display.ports.value = True
    assert all(p.visible for p in scene.port_nodes)
    viewer.display.end_effectors.value = False
    assert not any(e.visible for e in scene.ee_nodes)
    assert scene.show_ports is True and scene.show_end_effectors is False
    scene.show_end_effectors = True  # the property itself, as the panel sets it
    assert all(e.visible for e in scene.ee_nodes) and scene.show_end_effectors is True
    viewer.display.workspace.value = True  # computed on the cloud thread, drawn when ready
    assert wait_until(lambda: viewer._cloud is not None)
    six = viewer._cloud.points.copy()  # type: ignore[union-attr]
    assert six.ndim == 2 and six.shape[1] == 3 and len(six) > 500
    viewer.set_codes(PAPER_7DOF)  # the cloud follows the topology
    assert viewer._cloud is None  # the 6-DOF cloud went with the 6-DOF arm
    assert wait_until(lambda: viewer._cloud is not None)
    assert viewer._cloud.points.shape != six.shape  # type: ignore[union-attr]
    viewer.display.workspace.value = False
    assert viewer._cloud is None
    viewer.display.ports.value = False
    viewer.display.end_effectors.value = True


def test_exports(viewer: Viewer) -> None:
    import mujoco
    import yaml

    viewer.set_codes(PAPER_7DOF)
    name, codes = viewer.export("codes")
    assert name.endswith(".txt") and codes.decode().strip() == PAPER_7DOF
    name, urdf = viewer.export("urdf")
    root = ET.fromstring(urdf)
    assert root.tag == "robot" and len(root.findall("joint[@type='revolute']")) == 7
    name, mjcf = viewer.export("mjcf")
    assert mujoco.MjModel.from_xml_string(mjcf.decode()).njnt == 7
    name, data = viewer.export("assembly")
    assert yaml.safe_load(data)["schema"] == "modman-assembly/1"
    with pytest.raises(UnknownNameError):
        viewer.export("stl")
    for button in viewer.export_panel.buttons.values():
        button.value = True  # with no browser to send to, a click is a no-op, not an error


def test_animation_moves_the_joints_within_limits(viewer: Viewer) -> None:
    viewer.set_codes(PAPER_6DOF)
    sliders = viewer.sliders
    assert sliders is not None
    sliders.animate.value = True
    try:
        first = viewer.q
        assert wait_until(lambda: not np.allclose(viewer.q, first))
    finally:
        sliders.animate.value = False
    model = viewer.model
    assert model is not None and bool(model.within_limits(viewer.q))


def test_follow_mode_tracks_joints_and_topology() -> None:
    source = ManualSource(PAPER_6DOF)
    q = np.array([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    source.set_q(q, q_ref=q + 0.05)
    with StreamServer(source, port=0) as server, Viewer(connect=server.address, port=0, fps=50) as viewer:
        assert viewer.mode == "follow" and viewer.sliders is None
        assert wait_until(lambda: viewer.model is not None and np.allclose(viewer.q, q))
        np.testing.assert_allclose(
            _node_poses(viewer.scene.link_nodes),
            link_poses(viewer.model, q),
            atol=1e-6,  # type: ignore[arg-type]
        )
        plots = viewer.plots
        assert plots is not None
        assert wait_until(lambda: len(plots.handles) == 2)  # joint positions and tracking error
        _, *series = plots.handles[1].data
        assert len(series) == 6 and np.allclose(np.array(series)[:, -1], 0.05)
        with pytest.raises(ConfigurationError, match="follows a stream"):
            viewer.attach((5, 1), "001")
        assert viewer.configurator.attach.disabled
        source.set_codes(PAPER_7DOF)
        source.set_q(np.full(7, -0.2))
        assert wait_until(
            lambda: viewer.model is not None and viewer.model.dof == 7 and np.allclose(viewer.q, -0.2)
        )
        assert len(viewer.scene.link_nodes) == len(build_model(PAPER_7DOF).links)
        assert PAPER_7DOF in viewer.robot_panel.summary.content
        assert wait_until(lambda: "connected to" in viewer.robot_panel.status.content)
        assert "0 lost" in viewer.robot_panel.status.content


def test_workspace_cloud_is_the_reachable_shell_coloured_by_manipulability() -> None:
    from modman.viz.cloud import outer_shell
    from modman.workspace import analyze

    model = build_model(PAPER_6DOF)
    cloud = workspace_cloud(model, samples=1 << 14, voxel=0.1)
    ws = analyze(model, samples=1 << 14, voxel=0.1, seed=0)
    grid = ws.grid
    shell = outer_shell(np.asarray(grid.index))
    # the workspace module's voxels on the outer shell, with their best manipulability
    np.testing.assert_allclose(cloud.points, grid.centers()[shell], atol=1e-6)
    np.testing.assert_array_equal(cloud.manipulability, grid.manipulability_max[shell])
    assert (shell <= grid.boundary()).all() and shell.sum() < grid.boundary().sum()  # no inner holes
    assert cloud.colors.shape == (int(shell.sum()), 3) and cloud.colors.dtype == np.uint8
    # a dexterous voxel is brighter (viridis: dark blue -> yellow) than a poor one
    lo, hi = np.argmin(cloud.manipulability), np.argmax(cloud.manipulability)
    assert int(cloud.colors[hi].sum()) > int(cloud.colors[lo].sum())
    # j2's axis point (0, 0, 0.25) to the tool is at most its length at zero (the arm straight);
    # voxel centres lie within half a voxel diagonal of a reached position
    reach = np.linalg.norm(cloud.points - [0.0, 0.0, 0.25], axis=1)
    assert reach.max() <= 1.405 - 0.25 + 0.1 * np.sqrt(3) / 2 and reach.max() > 0.9
    every = workspace_cloud(model, samples=1 << 14, voxel=0.1, shell=False)
    assert len(every.points) == len(grid) > len(cloud.points)
    assert workspace_cloud(build_model("00010")).points.shape == (1, 3)


def test_outer_shell_leaves_enclosed_holes_out() -> None:
    from modman.viz.cloud import outer_shell

    cube = np.array(
        [(x, y, z) for x in range(5) for y in range(5) for z in range(5) if (x, y, z) != (2, 2, 2)]
    )
    shell = outer_shell(cube)
    on_face = (cube == 0).any(axis=1) | (cube == 4).any(axis=1)
    np.testing.assert_array_equal(shell, on_face)  # the hole's six neighbours are not on the shell
    assert outer_shell(np.array([[0, 0], [0, 1]])).all() and len(outer_shell(np.zeros((0, 3), int))) == 0


def test_time_series_keeps_the_last_samples_in_order() -> None:
    s = TimeSeries(3, 2)
    for k in range(5):
        s.append(float(k), [k, -k])
    t, v = s.data()
    assert t.tolist() == [2.0, 3.0, 4.0] and v[:, 1].tolist() == [-2.0, -3.0, -4.0]
    s.clear()
    assert len(s) == 0 and s.data()[0].shape == (0,)


def test_view_command_serves_then_stops() -> None:
    out = subprocess.run(
        [
            sys.executable,
            "-c",
            "from modman.cli import main; main()",
            "view",
            "--port",
            "0",
            "--duration",
            "0.5",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert out.returncode == 0, out.stderr
    assert f"modman view: {PAPER_6DOF} at http://127.0.0.1:" in out.stdout
    bad = subprocess.run(
        [sys.executable, "-c", "from modman.cli import main; main()", "view", PAPER_6DOF, "--connect", "h:1"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2 and bad.stderr.startswith("error: view: give CODES or --connect")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


def _accepting(port: int) -> bool:
    with socket.socket() as s:
        s.settimeout(1.0)
        return s.connect_ex(("127.0.0.1", port)) == 0


@pytest.fixture
def servers_started(monkeypatch: pytest.MonkeyPatch) -> list[object]:
    """Every viser server the viewer starts from now on (the servers themselves)."""
    started: list[object] = []
    real = viser.ViserServer

    def recording(*args: object, **kwargs: object) -> object:
        server = real(*args, **kwargs)
        started.append(server)
        return server

    monkeypatch.setattr(viser, "ViserServer", recording)
    return started


@pytest.mark.parametrize(
    ("kwargs", "message"),
    [
        ({"fps": 0}, r"fps must be a number of Hz in \(0, 240\]"),
        ({"fps": -5.0}, "fps must be"),
        ({"fps": float("nan")}, "fps must be"),
        ({"fps": "x"}, "fps must be"),
        ({"fps": True}, "fps must be"),
        ({"fps": 1e6}, "fps must be"),
        ({"trail_s": -1}, r"trail_s must be a number of seconds in \[0, 600\]"),
        ({"trail_s": float("inf")}, "trail_s must be"),
        ({"trail_s": 1e9}, "trail_s must be"),
        ({"workspace_samples": "x"}, "workspace_samples must be an integer in"),
        ({"workspace_samples": 0}, "workspace_samples must be an integer in"),
        ({"workspace_samples": 2.5}, "workspace_samples must be an integer in"),
        ({"workspace_samples": 10**12}, "workspace_samples must be an integer in"),
        ({"port": "8080"}, r"port must be an integer in \[0, 65535\]"),
        ({"port": -1}, "port must be an integer"),
        ({"port": 70_000}, "port must be an integer"),
        ({"port": True}, "port must be an integer"),
        ({"host": 5}, "host must be an address"),
        ({"label": None}, "label must be a string"),
        ({"catalog": "modman.yaml"}, "catalog must be a Catalog"),
        ({"codes": 12345}, "codes must be connection codes or an Assembly"),
        ({"connect": 5800}, "connect must be 'host:port'"),
        ({"codes": "00010-99914"}, "unknown module ID '999'"),
        ({"codes": PAPER_6DOF, "connect": "127.0.0.1:1"}, "not both"),
    ],
)
def test_bad_arguments_fail_before_the_server_starts(
    servers_started: list[object], kwargs: dict[str, object], message: str
) -> None:
    kwargs.setdefault("port", 0)
    with pytest.raises(ModmanError, match=message) as info:
        Viewer(**kwargs)  # type: ignore[arg-type]
    assert "\n" not in str(info.value)
    assert servers_started == []


def test_unknown_module_leaves_no_server_listening() -> None:
    port = _free_port()
    with pytest.raises(UnknownModuleError):
        Viewer("00010-99914", port=port)
    assert not _accepting(port)


def test_a_failure_after_the_server_started_stops_it(monkeypatch: pytest.MonkeyPatch) -> None:
    def broken(self: object, model: object, q: object) -> None:
        raise ConfigurationError("scene failed")

    monkeypatch.setattr(RobotScene, "set_model", broken)
    port = _free_port()
    with pytest.raises(ConfigurationError, match="scene failed"):
        Viewer(PAPER_6DOF, port=port)
    assert wait_until(lambda: not _accepting(port))
