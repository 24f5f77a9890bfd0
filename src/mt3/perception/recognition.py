"""Shape recognition: is the segmented object the kind of object the demo was recorded with?

A segmenter asked for "the mug" returns the best mask it has, even when the thing under it is a
candle. `ShapeRecognizer` checks the answer before anything moves. A PointNet++ classifier over the
object library's nouns (`mt3.perception.models.shape_classifier`, weights shipped in
`mt3/assets/shape_recognizer.pt`) gives each cloud a posterior over nouns, averaged over `turns`
yaw turns. Two things are compared:
- the live object's posterior with the retrieved demo's object's (their Bhattacharyya coefficient,
  `similarity`): a check against what the user demonstrated, so it also works for objects and nouns
  the classifier was never trained on, where it reads the posterior as a shape descriptor;
- the live posterior of the noun relative to the demo object's (`ratio`), when the classifier knows
  the noun: the live object must not be much less of a "mug" than the demo's mug was;
- the live object's width relative to the demo object's (`size_ratio`, `width_ratio`): two categories
  of one shape in different sizes (a glue stick and a salt shaker are both plain cylinders) give
  similar posteriors but not similar widths.
The first two below their thresholds, or the third above its, raise `ObjectNotRecognized` (a
`SegmentationFailed`). The defaults (0.4, 0.05 and 1.3) were chosen on development seeds 5 and 6 of
the quick suite (the README's "Recognition" paragraph). The similarity is not judged when the
classifier knows the noun but does not take the demo's own object for one (its probability below
`min_demo_probability`, 0.05): such an object lies outside what it learned of the noun, and its
posterior there moves with mask noise (a flat cloth is a mousepad in the demo, a pot lid in the
rollout); the ratio and the width still are. That gate was chosen on the same development seeds.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mt3.errors import ConfigError, InvalidPointCloud, ObjectNotRecognized
from mt3.geometry import pointcloud
from mt3.perception.learned import ASSETS, resample
from mt3.perception.models.shape_classifier import ShapeClassifier, turned_about_centroid
from mt3.perception.segmentation import normalise_label

DEFAULT_RECOGNIZER_PATH = ASSETS / "shape_recognizer.pt"


def horizontal_extent(points_world: np.ndarray, bottom: float = 0.25) -> float:
    """Width (m) of a world-frame cloud (N, 3): the largest 2nd-98th percentile span of its x, y
    projection over 18 directions 10 degrees apart (yaw-invariant, and steady for a square footprint,
    whose principal axis is not), over the points above the bottom `bottom` share of its height (at
    least 3 mm up; all points when fewer than 20 are left)."""
    z = points_world[:, 2]
    lo, hi = np.percentile(z, [1, 99])
    upper = points_world[z > lo + max(bottom * (hi - lo), 0.003)]
    xy = (upper if len(upper) >= 20 else points_world)[:, :2].astype(np.float64)
    angles = np.arange(18) * (np.pi / 18)
    spans = np.percentile(xy @ np.stack([np.cos(angles), np.sin(angles)]), [2, 98], axis=0)
    return float((spans[1] - spans[0]).max())


def widths(points_world: np.ndarray) -> np.ndarray:
    """(2,) the `horizontal_extent` of a world-frame cloud (N, 3) over the points above the bottom quarter
    of its height, and over all but its bottom 3 mm."""
    return np.array([horizontal_extent(points_world, 0.25), horizontal_extent(points_world, 0.0)])


def width_ratio(widths_a: np.ndarray, widths_b: np.ndarray) -> float:
    """How much two objects differ in width (>= 1), from their `widths` (2,): the larger over the smaller,
    the less of the two ways of measuring it. Over the points above the bottom quarter, a mask that spills
    onto the table behind the object (points at the bottom) does not widen it; over all but the bottom
    3 mm, a mask that misses a thin upper part (a hook rack's peg, the top of its post) does not narrow it
    to what is left. Two objects of different sizes differ both ways."""
    a, b = np.asarray(widths_a, np.float64), np.asarray(widths_b, np.float64)
    return float((np.maximum(a, b) / np.maximum(np.minimum(a, b), 1e-4)).min())


def noun_key(name: str) -> str:
    """A noun as the classifier's classes are matched: normalised, "_" read as a space ("Salt_Shaker" -> "salt shaker")."""
    return normalise_label(str(name).replace("_", " "))


@dataclass
class Recognition:
    """One check: the noun asked for; the Bhattacharyya coefficient in [0, 1] of the live and demo
    posteriors; the live and the demo posterior of the noun and their ratio (nan when the classifier
    does not know the noun); the two objects' `width_ratio` (>= 1); the most probable noun of the live
    and of the demo object."""

    noun: str
    similarity: float
    probability: float
    demo_probability: float
    ratio: float
    size_ratio: float
    live_best: str
    demo_best: str

    def to_json(self) -> dict[str, Any]:
        """Plain JSON (nan, for a noun the classifier does not know, becomes None)."""
        return {k: None if isinstance(v, float) and np.isnan(v) else v for k, v in asdict(self).items()}


class ShapeRecognizer:
    """`check(points_live, points_demo, noun)` (clouds (N, 3) world frame) -> Recognition, or
    ObjectNotRecognized before any motion.

    model: a ShapeClassifier or a weights path (None: the shipped weights, loaded on first use).
    min_similarity, min_ratio, max_size_ratio: the refusal thresholds (see the module docstring;
    max_size_ratio=inf turns the width test off). min_demo_probability: the least probability of a
    known noun for the demo's object under which the similarity is judged (0: always). turns: yaw
    turns averaged (>= 1). A demo object's posterior and widths are cached by `demo_key` (a demo id).
    """

    name = "shape"

    def __init__(self, model: ShapeClassifier | str | Path | None = None, min_similarity: float = 0.4,
                 min_ratio: float = 0.05, max_size_ratio: float = 1.3, turns: int = 4, seed: int = 0,
                 device: str = "cpu", min_demo_probability: float = 0.05):
        if not (0 <= min_similarity < 1 and 0 <= min_ratio < 1 and max_size_ratio >= 1
                and 0 <= min_demo_probability < 1) or turns < 1:
            raise ConfigError(f"ShapeRecognizer needs min_similarity, min_ratio and min_demo_probability in [0, 1), "
                              f"max_size_ratio >= 1 and turns >= 1, got min_similarity={min_similarity}, min_ratio="
                              f"{min_ratio}, max_size_ratio={max_size_ratio}, min_demo_probability="
                              f"{min_demo_probability}, turns={turns}")
        self._model = model
        self.min_similarity, self.min_ratio = float(min_similarity), float(min_ratio)
        self.max_size_ratio, self.min_demo_probability = float(max_size_ratio), float(min_demo_probability)
        self.turns, self.seed = int(turns), int(seed)
        self.device = torch.device(device)
        self._demo_features: dict[str, tuple[np.ndarray, np.ndarray]] = {}   # posterior, widths
        self._classes: list[str] | None = None

    @property
    def model(self) -> ShapeClassifier:
        if not isinstance(self._model, ShapeClassifier):
            self._model = ShapeClassifier.from_pretrained(self._model or DEFAULT_RECOGNIZER_PATH, device=self.device)
        return self._model

    @property
    def classes(self) -> list[str]:
        """The nouns the classifier knows, as `noun_key` spells them."""
        if self._classes is None:
            self._classes = [noun_key(c) for c in self.model.config.classes]
        return self._classes

    @torch.no_grad()
    def probabilities(self, points_world: np.ndarray) -> np.ndarray:
        """(C,) float posterior over the classes of a world-frame cloud (N, 3), mean over the yaw turns."""
        model = self.model
        points = pointcloud.validate_points(points_world, "points_world")
        pts = resample(points, model.config.backbone.n_points, self.seed).astype(np.float64)
        yaws = np.arange(self.turns) * (2 * np.pi / self.turns)
        clouds = turned_about_centroid(np.repeat(pts[None], self.turns, axis=0), yaws)
        logits = model(torch.as_tensor(clouds, dtype=torch.float32, device=self.device))
        p = torch.softmax(logits, -1).mean(0).cpu().numpy().astype(np.float64)
        if not np.all(np.isfinite(p)):
            raise InvalidPointCloud(f"a cloud (max |coordinate| {float(np.abs(pts).max()):.3g} m) overflows the "
                                    "recognizer's float32 arithmetic; world coordinates must be metres near the robot")
        return p

    def recognise(self, points_live: np.ndarray, points_demo: np.ndarray, noun: str,
                  demo_key: str | None = None) -> Recognition:
        """The Recognition of the live cloud against the demo's object cloud and `noun`; refuses nothing."""
        p_live = self.probabilities(points_live)
        demo = self._demo_features.get(demo_key) if demo_key is not None else None
        if demo is None:
            demo = self.probabilities(points_demo), widths(points_demo)
            if demo_key is not None:
                self._demo_features[demo_key] = demo
        p_demo, widths_demo = demo
        classes, key = self.classes, noun_key(noun)
        mine, theirs = ((float(p_live[classes.index(key)]), float(p_demo[classes.index(key)])) if key in classes
                        else (float("nan"), float("nan")))
        size_ratio = width_ratio(widths(points_live), widths_demo)
        return Recognition(key, float(np.sqrt(p_live * p_demo).sum()), mine, theirs, mine / max(theirs, 1e-12),
                           size_ratio, classes[int(p_live.argmax())], classes[int(p_demo.argmax())])

    def check(self, points_live: np.ndarray, points_demo: np.ndarray, noun: str,
              demo_key: str | None = None) -> Recognition:
        """The Recognition, or ObjectNotRecognized when the similarity (where judged) or the noun's
        probability ratio is too low, or the widths differ too much."""
        r = self.recognise(points_live, points_demo, noun, demo_key)
        low = []
        unrecognised_demo = r.demo_probability < self.min_demo_probability   # False for nan: an unknown noun
        if r.similarity < self.min_similarity and not unrecognised_demo:
            low.append(f"its shape matches the demo's object {r.similarity:.2f} (min {self.min_similarity})")
        if r.ratio < self.min_ratio:  # False for nan: an unknown noun is not judged
            low.append(f"it is a {r.noun!r} with p={r.probability:.3f}, {r.ratio:.2f} times the demo object's "
                       f"p={r.demo_probability:.3f} (min {self.min_ratio})")
        if r.size_ratio > self.max_size_ratio:
            low.append(f"its width and the demo object's differ by a factor of {r.size_ratio:.2f} "
                       f"(max {self.max_size_ratio})")
        if low:
            raise ObjectNotRecognized(
                f"the object segmented as {noun!r} does not look like one: {' and '.join(low)}; it looks most "
                f"like a {r.live_best!r}, the demo's object like a {r.demo_best!r}. Not moving the robot. If it is "
                "the right object, record a demo with it, or pass recognizer='none'")
        return r
