"""Occupancy geometry encoder: PointNet++ -> unit-norm embedding -> implicit occupancy decoder.

Inputs are world-frame clouds. The model works in a world-ALIGNED frame (axes never rotate with the
object, so the embedding encodes the object's orientation as well as its shape): by default a FIXED
task-space ``origin`` is subtracted, so position is encoded too; with ``centre_xy`` (the default, see
the model card) the frame's x, y follow the cloud centroid (height and orientation still encoded,
table position not: retrieval then ranks by shape and yaw, which the pose estimator cares about);
with ``centre_z`` its z follows the cloud's lowest point, so no world's table height or robot base
is built in (the domain-randomised models). The decoder
predicts occupancy of the full object at query points (same frame) through Fourier features.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mt3.config import plain_fields
from mt3.errors import ModelError
from mt3.perception.models.checkpoint import SavableModel
from mt3.perception.models.pointnet2 import PointNet2Config, PointNet2Encoder, mlp


def small_backbone() -> PointNet2Config:
    """CPU-sized backbone used by the shipped models (512 points, two SA levels)."""
    return PointNet2Config(n_points=512, sa_npoints=(128, 32), sa_radii=(0.03, 0.08),
                           sa_nsamples=(16, 16), sa_mlps=((32, 32, 64), (64, 96, 128)), global_dim=256)


@dataclass
class OccupancyConfig:
    """``origin`` (world, m) is subtracted from clouds and queries; ``centre_xy`` replaces its x, y by
    the cloud centroid's, ``centre_z`` its z by the cloud's lowest point; ``extent`` (m) is the half size of the box the Fourier features resolve;
    ``n_freqs`` octaves of sin/cos per axis."""

    backbone: PointNet2Config = field(default_factory=small_backbone)
    embed_dim: int = 128
    origin: tuple[float, float, float] = (0.0, 0.0, 0.0)  # world point subtracted (checkpoints record theirs)
    extent: float = 0.45
    n_freqs: int = 6
    decoder_widths: tuple[int, ...] = (128, 128)
    centre_xy: bool = True
    centre_z: bool = False

    def __post_init__(self) -> None:
        plain_fields(self)
        if isinstance(self.backbone, dict):
            self.backbone = PointNet2Config(**self.backbone)
        self.origin = tuple(float(v) for v in self.origin)  # type: ignore[assignment]
        self.decoder_widths = tuple(int(v) for v in self.decoder_widths)
        if len(self.origin) != 3:
            raise ModelError(f"OccupancyConfig.origin must have 3 values, got {self.origin}")
        if self.embed_dim < 1 or self.n_freqs < 1 or self.extent <= 0 or not self.decoder_widths:
            raise ModelError("OccupancyConfig: embed_dim, n_freqs >= 1, extent > 0 and at least one "
                             "decoder width are required")


def fourier_features(x: Tensor, n_freqs: int) -> Tensor:
    """x (..., 3) in roughly [-1, 1] -> (..., 3 + 6 n_freqs): [x, sin(2^k pi x), cos(2^k pi x)]."""
    freqs = (2.0 ** torch.arange(n_freqs, device=x.device, dtype=x.dtype)) * math.pi
    ang = x.unsqueeze(-1) * freqs  # (...,3,F)
    return torch.cat([x, ang.sin().flatten(-2), ang.cos().flatten(-2)], dim=-1)


class OccupancyEncoder(SavableModel):
    """``encode(points (B, N, 3) world)`` -> unit embeddings (B, D);
    ``forward(points, queries (B, Q, 3) world)`` -> occupancy logits (B, Q)."""

    kind = "occupancy_encoder"
    config_cls = OccupancyConfig

    def __init__(self, config: OccupancyConfig):
        super().__init__()
        self.config = config
        self.backbone = PointNet2Encoder(config.backbone)
        self.head = nn.Linear(config.backbone.global_dim, config.embed_dim)
        self.register_buffer("origin", torch.tensor(config.origin, dtype=torch.float32), persistent=False)
        in_dim = config.embed_dim + 3 + 6 * config.n_freqs
        self.decoder = nn.Sequential(mlp((in_dim,) + config.decoder_widths),
                                     nn.Linear(config.decoder_widths[-1], 1))

    def frame_origin(self, points: Tensor) -> Tensor:
        """(B, 1, 3) world position of the model frame's origin for clouds (B, N, 3)."""
        origin = self.origin.expand(points.shape[0], 1, 3)
        if self.config.centre_xy:
            origin = torch.cat([points[..., :2].mean(1, keepdim=True), origin[..., 2:]], dim=-1)
        if self.config.centre_z:
            origin = torch.cat([origin[..., :2], points[..., 2:].min(1, keepdim=True).values], dim=-1)
        return origin

    def encode(self, points: Tensor) -> Tensor:
        """points (B, N, 3) world frame -> (B, embed_dim) unit-norm embeddings."""
        feats = self.backbone(points - self.frame_origin(points)).global_feat
        return F.normalize(self.head(feats), dim=-1)

    def decode(self, embedding: Tensor, queries: Tensor, origin: Tensor | None = None) -> Tensor:
        """embedding (B, D), queries (B, Q, 3) world frame -> occupancy logits (B, Q); ``origin``
        (B, 1, 3) is ``frame_origin(points)`` of the encoded clouds (needed with ``centre_xy``)."""
        origin = self.origin if origin is None else origin
        q = fourier_features((queries - origin) / self.config.extent, self.config.n_freqs)
        z = embedding.unsqueeze(1).expand(-1, q.shape[1], -1) * math.sqrt(self.config.embed_dim)
        return self.decoder(torch.cat([z, q], dim=-1)).squeeze(-1)

    def forward(self, points: Tensor, queries: Tensor) -> Tensor:
        return self.decode(self.encode(points), queries, self.frame_origin(points))


def occupancy_loss(logits: Tensor, occupied: Tensor) -> Tensor:
    """Binary cross entropy of logits (B, Q) against 0/1 targets (B, Q)."""
    return F.binary_cross_entropy_with_logits(logits, occupied.to(logits.dtype))
