"""Object pose estimation for trajectory transfer: `T_delta` maps the demo object onto the live one.

`points_live_world ~= apply(T_delta, points_demo_world)`; MT3 then aligns the gripper at
`T_delta @ T_world_ee_demo[0]`. `RegistrationPoseEstimator` is the analytic estimator:
1. global init: centroid alignment, then every yaw hypothesis x (x, y) offset scored on a distance
   field of the live cloud; the best yaws are refined by a vectorised symmetric 4-DoF ICP (KD-trees);
2. Open3D generalized-ICP refinement of the best candidate;
3. in 4-DoF mode, projection to x, y, z, yaw about `rotation_center` (the paper's tabletop bias);
4. confidence: symmetric fitness / inlier RMSE; below threshold it raises RegistrationFailed.
Points on up-facing surfaces weigh more in the search (`up_weight`): from an elevated head camera
they stay visible under any 4-DoF motion, while the visible vertical faces change with the view.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass
from typing import Literal, Protocol, runtime_checkable

import numpy as np
from scipy.ndimage import distance_transform_edt
from scipy.spatial import cKDTree

from mt3.config import plain_fields
from mt3.errors import ConfigError, InvalidPointCloud, RegistrationFailed
from mt3.geometry import arrays, pointcloud, registration, se3, so3


@dataclass(frozen=True)
class PoseEstimate:
    """T_delta (4, 4) float64 world-frame transform demo object -> live object, with its confidence
    and the `source` of the answer ("registration" search or "learned" regressor)."""

    T_delta: np.ndarray
    fitness: float
    inlier_rmse: float
    time_s: float
    source: str = "registration"


@runtime_checkable
class PoseEstimator(Protocol):
    """Estimates T_delta; raises RegistrationFailed when not confident enough to move on it."""

    def estimate(
        self, points_demo_world: np.ndarray, points_live_world: np.ndarray, rotation_center: np.ndarray | None = None
    ) -> PoseEstimate: ...


@dataclass
class RegistrationConfig:
    """Settings of RegistrationPoseEstimator (metres, degrees).

    yaw_range_deg: search yaw in [-r, r]; 180 searches the full circle. n_yaw_hypotheses: yaws in it.
    voxel_size / max_points: both clouds are voxelised, then capped to max_points (fixed seed).
    up_weight: weight 1 + up_weight * |n_z| per point in the search (0 disables).
    search_offset / search_step: the (x, y) grid around centroid alignment scored for each yaw;
    search_points: points scored; search_keep: yaws kept for the symmetric 4-DoF ICP, whose
    correspondence gate shrinks from search_max_distance to fitness_distance over search_iterations.
    n_refine: best candidates refined by GICP (gicp_*); the best by weighted overlap wins.
    fitness / inlier_rmse are symmetric (worse of demo->live and live->demo) at fitness_distance;
    below min_fitness or above max_inlier_rmse the estimate raises RegistrationFailed.
    """

    dof: Literal["4dof", "6dof"] = "4dof"
    yaw_range_deg: float = 180.0
    n_yaw_hypotheses: int = 36
    voxel_size: float = 0.005
    max_points: int = 1024
    up_weight: float = 8.0
    search_points: int = 64
    search_offset: float = 0.03
    search_step: float = 0.015
    search_iterations: int = 6
    search_keep: int = 4
    search_max_distance: float = 0.02
    n_refine: int = 1
    gicp_max_correspondence_distance: float = 0.008
    gicp_max_iterations: int = 20
    gicp_tolerance: float = 1e-6
    fitness_distance: float = 0.01
    min_fitness: float = 0.5
    max_inlier_rmse: float = 0.008  # ~ the noise floor of two 5 mm voxel samplings plus view changes
    seed: int = 0

    def __post_init__(self) -> None:
        plain_fields(self)
        if self.dof not in ("4dof", "6dof"):
            raise ConfigError(f"dof must be '4dof' or '6dof', got {self.dof!r}")
        if not 0 < self.yaw_range_deg <= 180:
            raise ConfigError(f"yaw_range_deg must be in (0, 180], got {self.yaw_range_deg}")
        for name in ("n_yaw_hypotheses", "search_points", "search_iterations", "search_keep", "n_refine",
                     "gicp_max_iterations", "max_points"):
            if int(getattr(self, name)) < 1:
                raise ConfigError(f"{name} must be >= 1, got {getattr(self, name)}")
        for name in ("voxel_size", "search_offset", "search_step", "search_max_distance",
                     "gicp_max_correspondence_distance", "gicp_tolerance", "fitness_distance", "max_inlier_rmse"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"{name} must be a positive number of metres, got {getattr(self, name)}")
        if not self.up_weight >= 0:
            raise ConfigError(f"up_weight must be >= 0, got {self.up_weight}")
        if not 0 <= self.min_fitness <= 1:
            raise ConfigError(f"min_fitness must be in [0, 1], got {self.min_fitness}")

    def to_dict(self) -> dict:
        return asdict(self)


_MAX_FIELD_CELLS = 100_000
DIVERGED_OVERLAP_LOSS = 0.1  # a GICP refinement losing this much overlap has diverged  # the coarse distance field coarsens beyond this (large objects)


def registration_inputs(points_demo_world: np.ndarray, points_live_world: np.ndarray,
                        rotation_center: np.ndarray | None, voxel_size: float, max_points: int | None = None,
                        seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Validated inputs of a pose estimate: (center (3,), demo and live clouds voxelised to `voxel_size`,
    each then capped to a fixed random subset of `max_points` so large objects take bounded time).

    center defaults to the demo centroid. Raises InvalidPointCloud on bad clouds or centre, and
    RegistrationFailed when fewer than 10 points remain on either side.
    """
    demo = pointcloud.validate_points(points_demo_world, "points_demo_world")
    live = pointcloud.validate_points(points_live_world, "points_live_world")
    if rotation_center is None:
        center = demo.mean(axis=0).astype(np.float64)
    else:
        center = arrays.real_array(rotation_center, "rotation_center", _invalid_center, (3,))
    src, tgt = pointcloud.voxel_downsample(demo, voxel_size), pointcloud.voxel_downsample(live, voxel_size)
    if len(src) < 10 or len(tgt) < 10:
        raise RegistrationFailed(
            f"too few points to register after {voxel_size} m voxels (demo {len(src)}, live {len(tgt)}); "
            "check the segmentation mask", fitness=0.0, inlier_rmse=float("inf"))
    if max_points is not None:
        rng = np.random.default_rng(seed)
        src, tgt = capped(src, max_points, rng), capped(tgt, max_points, rng)
    return center, src, tgt


def capped(points: np.ndarray, max_points: int | None, rng: np.random.Generator) -> np.ndarray:
    """At most `max_points` (None: all) of a cloud (N, 3): a random subset drawn from `rng`, in the cloud's order."""
    if max_points is None or len(points) <= max_points:
        return points
    return points[np.sort(rng.choice(len(points), max_points, replace=False))]


def _invalid_center(name: str, problem: str) -> InvalidPointCloud:
    return InvalidPointCloud(f"{name} must be a finite (3,) world point: it {problem}")


def confident_overlap(src: np.ndarray, tgt: np.ndarray, T_delta: np.ndarray, config: "RegistrationConfig") -> tuple[float, float]:
    """Symmetric (fitness, inlier RMSE) of src moved by T_delta onto tgt; RegistrationFailed below the thresholds."""
    fitness, rmse = registration.symmetric_overlap(src, tgt, T_delta, config.fitness_distance)
    if fitness < config.min_fitness or rmse > config.max_inlier_rmse:
        raise RegistrationFailed(
            f"registration not confident: fitness {fitness:.3f} (min {config.min_fitness}), inlier RMSE "
            f"{rmse * 1000:.1f} mm (max {config.max_inlier_rmse * 1000:.1f} mm); the live object may differ "
            "from the retrieved demo's, or be badly segmented; not moving the robot",
            fitness=fitness, inlier_rmse=rmse)
    return float(fitness), float(rmse)


def _yaw_procrustes(src: np.ndarray, dst: np.ndarray, w: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Weighted best yaw + translation per hypothesis: src, dst (K, M, 3), w (K, M) -> yaw (K,), t (K, 3)."""
    ws = np.maximum(w.sum(axis=1, keepdims=True), 1e-9)
    ps = (w[..., None] * src).sum(axis=1) / ws
    qs = (w[..., None] * dst).sum(axis=1) / ws
    a, b = src - ps[:, None], dst - qs[:, None]
    s = (w * (a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0])).sum(axis=1)
    c = (w * (a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1])).sum(axis=1)
    yaw = np.arctan2(s, c)
    t = qs - np.einsum("kij,kj->ki", so3.rot_z(yaw), ps)
    return yaw, t


class RegistrationPoseEstimator:
    """Yaw-hypothesis search + generalized ICP (+ 4-DoF projection). See the module and RegistrationConfig.

    estimate(points_demo_world (N, 3), points_live_world (M, 3), rotation_center (3,) | None) -> PoseEstimate;
    rotation_center defaults to the demo cloud centroid (MT3 passes the gripper tip, as the official code).
    """

    def __init__(self, config: RegistrationConfig | None = None):
        self.config = config or RegistrationConfig()

    def _yaw_grid(self) -> np.ndarray:
        cfg = self.config
        r = np.deg2rad(cfg.yaw_range_deg)
        if cfg.yaw_range_deg >= 180:
            return np.linspace(-np.pi, np.pi, cfg.n_yaw_hypotheses, endpoint=False)
        return np.linspace(-r, r, cfg.n_yaw_hypotheses) if cfg.n_yaw_hypotheses > 1 else np.zeros(1)

    def _weights(self, points: np.ndarray) -> np.ndarray:
        """Per-point weights (N,): 1 + up_weight * |n_z|. Horizontal faces stay visible to an
        elevated camera under any x, y, z, yaw motion, vertical faces come and go with the view."""
        if self.config.up_weight == 0:
            return np.ones(len(points))
        n = registration.estimate_normals(points, knn=12)
        return 1.0 + self.config.up_weight * np.abs(n[:, 2].astype(np.float64))

    def _coarse(self, src: np.ndarray, tgt: np.ndarray, w_src: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """Exhaustive yaw x (x, y)-offset scoring on a distance field of tgt -> best `search_keep` (yaw, t)."""
        cfg = self.config
        margin = cfg.search_offset + cfg.search_max_distance
        lo = tgt.min(axis=0) - margin
        res = max(cfg.voxel_size, float(np.prod(tgt.max(axis=0) + margin - lo) / _MAX_FIELD_CELLS) ** (1.0 / 3.0))
        shape = np.ceil((tgt.max(axis=0) + margin - lo) / res).astype(int) + 1
        occ = np.ones(shape, dtype=bool)
        idx = np.floor((tgt - lo) / res).astype(int)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = False
        field = distance_transform_edt(occ, sampling=res).astype(np.float32)
        m = cfg.search_points
        pick = rng.choice(len(src), m, replace=False) if len(src) > m else np.arange(len(src))
        sub, w = src[pick].astype(np.float64), w_src[pick]
        yaw = self._yaw_grid()
        steps = np.arange(-cfg.search_offset, cfg.search_offset + 1e-9, cfg.search_step)
        off = np.stack(np.meshgrid(steps, steps, [0.0], indexing="ij"), -1).reshape(-1, 3)
        R = so3.rot_z(yaw)
        t = (tgt.mean(axis=0) - np.einsum("kij,j->ki", R, src.mean(axis=0)))[:, None, :] + off[None]  # (Y, O, 3)
        pts = np.einsum("kij,mj->kmi", R, sub)[:, None] + t[:, :, None]  # (Y, O, M, 3)
        cell = np.floor((pts - lo) / res).astype(int)
        inside = np.all((cell >= 0) & (cell < shape), axis=-1)
        cell = np.clip(cell, 0, shape - 1)
        d = np.where(inside, field[cell[..., 0], cell[..., 1], cell[..., 2]], np.inf)
        score = np.einsum("yom,m->yo", np.minimum(d, cfg.search_max_distance) ** 2, w) / w.sum()  # (Y, O)
        best = np.argmin(score, axis=1)
        order = np.argsort(score[np.arange(len(yaw)), best])[: cfg.search_keep]
        return yaw[order], t[order, best[order]]

    def search(self, src: np.ndarray, tgt: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Coarse 4-DoF alignment candidates (search_keep, 4, 4) of src onto tgt, best first.

        A distance-field grid search over yaw and (x, y) offsets from centroid alignment keeps
        the best `search_keep` yaws; those are refined by symmetric point-to-point ICP restricted
        to yaw + translation (demo->live pairs from a KD-tree on tgt, live->demo pairs from one on
        src), so partial views that overlap only in part do not slide into local minima.
        """
        return self._search(src, tgt, self._weights(src), self._weights(tgt), rng)[0]

    def _search(self, src: np.ndarray, tgt: np.ndarray, w_src: np.ndarray, w_tgt: np.ndarray,
                rng: np.random.Generator) -> tuple[np.ndarray, tuple[cKDTree, cKDTree]]:
        """`search` with precomputed weights; also returns the KD-trees (src, tgt) for scoring."""
        cfg = self.config
        yaw, t = self._coarse(src, tgt, w_src, rng)
        tree_t, tree_s = cKDTree(tgt), cKDTree(src)
        src64, tgt64 = src.astype(np.float64), tgt.astype(np.float64)
        m = cfg.search_points
        i_s = rng.choice(len(src), m, replace=False) if len(src) > m else np.arange(len(src))
        i_t = rng.choice(len(tgt), m, replace=False) if len(tgt) > m else np.arange(len(tgt))
        sub_s, sub_t = src64[i_s], tgt64[i_t]
        w_pair = np.concatenate([w_src[i_s], w_tgt[i_t]])

        def pairs(yaw: np.ndarray, t: np.ndarray):
            R = so3.rot_z(yaw)
            fwd = np.einsum("kij,mj->kmi", R, sub_s) + t[:, None]
            d_f, j_f = tree_t.query(fwd.reshape(-1, 3), k=1)
            back = np.einsum("kji,kmj->kmi", R, sub_t[None] - t[:, None])
            d_b, j_b = tree_s.query(back.reshape(-1, 3), k=1)
            k = len(yaw)
            d = np.concatenate([d_f.reshape(k, -1), d_b.reshape(k, -1)], axis=1)
            p = np.concatenate([np.broadcast_to(sub_s, fwd.shape), src64[j_b].reshape(k, -1, 3)], axis=1)
            q = np.concatenate([tgt64[j_f].reshape(k, -1, 3), np.broadcast_to(sub_t, back.shape)], axis=1)
            return d, p, q

        for gate in np.geomspace(cfg.search_max_distance, cfg.fitness_distance, cfg.search_iterations):
            d, p, q = pairs(yaw, t)
            w = (d < gate) * w_pair
            new_yaw, new_t = _yaw_procrustes(p, q, w)
            ok = (d < gate).sum(axis=1) >= 3
            yaw, t = np.where(ok, new_yaw, yaw), np.where(ok[:, None], new_t, t)
        d, _, _ = pairs(yaw, t)
        score = np.einsum("km,m->k", np.minimum(d, cfg.fitness_distance) ** 2, w_pair) / w_pair.sum()
        order = np.argsort(score)
        return se3.make(so3.rot_z(yaw[order]), t[order]), (tree_s, tree_t)

    def _weighted_overlap(self, T: np.ndarray, src: np.ndarray, tgt: np.ndarray, w_src: np.ndarray,
                          w_tgt: np.ndarray, trees: tuple[cKDTree, cKDTree]) -> float:
        """Weighted symmetric inlier fraction of src moved by T against tgt (used to pick a candidate)."""
        tree_s, tree_t = trees
        gate = self.config.fitness_distance
        d_f, _ = tree_t.query(se3.apply(T, src.astype(np.float64)), k=1)
        d_b, _ = tree_s.query(se3.apply(se3.inverse(T), tgt.astype(np.float64)), k=1)
        return min(float(np.sum(w_src * (d_f < gate)) / w_src.sum()), float(np.sum(w_tgt * (d_b < gate)) / w_tgt.sum()))

    def estimate(
        self, points_demo_world: np.ndarray, points_live_world: np.ndarray, rotation_center: np.ndarray | None = None
    ) -> PoseEstimate:
        """T_delta with points_live ~= apply(T_delta, points_demo); 4-DoF about rotation_center (world, (3,))."""
        cfg = self.config
        t0 = time.perf_counter()
        center, src, tgt = registration_inputs(points_demo_world, points_live_world, rotation_center, cfg.voxel_size,
                                               cfg.max_points, cfg.seed)
        rng = np.random.default_rng(cfg.seed)
        w_src, w_tgt = self._weights(src), self._weights(tgt)
        candidates, trees = self._search(src, tgt, w_src, w_tgt, rng)
        src_o3d, tgt_o3d = registration.prepare(src), registration.prepare(tgt)
        best: tuple[float, np.ndarray] | None = None
        for init in candidates[: cfg.n_refine]:
            T = registration.gicp(src_o3d, tgt_o3d, cfg.gicp_max_correspondence_distance, init, cfg.gicp_max_iterations,
                                  relative_tolerance=cfg.gicp_tolerance).T_target_source
            # GICP can slide off along planar faces (degenerate covariances) or return NaN: keep the
            # search's own candidate when the refinement is not finite or clearly lost overlap.
            init_score = self._weighted_overlap(init, src, tgt, w_src, w_tgt, trees)
            score = -1.0
            if np.all(np.isfinite(T)):
                if cfg.dof == "4dof":
                    T = se3.project_4dof(T, center)
                score = self._weighted_overlap(T, src, tgt, w_src, w_tgt, trees)
            if score < init_score - DIVERGED_OVERLAP_LOSS:
                score, T = init_score, init
            if best is None or score > best[0]:
                best = (score, T)
        T_delta = best[1]
        fitness, rmse = confident_overlap(src, tgt, T_delta, cfg)
        return PoseEstimate(T_delta, fitness, rmse, time.perf_counter() - t0)
