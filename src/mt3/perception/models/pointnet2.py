"""PointNet++ (Qi et al. 2017) in pure PyTorch: farthest-point sampling, ball query, set abstraction.

No compiled extensions; runs batched on CPU and on CUDA when the tensors are there. Coordinates are
metres in whatever frame the caller uses (the models here feed world-frame clouds minus a fixed
task-space origin, so features keep pose information).
"""
from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from mt3.errors import ModelError
from mt3.perception.models.checkpoint import SavableModel


def farthest_point_sample(xyz: Tensor, m: int) -> Tensor:
    """Indices (B, m) long of ``m`` farthest points of ``xyz`` (B, N, 3); deterministic, starts at index 0.

    Each next index maximises the distance to the already chosen set (ties: lowest index)."""
    if xyz.ndim != 3 or xyz.shape[-1] != 3:
        raise ModelError(f"farthest_point_sample expects xyz of shape (B, N, 3), got {tuple(xyz.shape)}")
    b, n, _ = xyz.shape
    if not 1 <= m <= n:
        raise ModelError(f"farthest_point_sample cannot pick m={m} of N={n} points; need 1 <= m <= N")
    idx = torch.zeros(b, m, dtype=torch.long, device=xyz.device)
    dist = torch.full((b, n), float("inf"), dtype=xyz.dtype, device=xyz.device)
    batch = torch.arange(b, device=xyz.device)
    farthest = torch.zeros(b, dtype=torch.long, device=xyz.device)
    for i in range(m):
        idx[:, i] = farthest
        centre = xyz[batch, farthest].unsqueeze(1)  # (B,1,3)
        dist = torch.minimum(dist, ((xyz - centre) ** 2).sum(-1))
        farthest = dist.argmax(-1)
    return idx


def ball_query(xyz: Tensor, centers: Tensor, radius: float, k: int) -> Tensor:
    """Neighbour indices (B, M, k) long into ``xyz`` (B, N, 3) for each of ``centers`` (B, M, 3).

    Takes the first ``k`` points (in index order) within ``radius`` (inclusive); short lists are padded
    with their first entry; a centre with no point in range gets its nearest point repeated."""
    if xyz.ndim != 3 or centers.ndim != 3 or xyz.shape[0] != centers.shape[0]:
        raise ModelError(f"ball_query expects xyz (B,N,3) and centers (B,M,3), got {tuple(xyz.shape)} "
                         f"and {tuple(centers.shape)}")
    n = xyz.shape[1]
    if k < 1 or radius <= 0:
        raise ModelError(f"ball_query needs k >= 1 and radius > 0, got k={k}, radius={radius}")
    d2 = square_distances(centers, xyz)  # (B,M,N)
    order = torch.arange(n, device=xyz.device).expand_as(d2)
    masked = torch.where(d2 <= radius * radius, order, torch.full_like(order, n))
    kk = min(k, n)
    idx = masked.topk(kk, dim=-1, largest=False, sorted=True).values  # (B,M,kk) ascending
    first = idx[..., :1]
    nearest = d2.argmin(-1, keepdim=True)
    first = torch.where(first == n, nearest, first)
    idx = torch.where(idx == n, first.expand_as(idx), idx)
    if kk < k:
        idx = torch.cat([idx, first.expand(*idx.shape[:2], k - kk)], dim=-1)
    return idx


def square_distances(a: Tensor, b: Tensor) -> Tensor:
    """Squared distances (B, M, N) between a (B, M, 3) and b (B, N, 3) (|a|^2 + |b|^2 - 2ab, >= 0)."""
    d2 = (a * a).sum(-1, keepdim=True) + (b * b).sum(-1).unsqueeze(1) - 2.0 * a @ b.transpose(1, 2)
    return d2.clamp_min_(0.0)


def gather_points(x: Tensor, idx: Tensor) -> Tensor:
    """Gather rows: x (B, N, C), idx (B, ...) long -> (B, ..., C)."""
    b = x.shape[0]
    flat = idx.reshape(b, -1)
    out = torch.gather(x, 1, flat.unsqueeze(-1).expand(-1, -1, x.shape[-1]))
    return out.reshape(*idx.shape, x.shape[-1])


def mlp(channels: tuple[int, ...] | list[int], last_act: bool = True) -> nn.Sequential:
    """Pointwise MLP on the last axis: Linear -> LayerNorm -> ReLU (batch-size independent)."""
    layers: list[nn.Module] = []
    for i in range(len(channels) - 1):
        layers.append(nn.Linear(channels[i], channels[i + 1]))
        if last_act or i < len(channels) - 2:
            layers += [nn.LayerNorm(channels[i + 1]), nn.ReLU(inplace=True)]
    return nn.Sequential(*layers)


@dataclass
class PointNet2Config:
    """PointNet++ sizes. ``n_points``: points callers should feed (sampled from the cloud);
    ``sa_*``: per set-abstraction level centre count, radius (m), neighbours, MLP widths."""

    n_points: int = 1024
    sa_npoints: tuple[int, ...] = (256, 64)
    sa_radii: tuple[float, ...] = (0.04, 0.10)
    sa_nsamples: tuple[int, ...] = (32, 32)
    sa_mlps: tuple[tuple[int, ...], ...] = ((32, 32, 64), (64, 64, 128))
    global_dim: int = 256

    def __post_init__(self) -> None:
        self.sa_npoints = tuple(int(v) for v in self.sa_npoints)
        self.sa_radii = tuple(float(v) for v in self.sa_radii)
        self.sa_nsamples = tuple(int(v) for v in self.sa_nsamples)
        self.sa_mlps = tuple(tuple(int(c) for c in m) for m in self.sa_mlps)
        levels = {len(self.sa_npoints), len(self.sa_radii), len(self.sa_nsamples), len(self.sa_mlps)}
        if len(levels) != 1 or not self.sa_npoints:
            raise ModelError("PointNet2Config: sa_npoints, sa_radii, sa_nsamples and sa_mlps must have "
                             f"the same non-zero length, got {self.sa_npoints}, {self.sa_radii}, "
                             f"{self.sa_nsamples}, {self.sa_mlps}")
        if any(b > a for a, b in zip((self.n_points,) + self.sa_npoints, self.sa_npoints)):
            raise ModelError(f"PointNet2Config: sa_npoints {self.sa_npoints} must not increase and be "
                             f"<= n_points={self.n_points}")
        if min(self.sa_radii) <= 0 or min(self.sa_nsamples) < 1 or self.global_dim < 1:
            raise ModelError("PointNet2Config: radii must be > 0, nsamples >= 1 and global_dim >= 1")
        if any(len(m) == 0 for m in self.sa_mlps):
            raise ModelError("PointNet2Config: every sa_mlps entry needs at least one width")

    @property
    def token_dim(self) -> int:
        """Channels C of the last set-abstraction level (``PointNetFeatures.tokens``)."""
        return self.sa_mlps[-1][-1]


@dataclass
class PointNetFeatures:
    """Encoder output: ``global_feat`` (B, global_dim); ``tokens`` (B, M, C) last SA level features at
    ``token_xyz`` (B, M, 3) (same frame as the input)."""

    global_feat: Tensor
    tokens: Tensor
    token_xyz: Tensor


class SetAbstraction(nn.Module):
    """FPS ``npoint`` centres, group ``nsample`` neighbours within ``radius``, shared MLP, max-pool."""

    def __init__(self, npoint: int, radius: float, nsample: int, in_channels: int, widths: tuple[int, ...]):
        super().__init__()
        self.npoint, self.radius, self.nsample = npoint, radius, nsample
        self.mlp = mlp((in_channels + 3,) + tuple(widths))

    def forward(self, xyz: Tensor, feats: Tensor | None) -> tuple[Tensor, Tensor]:
        """xyz (B, N, 3), feats (B, N, C) or None -> centres (B, npoint, 3), feats (B, npoint, C')."""
        centre_idx = farthest_point_sample(xyz, self.npoint)
        centres = gather_points(xyz, centre_idx)
        nbr = ball_query(xyz, centres, self.radius, self.nsample)  # (B,M,k)
        local = (gather_points(xyz, nbr) - centres.unsqueeze(2)) / self.radius  # (B,M,k,3)
        if feats is not None:
            local = torch.cat([local, gather_points(feats, nbr)], dim=-1)
        return centres, self.mlp(local).max(dim=2).values


class PointNet2Encoder(SavableModel):
    """PointNet++ SSG backbone: SA levels then a group-all layer giving one global vector.

    ``forward(xyz (B, N, 3))`` with N >= ``sa_npoints[0]`` -> :class:`PointNetFeatures`."""

    kind = "pointnet2_encoder"
    config_cls = PointNet2Config

    def __init__(self, config: PointNet2Config):
        super().__init__()
        self.config = config
        levels = []
        in_ch = 0
        for npoint, radius, nsample, widths in zip(config.sa_npoints, config.sa_radii,
                                                   config.sa_nsamples, config.sa_mlps):
            levels.append(SetAbstraction(npoint, radius, nsample, in_ch, widths))
            in_ch = widths[-1]
        self.levels = nn.ModuleList(levels)
        hidden = max(config.global_dim, in_ch)
        self.global_mlp = mlp((in_ch + 3, hidden, config.global_dim))

    def forward(self, xyz: Tensor) -> PointNetFeatures:
        if xyz.ndim != 3 or xyz.shape[-1] != 3:
            raise ModelError(f"PointNet2Encoder expects xyz (B, N, 3), got {tuple(xyz.shape)}")
        if xyz.shape[1] < self.config.sa_npoints[0]:
            raise ModelError(f"PointNet2Encoder needs at least {self.config.sa_npoints[0]} points per "
                             f"cloud, got {xyz.shape[1]}; resample the cloud to config.n_points")
        centres, feats = self.levels[0](xyz, None)
        for level in self.levels[1:]:
            centres, feats = level(centres, feats)
        global_feat = self.global_mlp(torch.cat([centres, feats], dim=-1)).max(dim=1).values
        return PointNetFeatures(global_feat=global_feat, tokens=feats, token_xyz=centres)
