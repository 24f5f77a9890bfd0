"""The shape recognizer: trained on synthetic shapes it tells them apart, and MT3 refuses a wrong object before moving."""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from synthetic_rgbd import box_object, components, cylinder_object, make_demo, make_observation  # noqa: E402

from mt3.data.store import DemoStore  # noqa: E402
from mt3.errors import ConfigError, InvalidPointCloud, ModelError, ObjectNotRecognized  # noqa: E402
from mt3.geometry import se3, so3  # noqa: E402
from mt3.perception.models.pointnet2 import PointNet2Config  # noqa: E402
from mt3.perception.models.shape_classifier import ShapeClassifier, ShapeClassifierConfig  # noqa: E402
from mt3.perception.recognition import ShapeRecognizer, horizontal_extent, noun_key, width_ratio, widths  # noqa: E402
from mt3.perception.rgbd import object_points_world  # noqa: E402
from mt3.perception.training import RecognizerTrainConfig, TrainConfig, train_recognizer, turned  # noqa: E402
from mt3.policies.mt3 import make_mt3_policy  # noqa: E402

pytestmark = pytest.mark.usefixtures("torch_one_thread")

TINY = PointNet2Config(n_points=128, sa_npoints=(32, 8), sa_radii=(0.03, 0.08), sa_nsamples=(8, 8),
                       sa_mlps=((16, 16), (16, 32)), global_dim=32)
SHAPES = {"box": lambda s: box_object((0.15 * s, 0.09 * s, 0.04 * s)), "mug": lambda s: cylinder_object(0.03 * s, 0.13 * s)}
T_DEMO = se3.make_4dof(0.60, -0.05, 0.0, 0.2)


def view(noun: str, rng: np.random.Generator, label: str | None = None):
    """An observation of the `noun` shape (scaled 0.9-1.1) at a random 4-DoF pose, labelled `label` (default: noun)."""
    T = se3.make_4dof(rng.uniform(0.5, 0.7), rng.uniform(-0.15, 0.15), 0.0, rng.uniform(-np.pi, np.pi))
    return make_observation({label or noun: (SHAPES[noun](rng.uniform(0.9, 1.1)), T)})


def _cloud(obs, label: str) -> np.ndarray:
    return object_points_world(obs, obs.masks[label], voxel_size=0.005)


class Views:
    """What train_recognizer reads of a PerceptionDataset: clouds, each view's object, each object's category."""

    def __init__(self, seed: int, per_class: int = 12):
        rng = np.random.default_rng(seed)
        clouds = [_cloud(view(noun, rng), noun) for noun in SHAPES for _ in range(per_class)]
        n = min(len(c) for c in clouds)
        self.points_world = np.stack([c[rng.choice(len(c), n, replace=False)] for c in clouds]).astype(np.float32)
        self.object_index = np.repeat([0, 1], per_class)
        self.categories = list(SHAPES)


@pytest.fixture(scope="module")
def trained(tmp_path_factory: pytest.TempPathFactory):
    config = RecognizerTrainConfig(model=ShapeClassifierConfig(classes=("box", "mug"), backbone=TINY),
                                   train=TrainConfig(steps=150, batch_size=16, lr=3e-3, eval_every=150))
    return train_recognizer(config, tmp_path_factory.mktemp("recognizer"), Views(0), {"held_out": Views(1)},
                            progress=False)


def test_training_tells_the_shapes_apart_on_held_out_views(trained) -> None:
    assert trained.steps == 150
    assert trained.metrics["held_out/top1"] >= 0.9, trained.metrics
    model = ShapeClassifier.from_pretrained(trained.path)
    assert model.config.classes == ("box", "mug")


def test_probabilities_are_a_distribution_and_deterministic(trained) -> None:
    points = _cloud(view("mug", np.random.default_rng(5)), "mug")
    rec = ShapeRecognizer(trained.path)
    p = rec.probabilities(points)
    assert p.shape == (2,) and abs(p.sum() - 1) < 1e-5 and np.all(p >= 0)
    assert np.array_equal(p, ShapeRecognizer(trained.path).probabilities(points.copy()))
    assert rec.classes[int(p.argmax())] == "mug"


def test_turned_keeps_the_centroid_and_turns_about_z() -> None:
    rng = np.random.default_rng(0)
    clouds = Views(0, per_class=2).points_world
    out = turned(clouds, np.random.default_rng(1))
    np.testing.assert_allclose(out.mean(1), clouds.mean(1), atol=1e-5)
    np.testing.assert_allclose(out[..., 2], clouds[..., 2], atol=1e-6)
    radius = lambda c: np.linalg.norm(c[..., :2] - c[..., :2].mean(1, keepdims=True), axis=-1)  # noqa: E731
    np.testing.assert_allclose(radius(out), radius(clouds), atol=1e-5)


def test_noun_key_reads_underscores_and_articles() -> None:
    assert noun_key("The Salt_Shaker ") == "salt shaker" == noun_key("salt shaker")


def test_bad_inputs_get_mt3_errors(trained) -> None:
    rec = ShapeRecognizer(trained.path)
    with pytest.raises(InvalidPointCloud):
        rec.probabilities(np.zeros((0, 3)))
    with pytest.raises(InvalidPointCloud):
        rec.probabilities(np.full((50, 3), np.nan))
    with pytest.raises(ConfigError):
        ShapeRecognizer(trained.path, turns=0)
    with pytest.raises(ConfigError):
        ShapeRecognizer(trained.path, max_size_ratio=0.9)
    with pytest.raises(ModelError):
        ShapeClassifierConfig(classes=("mug",))
    with pytest.raises(ModelError):
        ShapeRecognizer("/nonexistent/recognizer.pt").probabilities(Views(0, 1).points_world[0])


@pytest.fixture(scope="module")
def store(tmp_path_factory: pytest.TempPathFactory) -> DemoStore:
    store = DemoStore(tmp_path_factory.mktemp("recognition_store"))
    store.add_many([make_demo("pick up box", "box", SHAPES["box"](1.0), T_DEMO),
                    make_demo("pick up widget", "widget", SHAPES["box"](1.0), T_DEMO)],
                   encoder=components()["encoder"])
    return store


@pytest.mark.parametrize("skill,noun", [("pick up box", "box"), ("pick up widget", "widget")])
def test_mt3_refuses_a_wrong_object_before_moving(trained, store, skill, noun) -> None:
    """The box demo's noun is known to the classifier, the widget's is not (only the similarity to the demo judges)."""
    recognizer = ShapeRecognizer(trained.path)
    policy = make_mt3_policy(store, **components(recognizer=recognizer))
    T_live = se3.make_4dof(0.04, 0.03, 0.0, 0.3) @ T_DEMO
    plan = policy.reset(make_observation({noun: (SHAPES["box"](1.0), T_live)}), skill)
    r = plan.extras["recognition"]
    assert r["similarity"] >= recognizer.min_similarity and plan.T_delta is not None
    assert (r["ratio"] > 0.5) if noun == "box" else r["ratio"] is None   # an unknown noun: not judged
    policy = make_mt3_policy(store, **components(recognizer=recognizer))
    with pytest.raises(ObjectNotRecognized, match="does not look like"):
        policy.reset(make_observation({noun: (SHAPES["mug"](1.0), T_live)}), skill)   # a mug under the label
    with pytest.raises(ObjectNotRecognized):   # the refused plan names a demo: act must not replay it
        policy.act(make_observation({noun: (SHAPES["mug"](1.0), T_live)}))


def test_recognizer_none_checks_nothing(store) -> None:
    policy = make_mt3_policy(store, **components(recognizer="none"))
    T_live = se3.make_4dof(0.04, 0.03, 0.0, 0.3) @ T_DEMO
    plan = policy.reset(make_observation({"box": (SHAPES["box"](1.0), T_live)}), "pick up box")
    assert "recognition" not in plan.extras and "recognize" not in plan.timings


def test_each_threshold_refuses_just_above_the_measured_value(trained) -> None:
    rng = np.random.default_rng(7)
    live, demo = _cloud(view("box", rng), "box"), _cloud(view("box", rng), "box")
    r = ShapeRecognizer(trained.path).recognise(live, demo, "box", demo_key="d0")
    assert 0 <= r.similarity <= 1 + 1e-9 and r.ratio == pytest.approx(r.probability / r.demo_probability)
    wide = np.inf   # the width test off, unless it is the one tested
    below = ShapeRecognizer(trained.path, min_similarity=r.similarity - 1e-6, min_ratio=0.0, max_size_ratio=wide)
    assert below.check(live, demo, "box").similarity == pytest.approx(r.similarity)
    with pytest.raises(ObjectNotRecognized, match="matches the demo's object"):
        ShapeRecognizer(trained.path, min_similarity=r.similarity + 1e-6, min_ratio=0.0,
                        max_size_ratio=wide).check(live, demo, "box")
    # The similarity is judged only where the classifier takes the demo's object for its noun.
    dissimilar = dict(min_similarity=r.similarity + 1e-6, min_ratio=0.0, max_size_ratio=wide)
    ShapeRecognizer(trained.path, min_demo_probability=r.demo_probability + 1e-6, **dissimilar).check(live, demo, "box")
    with pytest.raises(ObjectNotRecognized, match="matches the demo's object"):
        ShapeRecognizer(trained.path, min_demo_probability=r.demo_probability - 1e-6, **dissimilar).check(
            live, demo, "box")
    with pytest.raises(ObjectNotRecognized, match="matches the demo's object"):   # an unknown noun: always judged
        ShapeRecognizer(trained.path, min_demo_probability=0.999, **dissimilar).check(live, demo, "widget")
    with pytest.raises(ConfigError):
        ShapeRecognizer(trained.path, min_demo_probability=1.0)
    if r.ratio < 1:   # the near miss of the ratio threshold (a ratio >= 1 cannot be refused by it)
        with pytest.raises(ObjectNotRecognized, match="times the demo object's"):
            ShapeRecognizer(trained.path, min_similarity=0.0, min_ratio=r.ratio + 1e-6,
                            max_size_ratio=wide).check(live, demo, "box")
    ShapeRecognizer(trained.path, min_similarity=0.0, min_ratio=0.999, max_size_ratio=wide).check(live, demo, "widget")
    assert r.size_ratio >= 1
    ShapeRecognizer(trained.path, min_similarity=0.0, min_ratio=0.0, max_size_ratio=r.size_ratio + 1e-6).check(
        live, demo, "box")
    if r.size_ratio > 1:
        with pytest.raises(ObjectNotRecognized, match="width"):
            ShapeRecognizer(trained.path, min_similarity=0.0, min_ratio=0.0,
                            max_size_ratio=max(r.size_ratio - 1e-6, 1.0)).check(live, demo, "box")


def test_horizontal_extent_of_a_square_footprint_does_not_depend_on_its_yaw() -> None:
    """A square has no principal axis; the widest span over directions is its diagonal at every yaw."""
    rng = np.random.default_rng(4)
    xy = rng.uniform(-0.05, 0.05, size=(6000, 2))
    extents = [horizontal_extent(np.c_[xy @ so3.rot_z(yaw)[:2, :2].T, rng.uniform(0, 0.02, 6000)])
               for yaw in np.linspace(0, np.pi / 2, 7)]
    assert max(extents) / min(extents) < 1.03
    assert min(extents) > 0.105   # the side's 2nd-98th percentile span is 0.096 m; the diagonal's is longer


def _hook_rack(rng: np.random.Generator, peg: bool = True) -> np.ndarray:
    """(N, 3): a 12 cm square plate 1 cm thick, a 2 cm post 20 cm tall and (peg) a thin peg reaching
    9 cm out from the post's top half, as a learned mask sees it with or without the peg."""
    plate = np.c_[rng.uniform(-0.06, 0.06, (3000, 2)), rng.uniform(0, 0.01, 3000)]
    post = np.c_[rng.uniform(-0.01, 0.01, (800, 2)), rng.uniform(0.01, 0.2, 800)]
    t = rng.uniform(0, 1, 300)
    arm = np.c_[0.09 * t, rng.uniform(-0.004, 0.004, 300), 0.1 + 0.08 * t]
    return np.r_[plate, post, arm] if peg else np.r_[plate, post]


def test_width_ratio_survives_a_mask_that_misses_a_thin_upper_part_or_spills_onto_the_table() -> None:
    rng = np.random.default_rng(5)
    whole, pegless = _hook_rack(rng), _hook_rack(rng, peg=False)
    assert horizontal_extent(whole) > 3 * horizontal_extent(pegless)   # above the bottom quarter: post + peg, or post
    assert width_ratio(widths(whole), widths(pegless)) < 1.15
    table = np.c_[rng.uniform(-0.12, 0.12, (1200, 2)), np.zeros(1200)]   # a mask spilling onto the table
    assert width_ratio(widths(whole), widths(np.r_[_hook_rack(rng), table])) < 1.15
    narrow = _hook_rack(rng) * [0.6, 0.6, 1.0]   # the same shape, 0.6 times as wide
    assert width_ratio(widths(whole), widths(narrow)) > 1.5


def test_horizontal_extent_is_the_long_side_at_any_yaw() -> None:
    rng = np.random.default_rng(3)
    for yaw in (0.0, 0.7, 2.0):
        xy = rng.uniform([-0.1, -0.03], [0.1, 0.03], size=(4000, 2))
        pts = np.c_[xy @ so3.rot_z(yaw)[:2, :2].T + [0.6, 0.1], rng.uniform(0, 0.05, 4000)]
        assert horizontal_extent(pts) == pytest.approx(0.2 * 0.96, rel=0.03)   # the 2nd-98th percentile span
        table = np.c_[rng.uniform([0.4, -0.1], [0.8, 0.3], size=(1500, 2)), np.zeros(1500)]   # a mask spilling onto it
        assert horizontal_extent(np.r_[pts, table]) == pytest.approx(0.2 * 0.96, rel=0.05)


def test_a_narrower_object_of_the_same_shape_is_refused_by_its_width(trained) -> None:
    """A glue stick for a salt shaker: both plain cylinders, one half as wide."""
    T = se3.make_4dof(0.6, 0.0, 0.0, 0.0)
    demo = _cloud(make_observation({"mug": (cylinder_object(0.03, 0.13), T)}), "mug")
    same = _cloud(make_observation({"mug": (cylinder_object(0.032, 0.13), T)}), "mug")
    narrow = _cloud(make_observation({"mug": (cylinder_object(0.015, 0.13), T)}), "mug")
    rec = ShapeRecognizer(trained.path, min_similarity=0.0, min_ratio=0.0)   # the width test alone (default 1.3)
    assert rec.check(same, demo, "mug").size_ratio < 1.15
    with pytest.raises(ObjectNotRecognized, match="width"):
        rec.check(narrow, demo, "mug")
