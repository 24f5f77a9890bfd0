"""Configuration of the behavioural-cloning baselines (MT-ACT+, BC-BC, BC-Ret, Ret-BC).

One `BCConfig` describes one BC policy: what it is trained on (`phase`), the data processing,
the augmentation, the network and the optimiser. Defaults are the small CPU recipe (a quick suite of
~6 skills x 1-5 demos trains in well under 20 min on 2 cores); the paper's sizes are noted per field.
"""
from __future__ import annotations

import json
import math
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, Literal

from mt3.config import plain_fields
from mt3.errors import ConfigError

BCPhaseName = Literal["alignment", "interaction", "full"]
PHASES: tuple[str, ...] = ("alignment", "interaction", "full")

# Which BC policies each method trains (method -> {role: phase}).
METHOD_PHASES: dict[str, dict[str, str]] = {
    "mtact": {"policy": "full"},
    "bc-bc": {"alignment": "alignment", "interaction": "interaction"},
    "bc-ret": {"alignment": "alignment"},
    "ret-bc": {"interaction": "interaction"},
}


def _default_pointnet() -> dict[str, Any]:
    # Fields of mt3.perception.models.pointnet2.PointNet2Config, scaled down for the CPU.
    return {
        "n_points": 256,
        "sa_npoints": [64, 16],
        "sa_radii": [0.05, 0.15],
        "sa_nsamples": [16, 16],
        "sa_mlps": [[32, 32, 64], [64, 64, 128]],
        "global_dim": 128,
    }


@dataclass
class BCConfig:
    """One BC policy: data, augmentation, network and training settings.

    phase: "alignment" (synthetic linear trajectories to each demo's first EE pose), "interaction"
    (the demonstrations), or "full" (MT-ACT+: alignment joined to interaction).
    """

    phase: str = "interaction"
    # --- data processing (paper: 1 cm spacing, k=3, history 10; here 20, below) ---
    spacing_m: float = 0.01
    rot_spacing_rad: float = 0.1  # also keep a waypoint after this much rotation (rotation-only motions)
    chunk: int = 3
    # paper: 10, tuned to its demos. The history must reach back past a demo's longest stretch that the
    # EE-frame cloud cannot tell apart: a scripted pick-up lifts 15 cm (15 waypoints) with the object in
    # the gripper, so with 10 the end of the lift (the terminal) is unobservable and the policy lifts on
    history: int = 20
    n_points: int = 256  # points per observation fed to PointNet++
    cloud_voxel_m: float = 0.005
    # interaction and full policies re-segment the target every control step, and train on the cloud seen
    # at each waypoint (a demo's `ObjectTrack`; its first frame where it has none). False: the first frame only.
    closed_loop: bool = True
    # --- synthetic alignment data ---
    trajectories_per_demo: int = 20  # paper: 1,000
    # start cuboid (world, m); None: `alignment_data.start_region` over the training demos' workspace
    start_lo: tuple[float, float, float] | None = None
    start_hi: tuple[float, float, float] | None = None
    start_yaw_range_deg: float = 90.0  # start orientation: the target's turned about world z by +-this
    start_tilt_deg: float = 15.0  # ... and tilted about a random axis by up to this
    near_target_trans_m: tuple[float, float] = (0.001, 0.01)  # paper: 1 mm - 1 cm
    near_target_rot_deg: tuple[float, float] = (0.5, 5.0)  # paper: 0.5 - 5 deg
    # --- augmentation ---
    n_clusters: int = 10  # paper: FPS 10 cluster centres, drop 4
    n_drop_clusters: int = 4
    drop_prob: float = 0.5  # probability a sample gets the cluster masking
    point_noise_m: float = 0.002
    # Gaussian noise on the history labels (paper: size not given), of demonstrated rows ...
    history_noise_m: float = 0.001
    history_noise_rad: float = 0.01
    # ... and of synthetic alignment rows: half a waypoint's spacing. On a straight synthetic line the history
    # alone gives the next step; with the demos' noise an alignment policy learned to copy its own past and,
    # closed loop, spun about its approach axis (`alignment_check`). Demonstrated rows need their history to
    # tell the phases of a demo apart (descending from lifting), which this much noise blurs.
    synthetic_history_noise_m: float = 0.005
    synthetic_history_noise_rad: float = 0.05
    perturb_trans_m: float = 0.009  # interaction samples only (paper: 0.9 cm, 5 deg)
    perturb_rot_deg: float = 5.0
    # --- network (ACT-style transformer CVAE, FiLM on PointNet++ features) ---
    text_dim: int = 384  # MiniLM (the paper uses CLIP)
    d_model: int = 128
    n_heads: int = 4
    enc_layers: int = 2
    dec_layers: int = 1
    vae_enc_layers: int = 1
    dim_feedforward: int = 256
    dropout: float = 0.1
    latent_dim: int = 16
    pointnet: dict[str, Any] = field(default_factory=_default_pointnet)
    # --- loss / optimiser ---
    kl_weight: float = 10.0
    lr: float = 3e-4
    weight_decay: float = 1e-4
    batch_size: int = 32
    steps: int = 2000  # the budget when `epochs` is None, else its cap
    # the budget in passes over the training samples: ceil(epochs x samples / batch_size) steps (at most `steps`),
    # so it scales with the data; None: a fixed `steps`
    epochs: float | None = None
    min_steps: int = 0  # with `epochs`, at least this many steps (a few demos are a few hundred samples)
    val_fraction: float = 0.0  # demos held out for validation (>= 1 when > 0 and >= 2 demos; 0: none)
    eval_every: int = 100  # steps between validation losses (the best weights are kept)
    patience: int = 0  # stop after this many validations without improvement (0: train the whole budget)
    grad_clip: float = 5.0
    seed: int = 0
    log_every: int = 25
    checkpoint_every: int = 500

    def __post_init__(self) -> None:
        plain_fields(self)
        if self.phase not in PHASES:
            raise ConfigError(f"BCConfig.phase={self.phase!r}; choose one of {', '.join(PHASES)}")
        positive = ("spacing_m", "rot_spacing_rad", "chunk", "history", "n_points", "cloud_voxel_m",
                    "d_model", "n_heads", "enc_layers", "dec_layers", "vae_enc_layers", "dim_feedforward",
                    "latent_dim", "lr", "batch_size", "steps", "text_dim", "log_every", "checkpoint_every")
        for name in positive:
            if not getattr(self, name) > 0:
                raise ConfigError(f"BCConfig.{name} must be > 0, got {getattr(self, name)!r}")
        if self.trajectories_per_demo < 0:
            raise ConfigError("BCConfig.trajectories_per_demo must be >= 0")
        if self.min_steps < 0:
            raise ConfigError(f"BCConfig.min_steps must be >= 0, got {self.min_steps}")
        if self.epochs is not None and not self.epochs > 0:
            raise ConfigError(f"BCConfig.epochs must be > 0 (or None for a fixed number of steps), got {self.epochs}")
        if not 0.0 <= self.val_fraction < 1.0 or self.eval_every < 1 or self.patience < 0:
            raise ConfigError("BCConfig needs 0 <= val_fraction < 1, eval_every >= 1 and patience >= 0")
        if self.d_model % self.n_heads:
            raise ConfigError(f"BCConfig.d_model={self.d_model} must be divisible by n_heads={self.n_heads}")
        if not 0 <= self.n_drop_clusters < self.n_clusters:
            raise ConfigError("BCConfig needs 0 <= n_drop_clusters < n_clusters")
        if not 0.0 <= self.drop_prob <= 1.0 or not 0.0 <= self.dropout < 1.0:
            raise ConfigError("BCConfig.drop_prob must be in [0, 1] and dropout in [0, 1)")
        if (self.start_lo is None) != (self.start_hi is None):
            raise ConfigError("BCConfig start_lo and start_hi are given together (or both None: from the demos)")
        if self.start_lo is not None:
            self.start_lo = tuple(float(v) for v in self.start_lo)  # type: ignore[assignment]
            self.start_hi = tuple(float(v) for v in self.start_hi)  # type: ignore[assignment]
            if len(self.start_lo) != 3 or len(self.start_hi) != 3 or any(
                lo >= hi for lo, hi in zip(self.start_lo, self.start_hi)
            ):
                raise ConfigError(f"BCConfig start cuboid needs lo < hi per axis, got {self.start_lo}, {self.start_hi}")
        for name in ("near_target_trans_m", "near_target_rot_deg"):
            lo, hi = (float(v) for v in getattr(self, name))
            if not 0 <= lo <= hi:
                raise ConfigError(f"BCConfig.{name} must be (lo, hi) with 0 <= lo <= hi")
            setattr(self, name, (lo, hi))
        for name in ("point_noise_m", "history_noise_m", "history_noise_rad", "synthetic_history_noise_m",
                     "synthetic_history_noise_rad", "perturb_trans_m",
                     "perturb_rot_deg", "kl_weight", "weight_decay", "start_yaw_range_deg", "start_tilt_deg"):
            if getattr(self, name) < 0:
                raise ConfigError(f"BCConfig.{name} must be >= 0")

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> BCConfig:
        known = {f.name for f in fields(cls)}
        unknown = set(data) - known
        if unknown:
            raise ConfigError(f"unknown BCConfig keys {sorted(unknown)}; known keys: {sorted(known)}")
        return cls(**data)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2))

    @classmethod
    def load(cls, path: str | Path) -> BCConfig:
        try:
            data = json.loads(Path(path).read_text())
        except (OSError, json.JSONDecodeError) as exc:
            raise ConfigError(f"cannot read BC config {path}: {exc}") from exc
        return cls.from_dict(data)

    def replace(self, **changes: Any) -> BCConfig:
        return BCConfig.from_dict({**self.to_dict(), **changes})

    def budget(self, n_samples: int) -> int:
        """Training steps for `n_samples` samples: `steps`, or with `epochs` that many passes, at least
        `min_steps` and at most `steps`."""
        if self.epochs is None:
            return self.steps
        passes = math.ceil(self.epochs * n_samples / self.batch_size)
        return int(min(self.steps, max(1, self.min_steps, passes)))

    def sized(self, size: str) -> BCConfig:
        """This recipe with the network of a `MODEL_SIZES` preset (tiny, cpu, act)."""
        if size not in MODEL_SIZES:
            raise ConfigError(f"unknown BC model size {size!r}; choose from {', '.join(MODEL_SIZES)}")
        return self.replace(**MODEL_SIZES[size])


#: Network presets per data regime: "tiny" for a handful of demos and tests, "cpu" (the defaults) for the
#: quick suite on a laptop, "act" ACT's own transformer sizes (MT-ACT+ builds on ACT; a GPU's).
MODEL_SIZES: dict[str, dict[str, Any]] = {
    "tiny": dict(d_model=64, n_heads=4, enc_layers=1, dec_layers=1, dim_feedforward=128, latent_dim=8, n_points=256,
                 pointnet={"sa_npoints": [32, 8], "sa_radii": [0.05, 0.15], "sa_nsamples": [16, 16],
                           "sa_mlps": [[16, 32], [32, 64]], "global_dim": 64}),
    "cpu": dict(d_model=128, n_heads=4, enc_layers=2, dec_layers=1, dim_feedforward=256, latent_dim=16, n_points=256,
                pointnet=_default_pointnet()),
    "act": dict(d_model=512, n_heads=8, enc_layers=4, dec_layers=7, dim_feedforward=3200, latent_dim=32, n_points=1024,
                pointnet={"sa_npoints": [512, 128], "sa_radii": [0.02, 0.08], "sa_nsamples": [32, 64],
                          "sa_mlps": [[64, 64, 128], [128, 128, 256]], "global_dim": 512}),
}

