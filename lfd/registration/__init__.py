"""Non-rigid registration: TPS, TPS-RPM, pose and force warping, point clouds.

numpy/scipy only (open3d, lazily, for point-cloud I/O and voxel filtering).

* :class:`TPS` -- 3-D thin plate spline (kernel ``-r``), exact weighted fit.
* :func:`tps_rpm` -- (bidirectional) TPS-RPM registration, returns a
  :class:`TPSRPMResult` (``.forward``, ``.backward``, ``.correspondence``, ``.cost``).
* :func:`warp_poses`, :func:`warp_forces`, :func:`warp_trajectory` -- warp
  force-augmented trajectories (paper 001, Sec. V-A).
* :mod:`lfd.registration.pointcloud` -- depth back-projection, segmentation,
  voxel down-sampling, ``.ply`` I/O.
"""

from . import pointcloud
from .pointcloud import (
    CameraIntrinsics,
    backproject_depth,
    color_filter,
    intrinsics_from_fov,
    linearize_depth,
    read_ply,
    segment_by_mask,
    validate_cloud,
    view_matrix_to_extrinsic,
    voxel_downsample,
    write_ply,
)
from .tps import TPS, TPSFitter, tps_kernel
from .tps_rpm import PRESETS, RegistrationError, TPSRPMResult, loglinspace, sinkhorn, tps_rpm
from .warp import WarpedTrajectory, orthonormalize, warp_forces, warp_poses, warp_trajectory

__all__ = [
    "TPS",
    "TPSFitter",
    "tps_kernel",
    "tps_rpm",
    "TPSRPMResult",
    "RegistrationError",
    "loglinspace",
    "sinkhorn",
    "PRESETS",
    "warp_poses",
    "warp_forces",
    "warp_trajectory",
    "WarpedTrajectory",
    "orthonormalize",
    "pointcloud",
    "CameraIntrinsics",
    "backproject_depth",
    "color_filter",
    "intrinsics_from_fov",
    "linearize_depth",
    "read_ply",
    "segment_by_mask",
    "validate_cloud",
    "view_matrix_to_extrinsic",
    "voxel_downsample",
    "write_ply",
]
