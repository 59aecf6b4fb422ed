"""An SR300-like RGB-D camera rendered offscreen by MuJoCo, with depth noise and quantisation.

**Intrinsics** (:data:`SR300`): 640 x 480 pixels (the SR300's VGA depth stream, Zabatani et al.,
"Intel RealSense SR300 Coded Light Depth Camera", IEEE TPAMI 42(10), 2020), a vertical field of
view of 54 deg (librealsense's camera specifications, doc/camera_specs.md: depth FoV 68 x 54 deg;
with square pixels the horizontal field is then 68.4 deg), a depth range of 0.2-1.5 m (the same
table's indoor range) and a depth unit of 0.125 mm (the paper above: "0.125 mm depth
resolution"). Depth and colour are rendered from one viewpoint, i.e. registered as librealsense's
``align`` would deliver them (the real SR300's colour sensor is 1080p with its own field of view:
OUR CHOICE to render both at the depth stream's resolution).

**Depth model** (:class:`DepthNoise`, OUR ESTIMATE): MuJoCo's depth is exact, so each valid pixel
gets Gaussian noise of standard deviation ``sigma(z) = k z^2`` (the quadratic growth of
triangulation error; ``k = 0.004 / m`` gives 1 mm at 0.5 m, the order the SR300 paper reports
near its best range), is then rounded to the depth unit, and a pixel outside ``[z_min, z_max]``
reads 0 ("no data", as librealsense reports it). Colour is rendered without noise (OUR CHOICE:
perception here segments on depth and only reports colour).

**Frames.** A camera's frame is the optical one (x right, y down, z forward along the view, as
OpenCV and ROS's ``*_optical_frame``): pixel ``(row, col)`` with depth ``z`` is the point
``((col + 0.5 - cx) z / fx, (row + 0.5 - cy) z / fy, z)``. MuJoCo cameras look along their -z with
y up: :func:`add_camera` converts.

Rendering uses MuJoCo's OpenGL renderer offscreen; on a machine without a display set
``MUJOCO_GL=egl`` (Mesa's EGL renders on the CPU) before MuJoCo is first imported: importing
:mod:`modman.perception` does so unless the variable is already set.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from types import TracebackType
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import validate
from modman.errors import ModmanError
from modman.typing import Array

__all__ = ["SR300", "Camera", "CameraIntrinsics", "DepthNoise", "PerceptionError", "RGBDImage", "add_camera"]

if not os.environ.get("DISPLAY"):  # as modman/__init__.py: EGL when there is no display
    os.environ.setdefault("MUJOCO_GL", "egl")


# optical frame (x right, y down, z forward) -> MuJoCo camera frame (x right, y up, z backward)
_OPTICAL_TO_MUJOCO = np.diag([1.0, -1.0, -1.0])
_NEAR_PLANE = 0.01  # m: OpenGL's near clipping plane, well inside z_min so nothing visible is clipped


class PerceptionError(ModmanError):
    """Bad camera or perception input, or an image in which perception finds no table."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CameraIntrinsics:
    """A pinhole camera with square pixels and its depth range.

    Attributes:
        width: Image width (pixels).
        height: Image height (pixels).
        fovy_deg: Vertical field of view (deg); ``fy = fx = (height / 2) / tan(fovy / 2)``.
        z_min: Nearest valid depth (m); nearer pixels read 0.
        z_max: Farthest valid depth (m); farther pixels (and the background) read 0.
        depth_unit: Depth quantisation step (m).

    Raises:
        PerceptionError: A value of the wrong type or out of range.
    """

    width: int = validate.integer_field(640, low=8, high=4096, label="camera width")
    height: int = validate.integer_field(480, low=8, high=4096, label="camera height")
    fovy_deg: float = validate.number_field(54.0, low=1.0, high=170.0, label="camera fovy_deg")
    z_min: float = validate.number_field(0.2, low=_NEAR_PLANE, label="camera z_min")
    z_max: float = 1.5
    depth_unit: float = validate.number_field(0.000125, low=0.0, high=0.1, label="camera depth_unit")

    def __post_init__(self) -> None:
        validate.check_fields(self, error=PerceptionError)
        validate.number(
            self.z_max, "camera z_max", low=self.z_min, low_open=True, high=100.0, error=PerceptionError
        )

    @property
    def f(self) -> float:
        """Focal length in pixels (``fx = fy``)."""
        return 0.5 * self.height / math.tan(math.radians(self.fovy_deg) / 2.0)

    @property
    def cx(self) -> float:
        """Principal point, x (pixels from the left edge)."""
        return 0.5 * self.width

    @property
    def cy(self) -> float:
        """Principal point, y (pixels from the top edge)."""
        return 0.5 * self.height

    @property
    def fovx_deg(self) -> float:
        """Horizontal field of view (deg)."""
        return math.degrees(2.0 * math.atan(0.5 * self.width / self.f))

    @property
    def K(self) -> Array:
        """``(3, 3)`` camera matrix ``[[f, 0, cx], [0, f, cy], [0, 0, 1]]`` (pixel edges at integers)."""
        return np.array([[self.f, 0.0, self.cx], [0.0, self.f, self.cy], [0.0, 0.0, 1.0]])


SR300 = CameraIntrinsics()
"""The SR300's depth stream: 640 x 480, 54 deg vertical field, 0.2-1.5 m, 0.125 mm steps (sources
in the module docstring)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class DepthNoise:
    """Depth noise ``sigma(z) = k z^2`` before quantisation (OUR ESTIMATE, see the module docstring).

    Attributes:
        k: Noise coefficient (1/m): ``sigma`` is ``k z^2`` metres at depth ``z``; 0 disables noise.
    """

    k: float = validate.number_field(0.004, low=0.0, high=1.0, label="depth noise k")

    def __post_init__(self) -> None:
        validate.check_fields(self, error=PerceptionError)

    def sigma(self, z: ArrayLike) -> Array:
        """Standard deviation (m) at depth ``z`` (m)."""
        zz = np.asarray(z, dtype=np.float64)
        out: Array = self.k * zz * zz
        return out


def _readonly(a: NDArray[Any]) -> NDArray[Any]:
    a.setflags(write=False)
    return a


@dataclass(frozen=True, slots=True)
class RGBDImage:
    """One registered colour and depth image.

    Attributes:
        rgb: ``(H, W, 3)`` uint8 colour, row 0 at the top (read-only).
        depth: ``(H, W)`` depth along the optical axis (m), 0 where there is no data (read-only).
        intrinsics: The camera's intrinsics.
    """

    rgb: NDArray[np.uint8]
    depth: Array
    intrinsics: CameraIntrinsics = field(default=SR300)

    def __post_init__(self) -> None:
        k = self.intrinsics
        if not isinstance(k, CameraIntrinsics):
            raise PerceptionError(f"intrinsics must be CameraIntrinsics, got {type(k).__name__}")
        depth = validate.array(self.depth, "depth image", (k.height, k.width), error=PerceptionError)
        if np.any(depth < 0.0):
            raise PerceptionError("depth image must be >= 0 (0 = no data)")
        rgb = np.asarray(self.rgb)
        if rgb.shape != (k.height, k.width, 3) or rgb.dtype != np.uint8:
            raise PerceptionError(
                f"rgb image must be ({k.height}, {k.width}, 3) uint8, got {rgb.shape} {rgb.dtype}"
            )
        object.__setattr__(self, "depth", _readonly(np.array(depth)))
        object.__setattr__(self, "rgb", _readonly(np.array(rgb)))

    @property
    def valid(self) -> NDArray[np.bool_]:
        """``(H, W)`` True where the depth is valid."""
        out: NDArray[np.bool_] = self.depth > 0.0
        return out

    def points(
        self, mask: NDArray[np.bool_] | None = None
    ) -> tuple[Array, NDArray[np.intp], NDArray[np.intp]]:
        """Back-project valid pixels (within ``mask``) into the camera's optical frame.

        ``p = ((col + 0.5 - cx) z / f, (row + 0.5 - cy) z / f, z)``.

        Returns:
            ``(N, 3)`` points (m), and the ``(N,)`` rows and columns they come from.
        """
        sel = self.valid if mask is None else (self.valid & mask)
        rows, cols = np.nonzero(sel)
        k = self.intrinsics
        z = self.depth[rows, cols]
        pts = np.empty((len(z), 3))
        pts[:, 0] = (cols + 0.5 - k.cx) * z / k.f
        pts[:, 1] = (rows + 0.5 - k.cy) * z / k.f
        pts[:, 2] = z
        return pts, rows, cols


def add_camera(
    spec: Any,
    body: Any,
    name: str,
    T_body_cam: ArrayLike,
    intrinsics: CameraIntrinsics = SR300,
) -> Any:
    """Add a camera to a ``mujoco.MjSpec`` body, posed by its optical frame.

    Args:
        spec: The ``mujoco.MjSpec`` (its offscreen buffer is enlarged to the image size).
        body: The ``MjsBody`` that carries the camera (``spec.worldbody`` for a fixed one).
        name: Camera name.
        T_body_cam: ``(4, 4)`` pose of the optical frame (x right, y down, z forward) in the body.
        intrinsics: Its intrinsics (the field of view is set on the camera).

    Returns:
        The new ``MjsCamera``.
    """
    from modman import so3

    T = validate.array(T_body_cam, "T_body_cam", (4, 4), error=PerceptionError)
    R = T[:3, :3] @ _OPTICAL_TO_MUJOCO
    cam = body.add_camera(name=name, pos=T[:3, 3], quat=so3.to_quaternion(R))
    cam.fovy = float(intrinsics.fovy_deg)
    glob = spec.visual.global_
    glob.offwidth = max(int(glob.offwidth), intrinsics.width)
    glob.offheight = max(int(glob.offheight), intrinsics.height)
    return cam


class Camera:
    """Renders a MuJoCo camera's colour and depth and applies the depth model.

    Args:
        mj_model: The compiled ``mujoco.MjModel`` holding the camera (its ``vis.map.znear`` and
            ``zfar`` are set for the camera's range: they only affect rendering).
        camera: The camera's name.
        intrinsics: Intrinsics; must match the camera's field of view in the model.
        noise: Depth noise model.
        seed: Seed of the noise (an integer >= 0; None for a fresh one).

    Raises:
        PerceptionError: No such camera, a field of view or offscreen buffer that does not match,
            or offscreen rendering is unavailable (no OpenGL: set ``MUJOCO_GL=egl``).
    """

    def __init__(
        self,
        mj_model: Any,
        camera: str,
        *,
        intrinsics: CameraIntrinsics = SR300,
        noise: DepthNoise | None = None,
        seed: int | None = None,
    ) -> None:
        import mujoco

        if not isinstance(intrinsics, CameraIntrinsics):
            raise PerceptionError(f"intrinsics must be CameraIntrinsics, got {type(intrinsics).__name__}")
        if noise is not None and not isinstance(noise, DepthNoise):
            raise PerceptionError(f"noise must be DepthNoise, got {type(noise).__name__}")
        if seed is not None:
            seed = validate.integer(seed, "camera seed", low=0, error=PerceptionError)
        cam_id = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_CAMERA, camera)
        if cam_id < 0:
            names = [mj_model.camera(i).name for i in range(mj_model.ncam)]
            from modman.errors import one_of

            raise PerceptionError(f"no camera {camera!r} in the MuJoCo model, {one_of(names)}")
        fovy = float(mj_model.cam_fovy[cam_id])
        if abs(fovy - intrinsics.fovy_deg) > 1e-6:
            raise PerceptionError(
                f"camera {camera!r} has fovy {fovy:g} deg, the intrinsics {intrinsics.fovy_deg:g}"
            )
        extent = float(mj_model.stat.extent)
        mj_model.vis.map.znear = _NEAR_PLANE / extent
        mj_model.vis.map.zfar = 2.0 * intrinsics.z_max / extent
        self.intrinsics = intrinsics
        self.noise = noise if noise is not None else DepthNoise()
        self.name = camera
        self._rng = np.random.default_rng(seed)
        try:
            self._renderer: Any = mujoco.Renderer(mj_model, intrinsics.height, intrinsics.width)
        except ValueError as exc:  # the offscreen buffer is smaller than the image
            raise PerceptionError(f"camera {camera!r}: {str(exc).splitlines()[0]}") from None
        except Exception as exc:
            raise PerceptionError(
                f"offscreen rendering is unavailable: {str(exc).splitlines()[0]} (MuJoCo takes its OpenGL"
                " backend when first imported: set MUJOCO_GL=egl, or import modman, before mujoco)"
            ) from None
        self._mujoco = mujoco

    def capture(self, mj_data: Any) -> RGBDImage:
        """Render the current state of ``mj_data`` (call ``mj_forward`` or step it first).

        Returns:
            The :class:`RGBDImage`: colour, and depth with noise, quantisation and range applied.
        """
        r = self._renderer
        r.update_scene(mj_data, camera=self.name)
        rgb = r.render().copy()
        r.enable_depth_rendering()
        try:
            z = r.render().astype(np.float64)
        finally:
            r.disable_depth_rendering()
        return RGBDImage(rgb=rgb, depth=self.apply_depth_model(z), intrinsics=self.intrinsics)

    def apply_depth_model(self, z: ArrayLike) -> Array:
        """Noise, quantisation and range of an exact depth image ``z`` (m): the measured depth.

        ``z' = round((z + N(0, sigma(z)^2)) / unit) * unit``, and 0 where ``z'`` is outside
        ``[z_min, z_max]``.
        """
        k = self.intrinsics
        zz = np.array(z, dtype=np.float64)
        if self.noise.k > 0.0:
            zz += self._rng.standard_normal(zz.shape) * self.noise.sigma(zz)
        if k.depth_unit > 0.0:
            zz = np.round(zz / k.depth_unit) * k.depth_unit
        zz[(zz < k.z_min) | (zz > k.z_max) | ~np.isfinite(zz)] = 0.0
        return zz

    def close(self) -> None:
        """Free the renderer's OpenGL context."""
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __enter__(self) -> Camera:
        return self

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()
