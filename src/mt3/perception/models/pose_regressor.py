"""4-DoF pose regressor: a yaw-equivariant pair network over demo and live clouds.

Each cloud (world frame) becomes a cylindrical occupancy image about its own centroid: ``radial_bins``
x ``height_bins`` channels (distance from the vertical axis through the centroid, height above the
cloud's lowest point) over ``n_yaw_bins`` azimuth columns. A shared circular 1-D CNN turns the image
into features (C, A). Turning an object by one bin about z rolls its image by one column, so the
score of the relative yaw ``k * 360 / A`` deg is the circular cross-correlation of the demo and live
features at shift k: yaw classification is equivariant by construction and only *which* features
survive a change of view must be learned. Points are split linearly between neighbouring azimuth
columns, so scores vary smoothly within a bin; the within-bin yaw residual is read from the slope of
the scores around each bin (a learned gain), and a translation head gives the residual ``r`` (m) per
shift, so that
``p_live ≈ Rz(yaw) (p_demo - c_demo) + c_live + r``; r is built from per-azimuth weights of the aligned
features (so it turns with the object) plus a vertical term.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import Tensor, nn

from mt3.config import plain_fields
from mt3.errors import ModelError
from mt3.perception.models.checkpoint import SavableModel


@dataclass
class PoseRegressorConfig:
    """Cylindrical image: ``n_yaw_bins`` azimuth columns, ``radial_bins`` over ``radial_extent_m`` and
    ``height_bins`` over ``height_extent_m`` (farther points fall in the last bin); ``n_points`` per
    cloud; circular CNN ``widths`` (kernel sizes ``kernels``) ending in ``feature_dim`` channels;
    ``translation_scale`` (m) divides translation residuals in the loss."""

    n_yaw_bins: int = 36
    radial_bins: int = 8
    radial_extent_m: float = 0.16
    height_bins: int = 8
    height_extent_m: float = 0.16
    n_points: int = 512
    widths: tuple[int, ...] = (64, 64, 64)
    kernels: tuple[int, ...] = (5, 5, 3)
    feature_dim: int = 32
    translation_scale: float = 0.02

    def __post_init__(self) -> None:
        plain_fields(self)
        self.widths = tuple(int(v) for v in self.widths)
        self.kernels = tuple(int(v) for v in self.kernels)
        if (self.n_yaw_bins < 4 or self.radial_bins < 1 or self.height_bins < 1 or self.n_points < 8
                or len(self.widths) != len(self.kernels) or self.feature_dim < 1 or self.translation_scale <= 0
                or self.radial_extent_m <= 0 or self.height_extent_m <= 0 or any(k % 2 == 0 for k in self.kernels)):
            raise ModelError("PoseRegressorConfig: n_yaw_bins >= 4, positive bins and extents, n_points >= 8, "
                             "one odd kernel per width and translation_scale > 0 are required")

    @property
    def bin_width(self) -> float:
        return 2.0 * math.pi / self.n_yaw_bins

    @property
    def channels(self) -> int:
        return self.radial_bins * self.height_bins


@dataclass
class PoseOutput:
    """Raw outputs per yaw bin k (relative yaw ``k * bin_width``): ``yaw_logits`` (B, K),
    ``yaw_residual`` (B, K) in bin widths (-0.5..0.5), ``translation`` (B, K, 3) residual r in metres;
    ``centroid_demo`` / ``centroid_live`` (B, 3) world."""

    yaw_logits: Tensor
    yaw_residual: Tensor
    translation: Tensor
    centroid_demo: Tensor
    centroid_live: Tensor


def wrap_angle(a: Tensor) -> Tensor:
    """Angles to [-pi, pi)."""
    return torch.remainder(a + math.pi, 2.0 * math.pi) - math.pi


def cylindrical_image(points: Tensor, config: PoseRegressorConfig) -> Tensor:
    """Clouds (B, N, 3) world -> log-occupancy images (B, radial_bins * height_bins, n_yaw_bins) about
    each cloud's centroid axis (column a is centred on azimuth (a + 0.5) * bin_width from world +x; a
    point is split linearly between the two nearest columns)."""
    b, n, _ = points.shape
    k = config.n_yaw_bins
    xy = points[..., :2] - points[..., :2].mean(1, keepdim=True)
    z = points[..., 2] - points[..., 2].amin(1, keepdim=True)
    u = torch.remainder(torch.atan2(xy[..., 1], xy[..., 0]), 2 * math.pi) / config.bin_width - 0.5
    a0 = torch.floor(u)
    frac = u - a0
    r = (xy.norm(dim=-1) / config.radial_extent_m * config.radial_bins).long().clamp_(0, config.radial_bins - 1)
    h = (z / config.height_extent_m * config.height_bins).long().clamp_(0, config.height_bins - 1)
    row = (r * config.height_bins + h) * k  # (B, N)
    a0 = a0.long()
    img = torch.zeros(b, config.channels * k, dtype=points.dtype, device=points.device)
    img.scatter_add_(1, row + a0 % k, (1.0 - frac) * (k / n))
    img.scatter_add_(1, row + (a0 + 1) % k, frac * (k / n))
    return torch.log1p(img).view(b, config.channels, k)


def circular_correlation(f_demo: Tensor, f_live: Tensor) -> Tensor:
    """(B, C, A) x (B, C, A) -> (B, A): out[k] = sum_c,a f_demo[c, a] f_live[c, a + k] (indices mod A)."""
    spec = torch.fft.rfft(f_demo, dim=-1).conj() * torch.fft.rfft(f_live, dim=-1)
    return torch.fft.irfft(spec, n=f_demo.shape[-1], dim=-1).sum(1)


class PoseRegressor(SavableModel):
    """``forward(demo (B, N, 3), live (B, N, 3))`` world frame -> :class:`PoseOutput`;
    ``hypotheses(demo, live, k)`` -> T_delta (B, k, 4, 4) float64 best first and their probabilities."""

    kind = "pose_regressor"
    config_cls = PoseRegressorConfig

    def __init__(self, config: PoseRegressorConfig):
        super().__init__()
        self.config = config
        layers: list[nn.Module] = []
        ch = config.channels
        for width, k in zip(config.widths, config.kernels):
            layers += [nn.Conv1d(ch, width, k, padding=k // 2, padding_mode="circular"), nn.ReLU()]
            ch = width
        self.trunk = nn.Sequential(*layers)
        # heads: score features, per-azimuth translation weight, vertical offset; residual gain
        self.score = nn.Conv1d(ch, config.feature_dim, 1)
        self.radial = nn.Conv1d(2 * ch, 1, 1)
        self.vertical = nn.Linear(2 * ch, 1)
        self.log_temperature = nn.Parameter(torch.tensor(math.log(20.0)))
        self.residual_gain = nn.Parameter(torch.tensor(10.0))

    def forward(self, demo: Tensor, live: Tensor) -> PoseOutput:
        cfg = self.config
        if demo.ndim != 3 or live.ndim != 3 or demo.shape[0] != live.shape[0] or demo.shape[-1] != 3 or live.shape[-1] != 3:
            raise ModelError(f"PoseRegressor needs demo and live clouds (B, N, 3), got {tuple(demo.shape)} and "
                             f"{tuple(live.shape)}")
        b, k, d = demo.shape[0], cfg.n_yaw_bins, cfg.feature_dim
        trunk = self.trunk(torch.cat([cylindrical_image(demo, cfg), cylindrical_image(live, cfg)]))
        score = F.normalize(self.score(trunk).flatten(1), dim=1).view(2 * b, d, k)
        corr = circular_correlation(score[:b], score[b:])  # cosine similarity per shift, in [-1, 1]
        logits = corr * self.log_temperature.exp()
        slope = torch.roll(corr, -1, dims=1) - torch.roll(corr, 1, dims=1)  # corr(k + 1) - corr(k - 1)
        residual = 0.5 * torch.tanh(self.residual_gain * slope)
        # translation per shift j: demo features rolled by j (turned like the object) next to live's
        t_demo, t_live = trunk[:b], trunk[b:]
        shifts = torch.arange(k, device=demo.device)
        cols = (torch.arange(k, device=demo.device).unsqueeze(0) - shifts.unsqueeze(1)) % k  # (K shifts, A)
        rolled = t_demo[:, :, cols].permute(0, 2, 1, 3)  # (B, K, C, A): column a holds demo column a - j
        pair = torch.cat([rolled, t_live.unsqueeze(1).expand_as(rolled)], dim=2).flatten(0, 1)  # (B K, 2C, A)
        weight = self.radial(pair).view(b, k, k) / k
        azimuth = (torch.arange(k, device=demo.device, dtype=demo.dtype) + 0.5) * cfg.bin_width
        r_xy = torch.stack([(weight * azimuth.cos()).sum(-1), (weight * azimuth.sin()).sum(-1)], dim=-1)
        r_z = self.vertical(pair.mean(-1)).view(b, k, 1)
        translation = torch.cat([r_xy, r_z], dim=-1) * cfg.translation_scale
        return PoseOutput(yaw_logits=logits, yaw_residual=residual, translation=translation,
                          centroid_demo=demo.mean(1), centroid_live=live.mean(1))

    def bin_centres(self, device: torch.device | None = None) -> Tensor:
        return torch.arange(self.config.n_yaw_bins, device=device, dtype=torch.float32) * self.config.bin_width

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
    """True relative yaw (...,) -> (bin index (...,) long, the bin whose centre k * bin_width is
    nearest; residual (...,) in bin widths, in [-0.5, 0.5))."""
    u = torch.remainder(yaw, 2.0 * math.pi) / config.bin_width
    idx = torch.floor(u + 0.5)
    return idx.long() % config.n_yaw_bins, u - idx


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
