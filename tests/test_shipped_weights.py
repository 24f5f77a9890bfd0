"""The weights shipped in mt3/assets load offline, are small, documented, and embed deterministically."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ObjectNotRecognized

from mt3.perception.learned import (DEFAULT_ENCODER_PATH, DEFAULT_POSE_PATH, NAME, LearnedGeometryEncoder,
                                    LearnedPoseEstimator)
from mt3.perception.learned_segmentation import DEFAULT_SEGMENTER_PATH, LearnedSegmenter
from mt3.perception.recognition import DEFAULT_RECOGNIZER_PATH, ShapeRecognizer


pytestmark = pytest.mark.usefixtures("torch_one_thread")


def cylinder(rng: np.random.Generator, centre, radius: float, height: float, n: int = 1500) -> np.ndarray:
    a = rng.uniform(-np.pi, np.pi, n)
    z = rng.uniform(0, height, n)
    return (np.stack([radius * np.cos(a), radius * np.sin(a), z], 1) + centre).astype(np.float32)


def box(rng: np.random.Generator, centre, half, n: int = 1500) -> np.ndarray:
    p = rng.uniform(-1, 1, (n, 3))
    face = rng.integers(0, 3, n)
    p[np.arange(n), face] = np.sign(p[np.arange(n), face])
    return (p * half + centre).astype(np.float32)


@pytest.mark.parametrize("path", [DEFAULT_ENCODER_PATH, DEFAULT_POSE_PATH, DEFAULT_SEGMENTER_PATH,
                                  DEFAULT_RECOGNIZER_PATH])
def test_weights_are_small_and_have_a_model_card(path):
    assert path.is_file(), f"{path} missing: train and ship it (see the model card)"
    assert path.stat().st_size <= 20 * 1024 * 1024
    card = path.with_suffix(".md").read_text()
    for word in ("Data", "Seed", "Command", "Training time", "Validation"):
        assert word.lower() in card.lower()


def test_shipped_encoder_embeds_deterministically_and_discriminates():
    enc = LearnedGeometryEncoder()
    assert enc.name == NAME and enc.dim == enc.model.config.embed_dim
    assert enc.model.metadata["steps"] > 0
    rng = np.random.default_rng(0)
    mug_like = cylinder(rng, [0.6, 0.0, -0.1], 0.03, 0.09)
    z = enc.encode(mug_like)
    assert z.dtype == np.float32 and abs(np.linalg.norm(z) - 1) < 1e-5
    assert np.array_equal(z, LearnedGeometryEncoder().encode(mug_like.copy()))  # fresh load, same code
    resampled = cylinder(np.random.default_rng(1), [0.6, 0.0, -0.1], 0.03, 0.09)
    slab = box(rng, [0.6, 0.0, -0.08], [0.12, 0.04, 0.02])
    assert float(z @ enc.encode(resampled)) > float(z @ enc.encode(slab))


def test_shipped_regressor_is_deterministic():
    est = LearnedPoseEstimator()
    rng = np.random.default_rng(0)
    demo = box(rng, [0.6, 0.1, -0.08], [0.08, 0.03, 0.02])
    live = box(rng, [0.55, -0.1, -0.08], [0.03, 0.08, 0.02])
    a, b = est.regress(demo, live), LearnedPoseEstimator().regress(demo, live)
    assert a.shape == (est.config.n_hypotheses, 4, 4) and np.array_equal(a, b)
    assert np.allclose(a[:, :3, :3] @ np.transpose(a[:, :3, :3], (0, 2, 1)), np.eye(3), atol=1e-6)
    assert np.allclose(a[:, 2, :3], [0, 0, 1], atol=1e-9)  # 4-DoF: rotation about z only


def test_shipped_segmenter_finds_the_target_of_a_benchmark_scene():
    """A quick-suite evaluation scene (benchmark instances, never training ones): the target's
    noun gives a mask on the target. (An absent noun still often gets pixels: see the model card.)"""
    from mt3.eval.evaluation import EVAL_STREAM
    from mt3.tasks.episode import make_episode
    from mt3.tasks.suite import TaskSuite, suite_config

    suite = TaskSuite(suite_config("quick", seed=0, skills=("open drawer", "pick up mug"), n_instances=1))
    seg = LearnedSegmenter()
    for task in suite:
        episode = make_episode(task, suite.scene_rng(task, EVAL_STREAM), depth_noise=True)
        try:
            obs = episode.world.capture()
            mask, truth = seg.segment(obs, task.target), obs.masks[task.target]
            assert (mask & truth).sum() / (mask | truth).sum() > 0.5, task.id
        finally:
            episode.world.close()


def test_shipped_recognizer_tells_a_tall_cylinder_from_a_slab():
    rec = ShapeRecognizer()
    rng = np.random.default_rng(0)
    candle = cylinder(rng, [0.6, 0.0, -0.1], 0.025, 0.12)
    other_candle = cylinder(np.random.default_rng(1), [0.5, 0.2, -0.1], 0.025, 0.12)
    slab = box(rng, [0.6, 0.0, -0.09], [0.12, 0.08, 0.01])
    same = rec.recognise(other_candle, candle, "pillar candle")
    assert same.similarity > 0.8 and same.similarity > rec.recognise(slab, candle, "pillar candle").similarity + 0.4
    with pytest.raises(ObjectNotRecognized):
        rec.check(slab, candle, "pillar candle")
    assert np.array_equal(rec.probabilities(candle), ShapeRecognizer().probabilities(candle.copy()))
