"""Tests for mt3.geometry.pointcloud: back-projection round trips, filters, sampling, validation."""
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from mt3.errors import InvalidPointCloud
from mt3.geometry import pointcloud as pc
from mt3.geometry import se3

K = np.array([[120.0, 0.0, 40.0], [0.0, 110.0, 30.0], [0.0, 0.0, 1.0]])


@settings(max_examples=50, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_depth_points_reprojection_round_trip(seed):
    rng = np.random.default_rng(seed)
    depth = rng.uniform(0.3, 2.0, size=(60, 80)).astype(np.float32)
    depth[rng.random(depth.shape) < 0.2] = 0.0  # invalid pixels
    pts = pc.depth_to_points_cam(depth, K)
    v, u = np.nonzero(depth > 0)
    assert pts.dtype == np.float32 and pts.shape == (u.size, 3)
    uv = pc.project_points_cam(pts, K)
    np.testing.assert_allclose(uv, np.stack([u, v], 1), atol=1e-3)
    np.testing.assert_allclose(pts[:, 2], depth[v, u], rtol=1e-6)


def test_known_pixel_and_world_frame():
    depth = np.zeros((60, 80), np.float32)
    depth[30, 40] = 2.0  # principal point -> on the optical axis
    depth[30, 52] = 1.0  # 12 px right -> x = 12 / 120 = 0.1 m
    pts = pc.depth_to_points_cam(depth, K)
    np.testing.assert_allclose(pts, [[0.0, 0.0, 2.0], [0.1, 0.0, 1.0]], atol=1e-6)
    T_world_cam = se3.make_4dof(1.0, 0.0, 0.5, np.pi / 2)
    pw = pc.depth_to_points_world(depth, K, T_world_cam)
    np.testing.assert_allclose(pw, se3.apply(T_world_cam, pts), atol=1e-6)
    np.testing.assert_allclose(pw[0], [1.0, 0.0, 2.5], atol=1e-6)


def test_mask_selection():
    depth = np.ones((60, 80), np.float32)
    mask = np.zeros((60, 80), bool)
    mask[10:20, 5:15] = True
    assert pc.depth_to_points_cam(depth, K, mask).shape == (100, 3)
    with pytest.raises(InvalidPointCloud, match="mask"):
        pc.depth_to_points_cam(depth, K, np.zeros_like(mask))
    with pytest.raises(InvalidPointCloud, match="shape"):
        pc.depth_to_points_cam(depth, K, mask[:10])


def test_validate_points_rejects_bad_input():
    with pytest.raises(InvalidPointCloud, match="empty"):
        pc.validate_points(np.zeros((0, 3)))
    with pytest.raises(InvalidPointCloud, match="NaN"):
        pc.validate_points(np.array([[0.0, np.nan, 1.0]]))
    with pytest.raises(InvalidPointCloud, match="shape"):
        pc.validate_points(np.zeros((5, 2)))
    out = pc.validate_points([[1, 2, 3]])
    assert out.dtype == np.float32 and out.shape == (1, 3)


def test_voxel_downsample_reduces_and_keeps_extent():
    rng = np.random.default_rng(0)
    pts = rng.uniform(0, 0.1, size=(5000, 3)).astype(np.float32)
    down = pc.voxel_downsample(pts, 0.02)
    assert down.dtype == np.float32
    assert 100 <= len(down) <= 6**3  # about 5^3 voxels of 2 cm in a 10 cm cube
    assert down.min() >= 0 and down.max() <= 0.1
    with pytest.raises(InvalidPointCloud):
        pc.voxel_downsample(pts, 0.0)


def test_remove_outliers_drops_far_points():
    rng = np.random.default_rng(1)
    inliers = rng.normal(0, 0.01, size=(500, 3))
    outliers = np.array([[1.0, 1.0, 1.0], [-1.0, 0.5, 0.0]])
    kept = pc.remove_outliers(np.vstack([inliers, outliers]))
    assert not np.any(np.linalg.norm(kept, axis=1) > 0.5)
    assert len(kept) > 450


def test_crop():
    pts = np.array([[0, 0, 0], [0.5, 0.5, 0.5], [2, 0, 0]], np.float32)
    np.testing.assert_array_equal(pc.crop(pts, [-0.1] * 3, [1.0] * 3), pts[:2])
    assert pc.crop(pts, [5.0] * 3, [6.0] * 3).shape == (0, 3)
    with pytest.raises(InvalidPointCloud):
        pc.crop(pts, [1.0] * 3, [0.0] * 3)


def test_farthest_point_sample_spreads_and_is_deterministic():
    rng = np.random.default_rng(2)
    cluster = rng.normal(0, 0.001, size=(1000, 3))
    corners = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 1]], float)
    pts = np.vstack([cluster, corners])
    s = pc.farthest_point_sample(pts, 5, np.random.default_rng(3))
    assert s.shape == (5, 3) and s.dtype == np.float32
    # every corner is picked (they are the farthest points from anything else)
    for c in corners:
        assert np.min(np.linalg.norm(s - c, axis=1)) < 1e-6
    np.testing.assert_array_equal(s, pc.farthest_point_sample(pts, 5, 3))
    np.testing.assert_array_equal(s, pc.farthest_point_sample(pts, 5, np.random.default_rng(3)))
    assert pc.farthest_point_sample(pts, 5000, 0).shape == (len(pts), 3)


def test_to_open3d():
    pcd = pc.to_open3d(np.eye(3, dtype=np.float32))
    np.testing.assert_allclose(np.asarray(pcd.points), np.eye(3))
