"""VoxelOccupancyEncoder: unit-norm, deterministic, pose- and shape-aware, fails loudly."""
import numpy as np
import pytest

from mt3.errors import ConfigError, InvalidPointCloud
from mt3.perception.encoders import ENCODERS, GeometryEncoder, VoxelOccupancyConfig, VoxelOccupancyEncoder


def box_surface(size, center, n, rng):
    """Points on the surface of an axis-aligned box (world frame)."""
    size, center = np.asarray(size, float), np.asarray(center, float)
    p = rng.uniform(-0.5, 0.5, size=(n, 3))
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face]) * 0.5
    return (p * size + center).astype(np.float32)


@pytest.fixture
def enc():
    return VoxelOccupancyEncoder()


def test_unit_norm_float32_deterministic(enc):
    rng = np.random.default_rng(0)
    pts = box_surface([0.08, 0.08, 0.1], [0.6, 0.0, -0.05], 2048, rng)
    e1, e2 = enc.encode(pts), enc.encode(pts.copy())
    assert isinstance(enc, GeometryEncoder)
    assert e1.dtype == np.float32 and e1.shape == (enc.dim,)
    assert np.linalg.norm(e1) == pytest.approx(1.0, abs=1e-5)
    np.testing.assert_array_equal(e1, e2)
    assert enc.name == "voxel-occupancy-v2" and ENCODERS[enc.name] is VoxelOccupancyEncoder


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


def test_bad_input_raises(enc):
    with pytest.raises(InvalidPointCloud, match="encoder box"):
        enc.encode(np.full((10, 3), 5.0, np.float32))
    with pytest.raises(InvalidPointCloud):
        enc.encode(np.zeros((0, 3), np.float32))
    with pytest.raises(InvalidPointCloud):
        enc.encode(np.array([[0.6, 0.0, np.nan]], np.float32))


def test_config_names_the_embedding_space():
    small = VoxelOccupancyEncoder(VoxelOccupancyConfig(shape=(8, 8, 4), shape_cells=4))
    assert small.dim == 256 + 64 and small.name.startswith("voxel-occupancy-v2-")
    assert small.name != VoxelOccupancyEncoder().name
    with pytest.raises(ConfigError):
        VoxelOccupancyConfig(lo=(1, 0, 0), hi=(0, 1, 1))
    with pytest.raises(ConfigError):
        VoxelOccupancyConfig(shape=(0, 4, 4))


def test_voxel_config_from_numpy_scalars_serialises_and_bad_fields_are_config_errors():
    import json
    from dataclasses import asdict

    import pytest

    from mt3.errors import ConfigError
    from mt3.perception.encoders import VoxelOccupancyConfig, VoxelOccupancyEncoder

    lo = np.array([0.1, -0.5, -0.2])
    config = VoxelOccupancyConfig(lo=lo, hi=lo + np.float32(0.8), shape=np.array([8, 8, 4]),
                                  sigma_cells=np.float64(1.0), shape_cells=np.int64(8))
    assert json.loads(json.dumps(asdict(config)))["shape"] == [8, 8, 4]
    enc = VoxelOccupancyEncoder(config)
    assert enc.name.startswith("voxel-occupancy-v2-")
    pts = np.random.default_rng(0).uniform(lo + 0.1, lo + 0.3, (200, 3)).astype(np.float32)
    assert np.isclose(np.linalg.norm(enc.encode(pts)), 1.0, atol=1e-5)
    with pytest.raises(ConfigError, match="numbers"):
        VoxelOccupancyConfig(lo=("a", 0, 0))
