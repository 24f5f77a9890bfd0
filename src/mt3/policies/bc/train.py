"""Training loop for the BC baselines: `train(method, store, out, config)`.

Layout of a training root (`train_methods` trains each distinct policy once for several methods):
  policies/<phase>.pt       final weights (BCModel checkpoint), phase in alignment | interaction | full
  policies/<phase>/last.pt  training state for resuming (weights, optimiser, step, RNG)
  policies/<phase>/loss.csv one row per `log_every` steps
  <method>/method.json      {"method", "policies": {role: "../policies/<phase>.pt"}, "skills", ...}:
                            the method directory the factories' `checkpoint=` takes
Picks CUDA when available. Resumes from `<role>/last.pt` when present (same config required).
"""
from __future__ import annotations

import csv
import json
import math
import time
from pathlib import Path
from typing import Any, Sequence

import numpy as np
import torch

from mt3.errors import ConfigError, ModelError
from mt3.policies.bc.alignment_data import start_region
from mt3.policies.bc.config import METHOD_PHASES, BCConfig
from mt3.robot.workspace import Workspace
from mt3.policies.bc.dataset import BCDataset, DemoSource
from mt3.policies.bc.model import LOSS_TERMS, BCModel

METHOD_FILE = "method.json"
CSV_FIELDS = ("step", "total", *LOSS_TERMS, "kl", "lr", "elapsed_s", "val")
VAL_SAMPLES = 512   # held-out samples scored per validation (a fixed draw)


def default_device() -> torch.device:
    return torch.device("cuda" if torch.cuda.is_available() else "cpu")


def load_sources(store: Any, demo_ids: Sequence[str] | None = None, voxel_size: float = 0.005,
                 tracks: dict[str, Any] | None = None) -> list[DemoSource]:
    """DemoSources for `demo_ids` (default: every demo in the store, sorted by id), each with its
    `ObjectTrack` from `tracks` ({demo id: track}) when there is one."""
    ids = sorted(store.list()) if demo_ids is None else list(demo_ids)
    if not ids:
        raise ConfigError("the demo store is empty; record demos first (mt3 demos ...)")
    tracks = tracks or {}
    return [DemoSource.from_demo(store.get(i), voxel_size, tracks.get(i)) for i in ids]


def build_dataset(sources: Sequence[DemoSource], config: BCConfig, embedder: Any, seed: int) -> BCDataset:
    """Embed the distinct descriptions and build the samples for `config.phase`."""
    texts = sorted({s.description for s in sources})
    emb = np.asarray(embedder.embed(texts), dtype=np.float32).reshape(len(texts), -1)
    if emb.shape[1] != config.text_dim:
        raise ConfigError(f"text embedder gives {emb.shape[1]}-d vectors but config.text_dim={config.text_dim}")
    return BCDataset(sources, config, emb, texts, np.random.default_rng(seed))


def split_demos(sources: Sequence[DemoSource], fraction: float, seed: int) -> tuple[list[DemoSource], list[DemoSource]]:
    """(training, validation) demos: `fraction` of them held out (at least one when fraction > 0 and there
    are >= 2), a seeded draw spread over the skills (every skill keeps a training demo)."""
    sources = list(sources)
    n_val = 0 if fraction <= 0 or len(sources) < 2 else max(1, int(round(fraction * len(sources))))
    order = np.random.default_rng(seed).permutation(len(sources))
    val, kept = [], {s.skill: 0 for s in sources}
    for i in order:
        if len(val) >= n_val:
            break
        skill = sources[i].skill
        if sum(s.skill == skill for s in sources) - kept[skill] > 1:   # never the skill's last training demo
            val.append(int(i))
            kept[skill] += 1
    return [s for i, s in enumerate(sources) if i not in val], [sources[i] for i in sorted(val)]


def _lr(config: BCConfig, step: int, total: int) -> float:
    warmup = min(100, total // 10)
    if step < warmup:
        return config.lr * (step + 1) / warmup
    progress = (step - warmup) / max(1, total - warmup)
    return config.lr * (0.1 + 0.9 * 0.5 * (1 + math.cos(math.pi * progress)))


def validation_loss(model: BCModel, val: BCDataset, device: torch.device, seed: int) -> float:
    """Mean total loss over a fixed draw of up to VAL_SAMPLES held-out samples, without augmentation."""
    rng = np.random.default_rng(seed)
    idx = rng.permutation(len(val))[:VAL_SAMPLES]
    model.eval()
    total, n = 0.0, 0
    with torch.no_grad():
        for start in range(0, len(idx), 64):
            chunk = idx[start:start + 64]
            loss, _ = model.loss(_to_device(val.batch(chunk, np.random.default_rng(seed), augment=False), device))
            total, n = total + float(loss) * len(chunk), n + len(chunk)
    model.train()
    return total / max(n, 1)


def _to_device(batch: dict[str, np.ndarray], device: torch.device) -> dict[str, torch.Tensor]:
    return {k: torch.as_tensor(v, device=device) for k, v in batch.items()}


def train_policy(dataset: BCDataset, out_dir: Path, *, device: torch.device | None = None, resume: bool = True,
                 progress: bool = True, metadata: dict[str, Any] | None = None, label: str = "",
                 val: BCDataset | None = None) -> BCModel:
    """Train one BCModel on `dataset` (its config sets the budget `config.budget(len(dataset))`, batch, lr).
    With `val` (held-out demos' samples) the validation loss is logged every `eval_every` steps, the best
    weights are kept (`out_dir/best.pt`) and returned, and training stops after `patience` validations
    without improvement. Writes `out_dir/last.pt` and `out_dir/loss.csv`; returns the model (eval mode, CPU)."""
    config = dataset.config
    total = config.budget(len(dataset))
    device = device or default_device()
    out_dir.mkdir(parents=True, exist_ok=True)
    torch.manual_seed(config.seed)
    rng = np.random.default_rng(config.seed)
    model = BCModel(config)
    raw_actions, raw_history = dataset.raw_labels(rng.permutation(len(dataset))[:20000])
    model.action_norm.fit(raw_actions)
    model.history_norm.fit(raw_history)
    model.to(device)
    optim = torch.optim.AdamW(model.parameters(), lr=config.lr, weight_decay=config.weight_decay)
    step, best = 0, {"loss": math.inf, "step": 0, "since": 0}
    state_path, csv_path, best_path = out_dir / "last.pt", out_dir / "loss.csv", out_dir / "best.pt"
    if resume and state_path.is_file():
        step, best = _load_state(state_path, model, optim, rng, config)
        _truncate_log(csv_path, step)
    else:
        csv_path.unlink(missing_ok=True)
        best_path.unlink(missing_ok=True)
    new_csv = not csv_path.exists()
    t0 = time.perf_counter()
    with csv_path.open("a", newline="") as fh, _progress(progress) as bar:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        if new_csv:
            writer.writeheader()
        task = bar.add_task(label or config.phase, total=total, completed=step, loss="") if bar else None
        model.train()
        while step < total and not (val is not None and config.patience and best["since"] >= config.patience):
            lr = _lr(config, step, total)
            for group in optim.param_groups:
                group["lr"] = lr
            idx = rng.integers(0, len(dataset), size=config.batch_size)
            loss, logs = model.loss(_to_device(dataset.batch(idx, rng), device))
            optim.zero_grad(set_to_none=True)
            loss.backward()
            torch.nn.utils.clip_grad_norm_(model.parameters(), config.grad_clip)
            optim.step()
            step += 1
            if not math.isfinite(logs["total"]):
                raise ModelError(f"BC training diverged at step {step} (loss {logs['total']}); lower lr")
            row = {}
            if val is not None and (step % config.eval_every == 0 or step == total):
                row["val"] = round(validation_loss(model, val, device, config.seed), 6)
                if row["val"] < best["loss"]:
                    best = {"loss": row["val"], "step": step, "since": 0}
                    torch.save(model.state_dict(), best_path)
                else:
                    best["since"] += 1
            if row or step % config.log_every == 0 or step == total:
                writer.writerow({"step": step, **{k: round(logs[k], 6) for k in ("total", *LOSS_TERMS, "kl")},
                                 "lr": lr, "elapsed_s": round(time.perf_counter() - t0, 2), **row})
                fh.flush()
            if step % config.checkpoint_every == 0 or step == total or row:
                _save_state(state_path, model, optim, rng, step, metadata, best)
            if bar is not None:
                bar.update(task, completed=step, loss=f"{logs['total']:.3f}")
    if val is not None and best_path.is_file():   # the best validated weights, not the last
        model.load_state_dict(torch.load(best_path, map_location=device, weights_only=True))
    model.training_summary = {"steps": step, "budget": total, "best_step": best["step"],
                              "best_val": best["loss"] if math.isfinite(best["loss"]) else None}
    return model.cpu().eval()


def _truncate_log(csv_path: Path, step: int) -> None:
    """Drop log rows written after the checkpoint being resumed (they will be written again)."""
    if not csv_path.exists():
        return
    with csv_path.open(newline="") as fh:
        rows = list(csv.DictReader(fh))
    with csv_path.open("w", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=CSV_FIELDS)
        writer.writeheader()
        writer.writerows(r for r in rows if int(r["step"]) <= step)


def _progress(enabled: bool):
    from contextlib import nullcontext

    if not enabled:
        return nullcontext(None)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

    return Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                    TextColumn("loss {task.fields[loss]}"), TimeRemainingColumn())


def _save_state(path: Path, model: BCModel, optim: torch.optim.Optimizer, rng: np.random.Generator,
                step: int, metadata: dict[str, Any] | None, best: dict[str, Any]) -> None:
    payload = {"step": step, "config": json.dumps(model.config.to_dict()), "model": model.state_dict(),
               "optim": optim.state_dict(), "rng": json.dumps(rng.bit_generator.state),
               "torch_rng": torch.get_rng_state(), "metadata": json.dumps(metadata or {}), "best": json.dumps(best)}
    tmp = path.with_suffix(".tmp")
    torch.save(payload, tmp)
    tmp.replace(path)


# may change between runs (e.g. train longer)
RESUME_FREE_KEYS = ("steps", "epochs", "min_steps", "patience", "log_every", "checkpoint_every")


def _resumable(config: dict[str, Any]) -> dict[str, Any]:
    return {k: v for k, v in config.items() if k not in RESUME_FREE_KEYS}


def _load_state(path: Path, model: BCModel, optim: torch.optim.Optimizer, rng: np.random.Generator,
                config: BCConfig) -> tuple[int, dict[str, Any]]:
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:
        raise ModelError(f"cannot resume from {path}: {exc}; delete it to start over") from exc
    if _resumable(json.loads(payload["config"])) != _resumable(json.loads(json.dumps(config.to_dict()))):
        raise ModelError(f"{path} was written with another BC config; delete {path.parent} or use resume=False")
    model.load_state_dict(payload["model"])
    optim.load_state_dict(payload["optim"])
    rng.bit_generator.state = json.loads(payload["rng"])
    torch.set_rng_state(payload["torch_rng"])
    best = json.loads(payload.get("best", "null")) or {"loss": math.inf, "step": 0, "since": 0}
    return int(payload["step"]), best


def _skill_info(sources: Sequence[DemoSource]) -> tuple[dict[str, str], dict[str, list[str]]]:
    """{skill: object noun} and {skill: [descriptions]} of the training demos."""
    skills = {s.skill: s.object_name for s in sources}
    descriptions: dict[str, list[str]] = {}
    for s in sources:
        if s.description not in descriptions.setdefault(s.skill, []):
            descriptions[s.skill].append(s.description)
    return skills, descriptions


def train_methods(methods: Sequence[str], store: Any, root: str | Path, config: BCConfig | None = None, *,
                  demo_ids: Sequence[str] | None = None, tracks: dict[str, Any] | None = None, embedder: Any = None,
                  resume: bool = True, device: str | torch.device | None = None, progress: bool = True
                  ) -> dict[str, Path]:
    """Train the BC methods `methods` on the store's demos, each distinct policy once.

    BC-BC and BC-Ret share one alignment policy, BC-BC and Ret-BC one interaction policy (same data,
    same recipe), so all four methods cost three trainings. Layout: `root/policies/<phase>.pt` (+ its
    `<phase>/` training state and loss log) and one method directory `root/<method>/method.json`
    per method, which is what `make_policy(method, store, checkpoint=root/<method>)` loads.
    `config`: the shared recipe (its `phase` is set per policy). `tracks`: {demo id: `ObjectTrack`}, the
    per-waypoint clouds closed-loop policies train on (`mt3.data.track`). Returns {method: method directory}.
    """
    unknown = [m for m in methods if m not in METHOD_PHASES]
    if unknown:
        raise ConfigError(f"unknown BC method(s) {unknown}; choose from {', '.join(METHOD_PHASES)}")
    base = config or BCConfig()
    if embedder is None:
        from mt3.retrieval.text_embedding import TextEmbedder

        embedder = TextEmbedder()
    root = Path(root)
    sources = load_sources(store, demo_ids, base.cloud_voxel_m, tracks)
    if base.start_lo is None:   # the start cuboid over the demos' workspace (no world is built in)
        lo, hi = start_region(Workspace.from_points([s.points_world for s in sources]))
        base = base.replace(start_lo=lo, start_hi=hi)
    skills, descriptions = _skill_info(sources)
    dev = torch.device(device) if device is not None else default_device()
    phases = list(dict.fromkeys(p for m in methods for p in METHOD_PHASES[m].values()))
    train_sources, val_sources = split_demos(sources, base.val_fraction, base.seed)
    for phase in phases:
        cfg = base.replace(phase=phase)
        meta = {"phase": phase, "n_demos": len(train_sources), "n_val_demos": len(val_sources), "skills": skills,
                "n_tracked_demos": sum(s.track is not None for s in train_sources)}
        dataset = build_dataset(train_sources, cfg, embedder, cfg.seed)
        val = build_dataset(val_sources, cfg, embedder, cfg.seed + 1) if val_sources else None
        model = train_policy(dataset, root / "policies" / phase, device=dev, resume=resume, progress=progress,
                             metadata=meta, label=f"{phase} ({len(dataset)} samples)", val=val)
        model.save(root / "policies" / f"{phase}.pt",
                   metadata={**meta, "n_samples": len(dataset), **model.training_summary})
    out: dict[str, Path] = {}
    for method in methods:
        method_dir = root / method
        method_dir.mkdir(parents=True, exist_ok=True)
        info = {"method": method,
                "policies": {role: f"../policies/{phase}.pt" for role, phase in METHOD_PHASES[method].items()},
                "skills": skills, "descriptions": descriptions, "n_demos": len(sources), "config": base.to_dict()}
        (method_dir / METHOD_FILE).write_text(json.dumps(info, indent=2))
        out[method] = method_dir
    return out


def train(method: str, store: Any, out: str | Path, config: BCConfig | None = None, **options: Any) -> Path:
    """Train every BC policy of `method` (mtact | bc-bc | bc-ret | ret-bc) under `out`; returns the
    method directory `out/<method>` that `make_policy(method, store, checkpoint=...)` loads.
    Options as `train_methods` (demo_ids, tracks, embedder, resume, device, progress)."""
    return train_methods([method], store, out, config, **options)[method]


def read_method_dir(path: str | Path, method: str) -> dict[str, Any]:
    """method.json of a trained method directory; ModelError if missing or for another method."""
    file = Path(path) / METHOD_FILE
    if not file.is_file():
        raise ModelError(f"{path} holds no trained BC policy ({METHOD_FILE} missing); run "
                         f"`mt3 train --method {method} --store STORE --out {path}` first")
    info = json.loads(file.read_text())
    if info.get("method") != method:
        raise ModelError(f"{path} was trained for method {info.get('method')!r}, not {method!r}")
    return info
