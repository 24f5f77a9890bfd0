"""Training loops for the occupancy encoder, the pose regressor and the shape recognizer (CPU; CUDA when available).

Both write into ``out/``: ``model.pt`` (final weights + metadata: config, metrics, time),
``checkpoint.pt`` (weights + optimiser + step, for resume) and ``log.csv`` (step, split, losses).
Data are arrays from ``mt3.sim.perception_data`` (views of a ``PerceptionDataset``), passed in by the
caller, so perception never imports sim. Minibatches are drawn from ``default_rng([seed, step])``,
so a resumed run continues exactly where it stopped.
"""
from __future__ import annotations

import csv
import math
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable, Protocol

import numpy as np
import torch
from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

from mt3.errors import ConfigError
from mt3.geometry import symmetry
from mt3.perception.models.checkpoint import SavableModel, to_jsonable
from mt3.perception.models.occupancy import OccupancyConfig, OccupancyEncoder, occupancy_loss
from mt3.perception.models.pose_regressor import (PoseRegressor, PoseRegressorConfig, PoseTargets, pose_loss,
                                                  symmetric_targets)
from mt3.perception.models.shape_classifier import ShapeClassifier, ShapeClassifierConfig, turned_about_centroid


class Views(Protocol):
    """What training reads (``PerceptionDataset`` satisfies it): points_world (V,P,3), queries_world
    (V,Q,3), occupancy (V,Q), T_world_obj (V,4,4), object_index (V,), symmetry_orders (per object)."""

    points_world: np.ndarray
    queries_world: np.ndarray
    occupancy: np.ndarray
    T_world_obj: np.ndarray
    object_index: np.ndarray
    symmetry_orders: list[int]


@dataclass
class TrainConfig:
    """Optimisation settings shared by both trainings. ``max_time_s`` stops early (weights kept)."""

    steps: int = 2000
    batch_size: int = 32
    lr: float = 1e-3
    weight_decay: float = 1e-5
    seed: int = 0
    eval_every: int = 250
    checkpoint_every: int = 250
    max_time_s: float | None = None
    device: str = "auto"
    n_queries: int = 256

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.lr <= 0 or self.eval_every < 1 or self.checkpoint_every < 1:
            raise ConfigError("TrainConfig: steps, batch_size, eval_every, checkpoint_every >= 1 and lr > 0 required")
        if self.device not in ("auto", "cpu", "cuda"):
            raise ConfigError(f"TrainConfig.device must be 'auto', 'cpu' or 'cuda', got {self.device!r}")


@dataclass
class EncoderTrainConfig:
    model: OccupancyConfig = field(default_factory=lambda: OccupancyConfig(centre_z=True))  # no world built in
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=3000))  # the shipped encoder's recipe


@dataclass
class PoseTrainConfig:
    model: PoseRegressorConfig = field(default_factory=PoseRegressorConfig)
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=6000, lr=2e-3, batch_size=32))


@dataclass
class TrainResult:
    path: Path
    steps: int
    time_s: float
    metrics: dict[str, float]


def pick_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    if name == "cuda" and not torch.cuda.is_available():
        raise ConfigError("device 'cuda' requested but torch sees no CUDA GPU; use 'auto' or 'cpu'")
    return torch.device(name)


def sample_points(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Random subset (B, n, 3) of clouds (B, P, 3) (with replacement only if P < n)."""
    b, p, _ = points.shape
    idx = np.stack([rng.choice(p, n, replace=p < n) for _ in range(b)])
    return np.take_along_axis(points, idx[..., None], axis=1)


# ---------------------------------------------------------------- encoder
def encoder_batch(data: Views, cfg: OccupancyConfig, n_queries: int, batch: int, rng: np.random.Generator,
                  device: torch.device, views: np.ndarray | None = None) -> tuple[torch.Tensor, ...]:
    """(points (B,n,3), queries (B,Q,3), occupancy (B,Q)) tensors for random (or given) views."""
    v = rng.integers(0, len(data.points_world), batch) if views is None else views
    pts = sample_points(data.points_world[v], cfg.backbone.n_points, rng)
    n_q = min(n_queries, data.queries_world.shape[1])
    qi = np.stack([rng.choice(data.queries_world.shape[1], n_q, replace=False) for _ in v])
    q = np.take_along_axis(data.queries_world[v], qi[..., None], axis=1)
    occ = np.take_along_axis(data.occupancy[v], qi, axis=1)
    f = lambda a: torch.as_tensor(np.ascontiguousarray(a), dtype=torch.float32, device=device)  # noqa: E731
    return f(pts), f(q), f(occ)


@torch.no_grad()
def evaluate_encoder(model: OccupancyEncoder, data: Views, n_queries: int = 512, max_views: int = 256,
                     seed: int = 1) -> dict[str, float]:
    """BCE, accuracy and IoU of occupancy on (up to ``max_views``) views."""
    model.eval()
    device = next(model.parameters()).device
    rng = np.random.default_rng(seed)
    views = np.arange(min(len(data.points_world), max_views))
    loss = inter = union = correct = total = 0.0
    for chunk in np.array_split(views, max(1, math.ceil(len(views) / 32))):
        pts, q, occ = encoder_batch(data, model.config, n_queries, len(chunk), rng, device, chunk)
        logits = model(pts, q)
        loss += occupancy_loss(logits, occ).item() * len(chunk)
        pred, gt = logits > 0, occ > 0.5
        inter += (pred & gt).sum().item()
        union += (pred | gt).sum().item()
        correct += (pred == gt).sum().item()
        total += gt.numel()
    return {"bce": loss / len(views), "accuracy": correct / total, "iou": inter / max(union, 1.0)}


def train_encoder(config: EncoderTrainConfig, out: str | Path, train_data: Views,
                  val_data: dict[str, Views] | None = None, resume: bool = True, progress: bool = True,
                  metadata: dict[str, Any] | None = None) -> TrainResult:
    """Train an OccupancyEncoder on ``train_data``; validate on each of ``val_data`` (name -> views)."""
    tc = config.train
    device = pick_device(tc.device)
    model = seeded_model(OccupancyEncoder, config.model, tc, device)

    def step(rng: np.random.Generator) -> dict[str, torch.Tensor]:
        pts, q, occ = encoder_batch(train_data, config.model, tc.n_queries, tc.batch_size, rng, device)
        return {"loss": occupancy_loss(model(pts, q), occ)}

    def evaluate() -> dict[str, float]:
        return {f"{name}/{k}": v for name, d in (val_data or {}).items() for k, v in evaluate_encoder(model, d).items()}

    return fit(model, config, step, evaluate, Path(out), resume, progress, metadata)


# ---------------------------------------------------------------- pose
@dataclass
class PoseBatch:
    """Clouds ``demo`` / ``live`` (B, n, 3) float32 world frame, loss ``targets``, the truth ``T_delta``
    (B, 4, 4) float64, ``T_world_obj_demo`` (B, 4, 4) and the objects' yaw-symmetry ``orders`` (B,)."""

    demo: torch.Tensor
    live: torch.Tensor
    targets: PoseTargets
    T_delta: np.ndarray
    T_world_obj_demo: np.ndarray
    orders: np.ndarray


def pose_batch(data: Views, cfg: PoseRegressorConfig, batch: int, rng: np.random.Generator,
               device: torch.device, pairs: np.ndarray | None = None) -> PoseBatch:
    """A :class:`PoseBatch` of view pairs of one object each (random, or the given (B, 2) view indices);
    targets count every yaw-symmetric equivalent of the truth as correct."""
    if pairs is None:
        pairs = random_pairs(data.object_index, batch, rng)
    a, b = pairs[:, 0], pairs[:, 1]
    n = cfg.n_points
    demo, live = sample_points(data.points_world[a], n, rng), sample_points(data.points_world[b], n, rng)
    T = data.T_world_obj[b] @ np.linalg.inv(data.T_world_obj[a])
    orders = np.asarray(data.symmetry_orders)[data.object_index[a]]
    turns = [symmetry.equivalent_turns(int(o)) for o in orders]
    S = max(len(t) for t in turns)
    T_equiv = np.tile(T[:, None], (1, S, 1, 1))
    valid = np.zeros((len(a), S), dtype=bool)
    for i, t in enumerate(turns):
        T_equiv[i, :len(t)] = symmetry.equivalent_deltas(T[i], data.T_world_obj[a[i]], t)
        valid[i, :len(t)] = True
    targets = symmetric_targets(cfg, torch.as_tensor(T_equiv), torch.as_tensor(demo.mean(1), dtype=torch.float64),
                                torch.as_tensor(live.mean(1), dtype=torch.float64), torch.as_tensor(valid))
    f = lambda x: torch.as_tensor(np.ascontiguousarray(x), dtype=torch.float32, device=device)  # noqa: E731
    targets = PoseTargets(*(t.to(device) for t in (targets.weight, targets.residual, targets.translation)))
    return PoseBatch(f(demo), f(live), targets, T, data.T_world_obj[a], orders)


def random_pairs(object_index: np.ndarray, batch: int, rng: np.random.Generator) -> np.ndarray:
    """(B, 2) view indices, each pair two different views of the same object."""
    by_obj = [np.flatnonzero(object_index == o) for o in np.unique(object_index)]
    by_obj = [v for v in by_obj if len(v) >= 2]
    if not by_obj:
        raise ConfigError("pose training needs at least two views of some object")
    objs = rng.integers(0, len(by_obj), batch)
    return np.stack([rng.choice(by_obj[o], 2, replace=False) for o in objs])


@torch.no_grad()
def evaluate_pose(model: PoseRegressor, data: Views, n_pairs: int = 256, seed: int = 1) -> dict[str, float]:
    """Regressor-only errors on fixed random pairs against the nearest yaw-symmetric equivalent of the
    truth: median yaw error (deg), median translation error (m, at the demo cloud centroid), the rate
    within 5 deg and 1 cm, and within 30 deg."""
    model.eval()
    device = next(model.parameters()).device
    rng = np.random.default_rng(seed)
    pairs = random_pairs(data.object_index, n_pairs, rng)
    errs = []
    for chunk in np.array_split(pairs, max(1, math.ceil(n_pairs / 32))):
        pb = pose_batch(data, model.config, len(chunk), rng, device, chunk)
        hyp = model.hypotheses(pb.demo, pb.live, k=1)[0][:, 0].cpu().numpy()
        centroids = pb.demo.double().cpu().mean(1).numpy()
        errs += [symmetry.symmetric_pose_error(hyp[i], pb.T_delta[i], pb.T_world_obj_demo[i], int(pb.orders[i]),
                                               centroids[i]) for i in range(len(chunk))]
    ye, te = np.array(errs).T
    return {"yaw_err_deg_median": float(np.median(ye)), "t_err_m_median": float(np.median(te)),
            "within_5deg_1cm": float(np.mean((ye <= 5) & (te <= 0.01))), "within_30deg": float(np.mean(ye <= 30))}


def train_pose(config: PoseTrainConfig, out: str | Path, train_data: Views,
               val_data: dict[str, Views] | None = None, resume: bool = True, progress: bool = True,
               metadata: dict[str, Any] | None = None) -> TrainResult:
    """Train a PoseRegressor on view pairs of ``train_data``; validate on each of ``val_data``."""
    tc = config.train
    device = pick_device(tc.device)
    model = seeded_model(PoseRegressor, config.model, tc, device)

    def step(rng: np.random.Generator) -> dict[str, torch.Tensor]:
        pb = pose_batch(train_data, config.model, tc.batch_size, rng, device)
        return pose_loss(config.model, model(pb.demo, pb.live), pb.targets)

    def evaluate() -> dict[str, float]:
        return {f"{name}/{k}": v for name, d in (val_data or {}).items() for k, v in evaluate_pose(model, d).items()}

    return fit(model, config, step, evaluate, Path(out), resume, progress, metadata)


# ---------------------------------------------------------------- shared loop
# ---------------------------------------------------------------- recognizer
@dataclass
class RecognizerTrainConfig:
    """``model``: None builds a ShapeClassifierConfig over the categories of the training views.
    ``scale_jitter``: clouds are scaled by 1 +- this (and turned about z at random) in training."""

    model: ShapeClassifierConfig | None = None
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=4000, lr=1e-3, batch_size=32))
    scale_jitter: float = 0.05


def view_labels(data: Any, classes: tuple[str, ...]) -> np.ndarray:
    """The class index (V,) of each view's object category (``data``: a PerceptionDataset)."""
    index = {c: i for i, c in enumerate(classes)}
    missing = sorted({data.categories[o] for o in np.unique(data.object_index)} - set(index))
    if missing:
        raise ConfigError(f"views of categories outside the classifier's classes: {missing[:5]}")
    return np.array([index[data.categories[o]] for o in data.object_index], dtype=np.int64)


def turned(points: np.ndarray, rng: np.random.Generator, scale_jitter: float = 0.0) -> np.ndarray:
    """Clouds (B, n, 3) each turned about z through its centroid by a random yaw and scaled by
    1 + U(-scale_jitter, scale_jitter) about that centroid."""
    yaw = rng.uniform(-np.pi, np.pi, len(points))
    scale = 1.0 + rng.uniform(-scale_jitter, scale_jitter, len(points))
    return turned_about_centroid(points, yaw, scale).astype(np.float32)


@torch.no_grad()
def evaluate_recognizer(model: ShapeClassifier, data: Any, max_views: int = 1024, seed: int = 1) -> dict[str, float]:
    """Top-1 and top-5 accuracy and mean NLL of the views' categories (up to ``max_views``, each turned at random)."""
    model.eval()
    device = next(model.parameters()).device
    rng = np.random.default_rng(seed)
    labels = view_labels(data, model.config.classes)
    views = rng.permutation(len(labels))[:max_views]
    top1 = top5 = nll = 0.0
    for chunk in np.array_split(views, max(1, math.ceil(len(views) / 64))):
        pts = turned(sample_points(data.points_world[chunk], model.config.backbone.n_points, rng), rng)
        logits = model(torch.as_tensor(pts, device=device))
        y = torch.as_tensor(labels[chunk], device=device)
        top1 += (logits.argmax(-1) == y).sum().item()
        top5 += (logits.topk(min(5, logits.shape[1]), -1).indices == y[:, None]).any(-1).sum().item()
        nll += torch.nn.functional.cross_entropy(logits, y, reduction="sum").item()
    n = max(len(views), 1)
    return {"top1": top1 / n, "top5": top5 / n, "nll": nll / n}


def train_recognizer(config: RecognizerTrainConfig, out: str | Path, train_data: Any,
                     val_data: dict[str, Any] | None = None, resume: bool = True, progress: bool = True,
                     metadata: dict[str, Any] | None = None) -> TrainResult:
    """Train a ShapeClassifier on the categories of ``train_data`` (a PerceptionDataset); validate on each
    of ``val_data`` (name -> views of objects it was not trained on)."""
    tc = config.train
    if config.model is None:
        config.model = ShapeClassifierConfig(classes=tuple(sorted(set(train_data.categories))))
    device = pick_device(tc.device)
    model = seeded_model(ShapeClassifier, config.model, tc, device)
    labels = view_labels(train_data, config.model.classes)

    def step(rng: np.random.Generator) -> dict[str, torch.Tensor]:
        v = rng.integers(0, len(labels), tc.batch_size)
        pts = turned(sample_points(train_data.points_world[v], config.model.backbone.n_points, rng), rng,
                     config.scale_jitter)
        logits = model(torch.as_tensor(pts, device=device))
        return {"loss": torch.nn.functional.cross_entropy(logits, torch.as_tensor(labels[v], device=device))}

    def evaluate() -> dict[str, float]:
        return {f"{name}/{k}": v for name, d in (val_data or {}).items() for k, v in evaluate_recognizer(model, d).items()}

    return fit(model, config, step, evaluate, Path(out), resume, progress, metadata)


def lr_factor(step: int, tc: TrainConfig, elapsed_s: float) -> float:
    """Linear warm-up over 5 % of the steps, then cosine decay to 5 % of ``lr``; progress is the larger
    of step / steps and elapsed / max_time_s, so a time-limited run still ends at a low rate."""
    progress = step / tc.steps
    if tc.max_time_s is not None:
        progress = max(progress, elapsed_s / tc.max_time_s)
    warm = min(1.0, (step + 1) / max(1, tc.steps // 20))
    return warm * (0.05 + 0.95 * 0.5 * (1.0 + math.cos(math.pi * min(progress, 1.0))))


def seeded_model(model_cls: type, model_config: Any, train: Any, device: Any) -> Any:
    """`model_cls(model_config)` on `device`, initialised from `train.seed` (a TrainConfig), not from whatever
    the process drew from torch's generator before."""
    torch.manual_seed(train.seed)
    return model_cls(model_config).to(device)


def fit(model: SavableModel, config: Any,
         step_fn: Callable[[np.random.Generator], dict[str, torch.Tensor]], eval_fn: Callable[[], dict[str, float]],
         out: Path, resume: bool, progress: bool, metadata: dict[str, Any] | None) -> TrainResult:
    """The shared loop: ``config.train`` (a TrainConfig) sets the schedule; ``step_fn(rng)`` returns
    {"loss": ..., other logged terms}; ``eval_fn()`` the validation metrics. Writes out/model.pt."""
    tc = config.train
    out.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(tc.seed)
    opt = torch.optim.AdamW(model.parameters(), lr=tc.lr, weight_decay=tc.weight_decay)
    ckpt, log_path = out / "checkpoint.pt", out / "log.csv"
    start, elapsed = 0, 0.0
    if resume and ckpt.is_file():
        state = torch.load(ckpt, map_location="cpu", weights_only=True)
        model.load_state_dict(state["model"])
        opt.load_state_dict(state["optimizer"])
        start, elapsed = int(state["step"]), float(state["elapsed_s"])
    elif log_path.exists():
        log_path.unlink()
    metrics: dict[str, float] = {}
    t0 = time.perf_counter() - elapsed
    with open(log_path, "a", newline="") as fh, Progress(TextColumn("{task.description}"), BarColumn(),
                                                         TextColumn("{task.completed}/{task.total} {task.fields[info]}"),
                                                         TimeElapsedColumn(), disable=not progress) as bar:
        writer = csv.writer(fh)
        if start == 0:
            writer.writerow(["step", "split", "name", "value", "time_s"])
        task = bar.add_task(f"train {model.kind}", total=tc.steps, completed=start, info="")
        step = start
        while step < tc.steps:
            model.train()
            for group in opt.param_groups:
                group["lr"] = tc.lr * lr_factor(step, tc, time.perf_counter() - t0)
            losses = step_fn(np.random.default_rng([tc.seed, step]))
            opt.zero_grad(set_to_none=True)
            losses["loss"].backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), 5.0)
            opt.step()
            step += 1
            now = time.perf_counter() - t0
            for k, v in losses.items():
                writer.writerow([step, "train", k, f"{v.item():.6f}", f"{now:.1f}"])
            bar.update(task, completed=step, info=f"loss {losses['loss'].item():.4f}")
            timed_out = tc.max_time_s is not None and now >= tc.max_time_s
            if step % tc.eval_every == 0 or step == tc.steps or timed_out:
                metrics = eval_fn()
                for k, v in metrics.items():
                    writer.writerow([step, "val", k, f"{v:.6f}", f"{now:.1f}"])
                fh.flush()
            if step % tc.checkpoint_every == 0 or step == tc.steps or timed_out:
                torch.save({"model": model.state_dict(), "optimizer": opt.state_dict(),
                            "step": step, "elapsed_s": now}, ckpt)
            if timed_out:
                break
    total = time.perf_counter() - t0
    meta = {"train_config": to_jsonable(config), "steps": step, "train_time_s": round(total, 1),
            "device": str(next(model.parameters()).device), "val_metrics": metrics,
            "torch": torch.__version__, **(metadata or {})}
    path = model.to("cpu").save(out / "model.pt", metadata=meta)
    return TrainResult(path, step, total, metrics)
