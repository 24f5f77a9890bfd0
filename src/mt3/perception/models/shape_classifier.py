"""Shape classifier: PointNet++ over one partial object cloud -> logits over the object library's nouns.

The model frame is world-aligned with its origin at the cloud's centroid in x, y and its lowest
point in z (no table height or robot base built in); yaw invariance is learned from random turns
about z in training. What it is for: `mt3.perception.recognition` checks that a segmented object has
the shape of the noun it was segmented as.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

from mt3.config import plain_fields
from mt3.errors import ModelError
from mt3.geometry import so3
from mt3.perception.models.checkpoint import SavableModel
from mt3.perception.models.occupancy import small_backbone
from mt3.perception.models.pointnet2 import PointNet2Config, PointNet2Encoder, mlp


def turned_about_centroid(points: np.ndarray, yaw: np.ndarray, scale: np.ndarray | float = 1.0) -> np.ndarray:
    """Clouds (B, n, 3) each turned about z through its centroid by yaw (B,) radians and scaled by
    `scale` ((B,) or scalar) about it: the training augmentation and the run-time yaw turns."""
    centre = points.mean(1, keepdims=True)
    scale = np.reshape(np.asarray(scale, dtype=np.float64), (-1, 1, 1))
    return np.einsum("bij,bnj->bni", so3.rot_z(yaw), points - centre) * scale + centre


@dataclass
class ShapeClassifierConfig:
    """``classes``: the nouns (labels as the object library spells them), one logit each."""

    classes: tuple[str, ...] = ()
    backbone: PointNet2Config = field(default_factory=small_backbone)
    hidden: int = 128
    dropout: float = 0.3

    def __post_init__(self) -> None:
        plain_fields(self)
        if isinstance(self.backbone, dict):
            self.backbone = PointNet2Config(**self.backbone)
        self.classes = tuple(str(c) for c in self.classes)
        if len(self.classes) < 2 or len(set(self.classes)) != len(self.classes):
            raise ModelError(f"ShapeClassifierConfig needs >= 2 distinct classes, got {len(self.classes)}")
        if self.hidden < 1 or not 0 <= self.dropout < 1:
            raise ModelError("ShapeClassifierConfig: hidden >= 1 and dropout in [0, 1) required")


class ShapeClassifier(SavableModel):
    """``forward(points (B, N, 3) world)`` -> logits (B, len(classes))."""

    kind = "shape_classifier"
    config_cls = ShapeClassifierConfig

    def __init__(self, config: ShapeClassifierConfig):
        super().__init__()
        self.config = config
        self.backbone = PointNet2Encoder(config.backbone)
        self.head = nn.Sequential(mlp((config.backbone.global_dim, config.hidden)), nn.Dropout(config.dropout),
                                  nn.Linear(config.hidden, len(config.classes)))

    @staticmethod
    def centred(points: Tensor) -> Tensor:
        """Clouds (B, N, 3) in the model frame: minus their x, y centroid and their lowest z."""
        origin = torch.cat([points[..., :2].mean(1, keepdim=True), points[..., 2:].min(1, keepdim=True).values], -1)
        return points - origin

    def forward(self, points: Tensor) -> Tensor:
        return self.head(self.backbone(self.centred(points)).global_feat)
