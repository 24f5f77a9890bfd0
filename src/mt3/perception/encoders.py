"""Geometry encoders: a point cloud of the target object (world frame) -> a unit-norm embedding.

Retrieval ranks demos by cosine similarity of these embeddings, so they must reflect both the
object's shape and its pose (the paper's PointNet++ occupancy encoder does; `VoxelOccupancyEncoder`
is the analytic baseline: Gaussian-splatted occupancy in a world-aligned grid over the workspace,
concatenated with occupancy in a centroid-centred, world-axis-aligned grid for the shape alone).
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
from mt3.robot.workspace import Workspace


#: Largest pose grid (cells) a workspace may span: a 4 m cube at the default 4 cm cells.
MAX_POSE_CELLS = 1_000_000
_CORNERS = np.array([[i >> 2 & 1, i >> 1 & 1, i & 1] for i in range(8)], dtype=np.int64)


@runtime_checkable
class GeometryEncoder(Protocol):
    """encode(points_world (N, 3)) -> (dim,) float32 with unit L2 norm; `name` identifies the embedding space."""

    name: str
    dim: int

    def encode(self, points_world: np.ndarray) -> np.ndarray: ...


@dataclass(frozen=True)
class VoxelOccupancyConfig:
    """Two grids, both world-axis-aligned, each Gaussian-blurred by sigma (in cells):

    pose grid: the encoder's `Workspace` box in cells of about `pose_cell_m` (so the embedding
    encodes where the object is). shape grid: a cube of half-size `shape_half_extent` m centred on
    the cloud's centroid in `shape_cells`^3 cells, so the same object elsewhere still looks alike.
    shape_weight in [0, 1]: the cosine of two embeddings is
    shape_weight * cos(shape grids) + (1 - shape_weight) * cos(pose grids).
    """

    pose_cell_m: float = 0.04
    sigma_cells: float = 1.0
    shape_half_extent: float = 0.12
    shape_cells: int = 16
    shape_sigma_cells: float = 0.5
    shape_weight: float = 0.8

    def __post_init__(self) -> None:
        try:  # numpy scalars become plain numbers, so the config serialises to JSON
            for name in ("pose_cell_m", "sigma_cells", "shape_half_extent", "shape_sigma_cells", "shape_weight"):
                object.__setattr__(self, name, float(getattr(self, name)))
            object.__setattr__(self, "shape_cells", int(self.shape_cells))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"VoxelOccupancyConfig fields must be numbers: {exc}") from exc
        if not self.pose_cell_m > 0 or self.shape_cells < 1:
            raise ConfigError(f"pose_cell_m must be > 0 and shape_cells >= 1, got {self.pose_cell_m}, {self.shape_cells}")
        if not (self.sigma_cells >= 0 and self.shape_sigma_cells >= 0 and self.shape_half_extent > 0):
            raise ConfigError("sigma_cells, shape_sigma_cells must be >= 0 and shape_half_extent > 0")
        if not 0 <= self.shape_weight <= 1:
            raise ConfigError(f"shape_weight must be in [0, 1], got {self.shape_weight}")


def _soft_occupancy(points: np.ndarray, lo: np.ndarray, cell: np.ndarray, shape: np.ndarray,
                    sigma: float) -> np.ndarray:
    """Trilinear splat of (N, 3) points into a grid with corner `lo`, blurred, square-rooted, unit-norm.

    Returns the flattened grid, or all zeros when no point falls in it.
    """
    g = (points - lo) / cell - 0.5  # continuous cell coordinates (cell centres at integers)
    g = g[np.all((g > -1.0) & (g < shape), axis=1)]
    dim = int(np.prod(shape))
    if not len(g):
        return np.zeros(dim)
    base = np.floor(g).astype(np.int64)
    frac = g - base
    nx, ny, nz = shape
    idx = base[None] + _CORNERS[:, None, :]  # (8, N, 3)
    w = np.prod(np.where(_CORNERS[:, None, :] == 1, frac[None], 1.0 - frac[None]), axis=2)  # (8, N)
    ok = np.all((idx >= 0) & (idx < shape), axis=2)
    flat = (idx[..., 0] * ny + idx[..., 1]) * nz + idx[..., 2]
    vol = np.bincount(flat[ok], weights=w[ok], minlength=dim).reshape(nx, ny, nz)
    if sigma > 0:
        vol = gaussian_filter(vol, sigma=sigma, mode="constant", truncate=2.5)
    vec = np.sqrt(np.maximum(vol.ravel(), 0.0))
    norm = float(np.sqrt(np.sum(vec * vec)))  # not BLAS: its thread start-up dominates here
    return vec / norm if norm > 0 else vec


class VoxelOccupancyEncoder:
    """Soft occupancy of the object cloud in a pose grid over the workspace and a shape grid (see
    VoxelOccupancyConfig).

    Points are trilinearly splatted (so results vary smoothly with the pose), each grid is
    Gaussian-blurred (nearby poses and similar shapes overlap, giving high cosine) and square-rooted
    (dense near-camera surfaces do not dominate); the two unit grids are weighted by the square roots
    of their weights and concatenated. Deterministic, ~1-2 ms for 2,048 points. The embedding space
    (`name`) depends on the workspace and the config.
    """

    def __init__(self, workspace: Workspace, config: VoxelOccupancyConfig | None = None):
        if not isinstance(workspace, Workspace):
            raise ConfigError(f"VoxelOccupancyEncoder needs a mt3.robot.workspace.Workspace, got {type(workspace).__name__}")
        c = self.config = config or VoxelOccupancyConfig()
        self.workspace = workspace
        self._lo = np.asarray(workspace.lo, dtype=np.float64)
        cells = np.maximum(1, np.round(workspace.size / c.pose_cell_m))
        if float(np.prod(cells)) > MAX_POSE_CELLS:
            raise ConfigError(f"the workspace {np.round(workspace.size, 3).tolist()} m gives a pose grid of "
                              f"{float(np.prod(cells)):.3g} cells of {c.pose_cell_m} m (max {MAX_POSE_CELLS:,}); give a "
                              "Workspace around the task, or check that the demos' poses are in metres")
        self._shape = cells.astype(np.int64)
        self._cell = workspace.size / self._shape
        self._shape_grid = np.full(3, c.shape_cells, dtype=np.int64)
        self._shape_cell = np.full(3, 2 * c.shape_half_extent / c.shape_cells)
        self.dim = int(np.prod(self._shape) + np.prod(self._shape_grid))
        digest = hashlib.sha1(json.dumps([asdict(c), workspace.to_dict()], sort_keys=True).encode()).hexdigest()[:8]
        self.name = f"voxel-occupancy-v3-{digest}"

    def encode(self, points_world: np.ndarray) -> np.ndarray:
        """(N, 3) world points -> (dim,) float32 unit vector. An object outside the workspace has an
        empty pose grid: its embedding is its shape alone (retrieval then ranks by shape)."""
        pts = pointcloud.validate_points(points_world, "points_world").astype(np.float64)
        pose = _soft_occupancy(pts, self._lo, self._cell, self._shape, self.config.sigma_cells)
        centre = pts.mean(axis=0) - self.config.shape_half_extent
        shape = _soft_occupancy(pts, centre, self._shape_cell, self._shape_grid, self.config.shape_sigma_cells)
        w = self.config.shape_weight
        out = np.concatenate([np.sqrt(1 - w) * pose, np.sqrt(w) * shape])
        norm = float(np.linalg.norm(out))
        if not norm > 0:  # no point landed in either grid: coordinates too large for float32 precision
            raise InvalidPointCloud(f"points_world (centroid {np.round(pts.mean(axis=0), 3).tolist()} m) occupies no "
                                    "cell of the embedding grids; world coordinates must be metres near the robot")
        return (out / norm).astype(np.float32)


#: Encoders by name (learned encoders register themselves where they are defined).
ENCODERS: dict[str, type] = {"voxel-occupancy-v3": VoxelOccupancyEncoder}
