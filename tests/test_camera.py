"""Head camera: intrinsics, OpenCV extrinsics, depth back-projection, masks, depth noise."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mt3.errors import ConfigError
from mt3.sim.camera import CameraConfig, DepthNoise, look_at
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world

HALF = np.array([0.03, 0.05, 0.04])  # box half extents (m)


def box_builder(half: np.ndarray, rgba=(0.8, 0.2, 0.2, 1.0)):
    def build(body: mujoco.MjsBody, prefix: str) -> None:
        body.add_geom(name=f"{prefix}box", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                      pos=[0, 0, half[2]], rgba=list(rgba), mass=0.2)
    return build


def pose(x: float, y: float, yaw: float = 0.0) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [x, y, TABLE_HEIGHT]
    return T


@pytest.fixture(scope="module")
def world():
    objects = [SceneObject("box", box_builder(HALF), pose(0.62, 0.05, 0.4), free=False),
               SceneObject("distractor_0", box_builder(np.array([0.02, 0.02, 0.02]), (0.2, 0.6, 0.2, 1)),
                           pose(0.5, -0.25), free=False)]
    w = build_world(objects, seed=0)
    yield w
    w.close()


def test_intrinsics_match_fov():
    cfg = CameraConfig()
    K = cfg.K()
    assert K[0, 0] == pytest.approx(320.0 / np.tan(np.deg2rad(32.5)))
    assert K[0, 0] == K[1, 1]
    assert (K[0, 2], K[1, 2]) == (319.5, 239.5)
    assert cfg.fovy_deg == pytest.approx(np.rad2deg(2 * np.arctan(240 / K[1, 1])))


def test_look_at_is_a_rotation_pointing_at_target():
    T = look_at(np.array([0.0, 0.0, 1.0]), np.array([0.6, 0.1, 0.0]))
    R = T[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)
    d = np.array([0.6, 0.1, -1.0])
    np.testing.assert_allclose(R[:, 2], d / np.linalg.norm(d))
    assert R[2, 1] < 0  # image y (down) points down in the world


def test_camera_config_validation():
    with pytest.raises(ConfigError):
        CameraConfig(hfov_deg=200.0)
    with pytest.raises(ConfigError):
        CameraConfig(position_world=(0, 0, 1), target_world=(0, 0, 1))


def test_capture_shapes_and_camera_pose(world):
    obs = world.capture()
    assert obs.rgb.shape == (480, 640, 3) and obs.rgb.dtype == np.uint8
    assert obs.depth.shape == (480, 640) and obs.depth.dtype == np.float32
    np.testing.assert_allclose(obs.T_world_cam, world.camera_config.T_world_cam(), atol=1e-6)
    np.testing.assert_allclose(obs.K, world.camera_config.K())
    assert set(obs.masks) == {"box", "distractor_0"}
    assert not np.any(obs.masks["box"] & obs.masks["distractor_0"])


def box_surface_distance(points_obj: np.ndarray, half: np.ndarray) -> np.ndarray:
    """Unsigned distance of points (N,3) in the box frame (centre origin) to the box surface."""
    q = np.abs(points_obj) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=1)
    inside = np.minimum(q.max(axis=1), 0.0)
    return np.abs(outside + inside)


def test_depth_backprojects_onto_the_true_box_surface(world):
    obs = world.capture()
    mask = obs.masks["box"] & (obs.depth > 0)
    assert mask.sum() > 500
    v, u = np.nonzero(mask)
    z = obs.depth[v, u].astype(np.float64)
    K = obs.K
    p_cam = np.stack([(u - K[0, 2]) * z / K[0, 0], (v - K[1, 2]) * z / K[1, 1], z], axis=1)
    p_world = p_cam @ obs.T_world_cam[:3, :3].T + obs.T_world_cam[:3, 3]
    T_world_box = world.object_pose("box").copy()
    T_world_box[:3, 3] += T_world_box[:3, 2] * HALF[2]  # geom centre
    p_box = (p_world - T_world_box[:3, 3]) @ T_world_box[:3, :3]
    dist = box_surface_distance(p_box, HALF)
    assert np.median(dist) < 0.001
    assert np.percentile(dist, 99) < 0.003
    # The projected box top centre falls inside the mask.
    top = T_world_box[:3, 3] + np.array([0, 0, HALF[2]])
    pc = np.linalg.inv(obs.T_world_cam) @ np.append(top, 1.0)
    uv = K @ (pc[:3] / pc[2])
    assert obs.masks["box"][int(round(uv[1])), int(round(uv[0]))]


def test_table_depth_is_planar_at_table_height(world):
    obs = world.capture()
    v, u = 300, 100
    z = float(obs.depth[v, u])
    ray = np.linalg.inv(obs.K) @ np.array([u, v, 1.0])
    p = obs.T_world_cam[:3, :3] @ (ray * z) + obs.T_world_cam[:3, 3]
    assert p[2] == pytest.approx(TABLE_HEIGHT, abs=1e-3)


def test_depth_noise_is_seeded_and_depth_proportional():
    depth = np.full((60, 80), 0.6, np.float32)
    depth[:, 40:] = 1.5
    depth[0, 0] = 0.0
    noise = DepthNoise(edge_dropout=1.0)
    a = noise.apply(depth, np.random.default_rng(1))
    b = noise.apply(depth, np.random.default_rng(1))
    c = noise.apply(depth, np.random.default_rng(2))
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, c)
    assert a[0, 0] == 0.0
    assert np.all(a[:, 39:41] == 0.0)  # the depth edge is dropped
    near, far = a[2:, 2:38] - 0.6, a[2:, 42:] - 1.5
    assert far.std() > 2 * near.std()
    assert np.allclose(a[a > 0] / 0.001, np.round(a[a > 0] / 0.001), atol=1e-3)  # 1 mm steps


def test_noisy_world_captures_are_seeded():
    objects = [SceneObject("box", box_builder(HALF), pose(0.62, 0.0), free=False)]
    d = [build_world(objects, seed=s, depth_noise=True).capture().depth for s in (5, 5, 6)]
    np.testing.assert_array_equal(d[0], d[1])
    assert not np.array_equal(d[0], d[2])


def test_whole_task_space_is_visible_with_the_arm_at_home():
    corners = [(0.40, -0.40), (0.40, 0.40), (0.85, -0.40), (0.85, 0.40), (0.625, 0.0)]
    half = np.array([0.02, 0.02, 0.02])
    objects = [SceneObject(f"distractor_{k}", box_builder(half), pose(x, y), free=False)
               for k, (x, y) in enumerate(corners)]
    world = build_world(objects, seed=0)
    obs = world.capture()
    for k in range(len(corners)):
        mask = obs.masks[f"distractor_{k}"]
        assert mask.sum() > 200, f"corner {corners[k]} hidden"
        v, u = np.nonzero(mask)
        assert u.min() > 0 and u.max() < 639 and v.min() > 0 and v.max() < 479
    world.close()
