"""The pick-and-place world in the viewer: table, tray and objects, and the wrist camera's image.

:class:`PickPlaceView` draws into a viser server's scene (boxes for the scene's box obstacles,
boxes and cylinders for the objects) and adds a panel folder "Wrist camera" with the last colour
image (and the detections drawn over it)::

    view = PickPlaceView(viewer.server)
    view.show_world(workcell, objects)                 # fixtures and objects at their start poses
    view.set_object_poses({"object0": T, ...})         # move objects (e.g. from the simulation)
    view.show_image(result.image, result.scan)         # the camera's picture in the panel

:class:`LiveTrial` is a :class:`modman.pickplace.trial.Observer` that shows a running trial in a
standalone :class:`~modman.viz.Viewer` of the arm: the world when it is built, the camera's
picture when it is taken, and every run of the arm replayed at the wall clock's pace::

    with Viewer(DEFAULT_CODES) as viewer:
        run_trials(model, trials=3, observer=LiveTrial(viewer))
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import so3
from modman.errors import ConfigurationError
from modman.perception.camera import RGBDImage
from modman.perception.segment import Scan
from modman.pickplace.world import TABLE_RGBA, TRAY_RGBA, ObjectSpec, Workcell
from modman.scene import Box

__all__ = ["LiveTrial", "PickPlaceView", "annotated"]

Array = NDArray[np.float64]


def _rgb(rgba: ArrayLike) -> tuple[int, int, int]:
    c = np.clip(np.asarray(rgba, dtype=np.float64)[:3], 0.0, 1.0)
    return (int(255 * c[0]), int(255 * c[1]), int(255 * c[2]))


def annotated(image: RGBDImage, scan: Scan | None) -> NDArray[np.uint8]:
    """``(H, W, 3)`` the colour image with each detection's pixels outlined in green."""
    out = np.array(image.rgb)
    if scan is None:
        return out
    lab = np.asarray(scan.labels)
    edge = np.zeros(lab.shape, dtype=bool)
    edge[1:, :] |= lab[1:, :] != lab[:-1, :]
    edge[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    out[edge & (lab > 0)] = (0, 255, 0)
    return out


class PickPlaceView:
    """Table, tray, objects and the camera image in a viser server.

    Args:
        server: The ``viser.ViserServer`` (e.g. :attr:`modman.viz.Viewer.server`).
        root: Scene-tree name of the world.
    """

    def __init__(self, server: Any, *, root: str = "/pickplace") -> None:
        self._server = server
        self._root = root
        self._objects: dict[str, Any] = {}
        self._fixtures: list[Any] = []
        with server.gui.add_folder("Wrist camera"):
            self._caption = server.gui.add_markdown("No image yet.")
            self._image = server.gui.add_image(
                np.zeros((48, 64, 3), dtype=np.uint8), label="RGB", format="jpeg"
            )

    @property
    def object_handles(self) -> Mapping[str, Any]:
        """The objects' scene handles by name (their ``position`` and ``wxyz``)."""
        return dict(self._objects)

    @property
    def image_handle(self) -> Any:
        """The panel's image handle (its ``image`` is the last picture shown)."""
        return self._image

    def show_world(self, workcell: Workcell, objects: Sequence[ObjectSpec]) -> None:
        """Draw the fixtures (their box obstacles) and the objects at their start poses."""
        if not isinstance(workcell, Workcell):
            raise ConfigurationError(f"workcell must be a Workcell, got {type(workcell).__name__}")
        scene = self._server.scene
        for handle in [*self._fixtures, *self._objects.values()]:
            handle.remove()
        self._fixtures, self._objects = [], {}
        for ob in workcell.scene.obstacles:
            if not isinstance(ob, Box):
                continue  # spheres, capsules and meshes are the planners' (the viewer's scene shows boxes)
            colour = TABLE_RGBA if ob.name == "table" else TRAY_RGBA
            self._fixtures.append(
                scene.add_box(
                    f"{self._root}/fixtures/{ob.name}",
                    dimensions=tuple(2.0 * ob.half_extents),
                    color=_rgb(colour),
                    position=tuple(ob.center),
                )
            )
        z0 = workcell.table_height
        for o in objects:
            name = f"{self._root}/objects/{o.name}"
            pos = (float(o.xy[0]), float(o.xy[1]), z0 + 0.5 * float(o.size[2]))
            wxyz = (float(np.cos(0.5 * o.yaw)), 0.0, 0.0, float(np.sin(0.5 * o.yaw)))
            if o.kind == "box":
                h = scene.add_box(name, dimensions=tuple(o.size), color=_rgb(o.rgba), position=pos, wxyz=wxyz)
            else:
                import trimesh

                mesh = trimesh.creation.cylinder(
                    radius=0.5 * float(o.size[0]), height=float(o.size[2]), sections=32
                )
                h = scene.add_mesh_simple(
                    name,
                    vertices=mesh.vertices,
                    faces=mesh.faces,
                    color=_rgb(o.rgba),
                    position=pos,
                    wxyz=wxyz,
                )
            self._objects[o.name] = h

    def set_object_poses(self, poses: Mapping[str, ArrayLike]) -> None:
        """Move objects: ``{name: (4, 4) world pose}``."""
        for name, T in poses.items():
            handle = self._objects.get(name)
            if handle is None:
                continue
            TT = np.asarray(T, dtype=np.float64)
            handle.position = tuple(TT[:3, 3])
            handle.wxyz = tuple(so3.to_quaternion(TT[:3, :3]))

    def show_image(self, image: RGBDImage, scan: Scan | None = None, *, caption: str = "") -> None:
        """Show the camera's colour image (detections outlined) in the panel."""
        self._image.image = annotated(image, scan)
        n = 0 if scan is None else len(scan.detections)
        self._caption.content = caption or f"{n} object(s) detected"


class LiveTrial:
    """Shows a running trial in a standalone viewer of its arm (see the module docstring).

    Args:
        viewer: A standalone :class:`~modman.viz.Viewer` of the trial's arm.
        realtime: Replay each run of the arm at the wall clock's pace; else as fast as it draws.
        fps: Frames per second of simulated time drawn.
    """

    def __init__(self, viewer: Any, *, realtime: bool = True, fps: float = 30.0) -> None:
        self.viewer = viewer
        self.view = PickPlaceView(viewer.server)
        self.realtime = bool(realtime)
        self.fps = float(fps)
        self.frames = 0

    def world(self, workcell: Workcell, objects: tuple[ObjectSpec, ...]) -> None:
        self.view.show_world(workcell, objects)

    def image(self, image: RGBDImage, scan: Scan | None) -> None:
        self.view.show_image(image, scan, caption="" if scan is not None else "no table in view")

    def motion(self, period: float, q: Array, objects: Mapping[str, Array]) -> None:
        every = max(1, round(1.0 / (self.fps * period)))
        moving = {name: T for name, T in objects.items() if np.ndim(T) == 3}
        start = time.perf_counter()
        for i in range(0, len(q), every):
            self.viewer.set_q(q[i])
            self.view.set_object_poses({name: T[i] for name, T in moving.items()})
            self.frames += 1
            if self.realtime:
                ahead = i * period - (time.perf_counter() - start)
                if ahead > 0:
                    time.sleep(ahead)
        self.viewer.set_q(q[-1])
        self.view.set_object_poses({name: (T[-1] if np.ndim(T) == 3 else T) for name, T in objects.items()})
