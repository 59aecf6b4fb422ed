"""The browser viewer (viser): the robot's link meshes at their eq. (6) poses, live.

Two modes:

- **standalone** (``Viewer(codes)``, ``modman view CODES``): joint sliders, and the configurator
  edits the assembly (attach, insert, remove, re-mount); the scene rebuilds at once.
- **follow** (``Viewer(connect="host:port")``, ``modman view --connect``): a
  :class:`~modman.stream.StreamClient` follows the master; the model is rebuilt whenever a
  topology frame arrives, and the joints, the trail and the live plots follow the readings; a
  world on the stream (``world``, ``objects`` and ``image`` frames: the demo's pick-and-place
  cell) is drawn by :class:`modman.viz.pickplace.PickPlaceView`, its picture in the panel's
  "Wrist camera" folder, and removed again when the stream's world becomes empty.

A redraw thread runs at ``fps`` (30 Hz by default: the stream is received at 100 Hz, but a browser
shows at most its refresh rate and every pose update is a websocket message per link).
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Sequence
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import PAPER_6DOF
from modman._attributes import Attribute
from modman.assembly import Assembly, assemble
from modman.catalog import Catalog, as_catalog, builtin_catalog
from modman.errors import ConfigurationError, ModmanError
from modman.model import Model, build_model
from modman.stream import ScriptedSource, StreamClient, Ticker
from modman.stream._ratelimit import RateLimitedLog
from modman.typing import Array
from modman.validate import is_finite_real, shown
from modman.viz import configurator, origin
from modman.viz.cloud import DEFAULT_SAMPLES, Cloud, CloudWorker
from modman.viz.configurator import Slot
from modman.viz.configurator_panel import ConfiguratorPanel
from modman.viz.history import TimeSeries
from modman.viz.panel import DisplayPanel, ExportPanel, RobotPanel, export_files
from modman.viz.plots import LivePlots
from modman.viz.scene import RobotScene
from modman.viz.sliders import JointSliders

__all__ = ["Viewer"]

_log = logging.getLogger("modman.viz")
TRAIL_PERIOD_S = 0.1
MAX_FPS = 240.0
"""Highest redraw rate: a browser shows at most its refresh rate, and every redraw that moves the
robot is a websocket message per link."""
MAX_TRAIL_S = 600.0
"""Longest end-effector trail, s (its buffer holds ``trail_s * fps`` samples)."""
MAX_WORKSPACE_SAMPLES = 1 << 22
"""Most joint-space samples per end effector for the workspace cloud (64 times the default)."""
TRAIL_COLORS = ((230, 60, 60), (60, 120, 230), (40, 170, 90), (200, 140, 20))


class Viewer:
    """A viser server showing a modman robot.

    Args:
        codes: Connection codes or an :class:`Assembly` (standalone mode); the paper's 6-DOF arm
            when neither this nor ``connect`` is given.
        connect: ``"host:port"`` of a stream server to follow (follow mode).
        catalog: Module catalog (built-in by default).
        host: Address the web server binds; ``127.0.0.1`` unless another is asked for explicitly.
        port: HTTP/websocket port (viser takes the next free one when it is taken; 0: any free).
        fps: Redraw rate.
        workspace_samples: Joint-space samples per end effector for the workspace cloud
            (:func:`modman.viz.cloud.workspace_cloud`, computed on a thread of its own).
        trail_s: Seconds of end-effector trail, at most :data:`MAX_TRAIL_S`.
        label: Title of the side panel.
        allow_origins: Web origins (``https://host[:port]``) allowed to open the viewer's
            WebSocket besides its own address, e.g. a reverse proxy's; every other page is refused
            at the handshake (:mod:`modman.viz.origin`).

    Every argument is checked, and a standalone robot built, before the web server starts; if
    anything fails after it has started, it is stopped again before the error is raised.

    Raises:
        ConfigurationError: An argument of the wrong type or out of range (``fps`` in
            ``(0, MAX_FPS]``, ``trail_s`` in ``[0, MAX_TRAIL_S]``, ``workspace_samples`` an
            integer in ``[1, MAX_WORKSPACE_SAMPLES]``, ``port`` in ``[0, 65535]``), or both
            ``codes`` and ``connect``.
        CodeError: Malformed connection codes (UnknownModuleError: a module the catalog lacks).
        AssemblyError: Codes that do not assemble.

    Example::

        with Viewer("00010-21114-00212-22214-00512-23112-00101") as viewer:
            print(viewer.url)
            viewer.wait()          # until Ctrl-C
    """

    def __init__(
        self,
        codes: str | Assembly | None = None,
        *,
        connect: str | tuple[str, int] | None = None,
        catalog: Catalog | None = None,
        host: str = "127.0.0.1",
        port: int = 8080,
        fps: float = 30.0,
        workspace_samples: int = DEFAULT_SAMPLES,
        trail_s: float = 4.0,
        label: str = "modman",
        allow_origins: Sequence[str] = (),
    ) -> None:
        import viser

        _check_arguments(codes, connect, catalog, host, port, fps, workspace_samples, trail_s, label)
        if isinstance(allow_origins, str):
            allow_origins = (allow_origins,)
        origin.allow(allow_origins)
        if codes is not None and connect is not None:
            raise ConfigurationError("give connection codes (standalone) or a stream to follow, not both")
        self._catalog = codes.catalog if isinstance(codes, Assembly) else (catalog or builtin_catalog())
        self._fps = float(fps)
        self._trail_len = max(2, int(trail_s * fps))
        self._workspace_samples = int(workspace_samples)
        self._lock = threading.RLock()
        self._stop = threading.Event()
        self._warn = RateLimitedLog(_log)
        self._model: Model | None = None
        self._q = np.zeros(0)
        self._history: list[Assembly] = []
        self._last_attached: int | None = None
        self._clients_seen = 0
        self._state: Any = None
        self._trail: TimeSeries | None = None
        self._cloud: Any = None
        self._cloud_worker: CloudWorker | None = None
        self._trail_nodes: list[Any] = []
        self._animation: ScriptedSource | None = None
        self._last_push = 0.0
        self._last_trail = 0.0
        self._world_shown: Any = None  # the stream's WorldState drawn (follow mode)
        self._world_view: Any = None  # its PickPlaceView, while the world is not empty
        # Import the stream client before viser starts its threads: models built for the stream
        # use the catalog given here.
        self._client = None if connect is None else StreamClient(connect, catalog=self._catalog)
        # the standalone robot is built before the server starts: bad codes must not leave a
        # server listening (and its thread running) behind a constructor that raised
        first: Model | None = None
        if self._client is None:
            asm = codes if isinstance(codes, Assembly) else assemble(codes or PAPER_6DOF, self._catalog)
            first = build_model(asm)

        origin.install()  # the handshake refuses pages of other origins (modman.viz.origin)
        server = viser.ViserServer(host=host, port=port, label=label, verbose=False)
        self._server = server
        try:
            self._set_up(server, first, fps)
        except BaseException:
            self._abort()
            raise

    def _set_up(self, server: Any, first: Model | None, fps: float) -> None:
        """Fill the scene and the panels, show the first robot and start the redraw thread."""
        server.on_client_connect(self._client_connected)
        server.scene.set_up_direction("+z")
        # viser's default image-based lighting costs ~12 s of shader compilation per page load in
        # software WebGL (headless browsers, machines without a GPU); the default lights suffice.
        server.scene.configure_environment_map(None)
        server.scene.add_light_hemisphere(
            "/lights/sky",
            sky_color=(255, 255, 255),
            ground_color=(120, 120, 130),
            intensity=2.0,
            position=(0, 0, 1),
        )
        server.initial_camera.position = (1.25, -1.25, 1.05)
        server.initial_camera.look_at = (0.0, 0.0, 0.5)
        server.scene.add_grid("/grid", width=2.0, height=2.0, cell_size=0.1, section_size=0.5, plane="xy")
        self._scene = RobotScene(server)
        gui = server.gui
        follow = self._client is not None
        self.robot_panel = RobotPanel(gui, None if follow else self._apply_codes)
        self.sliders = None if follow else JointSliders(gui, self._slid)
        self.plots = LivePlots(gui, rate_hz=fps) if follow else None
        self.configurator = ConfiguratorPanel(
            gui,
            self._catalog,
            {
                "attach": self._gui_attach,
                "set_offset": self._gui_offset,
                "remove": self._gui_remove,
                "undo": self._gui_undo,
            },
            enabled=not follow,
        )
        self.display = DisplayPanel(gui, trail=follow)
        self.export_panel = ExportPanel(gui, lambda: self._model)
        self.display.ports.on_update(lambda e: setattr(self._scene, "show_ports", e.target.value))
        self.display.end_effectors.on_update(
            lambda e: setattr(self._scene, "show_end_effectors", e.target.value)
        )
        self.display.trail.on_update(lambda e: self._show_trail(e.target.value))
        self.display.workspace.on_update(lambda e: self._show_workspace(e.target.value))
        self._scene.show_free_ports = not follow
        self._scene.on_port_click(self.configurator.clicked)

        if self._client is not None:
            self.robot_panel.summary.content = f"Waiting for the stream at `{self._client.address}` ..."
            self._client.start()
        else:
            assert first is not None
            with self._lock:
                self._show_model(first)
        self._thread = threading.Thread(target=self._run, name="modman-viz-redraw", daemon=True)
        self._thread.start()

    def _abort(self) -> None:
        """Undo a constructor that failed once the server was up: stop whatever was started."""
        self._stop.set()
        for stop in (
            getattr(self._cloud_worker, "close", None),
            getattr(self._client, "close", None),
            self._server.stop,
        ):
            if stop is None:
                continue
            try:
                stop()
            except Exception:  # the original error is the one to report
                _log.debug("viewer: cleanup after a failed start failed", exc_info=True)

    # --- lifecycle -------------------------------------------------------------------------

    def close(self) -> None:
        """Stop redrawing, disconnect from the stream and stop the web server."""
        if self._stop.is_set():
            return
        self._stop.set()
        self._thread.join(timeout=3.0)
        if self._cloud_worker is not None:
            self._cloud_worker.close()
        if self._client is not None:
            self._client.close()
        self._server.stop()

    def wait(self, timeout: float | None = None) -> bool:
        """Block until :meth:`close` (from another thread) or ``timeout``; True if closed."""
        return self._stop.wait(timeout)

    def __enter__(self) -> Viewer:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    # --- properties ------------------------------------------------------------------------

    server = Attribute[Any](lambda self: self._server, "The ``viser.ViserServer``.")
    scene = Attribute[RobotScene](lambda self: self._scene, "The drawn robot.")
    host = Attribute[str](lambda self: str(self._server.get_host()), "Bound address of the web server.")
    port = Attribute[int](lambda self: int(self._server.get_port()), "Bound port of the web server.")
    mode = Attribute[str](
        lambda self: "follow" if self._client is not None else "standalone",
        '``"standalone"`` or ``"follow"``.',
    )
    stream = Attribute[StreamClient | None](lambda self: self._client, "The stream client in follow mode.")
    model = Attribute[Model | None](
        lambda self: self._model, "The model drawn (``None`` in follow mode before the first topology)."
    )
    world_view = Attribute[Any](
        lambda self: self._world_view,
        "Follow mode: the :class:`~modman.viz.pickplace.PickPlaceView` drawing the stream's world,"
        " or ``None`` while the stream has none.",
    )
    q = Attribute[Array](lambda self: self._q.copy(), "The joint values drawn.")
    clients_seen = Attribute[int](
        lambda self: self._clients_seen, "Browser clients that connected since start."
    )
    clients_connected = Attribute[int](
        lambda self: len(self._server.get_clients()), "Browser clients connected now."
    )

    @property
    def url(self) -> str:
        """Address to open in a browser."""
        host = self.host
        return f"http://{'127.0.0.1' if host in ('', '0.0.0.0') else host}:{self.port}"

    # --- the robot -------------------------------------------------------------------------

    def set_codes(self, codes: str) -> Model:
        """Standalone: rebuild from connection codes (raises ModmanError on bad codes)."""
        return self.set_assembly(assemble(codes, self._catalog))

    def set_assembly(self, asm: Assembly) -> Model:
        """Standalone: rebuild the model and the scene from an assembly, joints at zero."""
        self._standalone("changing the robot")
        model = build_model(asm)
        with self._lock:
            if self._model is not None:
                self._history.append(self._model.assembly)
            self._show_model(model)
        return model

    def set_q(self, q: ArrayLike) -> None:
        """Standalone: draw the robot at ``q`` (the sliders follow)."""
        self._standalone("setting joints")
        with self._lock:
            assert self._model is not None
            qq = self._model.check_q(q)
            if qq.shape != (self._model.dof,):
                raise ConfigurationError(f"expected one configuration of {self._model.dof} joint values")
            if self.sliders is not None:
                self.sliders.set_values(qq)
            self._draw(qq)

    def attach(
        self, slot: Slot | tuple[int, int], module_id: str, *, port: int = 0, offset_deg: int = 0
    ) -> int:
        """Standalone: plug a module into a child port (see :func:`configurator.attach`)."""
        asm = self._current_assembly()
        new, index = configurator.attach(asm, slot, module_id, port=port, offset_deg=offset_deg)
        self.set_assembly(new)
        self._last_attached = index
        return index

    def set_offset(self, instance: int, offset_deg: int) -> None:
        """Standalone: re-mount an instance with another offset."""
        self.set_assembly(configurator.set_offset(self._current_assembly(), instance, offset_deg))
        self._last_attached = instance

    def remove(self, instance: int) -> None:
        """Standalone: unplug an instance and its subtree."""
        self.set_assembly(configurator.remove(self._current_assembly(), instance))
        self._last_attached = None

    def undo(self) -> bool:
        """Standalone: go back to the assembly before the last change; False when there is none."""
        self._standalone("undo")
        with self._lock:
            if not self._history:
                return False
            self._show_model(build_model(self._history.pop()))
            self._last_attached = None
            return True

    def export(self, kind: str) -> tuple[str, bytes]:
        """The file an export button downloads: ``kind`` in codes, assembly, urdf, mjcf."""
        if self._model is None:
            raise ConfigurationError("there is no robot to export yet")
        files = export_files(self._model)
        if kind not in files:
            from modman.errors import UnknownNameError, one_of

            raise UnknownNameError(f"unknown export {kind!r}, {one_of(files)}")
        return files[kind]

    def redraw(self) -> None:
        """Run one redraw pass now (the redraw thread does this at ``fps``)."""
        with self._lock:
            self._redraw()

    # --- internals -------------------------------------------------------------------------

    def _standalone(self, what: str) -> None:
        if self._client is not None:
            raise ConfigurationError(f"{what}: the viewer follows a stream, whose topology it cannot change")

    def _current_assembly(self) -> Assembly:
        self._standalone("editing the robot")
        assert self._model is not None
        return self._model.assembly

    def _client_connected(self, client: Any) -> None:
        with self._lock:
            self._clients_seen += 1

    def _show_model(self, model: Model) -> None:
        """Rebuild everything that depends on the topology (caller holds the lock)."""
        self._q = model.zero()
        self._scene.set_model(model, self._q)
        self._model = model
        self.robot_panel.show(model)
        self.robot_panel.error("")
        if self.sliders is not None:
            self.sliders.set_model(model)
        if self.plots is not None:
            self.plots.set_model(model)
        self.configurator.show(model.assembly)
        self._trail = TimeSeries(self._trail_len, 3 * len(model.end_effectors))
        self._animation = None
        for node in self._trail_nodes:
            node.remove()
        self._trail_nodes = []
        self._show_workspace(self.display.workspace.value)
        self._draw(self._q, force=True)

    def _draw(
        self, q: Array, t: float | None = None, q_ref: Array | None = None, *, force: bool = False
    ) -> None:
        """Pose the scene at ``q`` and extend the trail (caller holds the lock).

        Unchanged joints send nothing: every pose update is a websocket message per link.
        """
        if self.plots is not None and t is not None:
            self.plots.append(t, q, q_ref)
        if not force and q.shape == self._q.shape and np.array_equal(q, self._q):
            return
        self._q = q
        T_ee = self._scene.set_q(q)
        if self._trail is not None:
            self._trail.append(time.monotonic() if t is None else t, T_ee[:, :3, 3].reshape(-1))
            now = time.monotonic()
            if self.display.trail.value and now - self._last_trail >= TRAIL_PERIOD_S:
                self._last_trail = now  # resending the whole trail is the costly part of a redraw
                self._draw_trail()

    def _draw_trail(self) -> None:
        assert self._trail is not None and self._model is not None
        _, points = self._trail.data()
        if len(points) < 2:
            return
        n_ee = len(self._model.end_effectors)
        nodes = []
        for e in range(n_ee):
            p = points[:, 3 * e : 3 * e + 3]
            segments = np.stack([p[:-1], p[1:]], axis=1)
            nodes.append(
                self._server.scene.add_line_segments(
                    f"/trail/ee{e}", segments, TRAIL_COLORS[e % len(TRAIL_COLORS)], thickness=0.004
                )
            )
        self._trail_nodes = nodes

    def _show_trail(self, visible: bool) -> None:
        with self._lock:
            if visible:
                self._draw_trail()
            else:
                for node in self._trail_nodes:
                    node.remove()
                self._trail_nodes = []

    def _show_workspace(self, visible: bool) -> None:
        """Drop the cloud; when visible, ask the worker for the current model's (drawn when ready)."""
        with self._lock:
            if self._cloud is not None:
                self._cloud.remove()
                self._cloud = None
            if not visible or self._model is None:
                return
            if self._cloud_worker is None:
                self._cloud_worker = CloudWorker(self._cloud_ready, samples=self._workspace_samples)
            self._cloud_worker.request(self._model)

    def _cloud_ready(self, model: Model, cloud: Cloud) -> None:
        with self._lock:
            if model is not self._model or not self.display.workspace.value or self._stop.is_set():
                return  # the robot changed, or the cloud was switched off, meanwhile
            if self._cloud is not None:
                self._cloud.remove()
            self._cloud = self._server.scene.add_point_cloud(
                "/workspace", cloud.points, cloud.colors, point_size=0.1 * cloud.voxel, point_shape="circle"
            )

    def _slid(self, q: Array) -> None:
        with self._lock:
            if self._model is not None and q.shape == (self._model.dof,):
                self._draw(q)

    def _apply_codes(self, codes: str) -> None:
        try:
            self.set_codes(codes)
        except ModmanError as exc:
            self.robot_panel.error(str(exc))

    def _edit(self, action: Any) -> None:
        try:
            action()
        except ModmanError as exc:
            self.robot_panel.error(str(exc))

    def _gui_attach(self, slot: Slot, module_id: str, port: int, offset_deg: int) -> None:
        self._edit(lambda: self.attach(slot, module_id, port=port, offset_deg=offset_deg))

    def _gui_offset(self, offset_deg: int) -> None:
        if self._last_attached is not None:
            instance = self._last_attached
            self._edit(lambda: self.set_offset(instance, offset_deg))

    def _gui_remove(self, instance: int) -> None:
        self._edit(lambda: self.remove(instance))

    def _gui_undo(self) -> None:
        self._edit(self.undo)

    def _run(self) -> None:
        ticker = Ticker(self._fps)
        while ticker.wait(self._stop):
            try:
                with self._lock:
                    self._redraw()
            except Exception as exc:  # a drawing bug must not freeze the viewer for good
                self._warn.warning("redraw", f"viewer: redraw failed: {shown(exc, 300)}")

    def _redraw(self) -> None:
        if self._client is not None:
            self._follow()
        elif self.sliders is not None and self.sliders.animate.value and self._model is not None:
            if self._animation is None:
                self._animation = ScriptedSource(self._model.codes, catalog=self._catalog, amplitude=0.6)
            snap = self._animation.snapshot()
            if snap.q.shape == (self._model.dof,):
                self.sliders.set_values(snap.q)
                self._draw(snap.q)

    def _follow(self) -> None:
        assert self._client is not None
        state = self._client.state
        now = time.monotonic()
        if state is not None and state is not self._state:
            if state.model is not self._model:
                self._show_model(state.model)
            self._state = state
            self._draw(np.array(state.q), state.t, None if state.q_ref is None else np.array(state.q_ref))
        world = self._client.world
        if world is not self._world_shown:
            self._follow_world(world)
        if now - self._last_push >= 0.1:
            self._last_push = now
            if self.plots is not None:
                self.plots.push()
            s = self._client.stats
            link = "connected to" if s.connected else "reconnecting to"
            problem = f" · last problem: {s.last_error}" if s.last_error and not s.connected else ""
            self.robot_panel.status.content = (
                f"Stream: {link} `{self._client.address}` · {s.joint_frames} frames · {s.lost} lost · "
                f"{s.dropped} bad · {s.connections} connections{problem}"
            )

    def _follow_world(self, world: Any) -> None:
        """Draw what changed of the stream's world (a :class:`~modman.stream.WorldState` or None;
        caller holds the lock)."""
        from modman.viz.pickplace import PickPlaceView

        shown, self._world_shown = self._world_shown, world
        new = shown is None or world is None or world.world is not shown.world
        if new and self._world_view is not None:
            self._world_view.remove()  # another world (or none): its shapes and its picture go
            self._world_view = None
        if world is None or world.world.empty:
            return
        view = self._world_view
        if view is None:
            # the camera's picture at the top of the panel while the stream has a world (our
            # choice: it is what changes during a trial; the folder goes when the world does)
            view = PickPlaceView(self._server, order=0.5)
            view.show_shapes(world.world.fixtures, world.world.objects)
            self._world_view = view  # published drawn (world_view is read from other threads)
        if world.poses and (new or world.poses is not shown.poses):
            view.set_object_poses(world.poses)
        if world.image is not None and (new or world.image is not shown.image):
            rgb = _decoded(world.image)
            if rgb is None:
                self._warn.warning(
                    "image", "viewer: dropped a stream picture that does not decode to its size"
                )
            else:
                view.show_picture(rgb, caption=world.image.caption)


def _decoded(image: Any) -> NDArray[np.uint8] | None:
    """The ``(H, W, 3)`` pixels of a stream :class:`~modman.stream.wire.Image`, or None when its
    data is no picture of its stated size (checked before the pixels are decoded)."""
    import io

    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(image.data), formats=[image.format.upper()]) as pic:
            if pic.size != (image.width, image.height):
                return None
            return np.asarray(pic.convert("RGB"), dtype=np.uint8)
    except (UnidentifiedImageError, OSError, ValueError, SyntaxError):
        return None


def _check_arguments(
    codes: object,
    connect: object,
    catalog: object,
    host: object,
    port: object,
    fps: object,
    workspace_samples: object,
    trail_s: object,
    label: object,
) -> None:
    """The checks of :class:`Viewer`'s arguments, all made before anything starts."""
    if codes is not None and not isinstance(codes, str | Assembly):
        raise ConfigurationError(f"codes must be connection codes or an Assembly, got {type(codes).__name__}")
    if connect is not None and not isinstance(connect, str | tuple):
        raise ConfigurationError(f"connect must be 'host:port' or (host, port), got {type(connect).__name__}")
    as_catalog(catalog)
    if not isinstance(host, str) or not host:
        raise ConfigurationError(f"host must be an address such as '127.0.0.1', got {shown(host)}")
    if isinstance(port, bool) or not isinstance(port, int | np.integer) or not 0 <= port <= 65535:
        raise ConfigurationError(
            f"port must be an integer in [0, 65535] (0: any free port), got {shown(port)}"
        )
    # the redraw thread's Ticker refuses 0: the viewer would start and never redraw
    if not is_finite_real(fps) or not 0.0 < fps <= MAX_FPS:
        raise ConfigurationError(f"fps must be a number of Hz in (0, {MAX_FPS:g}], got {shown(fps)}")
    if not is_finite_real(trail_s) or not 0.0 <= trail_s <= MAX_TRAIL_S:
        raise ConfigurationError(
            f"trail_s must be a number of seconds in [0, {MAX_TRAIL_S:g}], got {shown(trail_s)}"
        )
    if (
        isinstance(workspace_samples, bool)
        or not isinstance(workspace_samples, int | np.integer)
        or not 1 <= workspace_samples <= MAX_WORKSPACE_SAMPLES
    ):
        raise ConfigurationError(
            f"workspace_samples must be an integer in [1, {MAX_WORKSPACE_SAMPLES}], "
            f"got {shown(workspace_samples)}"
        )
    if not isinstance(label, str):
        raise ConfigurationError(f"label must be a string, got {type(label).__name__}")
