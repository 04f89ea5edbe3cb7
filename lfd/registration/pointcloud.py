"""Point clouds from simulated depth cameras (PyBullet conventions), open3d I/O.

Conventions
-----------
* Camera frame is OpenCV's: x right, y down, z forward (optical axis); a
  pixel ``(u, v)`` (column, row) with metric depth ``d`` along the optical axis
  back-projects to ``d * ((u - cx) / fx, (v - cy) / fy, 1)``.
* ``extrinsic`` is the (4, 4) *world -> camera* rigid transform
  (``p_cam = R p_world + t``).
* PyBullet's ``computeViewMatrix`` returns a column-major OpenGL view matrix
  (camera looks along -z, y up) and ``computeProjectionMatrixFOV`` takes the
  *vertical* field of view; :func:`view_matrix_to_extrinsic` and
  :func:`intrinsics_from_fov` convert them.
* Lengths are metres; images are ``(height, width)`` arrays.

open3d is imported lazily (only :func:`voxel_downsample`, :func:`read_ply` and
:func:`write_ply` need it).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

__all__ = [
    "CameraIntrinsics",
    "linearize_depth",
    "intrinsics_from_fov",
    "view_matrix_to_extrinsic",
    "backproject_depth",
    "segment_by_mask",
    "color_filter",
    "voxel_downsample",
    "read_ply",
    "write_ply",
    "validate_cloud",
]


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics (pixels).

    Attributes
    ----------
    width, height : int
        Image size in pixels.
    fx, fy : float
        Focal lengths in pixels.
    cx, cy : float
        Principal point in pixels (pixel centres at integer coordinates).
    """

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @property
    def matrix(self) -> np.ndarray:
        """The (3, 3) camera matrix ``[[fx, 0, cx], [0, fy, cy], [0, 0, 1]]``."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])


def validate_cloud(points, name: str = "points", min_points: int = 4) -> np.ndarray:
    """Check a point cloud and return it as a float64 ``(n, 3)`` array.

    Parameters
    ----------
    points : array_like, shape (n, 3)
    name : str
        Name used in error messages.
    min_points : int, default 4
        Smallest acceptable number of points (a 3-D TPS needs 4 to fix its
        affine part).

    Raises
    ------
    ValueError
        For a wrong dimension, fewer than ``min_points`` points, or NaN/inf.
    """
    arr = np.asarray(points, dtype=np.float64)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"{name} must be an (n, 3) array of xyz points in metres, got shape {np.shape(points)}")
    if arr.shape[0] == 0:
        raise ValueError(f"{name} is empty: check the segmentation mask or colour filter")
    if arr.shape[0] < min_points:
        raise ValueError(
            f"{name} has only {arr.shape[0]} points, at least {min_points} are needed "
            "(use a smaller voxel size or a looser mask)"
        )
    if not np.all(np.isfinite(arr)):
        bad = int(np.sum(~np.all(np.isfinite(arr), axis=1)))
        raise ValueError(f"{name} contains {bad} points with NaN or infinite coordinates")
    return arr


def linearize_depth(zbuffer, near: float, far: float) -> np.ndarray:
    """Convert PyBullet's non-linear depth buffer to metric depth.

    Parameters
    ----------
    zbuffer : ndarray, shape (H, W)
        Depth buffer values in [0, 1] as returned by ``getCameraImage``.
    near, far : float
        Near and far clipping planes (m) of the projection matrix.

    Returns
    -------
    depth_m : ndarray, shape (H, W)
        Depth along the optical axis, ``far * near / (far - (far - near) * z)`` (m).
    """
    near = float(near)
    far = float(far)
    if not (0 < near < far):
        raise ValueError(f"need 0 < near < far, got near={near}, far={far}")
    z = np.asarray(zbuffer, dtype=np.float64)
    return far * near / (far - (far - near) * z)


def intrinsics_from_fov(width: int, height: int, fov_deg: float, pixel_origin: str = "center") -> CameraIntrinsics:
    """Intrinsics of a PyBullet camera (``computeProjectionMatrixFOV``).

    PyBullet's ``fov`` is the *vertical* field of view; pixels are square, so
    ``fx = fy = height / (2 tan(fov / 2))``.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view in degrees, in (0, 180).
    pixel_origin : {"center", "tiny"}, default "center"
        ``"center"``: the OpenGL convention (rays through pixel centres),
        ``cx = width / 2 - 0.5``, ``cy = height / 2 - 0.5``.  ``"tiny"``:
        what ``ER_TINY_RENDERER`` actually renders (rays through pixel
        corners of the flipped image), ``cx = width / 2``, ``cy = height / 2 - 1``;
        measured here on rendered planes (exact to ~2 um, while the "center"
        model is off by half a pixel, e.g. 6 mm on an 80 x 60 image at 0.8 m).
    """
    width = int(width)
    height = int(height)
    if width <= 0 or height <= 0:
        raise ValueError(f"width and height must be positive, got {width}x{height}")
    if not (0 < float(fov_deg) < 180):
        raise ValueError(f"fov_deg must be in (0, 180), got {fov_deg}")
    f = height / (2.0 * np.tan(np.deg2rad(fov_deg) / 2.0))
    if pixel_origin == "center":
        cx, cy = width / 2.0 - 0.5, height / 2.0 - 0.5
    elif pixel_origin == "tiny":
        cx, cy = width / 2.0, height / 2.0 - 1.0
    else:
        raise ValueError(f"pixel_origin must be 'center' or 'tiny', got {pixel_origin!r}")
    return CameraIntrinsics(width, height, f, f, cx, cy)


def view_matrix_to_extrinsic(view_matrix16) -> np.ndarray:
    """World -> camera transform (OpenCV axes) from a PyBullet view matrix.

    Parameters
    ----------
    view_matrix16 : sequence of 16 floats
        Column-major OpenGL view matrix (``computeViewMatrix``).

    Returns
    -------
    extrinsic : ndarray, shape (4, 4)
        ``diag(1, -1, -1, 1) @ V_gl``: maps world points to the OpenCV camera frame.
    """
    v = np.asarray(view_matrix16, dtype=np.float64).reshape(-1)
    if v.shape != (16,):
        raise ValueError(f"view_matrix16 must have 16 entries, got {v.shape[0]}")
    V = v.reshape(4, 4).T  # column-major -> row-major
    return np.diag([1.0, -1.0, -1.0, 1.0]) @ V


def backproject_depth(depth_m, intrinsics: CameraIntrinsics, extrinsic=None, mask=None) -> np.ndarray:
    """Back-project a metric depth image to 3-D points.

    Parameters
    ----------
    depth_m : ndarray, shape (H, W)
        Depth along the optical axis (m); non-finite or non-positive pixels
        are dropped.
    intrinsics : CameraIntrinsics
        Must have ``height == H`` and ``width == W``.
    extrinsic : ndarray, shape (4, 4), optional
        World -> camera transform (OpenCV axes); if given, points are
        returned in the world frame, else in the camera frame.
    mask : ndarray of bool, shape (H, W), optional
        Pixels to keep.

    Returns
    -------
    points : ndarray, shape (n, 3)
        Points in row-major pixel order (m).
    """
    d = np.asarray(depth_m, dtype=np.float64)
    h, w = intrinsics.height, intrinsics.width
    if d.shape != (h, w):
        raise ValueError(
            f"depth image has shape {d.shape} but intrinsics are for "
            f"(height, width) = ({h}, {w}); use matching intrinsics_from_fov(width, height, ...)"
        )
    keep = np.isfinite(d) & (d > 0)
    if mask is not None:
        mk = np.asarray(mask)
        if mk.shape != (h, w):
            raise ValueError(f"mask has shape {mk.shape}, expected {(h, w)}")
        keep &= mk.astype(bool)
    v, u = np.nonzero(keep)
    z = d[v, u]
    pts = np.column_stack([(u - intrinsics.cx) / intrinsics.fx * z, (v - intrinsics.cy) / intrinsics.fy * z, z])
    if extrinsic is not None:
        E = np.asarray(extrinsic, dtype=np.float64)
        if E.shape != (4, 4):
            raise ValueError(f"extrinsic must be (4, 4), got {E.shape}")
        R, t = E[:3, :3], E[:3, 3]
        pts = (pts - t) @ R  # R^T (p - t) for each row
    return pts


def segment_by_mask(seg_image, object_ids) -> np.ndarray:
    """Boolean mask of the pixels that show the given PyBullet bodies.

    Parameters
    ----------
    seg_image : ndarray of int, shape (H, W)
        PyBullet segmentation image.  With
        ``ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX`` the value is
        ``body + ((link + 1) << 24)``; the body id is recovered with
        ``seg & ((1 << 24) - 1)``.  Background pixels are ``-1``.
    object_ids : int or sequence of int
        Body unique ids to keep.

    Returns
    -------
    mask : ndarray of bool, shape (H, W)
    """
    seg = np.asarray(seg_image).astype(np.int64)
    ids = np.atleast_1d(np.asarray(object_ids, dtype=np.int64))
    body = np.where(seg >= 0, seg & ((1 << 24) - 1), -1)
    return np.isin(body, ids) & (seg >= 0)


def _rgb_to_hsv(rgb: np.ndarray) -> np.ndarray:
    """RGB in [0, 1] -> HSV with H in degrees [0, 360), S, V in [0, 1]."""
    r, g, b = rgb[..., 0], rgb[..., 1], rgb[..., 2]
    mx = rgb.max(axis=-1)
    mn = rgb.min(axis=-1)
    c = mx - mn
    h = np.zeros_like(mx)
    nz = c > 0
    rm = nz & (mx == r)
    gm = nz & (mx == g) & ~rm
    bm = nz & ~rm & ~gm
    h[rm] = ((g[rm] - b[rm]) / c[rm]) % 6.0
    h[gm] = (b[gm] - r[gm]) / c[gm] + 2.0
    h[bm] = (r[bm] - g[bm]) / c[bm] + 4.0
    h = 60.0 * h
    s = np.where(mx > 0, c / np.where(mx > 0, mx, 1.0), 0.0)
    return np.stack([h, s, mx], axis=-1)


def color_filter(rgb, lower, upper, space: str = "hsv") -> np.ndarray:
    """Boolean mask of pixels whose colour lies in a box ``[lower, upper]``.

    Parameters
    ----------
    rgb : ndarray, shape (H, W, 3) or (H, W, 4)
        Colour image, uint8 (0-255) or float (0-1); an alpha channel is ignored.
    lower, upper : sequence of 3 floats
        Inclusive bounds.  For ``space="hsv"``: hue in degrees [0, 360),
        saturation and value in [0, 1]; a hue range with ``lower[0] > upper[0]``
        wraps around 360 (e.g. red: ``(340, .5, .2)``-``(20, 1, 1)``).  For
        ``space="rgb"``: channels in [0, 1].
    space : {"hsv", "rgb"}

    Returns
    -------
    mask : ndarray of bool, shape (H, W)
    """
    img = np.asarray(rgb)
    if img.ndim != 3 or img.shape[2] not in (3, 4):
        raise ValueError(f"rgb must have shape (H, W, 3|4), got {img.shape}")
    img = img[..., :3]
    if np.issubdtype(img.dtype, np.integer):
        col = img.astype(np.float64) / 255.0
    else:
        col = img.astype(np.float64)
    lo = np.asarray(lower, dtype=np.float64)
    hi = np.asarray(upper, dtype=np.float64)
    if lo.shape != (3,) or hi.shape != (3,):
        raise ValueError("lower and upper must have 3 entries")
    if space == "rgb":
        return np.all((col >= lo) & (col <= hi), axis=-1)
    if space != "hsv":
        raise ValueError(f"space must be 'hsv' or 'rgb', got {space!r}")
    hsv = _rgb_to_hsv(col)
    h = hsv[..., 0]
    if lo[0] <= hi[0]:
        hmask = (h >= lo[0]) & (h <= hi[0])
    else:
        hmask = (h >= lo[0]) | (h <= hi[0])
    sv = np.all((hsv[..., 1:] >= lo[1:]) & (hsv[..., 1:] <= hi[1:]), axis=-1)
    return hmask & sv


def _o3d():
    import open3d as o3d  # lazy: heavy import

    return o3d


def voxel_downsample(points, voxel_size: float) -> np.ndarray:
    """Voxel-grid downsample (open3d): one point (the mean) per occupied voxel.

    Parameters
    ----------
    points : ndarray, shape (n, 3)
    voxel_size : float
        Voxel edge length (m), > 0 (the Berkeley demos used 0.025).

    Returns
    -------
    ndarray, shape (m, 3), m <= n
    """
    pts = validate_cloud(points, "points", min_points=1)
    if not (np.isfinite(voxel_size) and voxel_size > 0):
        raise ValueError(f"voxel_size must be > 0 (m), got {voxel_size}")
    o3d = _o3d()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    return np.asarray(pc.voxel_down_sample(float(voxel_size)).points, dtype=np.float64)


def read_ply(path) -> np.ndarray:
    """Read the points of a ``.ply`` file (open3d).

    Returns
    -------
    ndarray, shape (n, 3), float64 (m)
    """
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"no such point cloud file: {p}")
    o3d = _o3d()
    pc = o3d.io.read_point_cloud(str(p))
    return np.asarray(pc.points, dtype=np.float64).reshape(-1, 3)


def write_ply(path, points) -> Path:
    """Write points to a ``.ply`` file atomically (temporary file + rename).

    Parameters
    ----------
    path : str or Path
        Destination; parent directories are created.
    points : ndarray, shape (n, 3)

    Returns
    -------
    Path
    """
    pts = validate_cloud(points, "points", min_points=1)
    dest = Path(path)
    dest.parent.mkdir(parents=True, exist_ok=True)
    o3d = _o3d()
    pc = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts))
    from ..data import atomic_path  # temp file + rename, mode from the user's umask

    with atomic_path(dest, suffix=".ply") as tmp:
        if not o3d.io.write_point_cloud(str(tmp), pc, write_ascii=False):
            raise OSError(f"open3d failed to write {dest}")
    return dest
