"""VoxelOccupancyEncoder: unit-norm, deterministic, pose- and shape-aware, fails loudly."""
import numpy as np
import pytest

from mt3.errors import ConfigError, InvalidPointCloud
from mt3.perception.encoders import GeometryEncoder, VoxelOccupancyConfig, VoxelOccupancyEncoder
from mt3.robot.workspace import Workspace

#: a 55 x 90 x 40 cm table-top box (test data; the encoder has no default world)
SPACE = Workspace((0.35, -0.45, -0.11), (0.90, 0.45, 0.29))


def box_surface(size, center, n, rng):
    """Points on the surface of an axis-aligned box (world frame)."""
    size, center = np.asarray(size, float), np.asarray(center, float)
    p = rng.uniform(-0.5, 0.5, size=(n, 3))
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face]) * 0.5
    return (p * size + center).astype(np.float32)


@pytest.fixture
def enc():
    return VoxelOccupancyEncoder(SPACE)


def test_unit_norm_float32_deterministic(enc):
    rng = np.random.default_rng(0)
    pts = box_surface([0.08, 0.08, 0.1], [0.6, 0.0, -0.05], 2048, rng)
    e1, e2 = enc.encode(pts), enc.encode(pts.copy())
    assert isinstance(enc, GeometryEncoder)
    assert e1.dtype == np.float32 and e1.shape == (enc.dim,)
    assert np.linalg.norm(e1) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(e1, e2)
    assert enc.name.startswith("voxel-occupancy-v3-") and enc.name == VoxelOccupancyEncoder(SPACE).name


def test_cosine_decreases_with_pose_distance(enc):
    rng = np.random.default_rng(1)
    base = enc.encode(box_surface([0.08, 0.08, 0.1], [0.6, 0.0, -0.05], 2048, rng))
    cos = [float(base @ enc.encode(box_surface([0.08, 0.08, 0.1], [0.6 + dx, 0.0, -0.05], 2048, rng)))
           for dx in (0.0, 0.01, 0.04, 0.15)]
    assert cos[0] > 0.97  # a new sample of the same object in the same pose
    assert cos[0] > cos[1] > cos[2] > cos[3]
    assert cos[3] < 0.9  # only the shape grid (weight 0.8) still matches 15 cm away


def test_same_shape_elsewhere_beats_other_shape_nearby(enc):
    rng = np.random.default_rng(3)
    ref = enc.encode(box_surface([0.08, 0.08, 0.10], [0.6, 0.1, -0.05], 2048, rng))
    same_far = enc.encode(box_surface([0.08, 0.08, 0.10], [0.75, -0.1, -0.05], 2048, rng))
    other_near = enc.encode(box_surface([0.14, 0.05, 0.06], [0.62, 0.1, -0.07], 2048, rng))
    assert float(ref @ same_far) > float(ref @ other_near)


def test_shape_matters_at_the_same_place(enc):
    rng = np.random.default_rng(2)
    c = [0.6, 0.1, -0.05]
    ref = enc.encode(box_surface([0.08, 0.08, 0.10], c, 2048, rng))
    similar = enc.encode(box_surface([0.09, 0.08, 0.10], c, 2048, rng))
    different = enc.encode(box_surface([0.30, 0.03, 0.03], c, 2048, rng))
    assert float(ref @ similar) > float(ref @ different) + 0.2


def test_bad_input_raises_and_an_object_outside_the_workspace_is_its_shape(enc):
    rng = np.random.default_rng(6)
    pts = box_surface([0.08, 0.08, 0.1], [0.6, 0.0, -0.05], 2048, rng)
    far = enc.encode(pts + np.array([3.0, 0.0, 0.0], np.float32))       # no point in the pose grid
    shape_part = enc.encode(pts)[-enc.config.shape_cells ** 3:]
    assert np.isclose(np.linalg.norm(far), 1.0, atol=1e-5) and not far[:-enc.config.shape_cells ** 3].any()
    assert np.allclose(far[-enc.config.shape_cells ** 3:], shape_part / np.linalg.norm(shape_part), atol=1e-5)
    with pytest.raises(InvalidPointCloud):
        enc.encode(np.zeros((0, 3), np.float32))
    with pytest.raises(InvalidPointCloud):
        enc.encode(np.array([[0.6, 0.0, np.nan]], np.float32))


def test_config_and_workspace_name_the_embedding_space():
    small = VoxelOccupancyEncoder(SPACE, VoxelOccupancyConfig(pose_cell_m=0.1, shape_cells=4))
    assert small.dim == 6 * 9 * 4 + 64 and small.name != VoxelOccupancyEncoder(SPACE).name
    moved = VoxelOccupancyEncoder(Workspace((1.35, -0.45, -0.11), (1.90, 0.45, 0.29)))
    assert moved.name != VoxelOccupancyEncoder(SPACE).name and moved.dim == VoxelOccupancyEncoder(SPACE).dim
    with pytest.raises(ConfigError):
        Workspace((1, 0, 0), (0, 1, 1))
    with pytest.raises(ConfigError):
        VoxelOccupancyConfig(pose_cell_m=0)
    with pytest.raises(ConfigError, match="Workspace"):
        VoxelOccupancyEncoder(None)


def test_the_same_scene_in_a_shifted_workspace_embeds_alike():
    """Translating the objects and the workspace together leaves the embeddings unchanged."""
    rng = np.random.default_rng(4)
    pts = box_surface([0.08, 0.08, 0.1], [0.6, 0.0, -0.05], 2048, rng)
    shift = np.array([-1.2, 0.7, 0.5])
    moved = VoxelOccupancyEncoder(Workspace(tuple(np.add(SPACE.lo, shift)), tuple(np.add(SPACE.hi, shift))))
    assert np.allclose(VoxelOccupancyEncoder(SPACE).encode(pts), moved.encode(pts + shift), atol=1e-4)


def test_configs_from_numpy_scalars_serialise_and_bad_fields_are_config_errors():
    import json
    from dataclasses import asdict

    lo = np.array([0.1, -0.5, -0.2])
    space = Workspace(lo, lo + np.float32(0.8))
    config = VoxelOccupancyConfig(pose_cell_m=np.float32(0.1), sigma_cells=np.float64(1.0), shape_cells=np.int64(8))
    assert json.loads(json.dumps([asdict(config), space.to_dict()]))[1]["lo"] == list(lo)
    enc = VoxelOccupancyEncoder(space, config)
    pts = np.random.default_rng(0).uniform(lo + 0.1, lo + 0.3, (200, 3)).astype(np.float32)
    assert np.isclose(np.linalg.norm(enc.encode(pts)), 1.0, atol=1e-5)
    with pytest.raises(ConfigError, match="numbers"):
        VoxelOccupancyConfig(sigma_cells="a")
    with pytest.raises(ConfigError, match="3 numbers"):
        Workspace(("a", 0, 0), (1, 1, 1))


def test_workspace_from_clouds_contains_them_with_a_margin():
    rng = np.random.default_rng(5)
    clouds = [box_surface([0.1, 0.1, 0.1], c, 300, rng) for c in ([0.5, 0.2, 0.0], [0.8, -0.3, 0.05])]
    space = Workspace.from_points(clouds, margin=0.1)
    assert all(space.contains(c).all() for c in clouds)
    assert np.allclose(space.lo, np.min([c.min(0) for c in clouds], axis=0) - 0.1, atol=1e-6)
    assert not space.contains(np.array([[0.5, 0.2, 1.0]]))[0] and space.contains(np.array([[0.5, 0.2, 1.0]]), 1.0)[0]
    with pytest.raises(InvalidPointCloud):
        Workspace.from_points([])
