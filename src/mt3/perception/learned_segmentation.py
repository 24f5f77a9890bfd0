"""`LearnedSegmenter`: the `Segmenter` protocol from pixels, with the trained `SegmenterNet`.

The frame (RGB + depth) is resized to the network's working size, the object noun is embedded with
MiniLM, the per-pixel probabilities are scaled back to the frame and thresholded. The net finds
every instance of the noun; the segmenter returns ONE object: the connected region holding the most
probability mass (with two mugs on the table, the more confidently seen one), or, given `prefer`, the
candidate region it picks. Defaults to the weights
shipped in ``mt3/assets`` (no network). Masks are in the observation's pixel grid.
"""
from __future__ import annotations

import hashlib
from pathlib import Path

import numpy as np
import torch
import torch.nn.functional as F
from scipy import ndimage

from mt3.errors import ConfigError, SegmentationFailed
from mt3.perception.models.segmenter_net import SegmenterNet, image_tensor, noun_text, resized_frame
from mt3.perception.segmentation import SEGMENTERS, Prefer, frame_arrays, normalise_label
from mt3.retrieval.text_embedding import TextEmbedder
from mt3.robot.protocol import Observation

DEFAULT_SEGMENTER_PATH = Path(__file__).resolve().parent.parent / "assets" / "segmenter.pt"


class LearnedSegmenter:
    """segment(observation, object_name) -> (H, W) bool mask of one object of that noun.

    threshold: probability above which a pixel is the object. min_pixels: a smaller region counts as
    not found (SegmentationFailed). Candidates offered to `prefer`: the regions of at least min_pixels
    whose probability mass is at least `candidate_share` of the largest's, at most `max_candidates`."""

    def __init__(self, model: SegmenterNet | str | Path | None = None, device: str = "cpu",
                 threshold: float = 0.5, min_pixels: int = 20, candidate_share: float = 0.2, max_candidates: int = 4):
        if not 0.0 < threshold < 1.0 or min_pixels < 1 or not 0.0 < candidate_share <= 1.0 or max_candidates < 1:
            raise ConfigError(f"threshold must be in (0, 1), min_pixels and max_candidates >= 1 and candidate_share "
                              f"in (0, 1], got {threshold}, {min_pixels}, {max_candidates}, {candidate_share}")
        if model is None or isinstance(model, (str, Path)):
            path = Path(model) if model is not None else DEFAULT_SEGMENTER_PATH
            model = SegmenterNet.from_pretrained(path, device=device)
            self.name = "learned" if path.resolve() == DEFAULT_SEGMENTER_PATH.resolve() else \
                f"learned-{hashlib.sha1(path.read_bytes()).hexdigest()[:8]}"
        else:
            self.name = "learned-custom"
        self.model = model.to(device).eval().to(memory_format=torch.channels_last)   # faster convolutions on CPU
        self.device = torch.device(device)
        self.threshold, self.min_pixels = float(threshold), int(min_pixels)
        self.candidate_share, self.max_candidates = float(candidate_share), int(max_candidates)
        self.text = TextEmbedder()

    @torch.inference_mode()
    def probabilities(self, observation: Observation, object_name: str) -> np.ndarray:
        """(H, W) float32 per-pixel probability that the pixel shows an object of that noun."""
        rgb, depth = frame_arrays(observation)
        label = normalise_label(object_name)
        if not label:
            raise ConfigError(f"object_name must be a non-empty noun such as 'mug', got {object_name!r}")
        cfg = self.model.config
        H, W = depth.shape
        small = image_tensor(*resized_frame(torch.as_tensor(rgb)[None], torch.as_tensor(depth)[None],
                                            cfg.height, cfg.width))
        text = torch.as_tensor(self.text.embed(noun_text(label)), device=self.device)
        logits = self.model(small.to(self.device).contiguous(memory_format=torch.channels_last), text)
        prob = torch.sigmoid(F.interpolate(logits[:, None], size=(H, W), mode="bilinear", align_corners=False))
        return prob[0, 0].cpu().numpy()

    def candidates(self, observation: Observation, object_name: str, limit: int | None = None) -> list[np.ndarray]:
        """(H, W) bool masks of the objects of that noun (see the class docstring), most probability mass
        first, at most `limit` (default max_candidates); SegmentationFailed when there is none."""
        prob = self.probabilities(observation, object_name)
        regions, n = ndimage.label(prob > self.threshold)
        if n == 0:
            raise SegmentationFailed(f"no {object_name!r} found in the image (highest probability "
                                     f"{float(prob.max()):.2f} < {self.threshold})")
        valid = np.asarray(observation.depth) > 0
        flat = regions.ravel()   # per region 1..n: its probability mass, its pixels with depth (one pass each)
        mass = np.bincount(flat, weights=prob.ravel(), minlength=n + 1)[1:]
        pixels = np.bincount(flat, weights=valid.ravel(), minlength=n + 1)[1:]
        order = np.argsort(-mass, kind="stable")
        if pixels[order[0]] < self.min_pixels:
            raise SegmentationFailed(f"the {object_name!r} found covers {int(pixels[order[0]])} pixels with depth "
                                     f"(< {self.min_pixels}); it is occluded or out of view")
        keep = [k for k in order if pixels[k] >= self.min_pixels and mass[k] >= self.candidate_share * mass[order[0]]]
        return [(regions == k + 1) & valid for k in keep[: min(limit or self.max_candidates, self.max_candidates)]]

    def segment(self, observation: Observation, object_name: str, prefer: Prefer | None = None) -> np.ndarray:
        masks = self.candidates(observation, object_name, limit=None if prefer else 1)
        if prefer is None or len(masks) == 1:
            return masks[0]
        k = int(prefer(masks))
        if not 0 <= k < len(masks):
            raise ConfigError(f"prefer chose candidate {k} of {len(masks)}")
        return masks[k]


SEGMENTERS["learned"] = LearnedSegmenter
