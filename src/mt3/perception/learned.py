"""Learned perception behind the shared protocols: ``LearnedGeometryEncoder`` (GeometryEncoder) and
``LearnedPoseEstimator`` (PoseEstimator: regressor hypotheses -> the registration's symmetric 4-DoF ICP
and generalized ICP -> 4-DoF).

Both default to the weights shipped in ``mt3/assets`` (no network). Clouds are world frame (N, 3).
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import torch

from mt3.errors import ConfigError
from mt3.geometry import pointcloud, se3
from mt3.perception.encoders import ENCODERS
from mt3.perception.models.occupancy import OccupancyEncoder
from mt3.perception.models.pose_regressor import PoseRegressor
from mt3.perception.pose import RegistrationConfig, RegistrationPoseEstimator

ASSETS = Path(__file__).resolve().parent.parent / "assets"
DEFAULT_ENCODER_PATH = ASSETS / "geometry_encoder.pt"
DEFAULT_POSE_PATH = ASSETS / "pose_regressor.pt"
#: Embedding-space name of the shipped encoder (other weights get a "-<sha1 of file>" suffix).
NAME = "learned-occupancy-v1"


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
        z = self.model.encode(torch.as_tensor(pts, device=self.device))
        return z.cpu().numpy().astype(np.float32)


@dataclass
class LearnedPoseConfig:
    """``n_hypotheses`` most probable regressor outputs are refined; ``registration`` holds the shared
    refinement (symmetric 4-DoF ICP, GICP), voxel size and confidence thresholds, so the learned and the
    analytic estimator differ only in where the candidates come from and fail on the same evidence."""

    n_hypotheses: int = 1
    registration: RegistrationConfig = field(default_factory=RegistrationConfig)
    seed: int = 0

    def __post_init__(self) -> None:
        if self.n_hypotheses < 1:
            raise ConfigError(f"n_hypotheses must be >= 1, got {self.n_hypotheses}")


class LearnedPoseEstimator(RegistrationPoseEstimator):
    """PoseEstimator: the learned 4-DoF regressor's hypotheses replace the registration's exhaustive
    yaw search; the shared refinement (symmetric 4-DoF ICP, Open3D generalized ICP, projection to
    x, y, z, yaw about ``rotation_center``, confidence check) follows. ``regress`` is the regressor alone."""

    def __init__(self, model: PoseRegressor | str | Path | None = None, config: LearnedPoseConfig | None = None,
                 device: str = "cpu"):
        if model is None or isinstance(model, (str, Path)):
            model = PoseRegressor.from_pretrained(Path(model) if model is not None else DEFAULT_POSE_PATH, device=device)
        self.model = model.to(device).eval()
        self.device = torch.device(device)
        self.learned = config or LearnedPoseConfig()
        super().__init__(self.learned.registration)

    @torch.no_grad()
    def regress(self, points_demo_world: np.ndarray, points_live_world: np.ndarray, k: int | None = None) -> np.ndarray:
        """Regressor-only T_delta hypotheses (k, 4, 4) float64, most probable first."""
        n = self.model.config.backbone.n_points
        demo = resample(pointcloud.validate_points(points_demo_world, "points_demo_world"), n, self.learned.seed)
        live = resample(pointcloud.validate_points(points_live_world, "points_live_world"), n, self.learned.seed)
        f = lambda a: torch.as_tensor(a[None], device=self.device)  # noqa: E731
        hyp, _ = self.model.hypotheses(f(demo), f(live), k=k or self.learned.n_hypotheses)
        return hyp[0].cpu().numpy()

    def propose(self, points_demo_world: np.ndarray, points_live_world: np.ndarray, src: np.ndarray,
                tgt: np.ndarray, w_src: np.ndarray, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray]:
        """The regressor's top ``n_hypotheses`` as (yaw (K,), t (K, 3)), from the raw clouds (as trained)."""
        T = self.regress(points_demo_world, points_live_world)
        return se3.yaw_of(T), T[:, :3, 3]


ENCODERS[NAME] = LearnedGeometryEncoder
