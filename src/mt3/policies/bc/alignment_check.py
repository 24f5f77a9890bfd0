"""Offline closed-loop check of a trained alignment BC policy: does it reach its own goals?

No simulator and no controller error: each rollout starts where training trajectories start
(`alignment_data.sample_start_poses` in the policy's start cuboid), the object stays where the demo's
first frame saw it, and the EE moves exactly to the first pose of every predicted chunk until the
terminal output ends it (`policy.chunk_ends`, as `BCPhase` ends a phase) or `max_queries` pass.
Whatever error is left is the policy's own, compounded closed loop. The validation loss cannot show
this: it scores one step from a ground-truth history, while a rollout feeds the policy its own past.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np
import torch

from mt3.errors import ConfigError
from mt3.geometry import se3, so3
from mt3.policies.bc import alignment_data
from mt3.policies.bc.dataset import DemoSource
from mt3.policies.bc.model import BCModel
from mt3.policies.bc.policy import RolloutConfig, chunk_ends, predict_chunk
from mt3.policies.bc.processor import subsample_indices

REACHED_M = 0.01          # a rollout "reaches" its goal within 1 cm ...
REACHED_DEG = 10.0        # ... and 10 degrees, with the terminal output fired


@dataclass
class AlignmentRollout:
    """One rollout: start and final distance to the goal (m), final rotation error (deg), whether the
    terminal output fired, the queries made, and |cos| of the final rotation error's axis with the EE's
    approach axis (z): near 1, the error is a turn about the approach axis."""

    start_m: float
    final_m: float
    final_deg: float
    terminated: bool
    queries: int
    approach_axis_cos: float

    @property
    def reached(self) -> bool:
        return self.terminated and self.final_m <= REACHED_M and self.final_deg <= REACHED_DEG


def rollout(model: BCModel, T_world_start: np.ndarray, T_world_goal: np.ndarray, points_world: np.ndarray,
            text: torch.Tensor, rng: np.random.Generator, max_queries: int = 150) -> AlignmentRollout:
    """Roll `model` out from T_world_start (4,4) towards T_world_goal (4,4), the object cloud (P,3) world
    fixed and the task embedding `text` (1,D)."""
    T, past, terminated = np.asarray(T_world_start, dtype=np.float64), [], False
    for queries in range(1, max_queries + 1):
        targets, _, term = predict_chunk(model, T, past, points_world, text, rng)
        ended, last = chunk_ends(term, RolloutConfig.terminal_threshold)
        if not ended:
            past.append(T)
            T = targets[0]
        if ended or last:
            terminated = True
            break
    err = so3.log(T_world_goal[:3, :3].T @ T[:3, :3])
    angle = float(np.linalg.norm(err))
    return AlignmentRollout(float(se3.translation_distance(T_world_start, T_world_goal)),
                            float(se3.translation_distance(T, T_world_goal)), float(np.rad2deg(angle)), terminated,
                            queries, float(abs(err[2]) / angle) if angle > 1e-9 else 0.0)


def _goal(src: DemoSource) -> np.ndarray:
    """A demo's alignment goal (4,4): its first subsampled EE pose, as the synthetic trajectories end."""
    return np.asarray(src.T_world_ee, dtype=np.float64)[subsample_indices(src.T_world_ee, src.gripper)[0]]


def _embeddings(sources: Sequence[DemoSource], embedder: Any) -> dict[str, torch.Tensor]:
    """{description: (1, D) task embedding} of the sources' descriptions, each embedded once."""
    texts = sorted({s.description for s in sources})
    emb = np.asarray(embedder.embed(texts), dtype=np.float32).reshape(len(texts), -1)
    return {text: torch.as_tensor(row[None]) for text, row in zip(texts, emb)}


def check_alignment(model: BCModel, sources: Sequence[DemoSource], embedder: Any, n: int = 20, seed: int = 0,
                    max_queries: int = 150) -> list[AlignmentRollout]:
    """n rollouts of an alignment policy, cycling over `sources` (each rollout's goal is its demo's first
    subsampled EE pose, its cloud the demo's first frame), starts drawn from the policy's start cuboid."""
    cfg = model.config
    if cfg.phase != "alignment":
        raise ConfigError(f"check_alignment takes an alignment policy, got a {cfg.phase!r} one")
    if not sources or n < 1:
        raise ConfigError("check_alignment needs at least one demo and n >= 1")
    starts_rng, rng = (np.random.default_rng([seed, stream]) for stream in (0, 1))   # same starts for any model
    emb = _embeddings(sources, embedder)
    out = []
    for j in range(n):
        src = sources[j % len(sources)]
        goal = _goal(src)
        start = alignment_data.sample_start_poses(goal, 1, cfg.start_lo, cfg.start_hi,
                                                  np.deg2rad(cfg.start_yaw_range_deg), np.deg2rad(cfg.start_tilt_deg),
                                                  starts_rng)[0]
        out.append(rollout(model, start, goal, src.points_world, emb[src.description], rng, max_queries))
    return out


def summarise(rollouts: Sequence[AlignmentRollout]) -> dict[str, float]:
    """Shares and medians over rollouts: reached, terminated, final distance (mm) and rotation (deg)."""
    final_m = np.array([r.final_m for r in rollouts])
    return {"n": len(rollouts), "reached": float(np.mean([r.reached for r in rollouts])),
            "terminated": float(np.mean([r.terminated for r in rollouts])),
            "final_mm_median": float(np.median(final_m) * 1000),
            "final_deg_median": float(np.median([r.final_deg for r in rollouts])),
            "approach_axis_cos_median": float(np.median([r.approach_axis_cos for r in rollouts])),
            "start_mm_median": float(np.median([r.start_m for r in rollouts]) * 1000)}


def turns_towards_goal(model: BCModel, sources: Sequence[DemoSource], embedder: Any,
                       heights_m: Sequence[float] = (0.05, 0.2), yaws_deg: Sequence[float] = (-60, -30, 30, 60),
                       seed: int = 0) -> dict[float, float]:
    """Does the policy see which way to turn? From poses straight above each demo's goal (by each of
    `heights_m`), turned about the world z axis by each of `yaws_deg`, with no history, the share of first
    steps that turn back towards the goal's yaw, per height (0.5 is chance: the yaw goes unseen)."""
    rng = np.random.default_rng(seed)
    emb = _embeddings(sources, embedder)
    out = {}
    for height in heights_m:
        right = []
        for src in sources:
            goal = _goal(src)
            for yaw in yaws_deg:
                T = se3.make(so3.rot_z(np.deg2rad(yaw)) @ goal[:3, :3], goal[:3, 3] + [0.0, 0.0, height])
                targets, _, _ = predict_chunk(model, T, [], src.points_world, emb[src.description], rng)
                turn_z = so3.log(targets[0][:3, :3] @ T[:3, :3].T)[2]   # world-frame turn of the first step
                right.append(np.sign(turn_z) == -np.sign(yaw))
        out[float(height)] = float(np.mean(right))
    return out
