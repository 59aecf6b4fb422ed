"""The pick-and-place world in the viewer: table, tray and objects, and the wrist camera's image.

:class:`PickPlaceView` draws into a viser server's scene (boxes for the scene's box obstacles,
boxes and cylinders for the objects) and adds a panel folder "Wrist camera" with the last colour
image (and the detections drawn over it)::

    view = PickPlaceView(viewer.server)
    view.show_world(workcell, objects)                 # fixtures and objects at their start poses
    view.set_object_poses({"object0": T, ...})         # move objects (e.g. from the simulation)
    view.show_image(result.image, result.scan)         # the camera's picture in the panel

It draws from the stream's shapes (:class:`modman.stream.wire.Shape`): :func:`world_shapes` turns
a workcell and its objects into them, and :meth:`PickPlaceView.show_shapes` is the one drawing
routine, for a trial run here (:meth:`~PickPlaceView.show_world`) and for a world received over
the stream (the viewer's follow mode); :func:`picture` encodes the annotated camera image for an
``image`` frame.

:class:`LiveTrial` is a :class:`modman.pickplace.trial.Observer` that shows a running trial in a
standalone :class:`~modman.viz.Viewer` of the arm: the world when it is built, the camera's
picture when it is taken, and every run of the arm replayed at the wall clock's pace::

    with Viewer(DEFAULT_CODES) as viewer:
        run_trials(model, trials=3, observer=LiveTrial(viewer))
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import so3, validate
from modman.errors import ConfigurationError
from modman.perception.camera import RGBDImage
from modman.perception.segment import Scan
from modman.pickplace.world import TABLE_RGBA, TRAY_RGBA, ObjectSpec, Workcell
from modman.scene import Box
from modman.stream.wire import MAX_IMAGE_BYTES, MAX_IMAGE_SIDE, Shape
from modman.typing import Array

__all__ = ["PICTURE_WIDTH", "LiveTrial", "PickPlaceView", "annotated", "picture", "world_shapes"]

PICTURE_WIDTH = 320
"""Width of the picture sent over the stream (OUR CHOICE): the SR300's 640 x 480 halved is 320 x
240, whose JPEG at quality 80 took 4.6 KiB for the demo's first trial (pure noise, the worst case,
51 KiB), well inside a 64 KiB frame after base64; 160 x 120 would blur the objects to a few pixels."""
PICTURE_QUALITY = 80
"""JPEG quality of the stream's picture (OUR CHOICE: PIL's default is 75; the outlines stay crisp)."""


def _rgb(rgba: ArrayLike) -> tuple[int, int, int]:
    c = np.clip(np.asarray(rgba, dtype=np.float64)[:3], 0.0, 1.0)
    return (int(255 * c[0]), int(255 * c[1]), int(255 * c[2]))


def annotated(image: RGBDImage, scan: Scan | None, *, thickness: int = 1) -> NDArray[np.uint8]:
    """``(H, W, 3)`` the colour image with each detection's pixels outlined in green.

    The outline is a detection's pixels next to a pixel of another label, widened into the
    detection to ``thickness`` pixels (so that it survives downsampling by that factor).
    """
    out = np.array(image.rgb)
    if scan is None:
        return out
    lab = np.asarray(scan.labels)
    edge = np.zeros(lab.shape, dtype=bool)
    edge[1:, :] |= lab[1:, :] != lab[:-1, :]
    edge[:, 1:] |= lab[:, 1:] != lab[:, :-1]
    if thickness > 1:
        from scipy.ndimage import binary_dilation

        edge = binary_dilation(edge, iterations=thickness - 1)
    out[edge & (lab > 0)] = (0, 255, 0)
    return out


def _pose(xyz: ArrayLike, wxyz: ArrayLike) -> tuple[float, ...]:
    return (*np.asarray(xyz, dtype=np.float64).tolist(), *np.asarray(wxyz, dtype=np.float64).tolist())


def world_shapes(
    workcell: Workcell, objects: Sequence[ObjectSpec]
) -> tuple[tuple[Shape, ...], tuple[Shape, ...]]:
    """The fixtures (the scene's boxes) and the objects at their start poses, as stream shapes.

    Spheres, capsules and meshes of the scene are the planners' and are left out (the world
    frame carries boxes and cylinders).
    """
    if not isinstance(workcell, Workcell):
        raise ConfigurationError(f"workcell must be a Workcell, got {type(workcell).__name__}")
    fixtures = tuple(
        Shape(
            ob.name,
            "box",
            tuple((2.0 * ob.half_extents).tolist()),
            _pose(ob.center, (1.0, 0.0, 0.0, 0.0)),
            tuple(float(c) for c in (TABLE_RGBA if ob.name == "table" else TRAY_RGBA)),
        )
        for ob in workcell.scene.obstacles
        if isinstance(ob, Box)
    )
    z0 = workcell.table_height
    shapes = tuple(
        Shape(
            o.name,
            o.kind,
            tuple(o.size.tolist()),
            _pose(
                (o.xy[0], o.xy[1], z0 + 0.5 * float(o.size[2])),
                (math.cos(0.5 * o.yaw), 0.0, 0.0, math.sin(0.5 * o.yaw)),
            ),
            tuple(np.clip(o.rgba, 0.0, 1.0).tolist()),
        )
        for o in objects
    )
    return fixtures, shapes


def picture(image: RGBDImage, scan: Scan | None, *, width: int = PICTURE_WIDTH) -> tuple[bytes, int, int]:
    """The annotated colour image (:func:`annotated`) downsampled to ``width`` pixels across (the
    aspect kept; PIL's Lanczos filter) as JPEG: ``(data, width, height)``.

    The JPEG is at most :data:`~modman.stream.wire.MAX_IMAGE_BYTES` (an ``image`` frame's limit):
    a picture too detailed for that at :data:`PICTURE_QUALITY` is written at lower qualities
    (60, 40, 20), then at half the size, until it fits (the demo's first trial took 4.6 KiB at
    quality 80, pure noise 51 KiB). Outlines are drawn as thick as the downsampling factor, so
    they survive it.
    """
    import io

    from PIL import Image

    validate.integer(width, "width", low=8, high=MAX_IMAGE_SIDE)
    rgb = np.asarray(image.rgb)
    out = Image.fromarray(annotated(image, scan, thickness=max(1, -(-rgb.shape[1] // width))))
    while True:
        if width < out.width:
            out = out.resize((width, max(1, round(out.height * width / out.width))), Image.Resampling.LANCZOS)
        for quality in (PICTURE_QUALITY, 60, 40, 20):
            buf = io.BytesIO()
            out.save(buf, format="JPEG", quality=quality)
            if buf.tell() <= MAX_IMAGE_BYTES:
                return buf.getvalue(), out.width, out.height
        width = out.width // 2  # 8 x 6 pixels always fit


_MARKDOWN = str.maketrans({c: "\\" + c for c in "\\`*_[]!#|~"} | {"<": "&lt;", ">": "&gt;", "&": "&amp;"})


def plain_markdown(text: str) -> str:
    """``text`` escaped so that a markdown element shows it as it is (a caption from the network
    must not become a link, an image fetched from elsewhere, or HTML)."""
    return text.translate(_MARKDOWN)


class PickPlaceView:
    """Table, tray, objects and the camera image in a viser server.

    Args:
        server: The ``viser.ViserServer`` (e.g. :attr:`modman.viz.Viewer.server`).
        root: Scene-tree name of the world.
        order: Where the "Wrist camera" folder goes in the panel (viser's ``order``: the first
            element has 1); ``None``: after what is there.
    """

    def __init__(self, server: Any, *, root: str = "/pickplace", order: float | None = None) -> None:
        self._server = server
        self._root = root
        self._objects: dict[str, Any] = {}
        self._fixtures: list[Any] = []
        self._folder = server.gui.add_folder("Wrist camera", order=order)
        with self._folder:
            self._caption_text = "No image yet."
            self._caption = server.gui.add_markdown(self._caption_text)
            self._image = server.gui.add_image(
                np.zeros((48, 64, 3), dtype=np.uint8), label="RGB", format="jpeg"
            )

    @property
    def object_handles(self) -> Mapping[str, Any]:
        """The objects' scene handles by name (their ``position`` and ``wxyz``)."""
        return dict(self._objects)

    @property
    def fixture_handles(self) -> tuple[Any, ...]:
        """The fixtures' scene handles, in the order drawn."""
        return tuple(self._fixtures)

    @property
    def image_handle(self) -> Any:
        """The panel's image handle (its ``image`` is the last picture shown)."""
        return self._image

    @property
    def caption(self) -> str:
        """The caption of the picture shown (as given; the panel shows it escaped, as plain text)."""
        return self._caption_text

    def show_world(self, workcell: Workcell, objects: Sequence[ObjectSpec]) -> None:
        """Draw the fixtures (their box obstacles) and the objects at their start poses."""
        self.show_shapes(*world_shapes(workcell, objects))

    def show_shapes(self, fixtures: Sequence[Shape], objects: Sequence[Shape]) -> None:
        """Draw fixtures and objects (boxes and cylinders, see :class:`~modman.stream.wire.Shape`),
        replacing what was drawn; no shapes at all leaves the scene empty."""
        scene = self._server.scene
        self._clear_scene()
        for sh in fixtures:
            self._fixtures.append(self._add(scene, f"{self._root}/fixtures/{sh.name}", sh))
        for sh in objects:
            self._objects[sh.name] = self._add(scene, f"{self._root}/objects/{sh.name}", sh)

    @staticmethod
    def _add(scene: Any, name: str, sh: Shape) -> Any:
        pos, wxyz = tuple(sh.pose[:3]), tuple(sh.pose[3:])
        if sh.kind == "box":
            return scene.add_box(
                name, dimensions=tuple(sh.size), color=_rgb(sh.rgba), position=pos, wxyz=wxyz
            )
        import trimesh

        mesh = trimesh.creation.cylinder(
            radius=0.5 * float(sh.size[0]), height=float(sh.size[2]), sections=32
        )
        return scene.add_mesh_simple(
            name, vertices=mesh.vertices, faces=mesh.faces, color=_rgb(sh.rgba), position=pos, wxyz=wxyz
        )

    def _clear_scene(self) -> None:
        for handle in [*self._fixtures, *self._objects.values()]:
            handle.remove()
        self._fixtures, self._objects = [], {}

    def remove(self) -> None:
        """Remove the world from the scene and the "Wrist camera" folder from the panel."""
        self._clear_scene()
        self._folder.remove()

    def set_object_poses(self, poses: Mapping[str, ArrayLike]) -> None:
        """Move objects: ``{name: (4, 4) world pose or (x, y, z, qw, qx, qy, qz)}`` (unknown names
        are ignored)."""
        for name, T in poses.items():
            handle = self._objects.get(name)
            if handle is None:
                continue
            TT = np.asarray(T, dtype=np.float64)
            if TT.shape == (7,):
                handle.position = tuple(TT[:3])
                handle.wxyz = tuple(TT[3:] / np.linalg.norm(TT[3:]))
            else:
                handle.position = tuple(TT[:3, 3])
                handle.wxyz = tuple(so3.to_quaternion(TT[:3, :3]))

    def show_image(self, image: RGBDImage, scan: Scan | None = None, *, caption: str = "") -> None:
        """Show the camera's colour image (detections outlined) in the panel."""
        n = 0 if scan is None else len(scan.detections)
        self.show_picture(annotated(image, scan), caption=caption or f"{n} object(s) detected")

    def show_picture(self, rgb: ArrayLike, *, caption: str = "") -> None:
        """Show an ``(H, W, 3)`` uint8 colour picture (e.g. received over the stream) in the panel."""
        arr = np.asarray(rgb)
        if arr.ndim != 3 or arr.shape[2] != 3 or arr.dtype != np.uint8:
            raise ConfigurationError(f"a picture must be (H, W, 3) uint8, got {arr.shape} {arr.dtype}")
        self._image.image = arr
        self._caption_text = caption
        self._caption.content = plain_markdown(caption)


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
