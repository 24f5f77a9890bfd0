"""Open-vocabulary segmentation for real robots: Grounding DINO boxes, then SAM masks.

Needs the `open-vocab` extra (`pip install 'mt3[open-vocab]'`, Hugging Face `transformers`).
Weights come from the Hugging Face hub on first use; mt3 ships none. Importing this module does
not import `transformers`: the models load on the first `segment` call.

Boxes are in image pixels of `observation.rgb`, (x0, y0, x1, y1), x right and y down.
"""
from __future__ import annotations

from typing import Any

import numpy as np
import torch

from mt3.errors import ConfigError, SegmentationFailed
from mt3.perception.segmentation import frame_arrays, normalise_label
from mt3.robot.protocol import Observation

DEFAULT_DETECTOR_ID = "IDEA-Research/grounding-dino-tiny"
DEFAULT_SAM_ID = "facebook/sam-vit-base"


class GroundingDinoSamSegmenter:
    """Text-prompted boxes (Grounding DINO) prompting SAM; a `Segmenter`.

    segment(observation, "mug") -> (H, W) bool mask over observation.rgb, H, W from the image.
    detector_id / sam_id: hub ids or local directories, loaded lazily with `from_pretrained`
    (`local_files_only=True` never touches the network). detector, detector_processor, sam,
    sam_processor: already-built objects, used instead of loading by id.
    device: where models loaded by id go; inputs follow each model's own device.
    box_threshold / text_threshold: Grounding DINO's box and token score cut-offs.
    min_pixels: a mask with fewer True pixels raises SegmentationFailed.
    """

    name = "grounding-dino-sam"

    def __init__(self, detector_id: str = DEFAULT_DETECTOR_ID, sam_id: str = DEFAULT_SAM_ID, device: str = "cpu",
                 box_threshold: float = 0.35, text_threshold: float = 0.25, min_pixels: int = 20, *,
                 detector: Any = None, detector_processor: Any = None, sam: Any = None, sam_processor: Any = None,
                 local_files_only: bool = False):
        for key, value in (("box_threshold", box_threshold), ("text_threshold", text_threshold)):
            if not np.isfinite(value) or value < 0:
                raise ConfigError(f"{key} must be a finite number >= 0, got {value}")
        if min_pixels < 1:
            raise ConfigError(f"min_pixels must be >= 1, got {min_pixels}")
        self.detector_id, self.sam_id, self.device = str(detector_id), str(sam_id), str(device)
        self.box_threshold, self.text_threshold = float(box_threshold), float(text_threshold)
        self.min_pixels = int(min_pixels)
        self.local_files_only = bool(local_files_only)
        self.detector, self.detector_processor = detector, detector_processor
        self.sam, self.sam_processor = sam, sam_processor
        self._ready = False

    def _load(self) -> None:
        """Build whatever was not given, by id; a missing package or model raises ConfigError."""
        if self._ready:
            return
        try:
            import transformers
        except ImportError as exc:
            raise ConfigError("GroundingDinoSamSegmenter needs Hugging Face transformers: "
                              "pip install 'mt3[open-vocab]'") from exc
        parts = (("detector", self.detector_id, transformers.GroundingDinoForObjectDetection),
                 ("detector_processor", self.detector_id, transformers.GroundingDinoProcessor),
                 ("sam", self.sam_id, transformers.SamModel),
                 ("sam_processor", self.sam_id, transformers.SamProcessor))
        for attr, model_id, cls in parts:
            if getattr(self, attr) is not None:
                continue
            try:
                obj = cls.from_pretrained(model_id, local_files_only=self.local_files_only)
            except OSError as exc:
                raise ConfigError(
                    f"cannot load {attr} {model_id!r} with {cls.__name__}.from_pretrained: it is neither a local "
                    f"directory nor in the Hugging Face cache, and the hub is unreachable or offline "
                    f"(HF_HUB_OFFLINE / local_files_only). Fetch it once with `hf download {model_id}` "
                    f"(huggingface_hub's CLI) on a machine with network, or pass a local path. Cause: {exc}"
                ) from exc
            if isinstance(obj, torch.nn.Module):
                obj = obj.to(self.device)
            setattr(self, attr, obj)
        self.detector.eval()
        self.sam.eval()
        self._ready = True

    def segment(self, observation: Observation, object_name: str) -> np.ndarray:
        """(H, W) bool mask of `object_name` in observation.rgb; raises SegmentationFailed."""
        rgb, _ = frame_arrays(observation)
        label = normalise_label(object_name).strip(" .")
        if not label:
            raise ConfigError(f"object_name must be a non-empty noun such as 'mug', got {object_name!r}")
        self._load()
        with torch.inference_mode():
            box, score = self._best_box(rgb, label)
            mask = self._mask_from_box(rgb, box)
        n = int(mask.sum())
        if n < self.min_pixels:
            raise SegmentationFailed(f"SAM mask for {label!r} in box {np.round(box, 1).tolist()} (score {score:.2f}) "
                                     f"covers {n} pixels (< min_pixels={self.min_pixels}); the object is too small, "
                                     "occluded or not there")
        return mask

    def _best_box(self, rgb: np.ndarray, label: str) -> tuple[np.ndarray, float]:
        """Highest-scoring Grounding DINO box for "label." as (x0, y0, x1, y1) pixels, clipped to the image."""
        H, W = rgb.shape[:2]
        inputs = self.detector_processor(images=rgb, text=f"{label}.", return_tensors="pt")
        inputs = _to_model(inputs, self.detector)
        outputs = self.detector(**inputs)
        found = self.detector_processor.post_process_grounded_object_detection(
            outputs, inputs["input_ids"], threshold=self.box_threshold, text_threshold=self.text_threshold,
            target_sizes=[(H, W)])[0]
        scores = found["scores"].float().cpu()
        if scores.numel() == 0:
            raise SegmentationFailed(f"Grounding DINO found no {label!r} scoring above box_threshold="
                                     f"{self.box_threshold}; check the noun, the view, or lower the threshold")
        best = int(scores.argmax())
        box = found["boxes"][best].float().cpu().numpy().astype(np.float64)
        box = np.clip(box, 0.0, [W, H, W, H])
        if box[2] - box[0] < 1.0 or box[3] - box[1] < 1.0:
            raise SegmentationFailed(f"best {label!r} box {np.round(box, 1).tolist()} is under a pixel once clipped "
                                     "to the image; the object is at the edge of or outside the view")
        return box, float(scores[best])

    def _mask_from_box(self, rgb: np.ndarray, box: np.ndarray) -> np.ndarray:
        """SAM's mask with the best predicted IoU for one box, resized to rgb's (H, W), bool."""
        inputs = self.sam_processor(images=rgb, input_boxes=[[box.tolist()]], return_tensors="pt")
        original_sizes, reshaped_sizes = inputs.pop("original_sizes"), inputs.pop("reshaped_input_sizes")
        inputs = _to_model(inputs, self.sam)
        outputs = self.sam(**inputs, multimask_output=True)
        masks = self.sam_processor.post_process_masks(outputs.pred_masks.float().cpu(), original_sizes, reshaped_sizes)
        candidates = masks[0][0]                    # (n_masks, H, W) for the one box of the one image
        best = int(outputs.iou_scores[0, 0].float().argmax())
        return candidates[best].numpy().astype(bool)


def _to_model(inputs: Any, model: Any) -> Any:
    """Move processor outputs to the model's device; float tensors also take its dtype."""
    device, dtype = model.device, model.dtype
    return {k: (v.to(device=device, dtype=dtype) if v.is_floating_point() else v.to(device))
            if isinstance(v, torch.Tensor) else v for k, v in inputs.items()}
