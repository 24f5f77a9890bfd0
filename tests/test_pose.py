"""RegistrationPoseEstimator on ray-cast PARTIAL views of asymmetric objects (sim-like head camera).

The depth images are rendered with Open3D ray casting from a camera placed like the simulator's
head camera, so each cloud is only the camera-facing, self-occluded part of the object, plus noise.
"""
import numpy as np
import open3d as o3d
import pytest

from mt3.errors import ConfigError, InvalidPointCloud, RegistrationFailed
from mt3.geometry import pointcloud as pc
from mt3.geometry import raycast, registration, se3
from mt3.perception.pose import PoseEstimate, PoseEstimator, RegistrationConfig, RegistrationPoseEstimator

H, W = 240, 320
K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])


T_WORLD_CAM = raycast.look_at([0.02, 0.0, 0.8], [0.62, 0.0, -0.1])  # like the simulator's head camera


def l_block():
    return o3d.geometry.TriangleMesh.create_box(0.14, 0.04, 0.06) + o3d.geometry.TriangleMesh.create_box(0.04, 0.08, 0.06)


def mug():
    body = o3d.geometry.TriangleMesh.create_cylinder(0.04, 0.10, resolution=40).translate([0, 0, 0.05])
    handle = o3d.geometry.TriangleMesh.create_box(0.03, 0.012, 0.06).translate([0.04, -0.006, 0.02])
    return body + handle


def render_points(mesh, T_world_obj, rng, noise=0.001):
    """Ray-cast depth of the mesh (centred on its box centre) placed at T_world_obj -> noisy world points."""
    depth = raycast.raycast_depth([raycast.place(mesh, T_world_obj)], K, T_WORLD_CAM, H, W)
    depth = np.where(depth > 0, depth + rng.normal(0.0, noise, depth.shape), 0.0).astype(np.float32)
    return pc.depth_to_points_world(depth, K, T_WORLD_CAM)


def make_case(mesh, yaw_range_deg, rng):
    """Demo pose in the task space, live pose = demo rotated about its centre by a yaw in range and shifted."""
    T_demo = se3.make_4dof(rng.uniform(0.5, 0.75), rng.uniform(-0.25, 0.25), 0.03, rng.uniform(-np.pi, np.pi))
    c = T_demo[:3, 3]
    yaw = np.deg2rad(rng.uniform(-yaw_range_deg, yaw_range_deg))
    shift = se3.make_4dof(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0, 0.0)
    T_delta = se3.compose(shift, se3.make_4dof(*c, 0.0), se3.make_4dof(0, 0, 0, yaw), se3.make_4dof(*(-c), 0.0))
    demo = render_points(mesh, T_demo, rng)
    live = render_points(mesh, se3.compose(T_delta, T_demo), rng)
    return demo, live, T_delta, c


def errors(T_est, T_true, center):
    p = center[None]
    return (np.linalg.norm(se3.apply(T_est, p) - se3.apply(T_true, p)) * 1000.0,
            np.rad2deg(se3.rotation_distance(T_est, T_true)))


@pytest.mark.parametrize(
    "shape, yaw_range, seed",
    [("l_block", 45, 0), ("l_block", 45, 1), ("mug", 45, 2), ("mug", 45, 3),
     ("l_block", 180, 4), ("l_block", 180, 5), ("l_block", 180, 6)],
)
def test_recovers_4dof_transform_on_partial_views(shape, yaw_range, seed):
    rng = np.random.default_rng(seed)
    demo, live, T_true, center = make_case({"l_block": l_block, "mug": mug}[shape](), yaw_range, rng)
    est = RegistrationPoseEstimator(RegistrationConfig(yaw_range_deg=yaw_range))
    result = est.estimate(demo, live)
    assert isinstance(result, PoseEstimate)
    t_err_mm, r_err_deg = errors(result.T_delta, T_true, center)
    assert t_err_mm <= 5.0 and r_err_deg <= 2.0, (t_err_mm, r_err_deg)
    # 4-DoF: rotation only about the vertical axis
    np.testing.assert_allclose(result.T_delta[:3, 2], [0, 0, 1], atol=1e-9)
    assert result.fitness >= est.config.min_fitness and result.inlier_rmse <= est.config.max_inlier_rmse
    assert result.time_s > 0


def test_rotation_center_is_moved_like_the_object():
    rng = np.random.default_rng(10)
    demo, live, T_true, center = make_case(l_block(), 45, rng)
    tip = center + np.array([0.0, 0.0, 0.15])  # e.g. the gripper tip above the object
    result = RegistrationPoseEstimator(RegistrationConfig(yaw_range_deg=45)).estimate(demo, live, rotation_center=tip)
    np.testing.assert_allclose(se3.apply(result.T_delta, tip[None]), se3.apply(T_true, tip[None]), atol=0.005)
    np.testing.assert_allclose(se3.project_4dof(result.T_delta, tip), result.T_delta, atol=1e-9)


def test_6dof_mode_recovers_a_small_tilt():
    rng = np.random.default_rng(11)
    mesh = l_block()
    T_demo = se3.make_4dof(0.62, 0.05, 0.03, 0.4)
    tilt = se3.make(se3.exp([0, 0, 0, 0.06, 0.0, 0.0])[:3, :3], np.zeros(3))
    T_live = se3.compose(se3.make_4dof(0.64, 0.07, 0.035, 0.6), tilt)
    demo, live = render_points(mesh, T_demo, rng), render_points(mesh, T_live, rng)
    T_true = se3.compose(T_live, se3.inverse(T_demo))
    result = RegistrationPoseEstimator(RegistrationConfig(dof="6dof", yaw_range_deg=45)).estimate(demo, live)
    t_err_mm, r_err_deg = errors(result.T_delta, T_true, T_demo[:3, 3])
    assert t_err_mm <= 5.0 and r_err_deg <= 2.0, (t_err_mm, r_err_deg)


@pytest.mark.parametrize("wrong", ["big_box", "small_cylinder"])
def test_wrong_object_raises_registration_failed(wrong):
    rng = np.random.default_rng(12)
    demo = render_points(l_block(), se3.make_4dof(0.6, 0.0, 0.03, 0.3), rng)
    other = {
        "big_box": o3d.geometry.TriangleMesh.create_box(0.30, 0.20, 0.12),
        "small_cylinder": o3d.geometry.TriangleMesh.create_cylinder(0.02, 0.15, resolution=30),
    }[wrong]
    live = render_points(other, se3.make_4dof(0.62, 0.02, 0.06, 0.0), rng)
    with pytest.raises(RegistrationFailed) as info:
        RegistrationPoseEstimator().estimate(demo, live)
    assert info.value.fitness is not None and info.value.inlier_rmse is not None
    assert "fitness" in str(info.value)


def test_bad_input_raises_invalid_point_cloud():
    est = RegistrationPoseEstimator()
    good = np.random.default_rng(0).uniform(0, 0.1, size=(500, 3)).astype(np.float32)
    with pytest.raises(InvalidPointCloud):
        est.estimate(np.zeros((0, 3), np.float32), good)
    bad = good.copy()
    bad[3, 1] = np.nan
    with pytest.raises(InvalidPointCloud):
        est.estimate(good, bad)
    with pytest.raises(InvalidPointCloud):
        est.estimate(good, good, rotation_center=np.array([np.nan, 0, 0]))


def test_too_few_points_raise_registration_failed():
    few = np.random.default_rng(0).uniform(0, 0.005, size=(30, 3)).astype(np.float32)
    with pytest.raises(RegistrationFailed):
        RegistrationPoseEstimator().estimate(few, few)


def test_config_validation_and_protocol():
    with pytest.raises(ConfigError):
        RegistrationConfig(dof="5dof")
    with pytest.raises(ConfigError):
        RegistrationConfig(yaw_range_deg=0)
    with pytest.raises(ConfigError):
        RegistrationConfig(min_fitness=1.5)
    with pytest.raises(ConfigError):
        RegistrationConfig(voxel_size=-1.0)
    assert RegistrationConfig(**RegistrationConfig().to_dict()) == RegistrationConfig()
    assert isinstance(RegistrationPoseEstimator(), PoseEstimator)


# --- mt3.geometry.registration: the Open3D wrappers the estimators build on -----------------------

def test_gicp_recovers_a_small_known_transform():
    rng = np.random.default_rng(20)
    src = render_points(l_block(), se3.make_4dof(0.6, 0.0, 0.03, 0.2), rng)
    T_true = se3.exp([0.01, -0.008, 0.004, 0.02, -0.01, 0.05])
    tgt = se3.apply(T_true, src)
    res = registration.gicp(src, tgt, max_correspondence_distance=0.02)
    assert isinstance(res, registration.RegistrationResult)
    assert se3.translation_distance(res.T_target_source, T_true) < 1e-3
    assert se3.rotation_distance(res.T_target_source, T_true) < np.deg2rad(0.1)
    assert res.fitness > 0.99 and res.inlier_rmse < 1e-3
    fit, rmse = registration.evaluate(src, tgt, T_true, 0.005)
    assert fit > 0.99 and rmse < 1e-4


def test_symmetric_overlap_penalises_a_small_cloud_on_a_big_one():
    rng = np.random.default_rng(21)
    big = rng.uniform([0, 0, 0], [0.3, 0.3, 0.0], size=(4000, 3)).astype(np.float32)  # a 30 cm plate
    small = big[(big[:, 0] < 0.05) & (big[:, 1] < 0.05)]
    one_way, _ = registration.evaluate(small, big, np.eye(4), 0.01)
    both, _ = registration.symmetric_overlap(small, big, np.eye(4), 0.01)
    assert one_way > 0.99 and both < 0.1


def test_normals_covariances_fpfh_shapes():
    rng = np.random.default_rng(22)
    plane = np.c_[rng.uniform(0, 0.1, (500, 2)), np.zeros(500)].astype(np.float32)
    n = registration.estimate_normals(plane, knn=10)
    np.testing.assert_allclose(np.abs(n[:, 2]), 1.0, atol=1e-4)
    cov = registration.estimate_covariances(plane, knn=10)
    vals = np.linalg.eigvalsh(cov)
    assert cov.shape == (500, 3, 3) and np.allclose(vals[:, 0], registration.PLANE_EPSILON * vals[:, 2], rtol=1e-3)
    feat = registration.fpfh_features(render_points(l_block(), se3.make_4dof(0.6, 0, 0.03, 0), rng), radius=0.025)
    assert feat.shape[1] == 33 and feat.dtype == np.float32 and np.all(np.isfinite(feat))
    with pytest.raises(InvalidPointCloud):
        registration.gicp(np.zeros((0, 3)), plane, 0.01)
    with pytest.raises(InvalidPointCloud):
        registration.fpfh_features(plane, radius=0.0)


def test_raycast_depth_of_a_plane():
    plane = o3d.geometry.TriangleMesh.create_box(2.0, 2.0, 0.01).translate([-0.4, -1.0, -0.11])
    T = raycast.look_at([0.0, 0.0, 0.9], [0.5, 0.0, -0.1])
    pts = pc.depth_to_points_world(raycast.raycast_depth([plane], K, T, H, W), K, T)
    assert len(pts) == H * W
    np.testing.assert_allclose(pts[:, 2], -0.1, atol=1e-4)  # every ray hits the top face at z = -0.1


@pytest.mark.parametrize("bad", ["far", "nan"])
def test_diverging_gicp_falls_back_to_the_search_candidate(monkeypatch, bad):
    """Open3D GICP can slide along planar faces and diverge (or return NaN); the estimate must not follow it."""
    from mt3.geometry import registration
    from mt3.geometry.registration import RegistrationResult
    from mt3.perception import pose as pose_module

    rng = np.random.default_rng(5)
    demo = rng.uniform([0.5, -0.05, -0.1], [0.6, 0.05, -0.05], size=(600, 3)).astype(np.float32)
    T_true = se3.make_4dof(0.03, -0.02, 0.0, np.radians(10))
    live = se3.apply(T_true, demo)

    def diverged(*args, **kwargs):
        T = se3.make_4dof(0.5, -1.0, 0.0, 0.3) if bad == "far" else np.full((4, 4), np.nan)
        return RegistrationResult(T, 0.0, 0.0)

    monkeypatch.setattr(pose_module.registration, "gicp", diverged)
    est = pose_module.RegistrationPoseEstimator(pose_module.RegistrationConfig(yaw_range_deg=45))
    result = est.estimate(demo, live)
    assert se3.translation_distance(result.T_delta, T_true) < 0.01
    assert registration.symmetric_overlap(demo, live, result.T_delta, 0.01)[0] > 0.9


def test_gicp_on_flat_faces_is_finite_and_the_same_anywhere_in_the_world():
    """Perfectly flat patches (a synthetic box) have singular raw covariances; GICP stayed finite only
    by luck of the position. Regularised, it gives the same answer after moving the world."""
    rng = np.random.default_rng(3)
    box = render_points(l_block(), se3.make_4dof(0.6, 0.0, 0.0, 0.3), rng)
    T = se3.make_4dof(0.01, -0.005, 0.0, np.radians(3.0))
    live = se3.apply(T, box.astype(np.float64)).astype(np.float32)
    for shift in ([0.0, 0.0, 0.0], [0.0, 0.0, 0.3], [1.3, -0.8, 0.45]):
        G = se3.make(np.eye(3), shift)
        moved = lambda p: se3.apply(G, p.astype(np.float64)).astype(np.float32)  # noqa: E731
        out = registration.gicp(moved(box), moved(live), 0.01, np.eye(4), 30).T_target_source
        assert np.all(np.isfinite(out))
        assert se3.translation_distance(se3.inverse(G) @ out @ G, T) < 1e-3
