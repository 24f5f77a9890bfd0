"""Perception training data: deterministic, labelled correctly, split by instance and category."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError
from mt3.sim.objects.base import TRAINING_SEED
from mt3.sim.perception_data import (PerceptionDataConfig, PerceptionDataset, default_sources, generate,
                                     generate_pairs, load_or_generate, procedural_sources, recognizer_splits,
                                     robosuite_sources)
from mt3.sim.scene import TABLE_HEIGHT


@pytest.fixture(scope="module")
def small():
    cfg = PerceptionDataConfig(n_per_category=5, views_per_object=2, n_points=256, n_queries=256,
                               width=160, height=120, val_categories=("button",), min_points=16, randomization=None)
    sources = [s for s in procedural_sources(5) if s.id in {"mug-00", "mug-04", "button-01"}]
    sources += robosuite_sources(("can",))
    return cfg, sources, generate(cfg, sources)


def test_shapes_splits_and_determinism(small):
    cfg, sources, ds = small
    assert ds.points_world.shape == (8, 256, 3) and ds.points_world.dtype == np.float32
    assert ds.queries_world.shape == (8, 256, 3) and ds.occupancy.shape == (8, 256)
    assert ds.splits == ["train", "val_instance", "val_category", "train"]
    assert len(ds.select("val_instance")) == 2 and set(ds.select("train").object_index) == {0, 3}
    again = generate(cfg, sources)
    assert np.array_equal(again.points_world, ds.points_world) and np.array_equal(again.T_world_obj, ds.T_world_obj)
    other = generate(PerceptionDataConfig(**{**cfg.__dict__, "seed": 1}), sources)
    assert not np.allclose(other.T_world_obj, ds.T_world_obj)


def test_recognizer_splits_train_on_held_out_categories_and_validate_on_unseen_instances(small):
    _, _, ds = small
    train, val = recognizer_splits(ds)
    assert set(train.object_index) == {0, 2, 3} and set(val) == {"val_instance"}
    assert set(val["val_instance"].object_index) == {1} and len(train) + len(val["val_instance"]) == len(ds)


def test_symmetry_orders_measured_on_the_objects(small):
    _, _, ds = small
    assert ds.symmetry_orders == [1, 1, 4, 0]  # mugs (handle), square button base, round can


def test_views_lie_on_the_posed_object(small):
    _, _, ds = small
    for v in range(len(ds)):
        T = ds.T_world_obj[v]
        assert np.allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3)) and abs(T[2, 0]) < 1e-9  # yaw only
        # the partial cloud sits on the table near the object origin (a little table from mask dilation)
        pts = ds.points_world[v]
        assert pts[:, 2].min() > TABLE_HEIGHT - 0.02
        assert np.median(np.linalg.norm(pts[:, :2] - T[:2, 3], axis=1)) < 0.12
        occ, q = ds.occupancy[v], ds.queries_world[v]
        assert 0.02 < occ.mean() < 0.8  # balanced labels
        assert np.all(q[occ, 2] >= TABLE_HEIGHT - 1e-3)  # nothing occupied below the table


def test_occupancy_matches_analytic_cylinder(small):
    """The first mug's occupied queries lie in its body cylinder or handle (object frame)."""
    from mt3.sim.objects import make_instance

    _, _, ds = small
    p = make_instance("mug", 0).params
    T = ds.T_world_obj[0]
    local = (ds.queries_world[0].astype(np.float64) - T[:3, 3]) @ T[:3, :3]
    r = np.hypot(local[:, 0], local[:, 1])
    in_body = (r <= p.radius) & (local[:, 2] >= 0) & (local[:, 2] <= p.height)
    occ = ds.occupancy[0]
    assert np.all(occ[in_body])  # every query inside the body is labelled occupied
    outside = r > p.radius + p.handle_reach + 0.01
    assert not np.any(occ[outside])


def test_cache_round_trip(tmp_path, small):
    cfg, _, ds = small
    path = ds.save(tmp_path / "d.npz")
    back = PerceptionDataset.load(path)
    assert np.array_equal(back.occupancy, ds.occupancy) and back.object_ids == ds.object_ids
    assert back.symmetry_orders == ds.symmetry_orders
    cfg2 = PerceptionDataConfig(n_per_category=1, views_per_object=2, n_points=32, n_queries=32, width=80,
                                height=60, use_robosuite=False, min_points=4, categories=("mug",), randomization=None)
    first = load_or_generate(cfg2, tmp_path)
    assert (tmp_path / f"perception_{cfg2.key()}.npz").is_file()
    assert np.array_equal(load_or_generate(cfg2, tmp_path).points_world, first.points_world)


def test_bad_config_raises():
    with pytest.raises(ConfigError):
        PerceptionDataConfig(views_per_object=1)
    with pytest.raises(ConfigError, match="clean stream"):
        PerceptionDataConfig(instance_seed=0)   # the benchmark's seed-0 instances are not training data
    with pytest.raises(ConfigError):
        PerceptionDataset.select(PerceptionDataset(*(np.zeros(0),) * 5), "test")


def test_training_objects_are_never_benchmark_instances():
    """The clean stream: no training instance (every category, the default count) equals an instance
    of a benchmark suite at seeds 0-9, and suites refuse seeds of the training stream."""
    from mt3.sim.objects import CATEGORIES, make_instances
    from mt3.tasks.suite import SuiteConfig

    cfg = PerceptionDataConfig(use_robosuite=False)
    assert {s.category for s in default_sources(cfg)} == set(CATEGORIES)
    for category in CATEGORIES:
        train = [repr(i.params) for i in make_instances(category, cfg.n_per_category, cfg.instance_seed)]
        bench = {repr(i.params) for seed in range(10) for i in make_instances(category, 5, seed)}
        assert not bench & set(train), category
    with pytest.raises(ConfigError, match="training stream"):
        SuiteConfig(seed=TRAINING_SEED)


def test_randomised_views_move_the_world_and_keep_their_labels():
    """With domain randomisation each object has its own world frame (table height, base offset) and
    camera; clouds, occupancy and poses stay consistent in that world frame, and pairs' T_delta maps
    the demo view onto the live one."""
    from mt3.geometry import se3
    from mt3.sim.objects import make_instance

    cfg = PerceptionDataConfig(views_per_object=3, n_points=256, n_queries=256, use_robosuite=False, min_points=16)
    sources = [s for s in procedural_sources(2, seed=TRAINING_SEED, categories=("mug", "drawer"))]
    ds = generate(cfg, sources)
    z = ds.T_world_obj[:, 2, 3]
    assert np.allclose(z[:3], z[0]) and np.ptp(z) > 1e-3          # one world per object, differing
    for v in range(len(ds)):
        local = se3.apply(se3.inverse(ds.T_world_obj[v]), ds.points_world[v].astype(np.float64))
        assert np.median(np.linalg.norm(local[:, :2], axis=1)) < 0.15 and np.median(local[:, 2]) > -0.01
    p = make_instance("mug", 0, TRAINING_SEED).params
    local = se3.apply(se3.inverse(ds.T_world_obj[0]), ds.queries_world[0].astype(np.float64))
    r = np.hypot(local[:, 0], local[:, 1])
    assert np.all(ds.occupancy[0][(r <= p.radius) & (local[:, 2] >= 0) & (local[:, 2] <= p.height)])
    pair = generate_pairs(cfg, sources[:1], 1, np.pi)[0]
    moved = se3.apply(pair.T_delta, pair.T_world_obj_demo[:3, 3][None])[0]
    live_centre = np.median(pair.points_live, axis=0)
    assert np.linalg.norm(moved[:2] - live_centre[:2]) < 0.15
