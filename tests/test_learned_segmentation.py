"""The learned segmenter: network shapes, training on tiny synthetic scenes, inference rules, the audit."""
from dataclasses import replace

import numpy as np
import pytest
import torch

from mt3.errors import ConfigError, InvalidObservation, SegmentationFailed
from mt3.eval.attribution import SegmentationAudit, Truth, attribute
from mt3.eval.rollout import Rollout
from mt3.perception.learned_segmentation import LearnedSegmenter
from mt3.perception.models.segmenter_net import SegmenterConfig, SegmenterNet, image_tensor, noun_text
from mt3.perception.segmentation import frame_arrays
from mt3.perception.segmenter_training import SegmenterTrainConfig, evaluate_segmenter, train_segmenter
from mt3.retrieval.text_embedding import TextEmbedder
from mt3.robot.protocol import Observation

S = 32  # synthetic image size


class Shapes:
    """Views of 1-3 shapes on a grey table: "cube" (a reddish square) and "ball" (a bluish disk);
    labels are object indices, categories per view."""

    def __init__(self, n: int, seed: int):
        rng = np.random.default_rng(seed)
        yy, xx = np.mgrid[:S, :S]
        self.rgb = np.full((n, S, S, 3), 120, np.uint8)
        self.depth = np.full((n, S, S), 1.0, np.float32)
        self.labels = np.zeros((n, S, S), np.uint8)
        self.cats: list[list[str]] = []
        for v in range(n):
            cats = [str(c) for c in rng.choice(["cube", "ball"], int(rng.integers(1, 4)))]
            for k, c in enumerate(cats):
                cy, cx, r = *rng.integers(6, S - 6, 2), int(rng.integers(3, 6))
                inside = (np.abs(yy - cy) <= r) & (np.abs(xx - cx) <= r) if c == "cube" else \
                    (yy - cy) ** 2 + (xx - cx) ** 2 <= r * r
                colour = rng.integers(0, 90, 3)
                colour[0 if c == "cube" else 2] = rng.integers(170, 255)
                self.rgb[v][inside] = colour
                self.depth[v][inside] = 0.95
                self.labels[v][inside] = k + 1
            self.cats.append(cats)

    def __len__(self):
        return len(self.rgb)

    def categories_of(self, view):
        return self.cats[view]

    def mask(self, view, category):
        ids = [k + 1 for k, c in enumerate(self.cats[view]) if c == category]
        return np.isin(self.labels[view], ids)


@pytest.fixture(scope="module")
def nouns():
    names = ["cube", "ball"]
    return dict(zip(names, TextEmbedder().embed(names)))


@pytest.fixture(scope="module")
def trained(nouns, tmp_path_factory):
    cfg = SegmenterTrainConfig(model=SegmenterConfig(widths=(8, 16, 16, 16), width=S, height=S), permute_channels=0.0)
    cfg.train = replace(cfg.train, steps=500, batch_size=16, lr=3e-3, eval_every=500)
    threads = torch.get_num_threads()
    torch.set_num_threads(1)  # small convolutions: one thread is fastest, and safe on a busy machine
    try:
        result = train_segmenter(cfg, tmp_path_factory.mktemp("seg"), Shapes(400, 0), nouns,
                                 {"val": Shapes(60, 1)}, progress=False)
    finally:
        torch.set_num_threads(threads)
    return SegmenterNet.from_pretrained(result.path), result


def test_the_network_maps_an_rgbd_frame_and_a_noun_to_half_resolution_logits():
    net = SegmenterNet(SegmenterConfig(widths=(4, 4, 8, 8), width=64, height=48)).eval()
    rgb = torch.randint(0, 255, (2, 48, 64, 3), dtype=torch.uint8)
    depth = torch.rand(2, 48, 64)
    depth[0, :5] = 0
    x = image_tensor(rgb, depth)
    assert x.shape == (2, 5, 48, 64) and torch.all(x[0, 4, :5] == 0) and torch.all(x[0, 3, :5] == 0)
    assert net(x, torch.randn(2, 384)).shape == (2, 24, 32)
    assert noun_text("toggle_switch") == "toggle switch"
    with pytest.raises(Exception, match="divisible by 16"):
        SegmenterConfig(width=50)


def test_training_learns_to_tell_nouns_apart(trained, nouns):
    model, result = trained
    assert result.metrics["val/iou"] > 0.6, result.metrics
    assert set(evaluate_segmenter(model, Shapes(20, 1), nouns)) == {"loss", "iou", "absent_false_positive"}
    # The noun matters: in views with one cube and one ball, each noun's mask lies on its own shape.
    seg, data = LearnedSegmenter(model, min_pixels=4), Shapes(80, 4)
    right = total = 0
    for v in range(len(data)):
        if sorted(data.categories_of(v)) != ["ball", "cube"] or np.bincount(data.labels[v].ravel(), minlength=3).min() < 20:
            continue  # one cube and one ball, both well visible
        truth = np.kron(data.labels[v], np.ones((2, 2), np.uint8))
        for k, noun in enumerate(data.categories_of(v)):
            mask = seg.segment(_observation(data, v), noun)
            right += (truth[mask] == k + 1).mean() > 0.8
            total += 1
    assert total >= 10 and right / total > 0.8, (right, total)


def _observation(data, view, H=64, W=64):
    """A synthetic view scaled up to (H, W), as a camera frame."""
    up = lambda a: np.kron(a, np.ones((H // S, W // S) + (1,) * (a.ndim - 2), a.dtype))  # noqa: E731
    return Observation(rgb=up(data.rgb[view]), depth=up(data.depth[view]), K=np.eye(3), T_world_cam=np.eye(4),
                       T_world_ee=np.eye(4))


def test_the_segmenter_returns_one_object_at_frame_resolution(trained):
    model, _ = trained
    seg = LearnedSegmenter(model)
    data = Shapes(1, 2)   # two cubes apart (the larger one more visible) and a ball between them
    data.rgb[0], data.depth[0], data.labels[0] = 120, 1.0, 0
    for k, (rows, cols) in enumerate(((slice(2, 12), slice(2, 12)), (slice(22, 28), slice(22, 28)))):
        data.rgb[0][rows, cols], data.depth[0][rows, cols], data.labels[0][rows, cols] = (220, 30, 30), 0.95, k + 1
    data.rgb[0][14:19, 14:19], data.labels[0][14:19, 14:19] = (30, 30, 220), 3
    mask = seg.segment(_observation(data, 0), "the Cube")
    assert mask.shape == (64, 64) and mask.dtype == bool
    truth = np.kron(data.labels[0], np.ones((2, 2), np.uint8))
    assert (truth[mask] == 1).mean() > 0.8, "one instance of the noun (the most confident), not all of them"
    assert not (truth[mask] == 2).any()
    both = seg.candidates(_observation(data, 0), "cube")
    assert len(both) == 2 and (truth[both[1]] == 2).mean() > 0.8, "the other cube is the second candidate"
    offered = []
    chosen = seg.segment(_observation(data, 0), "cube", prefer=lambda masks: offered.append(len(masks)) or 1)
    assert offered == [2] and np.array_equal(chosen, both[1]), "prefer picks among the candidates"
    audited = SegmentationAudit(seg)   # the bench's wrappers pass prefer on
    assert np.array_equal(audited.segment(_observation(data, 0), "cube", prefer=lambda masks: 1), both[1])
    with pytest.raises(ConfigError, match="candidate 5 of 2"):
        seg.segment(_observation(data, 0), "cube", prefer=lambda masks: 5)
    solo = LearnedSegmenter(model, candidate_share=1.0)   # only the most confident region is a candidate
    assert len(solo.candidates(_observation(data, 0), "cube")) == 1


def test_the_segmenter_refuses_absent_objects_and_bad_frames(trained):
    model, _ = trained
    seg = LearnedSegmenter(model, min_pixels=10)
    data = Shapes(40, 3)
    only_balls = next(v for v in range(len(data)) if set(data.categories_of(v)) == {"ball"})
    with pytest.raises(SegmentationFailed, match="cube"):
        seg.segment(_observation(data, only_balls), "cube")
    obs = _observation(data, 0)
    with pytest.raises(InvalidObservation, match="uint8"):
        seg.segment(replace(obs, rgb=obs.rgb.astype(np.float32)), "ball")
    bad = obs.depth.copy()
    bad[3, 3] = np.nan  # a sensor hole: invalid depth (0), counted, not an error
    holed = replace(obs, depth=bad)
    assert holed.n_invalid_depth == 1 and holed.depth[3, 3] == 0.0
    assert frame_arrays(holed)[1][3, 3] == 0.0  # what the segmenter reads
    with pytest.raises(InvalidObservation, match="millimetres"):
        holed.depth = (obs.depth * 1000).astype(np.uint16)  # edited after construction: the segmenter checks
        seg.segment(holed, "ball")
    with pytest.raises(ConfigError, match="non-empty"):
        seg.segment(obs, "  ")
    with pytest.raises(ConfigError):
        LearnedSegmenter(model, threshold=1.5)


def test_the_audit_scores_the_first_mask_and_a_wrong_object_is_a_segmentation_failure():
    class Fixed:
        def __init__(self, mask):
            self.mask = mask

        def segment(self, observation, object_name):
            return self.mask

    truth = np.zeros((8, 8), bool)
    truth[:4] = True
    obs = Observation(rgb=np.zeros((8, 8, 3), np.uint8), depth=np.ones((8, 8), np.float32), K=np.eye(3),
                      T_world_cam=np.eye(4), T_world_ee=np.eye(4), masks={"mug": truth})
    audit = SegmentationAudit(Fixed(~truth))
    audit.start("mug")
    audit.segment(obs, "mug")
    audit.inner = Fixed(truth)
    audit.segment(obs, "mug")           # later masks of the episode do not count
    assert audit.first_iou == 0.0
    live = Truth("pick up mug", "mug", "mug-00", np.eye(4))
    failed = Rollout(plan=None, completed=True)
    assert attribute(failed, False, live, mask_iou=0.0).stage == "segmentation"
    assert attribute(failed, False, live, mask_iou=0.9).stage == "execution"
    assert attribute(failed, True, live, mask_iou=0.0).stage is None
    audit.start("mug")
    audit.segment(obs, "mug")
    assert audit.first_iou == 1.0


def test_the_bench_knows_its_segmenters():
    from mt3.eval.runner import BenchConfig

    assert BenchConfig(segmenter="learned").segmenter == "learned"
    with pytest.raises(ConfigError, match="segmenter"):
        BenchConfig(segmenter="oracle")


def test_the_shipped_segmenter_was_trained_on_every_category_of_the_object_library():
    """A category added to the library after training is a noun the shipped segmenter has never seen
    (it then finds nothing, or another object): retrain (`mt3 train segmenter`) and update its model card."""
    from mt3.perception.learned_segmentation import DEFAULT_SEGMENTER_PATH
    from mt3.perception.models.checkpoint import load_checkpoint
    from mt3.sim.objects import CATEGORIES

    trained_on = set(load_checkpoint(DEFAULT_SEGMENTER_PATH)["metadata"].get("categories", ()))
    assert sorted(set(CATEGORIES) - trained_on) == []
