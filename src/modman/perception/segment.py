"""Objects on a table from one depth image: plane removal, segmentation, box and cylinder fits.

:func:`detect` takes an :class:`~modman.perception.camera.RGBDImage` and the camera's pose in the
world (from the model's forward kinematics of the measured joints) and returns a :class:`Scan`:

1. **Table plane** by RANSAC (scikit-learn's ``RANSACRegressor``, a tested implementation with a
   seeded sampler, on a subsample of the valid pixels), the depth regressed as a plane
   ``z = a x + b y + c`` in the camera frame, then refitted by total least squares (SVD) on its
   inliers. Regressing ``z`` needs the camera to look at the table rather than along it: OUR
   CHOICE, a view within 60 deg of the table's normal (else :class:`PerceptionError`).
2. **Segmentation**: pixels more than ``min_height`` above the plane, grouped by 8-connected
   components on the image grid (``scipy.ndimage.label``: the depth image is already a grid, so
   its neighbourhoods are exact and linear in the pixels, where DBSCAN on the points would need a
   radius search); components under ``min_pixels`` are dropped.
3. **Fit** per component, in the table frame (origin on the plane, ``z`` its normal): the top face
   is the band of points within ``top_band`` of the component's 90th height percentile; its
   height ``h`` is their median. The footprint is the top face's points projected on the plane:
   its minimum-area rectangle (``trimesh.bounds.oriented_bounds_2D``) and convex hull
   (``scipy.spatial.ConvexHull``); a hull filling less than ``circle_fill`` of its rectangle is a
   cylinder (a disk fills ``pi / 4 = 0.785`` of its square, a rectangle all of it), diameter
   ``2 sqrt(A_hull / pi)``. Each extent is widened by one pixel's footprint (``z / f``) because
   the outermost pixel centres lie half a pixel inside the true edge on each side. The object's
   centre is the footprint's centre raised by ``h / 2``, its yaw the rectangle's long axis
   (boxes; 0 for cylinders) about the table normal.

Everything is computed from the images; the simulator's ground truth is used only to score.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike, NDArray

from modman import validate
from modman.perception.camera import PerceptionError, RGBDImage
from modman.typing import Array

__all__ = ["Detection", "PerceptionOptions", "Plane", "Scan", "detect"]

Kind = Literal["box", "cylinder"]


def _ro(a: ArrayLike) -> Array:
    out = np.array(a, dtype=np.float64)
    out.setflags(write=False)
    return out


@dataclass(frozen=True, slots=True, kw_only=True)
class PerceptionOptions:
    """How :func:`detect` segments and fits (all OUR CHOICE, for the SR300 model at 0.3-0.8 m).

    Attributes:
        plane_threshold: RANSAC inlier distance from the plane (m): about 4 sigma of the depth
            noise at 0.5 m.
        plane_samples: Pixels subsampled for RANSAC (the refit uses every inlier).
        plane_trials: RANSAC iterations.
        min_plane_fraction: Least share of the valid pixels the table must hold.
        min_height: Height above the plane (m) from which a pixel belongs to an object.
        min_pixels: Smallest object (pixels): about 1.5 cm x 1.5 cm at 0.5 m.
        top_band: Half-width of the top face's height band (m).
        circle_fill: Hull-to-rectangle area ratio below which a footprint is a cylinder.
        max_tilt_deg: Largest angle between the view axis and the table normal.
        seed: RANSAC's seed.

    Raises:
        PerceptionError: A value of the wrong type or out of range.
    """

    plane_threshold: float = validate.number_field(0.004, low=0.0, low_open=True, high=1.0)
    plane_samples: int = validate.integer_field(4000, low=10, high=10**6)
    plane_trials: int = validate.integer_field(100, low=1, high=10**5)
    min_plane_fraction: float = validate.number_field(0.2, low=0.0, high=1.0)
    min_height: float = validate.number_field(0.008, low=0.0, low_open=True, high=1.0)
    min_pixels: int = validate.integer_field(200, low=3)
    top_band: float = validate.number_field(0.004, low=0.0, low_open=True, high=1.0)
    circle_fill: float = validate.number_field(0.9, low=0.785, high=1.0)
    max_tilt_deg: float = validate.number_field(60.0, low=0.0, high=89.0)
    seed: int = validate.integer_field(0, low=0, high=2**32 - 1)

    def __post_init__(self) -> None:
        validate.check_fields(self, error=PerceptionError)


@dataclass(frozen=True, slots=True)
class Plane:
    """A plane ``n . p + d = 0`` with unit normal ``n`` toward the camera (in some frame).

    Attributes:
        normal: ``(3,)`` unit normal (read-only).
        offset: ``d`` (m).
        inliers: Pixels within the RANSAC threshold.
    """

    normal: Array
    offset: float
    inliers: int

    def height(self, points: ArrayLike) -> Array:
        """Signed distance of ``(..., 3)`` points from the plane, positive on the normal's side."""
        out: Array = np.asarray(points, dtype=np.float64) @ self.normal + self.offset
        return out

    def transformed(self, T: ArrayLike) -> Plane:
        """The same plane in another frame, given ``T`` mapping this frame's points into it."""
        TT = np.asarray(T, dtype=np.float64)
        n = TT[:3, :3] @ self.normal
        return Plane(normal=_ro(n), offset=float(self.offset - n @ TT[:3, 3]), inliers=self.inliers)


@dataclass(frozen=True, slots=True)
class Detection:
    """One object on the table.

    Attributes:
        kind: ``"box"`` or ``"cylinder"``.
        center_cam: ``(3,)`` centre in the camera's optical frame (m).
        center_world: ``(3,)`` centre in the world (m).
        size: ``(3,)`` length (long side), width (short side) and height (m); a cylinder's first
            two are its diameter.
        yaw: Angle of the long side about the world z axis (rad, in ``(-pi/2, pi/2]``; 0 for a
            cylinder).
        pixels: Image pixels of the object.
        color: ``(3,)`` mean colour of its top face (0..1 RGB).
        truncated: The object touches the image border (its size and centre are then partial).
    """

    kind: Kind
    center_cam: Array
    center_world: Array
    size: Array
    yaw: float
    pixels: int
    color: Array
    truncated: bool


@dataclass(frozen=True, slots=True)
class Scan:
    """What :func:`detect` found in one image.

    Attributes:
        plane_cam: The table plane in the camera frame.
        plane_world: The table plane in the world.
        detections: The objects, largest first.
        labels: ``(H, W)`` int32 image of component labels (0 table or no data; ``k`` for
            ``detections[k - 1]``), read-only.
        T_world_cam: ``(4, 4)`` the camera pose used.
    """

    plane_cam: Plane
    plane_world: Plane
    detections: tuple[Detection, ...]
    labels: NDArray[np.int32]
    T_world_cam: Array


def fit_plane(points: Array, options: PerceptionOptions) -> tuple[Plane, NDArray[np.bool_]]:
    """RANSAC plane through camera-frame points; returns it (normal toward the camera) and its inliers.

    Raises:
        PerceptionError: Too few points, no plane holding ``min_plane_fraction`` of them, or a plane
            seen at more than ``max_tilt_deg``.
    """
    from sklearn.linear_model import LinearRegression, RANSACRegressor

    n_pts = len(points)
    if n_pts < 100:
        raise PerceptionError(f"the camera sees nothing: {n_pts} valid depth pixels (at least 100 needed)")
    rng = np.random.default_rng(options.seed)
    sub = (
        points
        if n_pts <= options.plane_samples
        else points[rng.choice(n_pts, options.plane_samples, replace=False)]
    )
    ransac = RANSACRegressor(
        LinearRegression(),
        residual_threshold=options.plane_threshold,
        max_trials=options.plane_trials,
        random_state=options.seed,
    )
    try:
        ransac.fit(sub[:, :2], sub[:, 2])
    except ValueError as exc:  # no consensus set at all
        raise PerceptionError(f"no table plane in the depth image: {str(exc).splitlines()[0]}") from None
    a, b = ransac.estimator_.coef_
    c = float(ransac.estimator_.intercept_)
    # the regressed plane z = a x + b y + c selects the inliers among all points ...
    resid = np.abs(points[:, 2] - (a * points[:, 0] + b * points[:, 1] + c)) / math.sqrt(a * a + b * b + 1.0)
    inl = resid < options.plane_threshold
    if inl.sum() < max(3, options.min_plane_fraction * n_pts):
        raise PerceptionError(
            f"no table plane in the depth image: the best plane holds {inl.sum()} of {n_pts} valid pixels"
        )
    # ... and total least squares on them gives the plane (errors are along the view, not along z)
    P = points[inl]
    centroid = P.mean(axis=0)
    _, _, vt = np.linalg.svd(P - centroid, full_matrices=False)
    n = vt[2]
    if n[2] > 0.0:  # toward the camera: the camera looks along +z
        n = -n
    tilt = math.degrees(math.acos(min(1.0, abs(float(n[2])))))
    if tilt > options.max_tilt_deg:
        raise PerceptionError(
            f"the table is seen at {tilt:.0f} deg from its normal (at most {options.max_tilt_deg:g})"
        )
    return Plane(normal=_ro(n), offset=float(-n @ centroid), inliers=int(inl.sum())), inl


def detect(image: RGBDImage, T_world_cam: ArrayLike, *, options: PerceptionOptions | None = None) -> Scan:
    """Find the objects on a table in one RGB-D image (see the module docstring for the method).

    Args:
        image: The image.
        T_world_cam: ``(4, 4)`` pose of the camera's optical frame in the world (from FK).
        options: Thresholds (:class:`PerceptionOptions`).

    Returns:
        The :class:`Scan` (possibly with no detections).

    Raises:
        PerceptionError: Bad arguments, or no table in view (see :func:`fit_plane`).
    """
    from scipy import ndimage

    if not isinstance(image, RGBDImage):
        raise PerceptionError(f"image must be an RGBDImage, got {type(image).__name__}")
    opts = options if options is not None else PerceptionOptions()
    if not isinstance(opts, PerceptionOptions):
        raise PerceptionError(f"options must be PerceptionOptions, got {type(opts).__name__}")
    T = validate.array(T_world_cam, "T_world_cam", (4, 4), error=PerceptionError)
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0 or np.any(T[3] != (0, 0, 0, 1)):
        raise PerceptionError(
            "T_world_cam must be a rigid transform (orthonormal rotation, last row 0 0 0 1)"
        )
    pts, rows, cols = image.points()
    plane, _ = fit_plane(pts, opts)
    h = plane.height(pts)
    above = h > opts.min_height
    mask = np.zeros(image.depth.shape, dtype=bool)
    mask[rows[above], cols[above]] = True
    labels, count = ndimage.label(mask, structure=np.ones((3, 3), dtype=int))
    # per pixel: its point index, to gather each component's points
    index = np.full(image.depth.shape, -1, dtype=np.int64)
    index[rows, cols] = np.arange(len(pts))
    # table frame: origin on the plane, z the normal, x the camera x projected on the plane
    n = plane.normal
    ex = np.array([1.0, 0.0, 0.0]) - n[0] * n
    if np.linalg.norm(ex) < 1e-6:
        ex = np.array([0.0, 1.0, 0.0]) - n[1] * n
    ex /= np.linalg.norm(ex)
    ey = np.cross(n, ex)
    origin = -plane.offset * n
    found: list[tuple[int, Detection]] = []
    sizes = ndimage.sum_labels(np.ones_like(labels), labels, index=np.arange(1, count + 1)) if count else []
    H, W = image.depth.shape
    out_labels = np.zeros(image.depth.shape, dtype=np.int32)
    kept: list[int] = []
    for lab, npx in zip(range(1, count + 1), sizes, strict=True):
        if npx < opts.min_pixels:
            continue
        sel = labels == lab
        ids = index[sel]
        ids = ids[ids >= 0]
        P = pts[ids]
        d = _fit(P, h[ids], n, ex, ey, origin, image, rows[ids], cols[ids], opts, T)
        if d is None:
            continue
        r, c = np.nonzero(sel)
        truncated = bool(r.min() == 0 or c.min() == 0 or r.max() == H - 1 or c.max() == W - 1)
        d = _replace_truncated(d, truncated)
        found.append((int(npx), d))
        kept.append(lab)
    order = np.argsort([-f[0] for f in found], kind="stable")
    detections = tuple(found[i][1] for i in order)
    for new, i in enumerate(order, start=1):
        out_labels[labels == kept[i]] = new
    out_labels.setflags(write=False)
    return Scan(
        plane_cam=plane,
        plane_world=plane.transformed(T),
        detections=detections,
        labels=out_labels,
        T_world_cam=_ro(T),
    )


def _replace_truncated(d: Detection, truncated: bool) -> Detection:
    from dataclasses import replace

    return replace(d, truncated=truncated)


def _fit(
    P: Array,
    h: Array,
    n: Array,
    ex: Array,
    ey: Array,
    origin: Array,
    image: RGBDImage,
    rows: NDArray[np.intp],
    cols: NDArray[np.intp],
    opts: PerceptionOptions,
    T: Array,
) -> Detection | None:
    """Box or cylinder fit of one component's camera-frame points ``P`` (heights ``h``)."""
    import trimesh
    from scipy.spatial import ConvexHull, QhullError

    h90 = float(np.percentile(h, 90))
    top = np.abs(h - h90) < opts.top_band
    if top.sum() < 10:
        return None
    height = float(np.median(h[top]))
    Q = P[top] - origin
    uv = np.column_stack([Q @ ex, Q @ ey])
    try:
        to_center, extents = trimesh.bounds.oriented_bounds_2D(uv)
        hull_area = float(ConvexHull(uv).volume)  # a 2D hull's "volume" is its area
    except (QhullError, ValueError):  # degenerate (collinear) top face
        return None
    # centre of the rectangle in (u, v): invert the 2D transform that centres it at the origin
    M = np.asarray(to_center, dtype=np.float64)
    c_uv = np.linalg.solve(M[:2, :2], -M[:2, 2])
    pixel = float(np.median(P[top, 2])) / image.intrinsics.f  # one pixel's footprint on the top face
    ext = np.asarray(extents, dtype=np.float64)
    fill = hull_area / max(float(ext[0] * ext[1]), 1e-12)
    kind: Kind
    if fill < opts.circle_fill:
        kind = "cylinder"
        dia = 2.0 * math.sqrt(hull_area / math.pi) + pixel
        # a disk's rectangle is its bounding square: its centre is the disk's centre
        size = np.array([dia, dia, height])
        yaw_uv = 0.0
    else:
        kind = "box"
        long_axis = 0 if ext[0] >= ext[1] else 1
        # the rectangle's axes in (u, v) are the rows of the transform's rotation
        axis = M[long_axis, :2]
        yaw_uv = math.atan2(float(axis[1]), float(axis[0]))
        size = np.array([ext.max() + pixel, ext.min() + pixel, height])
    center_cam = origin + c_uv[0] * ex + c_uv[1] * ey + 0.5 * height * n
    R, t = T[:3, :3], T[:3, 3]
    center_world = R @ center_cam + t
    if kind == "box":
        # the long axis as a world direction, its angle about world z (the table is level in use)
        d_world = R @ (math.cos(yaw_uv) * ex + math.sin(yaw_uv) * ey)
        yaw = _wrap_half_turn(math.atan2(float(d_world[1]), float(d_world[0])))
    else:
        yaw = 0.0
    color = image.rgb[rows[top], cols[top]].mean(axis=0) / 255.0
    return Detection(
        kind=kind,
        center_cam=_ro(center_cam),
        center_world=_ro(center_world),
        size=_ro(size),
        yaw=yaw,
        pixels=len(P),
        color=_ro(color),
        truncated=False,
    )


def _wrap_half_turn(a: float) -> float:
    """An axis angle (a box is symmetric by a half turn) into ``(-pi/2, pi/2]``."""
    a = math.remainder(a, math.pi)
    return a if a > -math.pi / 2 else a + math.pi
