"""Shared PyBullet helpers: headless client, divergence detection, cameras, rendering.

Every world runs in its own ``p.DIRECT`` client (no GUI, no OpenGL). Rendering
uses ``p.ER_TINY_RENDERER`` (the OpenGL renderer returns blank images in DIRECT
mode, bullet3 #1157). The depth image is back-projected into a point cloud by
:mod:`lfd.registration.pointcloud` (``linearize_depth``, ``intrinsics_from_fov``,
``view_matrix_to_extrinsic``, ``backproject_depth``, ``segment_by_mask``,
``voxel_downsample``).

Units are SI throughout (m, s, kg, N).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from typing import Iterable

import numpy as np
import pybullet as p

log = logging.getLogger(__name__)

__all__ = [
    "SimulationDiverged",
    "connect",
    "disconnect",
    "Camera",
    "render_depth",
    "render_cloud",
    "min_jerk",
    "smooth_noise",
    "check_finite",
    "quat_error_rotvec",
]


# One class for every simulator: the CLI catches lfd.sim.errors.SimulationDiverged (a
# RuntimeError). Re-exported here so ``lfd.sim.pybullet_util.SimulationDiverged`` is the same class.
from lfd.sim.errors import SimulationDiverged  # noqa: E402


def connect(
    dt_s: float, solver_iterations: int, deformable: bool = False, gravity: float = -9.81, substeps: int = 0
) -> int:
    """Start a headless DIRECT physics client and set it up.

    Parameters
    ----------
    dt_s : float
        Physics time step in s (> 0).
    solver_iterations : int
        Constraint-solver iterations per step (>= 1).
    deformable : bool
        Reset into ``RESET_USE_DEFORMABLE_WORLD`` (required before loading any
        soft body that must use the implicit-damping mass-spring model).
    gravity : float
        Vertical gravity in m/s^2.
    substeps : int
        Solver sub-steps per ``dt_s`` (0 or 1: none), PyBullet's ``numSubSteps``.

    Returns
    -------
    int
        The physics client id.
    """
    if not dt_s > 0:
        raise ValueError(f"dt_s must be > 0 s, got {dt_s}")
    if int(solver_iterations) < 1:
        raise ValueError(f"solver_iterations must be >= 1, got {solver_iterations}")
    cid = p.connect(p.DIRECT)
    if deformable:
        p.resetSimulation(p.RESET_USE_DEFORMABLE_WORLD, physicsClientId=cid)
    else:
        p.resetSimulation(physicsClientId=cid)
    p.setGravity(0, 0, gravity, physicsClientId=cid)
    p.setPhysicsEngineParameter(
        fixedTimeStep=dt_s,
        numSolverIterations=int(solver_iterations),
        numSubSteps=int(substeps) if int(substeps) > 1 else 0,
        deterministicOverlappingPairs=1,
        physicsClientId=cid,
    )
    return cid


def disconnect(cid: int | None) -> None:
    """Disconnect a client, ignoring already-closed ones."""
    if cid is None:
        return
    try:
        p.disconnect(physicsClientId=cid)
    except p.error:  # pragma: no cover - already disconnected
        pass


def check_finite(arr: np.ndarray, what: str, advice: str) -> None:
    """Raise :class:`SimulationDiverged` if ``arr`` holds NaN or inf."""
    if not np.all(np.isfinite(arr)):
        raise SimulationDiverged(f"{what} became non-finite (NaN/inf); {advice}")


def quat_error_rotvec(q_des: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Rotation vector (rad, world frame) that rotates ``q`` onto ``q_des`` (xyzw)."""
    inv = p.invertTransform([0, 0, 0], q)[1]
    _, dq = p.multiplyTransforms([0, 0, 0], q_des, [0, 0, 0], inv)
    dq = np.asarray(dq)
    if dq[3] < 0:
        dq = -dq
    s = np.linalg.norm(dq[:3])
    if s < 1e-12:
        return np.zeros(3)
    angle = 2.0 * math.atan2(s, dq[3])
    return dq[:3] / s * angle


def min_jerk(t: np.ndarray, t0: float, t1: float, x0, x1) -> np.ndarray:
    """Minimum-jerk interpolation from ``x0`` at ``t0`` to ``x1`` at ``t1``.

    Returns positions of shape ``(len(t),) + shape(x0)``; constant outside
    ``[t0, t1]``.
    """
    x0 = np.asarray(x0, float)
    x1 = np.asarray(x1, float)
    s = np.clip((np.asarray(t, float) - t0) / max(t1 - t0, 1e-9), 0.0, 1.0)
    h = 10 * s**3 - 15 * s**4 + 6 * s**5
    return x0 + (x1 - x0) * h.reshape(h.shape + (1,) * x0.ndim)


def smooth_noise(
    rng: np.random.Generator, t: np.ndarray, dims: int, amplitude: float, n_modes: int = 3, max_freq_hz: float = 0.6
) -> np.ndarray:
    """Band-limited random signal (sum of sinusoids), shape ``(len(t), dims)``.

    Used for the teacher's hand tremor / path wobble; ``amplitude`` is the
    standard deviation of each dimension in the signal's unit.
    """
    t = np.asarray(t, float)
    out = np.zeros((t.size, dims))
    if amplitude == 0:
        return out
    for d in range(dims):
        f = rng.uniform(0.1, max_freq_hz, n_modes)
        ph = rng.uniform(0, 2 * np.pi, n_modes)
        a = rng.normal(0, 1, n_modes)
        out[:, d] = (a[None, :] * np.sin(2 * np.pi * f[None, :] * t[:, None] + ph[None, :])).sum(1)
    out *= amplitude / math.sqrt(n_modes / 2)
    return out


@dataclass(frozen=True)
class Camera:
    """A pinhole camera looking at ``target`` from ``eye`` (the paper's Kinect).

    Parameters
    ----------
    eye, target, up : 3-sequences (m)
        Camera pose, passed to ``p.computeViewMatrix``.
    width, height : int
        Image size in pixels.
    fov_deg : float
        Vertical field of view in degrees (PyBullet convention).
    near, far : float
        Clipping planes in m.
    """

    eye: tuple[float, float, float] = (0.0, -0.35, 1.0)
    target: tuple[float, float, float] = (0.0, 0.0, 0.0)
    up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    width: int = 320
    height: int = 240
    fov_deg: float = 60.0
    near: float = 0.05
    far: float = 3.0

    def view(self) -> list[float]:
        return list(p.computeViewMatrix(self.eye, self.target, self.up))

    def projection(self) -> list[float]:
        return list(p.computeProjectionMatrixFOV(self.fov_deg, self.width / self.height, self.near, self.far))


def render_depth(cid: int, cam: Camera) -> tuple[np.ndarray, np.ndarray]:
    """Render ``(zbuffer (H,W) float, segmentation (H,W) int)`` with TinyRenderer."""
    _, _, _, depth, seg = p.getCameraImage(
        cam.width,
        cam.height,
        cam.view(),
        cam.projection(),
        renderer=p.ER_TINY_RENDERER,
        flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
        physicsClientId=cid,
    )
    depth = np.asarray(depth, dtype=float).reshape(cam.height, cam.width)
    seg = np.asarray(seg, dtype=np.int64).reshape(cam.height, cam.width)
    return depth, seg


def _pointcloud_module():
    from lfd.registration import pointcloud  # noqa: PLC0415  (late: keeps `import lfd.sim` light)

    return pointcloud


def render_cloud(cid: int, cam: Camera, object_ids: Iterable[int], voxel_m: float | None = 0.005) -> np.ndarray:
    """The scene's point cloud as a depth camera sees it, filtered to ``object_ids``.

    Renders a depth image and a segmentation mask, keeps only the pixels of the
    given bodies (the paper's colour filter) and back-projects them to world
    coordinates through :mod:`lfd.registration.pointcloud`.

    Parameters
    ----------
    cid : int
        Physics client.
    cam : Camera
        Camera.
    object_ids : iterable of int
        Body unique ids that belong to the object.
    voxel_m : float or None
        Voxel size in m for down-sampling (``None``: keep every pixel).

    Returns
    -------
    ndarray, shape (n_points, 3)
        World coordinates in m.
    """
    pc = _pointcloud_module()
    zbuf, seg = render_depth(cid, cam)
    mask = pc.segment_by_mask(
        seg, list(object_ids)
    )  # body id = seg & (2**24 - 1): PyBullet packs the link index above bit 24
    depth_m = pc.linearize_depth(zbuf, cam.near, cam.far)
    K = pc.intrinsics_from_fov(cam.width, cam.height, cam.fov_deg)
    ext = pc.view_matrix_to_extrinsic(np.asarray(cam.view(), float))
    pts = np.asarray(pc.backproject_depth(depth_m, K, extrinsic=ext, mask=mask), float).reshape(-1, 3)
    if pts.shape[0] == 0:
        raise ValueError(
            f"rendered point cloud of bodies {list(object_ids)} is empty: the camera at {cam.eye} "
            f"looking at {cam.target} does not see them; move the camera or the object"
        )
    if voxel_m:
        pts = np.asarray(pc.voxel_downsample(pts, voxel_m), float).reshape(-1, 3)
    return pts


def write_cloud_ply(path, points: np.ndarray):
    """Write a point cloud with :func:`lfd.registration.pointcloud.write_ply` (atomic)."""
    return _pointcloud_module().write_ply(path, np.asarray(points, float))


def segment_polyline_distance(points: np.ndarray, poly: np.ndarray) -> np.ndarray:
    """Distance from each point (n,3) to a polyline (m,3), in m."""
    a = poly[:-1][None, :, :]
    b = poly[1:][None, :, :]
    x = points[:, None, :]
    ab = b - a
    t = np.clip(((x - a) * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-18), 0, 1)
    d = np.linalg.norm(x - (a + t[..., None] * ab), axis=-1)
    return d.min(1)
