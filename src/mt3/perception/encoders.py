"""Geometry encoders: a point cloud of the target object (world frame) -> a unit-norm embedding.

Retrieval ranks demos by cosine similarity of these embeddings, so they must reflect both the
object's shape and its pose (the paper's PointNet++ occupancy encoder does; `VoxelOccupancyEncoder`
is the analytic baseline: Gaussian-splatted occupancy in a world-aligned grid over the task space).
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Protocol, runtime_checkable

import numpy as np
from scipy.ndimage import gaussian_filter

from mt3.errors import ConfigError, InvalidPointCloud
from mt3.geometry import pointcloud


_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=np.int64)


@runtime_checkable
class GeometryEncoder(Protocol):
    """encode(points_world (N, 3)) -> (dim,) float32 with unit L2 norm; `name` identifies the embedding space."""

    name: str
    dim: int

    def encode(self, points_world: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class VoxelOccupancyConfig:
    """World-aligned grid: box lo..hi (metres, world frame), `shape` cells, Gaussian blur sigma in cells.

    Defaults cover the simulated task space (x 0.35..0.90, y -0.45..0.45, table top z -0.10 up 0.40 m).
    """

    lo: tuple[float, float, float] = (0.35, -0.45, -0.11)
    hi: tuple[float, float, float] = (0.90, 0.45, 0.29)
    shape: tuple[int, int, int] = (22, 36, 16)
    sigma_cells: float = 1.0

    def __post_init__(self) -> None:
        lo, hi = np.asarray(self.lo, float), np.asarray(self.hi, float)
        if lo.shape != (3,) or hi.shape != (3,) or not np.all(hi > lo):
            raise ConfigError(f"encoder box needs lo < hi, both (3,), got lo={self.lo} hi={self.hi}")
        if len(self.shape) != 3 or min(self.shape) < 1:
            raise ConfigError(f"encoder grid shape must be 3 positive ints, got {self.shape}")
        if not self.sigma_cells >= 0:
            raise ConfigError(f"sigma_cells must be >= 0, got {self.sigma_cells}")


class VoxelOccupancyEncoder:
    """Soft occupancy of the object cloud in a world-aligned grid, flattened and L2-normalised.

    Points are trilinearly splatted into the grid (so results vary smoothly with the pose), the
    grid is Gaussian-blurred (nearby poses and similar shapes overlap, giving high cosine) and
    square-rooted (dense near-camera surfaces do not dominate). Deterministic, ~1 ms for 2,048 points.
    """

    def __init__(self, config: VoxelOccupancyConfig | None = None):
        self.config = config or VoxelOccupancyConfig()
        self._lo = np.asarray(self.config.lo, dtype=np.float64)
        self._shape = np.asarray(self.config.shape, dtype=np.int64)
        self._cell = (np.asarray(self.config.hi, dtype=np.float64) - self._lo) / self._shape
        self.dim = int(np.prod(self._shape))
        if self.config == VoxelOccupancyConfig():
            self.name = "voxel-occupancy-v1"
        else:
            digest = hashlib.sha1(json.dumps(asdict(self.config), sort_keys=True).encode()).hexdigest()[:8]
            self.name = f"voxel-occupancy-v1-{digest}"

    def encode(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (dim,) float32 unit vector. Raises InvalidPointCloud if none is in the box."""
        pts = pointcloud.validate_points(points_world, "points_world").astype(np.float64)
        g = (pts - self._lo) / self._cell - 0.5  # continuous cell coordinates (cell centres at integers)
        inside = np.all((g > -1.0) & (g < self._shape), axis=1)
        if not inside.any():
            raise InvalidPointCloud(
                f"no point lies in the encoder box lo={self.config.lo} hi={self.config.hi}; the object is "
                "outside the task space (or the points are not in the world frame)"
            )
        g = g[inside]
        base = np.floor(g).astype(np.int64)
        frac = g - base
        nx, ny, nz = self._shape
        idx = base[None] + _CORNERS[:, None, :]  # (8, N, 3)
        w = np.prod(np.where(_CORNERS[:, None, :] == 1, frac[None], 1.0 - frac[None]), axis=2)  # (8, N)
        ok = np.all((idx >= 0) & (idx < self._shape), axis=2)
        flat = (idx[..., 0] * ny + idx[..., 1]) * nz + idx[..., 2]
        grid = np.bincount(flat[ok], weights=w[ok], minlength=self.dim)
        vol = grid.reshape(nx, ny, nz)
        if self.config.sigma_cells > 0:
            vol = gaussian_filter(vol, sigma=self.config.sigma_cells, mode="constant", truncate=2.5)
        vec = np.sqrt(np.maximum(vol.ravel(), 0.0))
        norm = float(np.sqrt(np.sum(vec * vec)))  # not BLAS: its thread start-up dominates here
        if not norm > 0:
            raise InvalidPointCloud("the object cloud produced an all-zero occupancy grid; check the input")
        return (vec / norm).astype(np.float32)


#: Encoders by name (learned encoders register themselves where they are defined).
ENCODERS: dict[str, type] = {"voxel-occupancy-v1": VoxelOccupancyEncoder}
