"""Learned perception behind the shared protocols: ``LearnedGeometryEncoder`` (GeometryEncoder) and
``LearnedPoseEstimator`` (PoseEstimator: regressor hypotheses -> generalized ICP -> 4-DoF).

Both default to the weights shipped in ``mt3/assets`` (no network). Clouds are world frame (N, 3).
"""
from __future__ import annotations

import hashlib
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from mt3.config import plain_fields
from mt3.errors import ConfigError, InvalidPointCloud, RegistrationFailed
from mt3.geometry import pointcloud, registration, se3, symmetry
from mt3.perception.encoders import ENCODERS
from mt3.perception.models.occupancy import OccupancyEncoder
from mt3.perception.models.pose_regressor import PoseRegressor
from mt3.perception.pose import (PoseEstimate, RegistrationConfig, RegistrationPoseEstimator, capped,
                                 confident_overlap, registration_inputs)

ASSETS = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_ENCODER_PATH = ASSETS / "geometry_encoder.pt"
DEFAULT_POSE_PATH = ASSETS / "pose_regressor.pt"
#: Embedding-space name of the shipped encoder (other weights get a "-<sha1 of file>" suffix).
NAME = "learned-occupancy-v2"


def resample(points: np.ndarray, n: int, seed: int = 0) -> np.ndarray:
    """Exactly ``n`` points of a cloud (N, 3), chosen by a generator seeded with ``seed`` (so the same
    cloud always gives the same sample); repeats points only when N < n."""
    rng = np.random.default_rng(seed)
    return points[rng.choice(len(points), n, replace=len(points) < n)]


def _file_tag(path: Path) -> str:
    return hashlib.sha1(path.read_bytes()).hexdigest()[:8]


class LearnedGeometryEncoder:
    """GeometryEncoder from a trained OccupancyEncoder: ``encode(points_world (N, 3)) -> (dim,)`` float32
    unit norm. Embeddings depend on pose as well as shape (fixed task-space origin)."""

    def __init__(self, model: OccupancyEncoder | str | Path | None = None, device: str = "cpu", seed: int = 0):
        if model is None or isinstance(model, (str, Path)):
            path = Path(model) if model is not None else DEFAULT_ENCODER_PATH
            self.model = OccupancyEncoder.from_pretrained(path, device=device)
            shipped = path.resolve() == DEFAULT_ENCODER_PATH.resolve()
            self.name = NAME if shipped else f"{NAME}-{_file_tag(path)}"
        else:
            self.model = model.to(device).eval()
            self.name = f"{NAME}-custom"
        self.device = torch.device(device)
        self.dim = int(self.model.config.embed_dim)
        self.seed = seed

    def encode(self, points_world: np.ndarray) -> np.ndarray:
        return self.encode_batch([points_world])[0]

    @torch.no_grad()
    def encode_batch(self, clouds: list[np.ndarray]) -> np.ndarray:
        """Embeddings (B, dim) float32 of B clouds (each (N_i, 3) world frame)."""
        n = self.model.config.backbone.n_points
        pts = np.stack([resample(pointcloud.validate_points(c, "points_world"), n, self.seed) for c in clouds])
        z = self.model.encode(torch.as_tensor(pts, device=self.device)).cpu().numpy().astype(np.float32)
        if not np.all(np.isfinite(z)):  # float32 overflow inside the network: never a silent NaN embedding
            raise InvalidPointCloud(f"a cloud (max |coordinate| {float(np.abs(pts).max()):.3g} m) overflows the "
                                    "encoder's float32 arithmetic; world coordinates must be metres near the robot")
        return z


@dataclass
class LearnedPoseConfig:
    """``n_hypotheses`` most probable regressor outputs are refined by GICP (the best overlap wins);
    GICP may turn a hypothesis by at most ``max_yaw_correction_deg`` (about one yaw bin), otherwise it
    slid along a symmetric or flat face and the regressor's own pose is kept. GICP settings, voxel size
    and confidence thresholds come from ``registration`` (as the registration baseline's, so both
    refuse on the same evidence). ``fallback``: when the best refined hypothesis fails those
    thresholds, the registration search (``RegistrationPoseEstimator`` with the same config) runs on
    the same clouds and the better-overlapping answer is checked, so the estimator refuses no more
    often than registration alone (the regressor has seen few viewpoints). ``fallback_below``: the
    search also runs when the best overlap is below this fitness (though above the refusal
    threshold), where a wrong proposal can still pass the check.

    Two speed-ups, off by default (the README's *Learned perception* measures them):
    ``gicp_max_points`` caps each cloud GICP sees to a fixed random subset (the overlap is still
    measured on every voxel); at 2048 it leaves small and medium objects as they are and cuts the
    pose estimate of large ones (a sink, a drawer, a cloth: up to 12,000 voxels) from a median of
    about 220 ms to 135 ms, but flat cloths then align about 0.5 mm worse and 3 cloth folds of the
    quick suite's seeds 0-2 failed (342 against 344 successes in 558). With ``accept_fitness`` the
    hypotheses are refined in order of probability and the first whose overlap reaches that fitness
    (within the RMSE bound) is taken without refining the rest. Together (1024, 0.8) they halve the
    time in shifted worlds, but a near-symmetric object (a cloth, a zipper pouch) then loses the
    better-fitting of its two hypotheses: 7 fewer quick-suite successes in 558."""

    n_hypotheses: int = 2
    gicp_max_points: int | None = None
    accept_fitness: float | None = None
    max_yaw_correction_deg: float = 10.0
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    fallback: bool = True
    fallback_below: float = 0.0
    seed: int = 0

    def __post_init__(self) -> None:
        plain_fields(self)
        if (self.n_hypotheses < 1 or not self.max_yaw_correction_deg >= 0
                or not (self.accept_fitness is None or self.accept_fitness >= 0)
                or not (self.gicp_max_points is None or self.gicp_max_points >= 10)):
            raise ConfigError(f"n_hypotheses must be >= 1, max_yaw_correction_deg >= 0, accept_fitness None or "
                              f">= 0 and gicp_max_points None or >= 10, got {self.n_hypotheses}, "
                              f"{self.max_yaw_correction_deg}, {self.accept_fitness}, {self.gicp_max_points}")


class LearnedPoseEstimator:
    """PoseEstimator: learned 4-DoF regressor hypotheses, refined by Open3D generalized ICP
    (``mt3.geometry.registration.gicp``) within a yaw trust region, projected to x, y, z, yaw about
    ``rotation_center`` and checked for overlap like the registration baseline."""

    def __init__(self, model: PoseRegressor | str | Path | None = None, config: LearnedPoseConfig | None = None,
                 device: str = "cpu"):
        if model is None or isinstance(model, (str, Path)):
            model = PoseRegressor.from_pretrained(Path(model) if model is not None else DEFAULT_POSE_PATH, device=device)
        self.model = model.to(device).eval()
        self.device = torch.device(device)
        self.config = config or LearnedPoseConfig()

    @torch.no_grad()
    def regress(self, points_demo_world: np.ndarray, points_live_world: np.ndarray, k: int | None = None) -> np.ndarray:
        """Regressor-only T_delta hypotheses (k, 4, 4) float64, most probable first."""
        n = self.model.config.n_points
        demo = resample(pointcloud.validate_points(points_demo_world, "points_demo_world"), n, self.config.seed)
        live = resample(pointcloud.validate_points(points_live_world, "points_live_world"), n, self.config.seed)
        f = lambda a: torch.as_tensor(a[None], device=self.device)  # noqa: E731
        hyp, _ = self.model.hypotheses(f(demo), f(live), k=k or self.config.n_hypotheses)
        return hyp[0].cpu().numpy()

    def refine(self, init: np.ndarray, src_o3d, tgt_o3d, center: np.ndarray) -> np.ndarray:
        """GICP from ``init`` (4, 4), projected to 4-DoF about ``center``; ``init`` itself when GICP
        returns non-finite values or turns it by more than ``max_yaw_correction_deg``."""
        rc = self.config.registration
        T = registration.gicp(src_o3d, tgt_o3d, rc.gicp_max_correspondence_distance, init, rc.gicp_max_iterations,
                              relative_tolerance=rc.gicp_tolerance).T_target_source
        if not np.all(np.isfinite(T)):
            return init
        if rc.dof == "4dof":
            T = se3.project_4dof(T, center)
        turn = symmetry.yaw_difference(se3.yaw_of(T), se3.yaw_of(init), 1)
        return init if turn > np.radians(self.config.max_yaw_correction_deg) else T

    def estimate(self, points_demo_world: np.ndarray, points_live_world: np.ndarray,
                 rotation_center: np.ndarray | None = None) -> PoseEstimate:
        """T_delta with points_live ~= apply(T_delta, points_demo); raises RegistrationFailed when the
        best hypothesis' symmetric overlap (and, with ``fallback``, the registration search's) is below
        the registration thresholds. The estimate's ``source`` says which one answered."""
        rc = self.config.registration
        t0 = time.perf_counter()
        center, src, tgt = registration_inputs(points_demo_world, points_live_world, rotation_center, rc.voxel_size)
        rng = np.random.default_rng(rc.seed)  # GICP on at most gicp_max_points each; the overlap on all of them
        src_o3d, tgt_o3d = (registration.prepare(capped(p, self.config.gicp_max_points, rng)) for p in (src, tgt))
        best: tuple[float, float, np.ndarray] | None = None
        accept = self.config.accept_fitness
        for init in self.regress(points_demo_world, points_live_world):
            T = self.refine(init, src_o3d, tgt_o3d, center)
            fit, rmse = registration.symmetric_overlap(src, tgt, T, rc.fitness_distance)
            if best is None or (fit, -rmse) > (best[0], -best[1]):
                best = (fit, rmse, T)
            if accept is not None and best[0] >= accept and best[1] <= rc.max_inlier_rmse:
                break
        fit, rmse, T_delta = best  # type: ignore[misc]
        fell_back = False
        doubtful = fit < max(rc.min_fitness, self.config.fallback_below) or rmse > rc.max_inlier_rmse
        if self.config.fallback and doubtful:
            try:
                alt = RegistrationPoseEstimator(rc).estimate(points_demo_world, points_live_world, rotation_center)
            except RegistrationFailed:
                alt = None
            if alt is not None:
                alt_fit, alt_rmse = registration.symmetric_overlap(src, tgt, alt.T_delta, rc.fitness_distance)
                if (alt_fit, -alt_rmse) > (fit, -rmse):
                    T_delta, fell_back = alt.T_delta, True
        fitness, rmse = confident_overlap(src, tgt, T_delta, rc)
        return PoseEstimate(T_delta, fitness, rmse, time.perf_counter() - t0, "registration" if fell_back else "learned")


ENCODERS[NAME] = LearnedGeometryEncoder
