"""Tests for lfd.registration.pointcloud."""

from __future__ import annotations

import os

import numpy as np
import pytest

from lfd.registration.pointcloud import (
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


def test_intrinsics_from_fov_vertical():
    K = intrinsics_from_fov(640, 480, 60.0)
    f = 480 / (2 * np.tan(np.deg2rad(30)))
    assert K.fx == pytest.approx(f) and K.fy == pytest.approx(f)
    assert (K.cx, K.cy) == (319.5, 239.5)
    assert K.matrix.shape == (3, 3)
    with pytest.raises(ValueError):
        intrinsics_from_fov(0, 480, 60)
    with pytest.raises(ValueError):
        intrinsics_from_fov(640, 480, 190)


def test_linearize_depth_endpoints():
    d = linearize_depth(np.array([[0.0, 1.0]]), 0.1, 5.0)
    np.testing.assert_allclose(d, [[0.1, 5.0]])
    with pytest.raises(ValueError):
        linearize_depth(np.zeros((2, 2)), 1.0, 0.5)


def _look_at_extrinsic(eye, target, up=(0, 0, 1)):
    """World -> OpenCV camera for a camera at eye looking at target."""
    eye, target, up = map(np.asarray, (eye, target, up))
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    x = x / np.linalg.norm(x)
    y = np.cross(z, x)
    R = np.stack([x, y, z])
    E = np.eye(4)
    E[:3, :3] = R
    E[:3, 3] = -R @ eye
    return E


def test_backproject_analytic_tilted_plane():
    K = intrinsics_from_fov(64, 48, 50.0)
    E = _look_at_extrinsic([0.3, -0.6, 0.8], [0.0, 0.0, 0.0])
    # ray-cast the plane z = 0.02 analytically
    v, u = np.mgrid[0:48, 0:64]
    rays = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u, float)], -1)  # camera frame, z = 1
    R, t = E[:3, :3], E[:3, 3]
    origin = -R.T @ t
    dirs = rays @ R  # world directions (R^T r)
    s = (0.02 - origin[2]) / dirs[..., 2]  # depth along the optical axis since ray z = 1
    pts = backproject_depth(s, K, E)
    assert pts.shape == (48 * 64, 3)
    np.testing.assert_allclose(pts[:, 2], 0.02, atol=1e-12)
    cam = backproject_depth(s, K)  # camera frame
    np.testing.assert_allclose(cam[:, 2], s.ravel())
    mask = np.zeros((48, 64), bool)
    mask[10:20, 5:9] = True
    assert backproject_depth(s, K, E, mask=mask).shape == (40, 3)


def test_backproject_shape_mismatch():
    K = intrinsics_from_fov(64, 48, 50.0)
    with pytest.raises(ValueError, match="intrinsics"):
        backproject_depth(np.ones((64, 48)), K)
    with pytest.raises(ValueError, match="mask"):
        backproject_depth(np.ones((48, 64)), K, mask=np.ones((4, 4), bool))


def test_pybullet_rendered_plane_backprojects_to_plane():
    p = pytest.importorskip("pybullet")
    cid = p.connect(p.DIRECT)
    try:
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=[0.5, 0.5, 0.01], physicsClientId=cid)
        vis = p.createVisualShape(
            p.GEOM_BOX, halfExtents=[0.5, 0.5, 0.01], rgbaColor=[0.2, 0.8, 0.2, 1], physicsClientId=cid
        )
        body = p.createMultiBody(0, col, vis, basePosition=[0, 0, -0.01], physicsClientId=cid)  # top at z = 0
        W, H, fov, near, far = 80, 60, 60.0, 0.05, 3.0
        view = p.computeViewMatrix([0.2, -0.4, 0.7], [0.0, 0.0, 0.0], [0, 0, 1], physicsClientId=cid)
        proj = p.computeProjectionMatrixFOV(fov, W / H, near, far, physicsClientId=cid)
        _, _, rgb, zbuf, seg = p.getCameraImage(
            W,
            H,
            view,
            proj,
            renderer=p.ER_TINY_RENDERER,
            flags=p.ER_SEGMENTATION_MASK_OBJECT_AND_LINKINDEX,
            physicsClientId=cid,
        )
        zbuf = np.reshape(zbuf, (H, W))
        seg = np.reshape(seg, (H, W))
        rgb = np.reshape(rgb, (H, W, 4))
    finally:
        p.disconnect(cid)
    mask = segment_by_mask(seg, body)
    assert mask.sum() > 0.5 * W * H
    depth = linearize_depth(zbuf, near, far)
    E = view_matrix_to_extrinsic(view)
    pts = backproject_depth(depth, intrinsics_from_fov(W, H, fov, pixel_origin="tiny"), E, mask=mask)
    assert np.abs(pts[:, 2]).max() < 1e-4  # the top face z = 0
    assert np.all(np.abs(pts[:, :2]) < 0.5 + 2e-2)
    # the pixel-centre model is off by at most half a pixel (~7.5 mm footprint here)
    pts_c = backproject_depth(depth, intrinsics_from_fov(W, H, fov), E, mask=mask)
    assert np.abs(pts_c[:, 2]).max() < 1e-2
    green = color_filter(rgb, (90, 0.5, 0.1), (150, 1.0, 1.0))
    assert (green & mask).sum() > 0.9 * mask.sum()


def test_view_matrix_to_extrinsic_camera_at_origin():
    # OpenGL view matrix of a camera at (0, 0, 2) looking down -z (world), column-major
    V = np.eye(4)
    V[2, 3] = -2.0
    E = view_matrix_to_extrinsic(V.T.reshape(-1))
    cam = E @ np.array([0.0, 0.0, 0.0, 1.0])  # the world origin is 2 m in front
    np.testing.assert_allclose(cam[:3], [0, 0, 2])
    with pytest.raises(ValueError):
        view_matrix_to_extrinsic(np.zeros(12))


def test_segment_by_mask_link_encoding():
    seg = np.array([[-1, 3, 3 + (1 << 24)], [5 + (2 << 24), 4, 0]])
    np.testing.assert_array_equal(segment_by_mask(seg, 3), [[False, True, True], [False, False, False]])
    np.testing.assert_array_equal(segment_by_mask(seg, [5, 0]), [[False, False, False], [True, False, True]])


def test_color_filter_hsv_and_rgb():
    img = np.array([[[255, 0, 0], [250, 10, 30], [0, 255, 0], [20, 20, 20]]], dtype=np.uint8)
    red = color_filter(img, (340, 0.5, 0.3), (20, 1, 1))  # hue wrap-around
    np.testing.assert_array_equal(red, [[True, True, False, False]])
    grn = color_filter(img / 255.0, (0, 0.8, 0), (0.2, 1, 0.2), space="rgb")
    np.testing.assert_array_equal(grn, [[False, False, True, False]])
    with pytest.raises(ValueError):
        color_filter(img, (0, 0, 0), (1, 1, 1), space="lab")


def test_voxel_downsample_and_ply_roundtrip(tmp_path):
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 0.1, (2000, 3))
    ds = voxel_downsample(pts, 0.025)
    assert 0 < len(ds) <= 125 and ds.dtype == np.float64
    path = write_ply(tmp_path / "sub" / "cloud.ply", pts)
    assert path.exists()
    assert [f for f in os.listdir(path.parent) if f != "cloud.ply"] == []  # no temp file left
    np.testing.assert_allclose(read_ply(path), pts, atol=1e-12)
    with pytest.raises(ValueError):
        voxel_downsample(pts, 0)
    with pytest.raises(FileNotFoundError):
        read_ply(tmp_path / "missing.ply")


def test_validate_cloud_errors():
    assert validate_cloud(np.zeros((5, 3))).dtype == np.float64
    with pytest.raises(ValueError, match="empty"):
        validate_cloud(np.zeros((0, 3)))
    with pytest.raises(ValueError, match="only 2"):
        validate_cloud(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="shape"):
        validate_cloud(np.zeros((10, 2)), name="source")
    bad = np.zeros((10, 3))
    bad[4, 2] = np.inf
    with pytest.raises(ValueError, match="NaN"):
        validate_cloud(bad)
    assert isinstance(intrinsics_from_fov(4, 4, 40), CameraIntrinsics)
