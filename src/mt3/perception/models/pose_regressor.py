"""4-DoF pose regressor: a pair network over demo and live clouds (shared PointNet++, fusion MLP).

Each cloud is centred on its own centroid (world axes kept, so yaw stays observable). The demo cloud
is rotated about z to every yaw-bin centre; the shared PointNet++ encodes those copies and the live
cloud, and the fusion MLP scores each (rotated demo, live) pair: a bin logit, a within-bin yaw
residual and a translation residual ``r`` (m), so that ``p_live ≈ Rz(yaw) (p_demo - c_demo) + c_live + r``.
Scoring rotated copies turns yaw regression into a learned shape comparison, which trains far faster
on a CPU than regressing relative yaw from two global codes (that plateaued at chance here).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mt3.errors import ModelError
from mt3.perception.models.checkpoint import SavableModel
from mt3.perception.models.pointnet2 import PointNet2Config, PointNet2Encoder, mlp


def pose_backbone() -> PointNet2Config:
    """CPU-sized backbone of the shipped regressor (256 points: it encodes n_yaw_bins + 1 clouds per call).
    Radii are in units of the regressor's ``input_scale`` (0.3 = 3 cm at the default 10 per metre)."""
    return PointNet2Config(n_points=256, sa_npoints=(64, 16), sa_radii=(0.3, 0.8), sa_nsamples=(16, 16),
                           sa_mlps=((32, 32, 64), (64, 96, 128)), global_dim=256)


@dataclass
class PoseRegressorConfig:
    """``n_yaw_bins`` equal bins over [-pi, pi); ``fusion_widths`` of the pair MLP;
    ``translation_scale`` (m) divides translation residuals in the loss; ``input_scale`` multiplies
    the centred clouds before the backbone (decimetres: the group-all layer then sees O(1) coordinates,
    which makes the orientation of rotated copies easy to tell apart)."""

    backbone: PointNet2Config = field(default_factory=pose_backbone)
    n_yaw_bins: int = 12
    fusion_widths: tuple[int, ...] = (256, 128)
    translation_scale: float = 0.02
    input_scale: float = 10.0

    def __post_init__(self) -> None:
        if isinstance(self.backbone, dict):
            self.backbone = PointNet2Config(**self.backbone)
        self.fusion_widths = tuple(int(v) for v in self.fusion_widths)
        if self.n_yaw_bins < 2 or not self.fusion_widths or self.translation_scale <= 0 or self.input_scale <= 0:
            raise ModelError("PoseRegressorConfig: n_yaw_bins >= 2, at least one fusion width and "
                             "translation_scale, input_scale > 0 are required")

    @property
    def bin_width(self) -> float:
        return 2.0 * math.pi / self.n_yaw_bins


@dataclass
class PoseOutput:
    """Raw outputs per yaw bin: ``yaw_logits`` (B, K), ``yaw_residual`` (B, K) in bin widths (-0.5..0.5),
    ``translation`` (B, K, 3) residual r in metres; ``centroid_demo`` / ``centroid_live`` (B, 3) world."""

    yaw_logits: Tensor
    yaw_residual: Tensor
    translation: Tensor
    centroid_demo: Tensor
    centroid_live: Tensor


def wrap_angle(a: Tensor) -> Tensor:
    """Angles to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


class PoseRegressor(SavableModel):
    """``forward(demo (B, N, 3), live (B, N, 3))`` world frame -> :class:`PoseOutput`;
    ``hypotheses(demo, live, k)`` -> T_delta (B, k, 4, 4) float64 best first and their probabilities."""

    kind = "pose_regressor"
    config_cls = PoseRegressorConfig

    def __init__(self, config: PoseRegressorConfig):
        super().__init__()
        self.config = config
        self.backbone = PointNet2Encoder(config.backbone)
        g = config.backbone.global_dim
        self.fusion = mlp((4 * g,) + config.fusion_widths)
        self.out = nn.Linear(config.fusion_widths[-1], 5)  # logit, yaw residual, translation (3)

    def forward(self, demo: Tensor, live: Tensor) -> PoseOutput:
        if demo.shape != live.shape or demo.ndim != 3:
            raise ModelError(f"PoseRegressor needs demo and live clouds of equal shape (B, N, 3), got "
                             f"{tuple(demo.shape)} and {tuple(live.shape)}; resample both to n_points")
        b, n, _ = demo.shape
        k = self.config.n_yaw_bins
        c_demo, c_live = demo.mean(1), live.mean(1)
        yaw = self.bin_centres(demo.device).to(demo.dtype)
        R = torch.zeros(k, 3, 3, dtype=demo.dtype, device=demo.device)
        R[:, 0, 0], R[:, 0, 1], R[:, 1, 0], R[:, 1, 1], R[:, 2, 2] = yaw.cos(), -yaw.sin(), yaw.sin(), yaw.cos(), 1.0
        rotated = torch.einsum("kij,bnj->bkni", R, demo - c_demo.unsqueeze(1)).reshape(b * k, n, 3)
        both = torch.cat([rotated, live - c_live.unsqueeze(1)], dim=0) * self.config.input_scale
        feats = self.backbone(both).global_feat
        g_demo = feats[: b * k].reshape(b, k, -1)
        g_live = feats[b * k:].unsqueeze(1).expand_as(g_demo)
        h = self.out(self.fusion(torch.cat([g_demo, g_live, g_demo * g_live, (g_demo - g_live).abs()], dim=-1)))
        return PoseOutput(yaw_logits=h[..., 0], yaw_residual=0.5 * torch.tanh(h[..., 1]),
                          translation=h[..., 2:] * self.config.translation_scale,
                          centroid_demo=c_demo, centroid_live=c_live)

    def bin_centres(self, device: torch.device | None = None) -> Tensor:
        k = self.config.n_yaw_bins
        return -math.pi + (torch.arange(k, device=device, dtype=torch.float32) + 0.5) * self.config.bin_width

    def hypotheses(self, demo: Tensor, live: Tensor, k: int = 1) -> tuple[Tensor, Tensor]:
        """Top-``k`` yaw hypotheses as T_delta (B, k, 4, 4) float64 mapping demo onto live (world
        frame), with their bin probabilities (B, k)."""
        out = self(demo, live)
        probs = out.yaw_logits.softmax(-1)
        top_p, top_i = probs.topk(min(k, self.config.n_yaw_bins), dim=-1)
        res = torch.gather(out.yaw_residual, 1, top_i)
        yaw = wrap_angle(self.bin_centres(demo.device)[top_i] + res * self.config.bin_width).double()
        r = torch.gather(out.translation, 1, top_i.unsqueeze(-1).expand(-1, -1, 3))
        return compose_delta(yaw, out.centroid_demo.double(), out.centroid_live.double(), r.double()), top_p


def compose_delta(yaw: Tensor, c_demo: Tensor, c_live: Tensor, r: Tensor) -> Tensor:
    """yaw (B, k), centroids (B, 3), residual (B, 3) or (B, k, 3) -> T (B, k, 4, 4) with
    p_live = Rz (p - c_demo) + c_live + r."""
    b, k = yaw.shape
    T = torch.zeros(b, k, 4, 4, dtype=yaw.dtype, device=yaw.device)
    c, s = yaw.cos(), yaw.sin()
    T[..., 0, 0], T[..., 0, 1], T[..., 1, 0], T[..., 1, 1] = c, -s, s, c
    T[..., 2, 2] = 1.0
    T[..., 3, 3] = 1.0
    rot_c = torch.einsum("bkij,bj->bki", T[..., :3, :3], c_demo)
    r = r.unsqueeze(1) if r.ndim == 2 else r
    T[..., :3, 3] = c_live.unsqueeze(1) + r - rot_c
    return T


def pose_targets(config: PoseRegressorConfig, yaw: Tensor) -> tuple[Tensor, Tensor]:
    """True relative yaw (...,) -> (bin index (...,) long, residual (...,) in bin widths)."""
    u = (wrap_angle(yaw) + math.pi) / config.bin_width
    idx = u.floor().long().clamp_(0, config.n_yaw_bins - 1)
    return idx, u - idx.to(u.dtype) - 0.5


@dataclass
class PoseTargets:
    """Per yaw bin: ``weight`` (B, K) target probability (uniform over the bins holding a correct
    answer), ``residual`` (B, K) within-bin yaw residual and ``translation`` (B, K, 3) residual r (m) of
    the correct answer in that bin (zero where the weight is zero)."""

    weight: Tensor
    residual: Tensor
    translation: Tensor


def symmetric_targets(config: PoseRegressorConfig, T_equiv: Tensor, c_demo: Tensor, c_live: Tensor,
                      valid: Tensor | None = None) -> PoseTargets:
    """Targets from every correct T_delta of each pair: ``T_equiv`` (B, S, 4, 4) (the truth and its
    symmetric equivalents, ``valid`` (B, S) marks real ones), cloud centroids (B, 3). Each bin holding
    a correct yaw is a target; its residuals are those of the correct answer nearest the bin centre."""
    b, s = T_equiv.shape[:2]
    valid = torch.ones(b, s, dtype=torch.bool, device=T_equiv.device) if valid is None else valid
    idx, res = pose_targets(config, torch.atan2(T_equiv[..., 1, 0], T_equiv[..., 0, 0]))
    r = translation_residual(T_equiv.reshape(b * s, 4, 4), c_demo.repeat_interleave(s, 0),
                             c_live.repeat_interleave(s, 0)).reshape(b, s, 3)
    bins = torch.arange(config.n_yaw_bins, device=T_equiv.device)
    hit = (idx.unsqueeze(-1) == bins) & valid.unsqueeze(-1)  # (B, S, K)
    pick = torch.where(hit, res.abs().unsqueeze(-1), torch.full_like(hit, math.inf, dtype=res.dtype)).argmin(1)
    present = hit.any(1)
    weight = present.to(res.dtype) / present.sum(1, keepdim=True).clamp(min=1)
    residual = torch.gather(res, 1, pick) * present
    translation = torch.gather(r, 1, pick.unsqueeze(-1).expand(-1, -1, 3)) * present.unsqueeze(-1)
    return PoseTargets(weight.float(), residual.float(), translation.float())


def pose_loss(config: PoseRegressorConfig, out: PoseOutput, targets: PoseTargets) -> dict[str, Tensor]:
    """Soft yaw-bin cross entropy against ``targets.weight`` (``yaw_kl`` = its excess over the target's
    entropy, 0 when perfect), smooth-L1 yaw residual and translation (in units of translation_scale),
    averaged over the target bins."""
    w = targets.weight.to(out.yaw_logits.dtype)
    ce = -(w * out.yaw_logits.log_softmax(-1)).sum(-1).mean()
    entropy = -(w * w.clamp(min=1e-12).log()).sum(-1).mean()
    res_loss = (F.smooth_l1_loss(out.yaw_residual, targets.residual, beta=0.1, reduction="none") * w).sum(-1).mean()
    ts = config.translation_scale
    t_err = F.smooth_l1_loss(out.translation / ts, targets.translation / ts, reduction="none").mean(-1)
    t_loss = (t_err * w).sum(-1).mean()
    return {"loss": ce + res_loss + t_loss, "yaw_ce": ce, "yaw_kl": ce - entropy, "yaw_residual": res_loss,
            "translation": t_loss}


def translation_residual(T_delta: Tensor, c_demo: Tensor, c_live: Tensor) -> Tensor:
    """Ground-truth r (B, 3) of T_delta (B, 4, 4) given cloud centroids (B, 3): r = R c_demo + t - c_live."""
    return torch.einsum("bij,bj->bi", T_delta[:, :3, :3], c_demo) + T_delta[:, :3, 3] - c_live
