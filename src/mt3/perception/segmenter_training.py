"""Training loop of the learned segmenter (CPU; CUDA when available), on the shared `training.fit` loop.

Each sample is one rendered view and one query noun: with ``present_share`` a category in the view
(its mask: every instance of it), otherwise a category absent from it (an empty mask, so the model
learns to find nothing). Augmentation: horizontal flips, brightness/contrast jitter and RGB channel
permutations (so colour alone cannot name a category). Data come from the caller
(``mt3.sim.segmentation_data``), so perception never imports sim.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Protocol

import numpy as np
import torch
import torch.nn.functional as F

from mt3.perception.models.segmenter_net import SegmenterConfig, SegmenterNet, image_tensor, mask_loss
from mt3.perception.training import TrainConfig, TrainResult, fit, pick_device, seeded_model


class SegmentationViews(Protocol):
    """What training reads (``SegmentationDataset`` satisfies it): rgb (V,H,W,3) uint8, depth (V,H,W)
    metres, and per view the categories present and the mask of any category."""

    rgb: np.ndarray
    depth: np.ndarray

    def __len__(self) -> int: ...
    def categories_of(self, view: int) -> list[str]: ...
    def mask(self, view: int, category: str) -> np.ndarray: ...


@dataclass
class SegmenterTrainConfig:
    model: SegmenterConfig = field(default_factory=SegmenterConfig)
    train: TrainConfig = field(default_factory=lambda: TrainConfig(steps=2500, batch_size=12, lr=2e-3, eval_every=250))
    present_share: float = 0.85
    permute_channels: float = 0.3  # chance per sample of shuffling R, G and B


def segmentation_batch(data: SegmentationViews, nouns: dict[str, np.ndarray], batch: int, present_share: float,
                       rng: np.random.Generator, device: torch.device, permute_channels: float | None = 0.3,
                       views: np.ndarray | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(images (B,5,H,W), text (B,384), target (B,H/2,W/2) soft mask) for random (or given) views;
    ``nouns``: category -> embedding of every category that may be queried. ``permute_channels``:
    None for no augmentation, else flips, colour jitter and this chance of an RGB shuffle."""
    v = rng.integers(0, len(data), batch) if views is None else views
    names = sorted(nouns)
    cats, masks = [], []
    for i in v:
        present = sorted(set(data.categories_of(int(i))))
        absent = [n for n in names if n not in present]
        pool = present if present and (rng.uniform() < present_share or not absent) else absent
        c = pool[int(rng.integers(len(pool)))]
        cats.append(c)
        masks.append(data.mask(int(i), c))
    rgb = torch.as_tensor(data.rgb[v])
    depth = torch.as_tensor(data.depth[v].astype(np.float32))
    target = torch.as_tensor(np.stack(masks)).float()
    if permute_channels is not None:
        flip = torch.as_tensor(rng.uniform(size=len(v)) < 0.5)
        rgb[flip], depth[flip], target[flip] = rgb[flip].flip(2), depth[flip].flip(2), target[flip].flip(2)
        perm = [rng.permutation(3) if rng.uniform() < permute_channels else np.arange(3) for _ in v]
        rgb = torch.stack([rgb[k][..., torch.as_tensor(p)] for k, p in enumerate(perm)])
        gain = torch.as_tensor(rng.uniform(0.7, 1.3, (len(v), 1, 1, 1)), dtype=torch.float32)
        bias = torch.as_tensor(rng.uniform(-25, 25, (len(v), 1, 1, 1)), dtype=torch.float32)
        rgb = (rgb.float() * gain + bias).clamp(0, 255).to(torch.uint8)
    images = image_tensor(rgb, depth)
    target = F.avg_pool2d(target[:, None], 2)[:, 0]
    text = torch.as_tensor(np.stack([nouns[c] for c in cats]), dtype=torch.float32)
    return images.to(device), text.to(device), target.to(device)


@torch.no_grad()
def evaluate_segmenter(model: SegmenterNet, data: SegmentationViews, nouns: dict[str, np.ndarray],
                       max_views: int = 240, seed: int = 1) -> dict[str, float]:
    """Loss, mean IoU of present queries (threshold 0.5) and the false-positive rate of absent ones
    (any predicted pixel) over the first ``max_views`` views, at stride 2."""
    model.eval()
    device = next(model.parameters()).device
    rng = np.random.default_rng(seed)
    views = np.arange(min(len(data), max_views))
    loss, ious, false_pos = 0.0, [], []
    for chunk in np.array_split(views, max(1, math.ceil(len(views) / 24))):
        images, text, target = segmentation_batch(data, nouns, len(chunk), 0.8, rng, device, None, chunk)
        logits = model(images, text)
        loss += mask_loss(logits, target).item() * len(chunk)
        pred, gt = logits > 0, target > 0.5
        for p, g in zip(pred, gt):
            if g.any():
                ious.append(((p & g).sum() / (p | g).sum()).item())
            else:
                false_pos.append(float(p.sum().item() >= 10))
    return {"loss": loss / len(views), "iou": float(np.mean(ious)) if ious else 0.0,
            "absent_false_positive": float(np.mean(false_pos)) if false_pos else 0.0}


def train_segmenter(config: SegmenterTrainConfig, out: str | Path, train_data: SegmentationViews,
                    nouns: dict[str, np.ndarray], val_data: dict[str, SegmentationViews] | None = None,
                    resume: bool = True, progress: bool = True, metadata: dict[str, Any] | None = None) -> TrainResult:
    """Train a SegmenterNet on ``train_data``; validate on each of ``val_data`` (name -> views)."""
    tc = config.train
    device = pick_device(tc.device)
    model = seeded_model(SegmenterNet, config.model, tc, device)

    def step(rng: np.random.Generator) -> dict[str, torch.Tensor]:
        images, text, target = segmentation_batch(train_data, nouns, tc.batch_size, config.present_share, rng, device,
                                                  config.permute_channels)
        return {"loss": mask_loss(model(images, text), target)}

    def evaluate() -> dict[str, float]:
        return {f"{name}/{k}": v for name, d in (val_data or {}).items()
                for k, v in evaluate_segmenter(model, d, nouns).items()}

    return fit(model, config, step, evaluate, Path(out), resume, progress, metadata)
