"""RegistrationPoseEstimator on ray-cast PARTIAL views of asymmetric objects (sim-like head camera).

The depth images are rendered with Open3D ray casting from a camera placed like the simulator's
head camera, so each cloud is only the camera-facing, self-occluded part of the object, plus noise.
"""
import numpy as np
import open3d as o3d
import pytest

from mt3.errors import ConfigError, InvalidPointCloud, RegistrationFailed
from mt3.geometry import pointcloud as pc
from mt3.geometry import se3
from mt3.perception.pose import PoseEstimate, PoseEstimator, RegistrationConfig, RegistrationPoseEstimator

H, W = 240, 320
K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])


def look_at(eye, target):
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    z = (target - eye) / np.linalg.norm(target - eye)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    return se3.make(np.stack([x, np.cross(z, x), z], axis=1), eye)


T_WORLD_CAM = look_at([0.02, 0.0, 0.8], [0.62, 0.0, -0.1])


def l_block():
    return o3d.geometry.TriangleMesh.create_box(0.14, 0.04, 0.06) + o3d.geometry.TriangleMesh.create_box(0.04, 0.08, 0.06)


def mug():
    body = o3d.geometry.TriangleMesh.create_cylinder(0.04, 0.10, resolution=40).translate([0, 0, 0.05])
    handle = o3d.geometry.TriangleMesh.create_box(0.03, 0.012, 0.06).translate([0.04, -0.006, 0.02])
    return body + handle


def render_points(mesh, T_world_obj, rng, noise=0.001):
    """Ray-cast depth of the mesh (centred on its box centre) placed at T_world_obj -> world points."""
    m = o3d.geometry.TriangleMesh(mesh)
    m.translate(-m.get_axis_aligned_bounding_box().get_center())
    m.transform(T_world_obj)
    scene = o3d.t.geometry.RaycastingScene()
    scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(m))
    v, u = np.mgrid[0:H, 0:W]
    rays_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((H, W))], -1).reshape(-1, 3)
    rays_world = rays_cam @ T_WORLD_CAM[:3, :3].T
    origins = np.broadcast_to(T_WORLD_CAM[:3, 3], rays_world.shape)
    t = scene.cast_rays(o3d.core.Tensor(np.hstack([origins, rays_world]).astype(np.float32)))["t_hit"].numpy()
    depth = np.where(np.isfinite(t), t, 0.0).reshape(H, W)  # ray z-component is 1: t is z-depth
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
