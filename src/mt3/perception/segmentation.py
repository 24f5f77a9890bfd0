"""Target-object segmentation: the `Segmenter` protocol and the simulator's ground-truth segmenter.

A segmenter maps an Observation and an object noun ("drawer", "mug") to an (H, W) bool mask of
that object in `observation.rgb` / `observation.depth`. Real-robot models plug in behind the same
protocol (register them in `SEGMENTERS`). A segmenter that can find several objects of one noun (two
bowls) may take `prefer`, a caller's rule for choosing among them (`segment_with`).
"""
from __future__ import annotations

import difflib
import inspect
from typing import Callable, Protocol, Sequence, runtime_checkable

import numpy as np

from mt3.errors import ConfigError, SegmentationFailed
from mt3.geometry import arrays
from mt3.robot.protocol import Observation, invalid_observation

_ARTICLES = ("the ", "a ", "an ")


@runtime_checkable
class Segmenter(Protocol):
    """segment(observation, object_name) -> (H, W) bool mask; raises SegmentationFailed."""

    def segment(self, observation: Observation, object_name: str) -> np.ndarray: ...


#: A caller's choice among candidate masks (each (H, W) bool, most confident first): the index of the one meant.
Prefer = Callable[[Sequence[np.ndarray]], int]


def takes_prefer(segmenter: object) -> bool:
    """Whether `segmenter.segment` accepts a `prefer` keyword."""
    try:
        return "prefer" in inspect.signature(segmenter.segment).parameters
    except (TypeError, ValueError):
        return False


def segment_with(segmenter: Segmenter, observation: Observation, object_name: str,
                 prefer: Prefer | None = None) -> np.ndarray:
    """`segmenter.segment(observation, object_name)`, with `prefer` passed on to a segmenter that takes it."""
    if prefer is not None and takes_prefer(segmenter):
        return segmenter.segment(observation, object_name, prefer=prefer)
    return segmenter.segment(observation, object_name)


def normalise_label(name: str) -> str:
    """Lowercase, trimmed, without a leading article: "The Drawer " -> "drawer"."""
    label = " ".join(str(name).lower().split())
    for article in _ARTICLES:
        if label.startswith(article):
            label = label[len(article):]
    return label


def frame_arrays(observation: Observation) -> tuple[np.ndarray, np.ndarray]:
    """(rgb (H, W, 3) uint8, depth (H, W) float32 m) of an observation, for segmenters that read
    pixels. An Observation validates these when built; they are checked again here because they
    may have been edited since (InvalidObservation with the fix); NaN/inf depth becomes 0 (invalid)
    as in Observation."""
    rgb = arrays.rgb_image(observation.rgb, invalid_observation)
    depth, _ = arrays.depth_image(observation.depth, rgb.shape[:2], invalid_observation)
    return rgb, depth


class GroundTruthSegmenter:
    """Reads `observation.masks[object_name]` (the simulator's instance masks, keyed by label).

    min_pixels: a mask with fewer True pixels counts as not visible and raises SegmentationFailed.
    """

    name = "ground-truth"

    def __init__(self, min_pixels: int = 20):
        if min_pixels < 1:
            raise ConfigError(f"min_pixels must be >= 1, got {min_pixels}")
        self.min_pixels = int(min_pixels)

    def segment(self, observation: Observation, object_name: str) -> np.ndarray:
        masks = observation.masks or {}
        label = normalise_label(object_name)
        by_label = {normalise_label(k): k for k in masks}
        if label not in by_label:
            known = sorted(masks)
            close = difflib.get_close_matches(label, list(by_label), n=3, cutoff=0.5)
            hint = f" Did you mean: {', '.join(by_label[c] for c in close)}?" if close else ""
            raise SegmentationFailed(
                f"no mask for object {object_name!r} in this observation; labels present: {known or 'none'}."
                f"{hint} Use a label from the scene, or a model-based segmenter on real robots."
            )
        mask = np.asarray(masks[by_label[label]])
        H, W = np.asarray(observation.depth).shape[:2]
        if mask.shape != (H, W):
            raise SegmentationFailed(f"mask for {object_name!r} has shape {mask.shape}, the image is {(H, W)}")
        mask = mask.astype(bool)
        n = int(mask.sum())
        if n < self.min_pixels:
            raise SegmentationFailed(
                f"object {object_name!r} covers {n} pixels (< {self.min_pixels}); it is occluded or out of view"
            )
        return mask


#: Segmenters by name; real-model segmenters register themselves here.
SEGMENTERS: dict[str, Callable[..., Segmenter]] = {"ground-truth": GroundTruthSegmenter}


def _grounding_dino_sam(**kwargs) -> Segmenter:
    """Lazy factory: imports mt3.perception.open_vocab (and transformers, on first segment) only when used."""
    from mt3.perception.open_vocab import GroundingDinoSamSegmenter

    return GroundingDinoSamSegmenter(**kwargs)


SEGMENTERS["grounding-dino-sam"] = _grounding_dino_sam
