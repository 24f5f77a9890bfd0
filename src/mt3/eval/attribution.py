"""Failure attribution against simulator ground truth: retrieval, segmentation, pose estimation,
planning or execution. `SegmentationAudit` wraps a method's segmenter to score its first mask of an
episode against the simulator's mask of the target."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mt3.eval.rollout import Rollout
from mt3.geometry import se3, so3, symmetry
from mt3.perception.segmentation import segment_with

STAGES = ("retrieval", "segmentation", "pose estimation", "planning", "safety", "execution")


@dataclass(frozen=True)
class Truth:
    """Ground truth of one scene: the target's micro skill, category, instance, pose (world) and
    yaw-symmetry order about its z axis (0 = any yaw, 1 = none: `mt3.sim.world.SimWorld.symmetry_order`)."""

    skill: str
    category: str
    instance: str
    T_world_obj: np.ndarray  # (4, 4)
    symmetry_order: int = 1


@dataclass(frozen=True)
class AttributionThresholds:
    """When the estimate counts as a pose failure.

    translation_m: the alignment pose is this far from the true transferred pose. surface_m: the demo
    cloud moved by the estimated T_delta lies this far (mean nearest-neighbour distance, ADD-S) from
    where the true motion puts it; symmetric objects (a bowl turned by any yaw) are not penalised.
    rotation_deg: used instead of surface_m when no demo cloud is given.
    """

    translation_m: float = 0.015
    surface_m: float = 0.01
    rotation_deg: float = 8.0
    mask_iou: float = 0.5  # a first mask overlapping the true target less than this is a segmentation failure


@dataclass
class Attribution:
    stage: str | None  # None: the episode succeeded
    same_skill: bool | None = None
    same_category: bool | None = None
    same_instance: bool | None = None
    align_error_m: float | None = None
    align_error_deg: float | None = None
    surface_error_m: float | None = None
    mask_iou: float | None = None

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def alignment_error(
    T_world_ee_align: np.ndarray, T_world_ee_demo0: np.ndarray, demo_truth: Truth, live_truth: Truth
) -> tuple[float, float]:
    """Distance (m, deg) from the policy's alignment pose to the nearest one a true object motion implies.

    True transfer: T_delta = T_world_obj_live @ Rz(s) @ inv(T_world_obj_demo), target = T_delta @
    T_world_ee_demo0, for every turn s under which the live object looks the same (its
    `symmetry_order`; s = 0 only for an asymmetric one): a can approached from another side than the
    demo's is not a pose error. The nearest target is the one with the least translation + 0.1 m per
    radian of rotation (a gripper above a square hole's centre is as near to each of its four turns
    in position; the rotation tells them apart).
    """
    turns = symmetry.equivalent_turns(live_truth.symmetry_order)
    S = se3.make(so3.rot_z(turns), np.zeros((len(turns), 3)))
    T_targets = live_truth.T_world_obj @ S @ se3.inverse(demo_truth.T_world_obj) @ T_world_ee_demo0
    translation = se3.translation_distance(T_world_ee_align, T_targets)
    rotation = se3.rotation_distance(T_world_ee_align[None], T_targets)
    nearest = int(np.argmin(translation + 0.1 * rotation))
    return float(translation[nearest]), float(np.degrees(rotation[nearest]))


def surface_error(T_delta: np.ndarray, T_delta_true: np.ndarray, points_demo_world: np.ndarray) -> float:
    """ADD-S (m): mean distance from each demo point moved by T_delta to the nearest point moved by T_delta_true."""
    from scipy.spatial import cKDTree

    truth = se3.apply(T_delta_true, points_demo_world.astype(np.float64))
    distances, _ = cKDTree(truth).query(se3.apply(T_delta, points_demo_world.astype(np.float64)))
    return float(distances.mean())


def attribute(
    rollout: Rollout,
    success: bool,
    live_truth: Truth,
    demo_truth: Truth | None = None,
    T_world_ee_demo0: np.ndarray | None = None,
    thresholds: AttributionThresholds = AttributionThresholds(),
    points_demo_world: np.ndarray | None = None,
    mask_iou: float | None = None,
) -> Attribution:
    """Class an episode's failure by the first stage that went wrong.

    Retrieval is wrong when the retrieved demo is of another micro skill or object category;
    pose estimation when the estimator refused, or the alignment pose / the moved demo cloud is off by
    more than the thresholds; planning when motion planning raised; safety when the safety monitor
    refused a motion of a decision that was otherwise right; execution otherwise (everything
    upstream was right but the task failed). Segmentation is wrong when it raised, or when its first
    mask (`mask_iou` with the true target, from `SegmentationAudit`) overlaps the target too little
    (another object, or half of it).
    """
    out = Attribution(stage=None, mask_iou=mask_iou)
    plan = rollout.plan
    if demo_truth is not None:
        out.same_skill = demo_truth.skill == live_truth.skill
        out.same_category = demo_truth.category == live_truth.category
        out.same_instance = demo_truth.instance == live_truth.instance
        if plan is not None and plan.T_world_ee_align is not None and T_world_ee_demo0 is not None:
            out.align_error_m, out.align_error_deg = alignment_error(
                plan.T_world_ee_align, T_world_ee_demo0, demo_truth, live_truth
            )
        if plan is not None and plan.T_delta is not None and points_demo_world is not None:
            T_delta_true = live_truth.T_world_obj @ se3.inverse(demo_truth.T_world_obj)
            out.surface_error_m = surface_error(plan.T_delta, T_delta_true, points_demo_world)
    if success:
        return out
    wrong = wrong_decision(out, thresholds)
    if rollout.error_stage in ("retrieval", "segmentation"):
        out.stage = rollout.error_stage
    elif wrong in ("segmentation", "retrieval"):
        out.stage = wrong
    elif rollout.error_stage == "pose estimation" or wrong == "pose estimation":
        out.stage = "pose estimation"
    elif rollout.error_stage in ("planning", "safety"):
        out.stage = rollout.error_stage
    else:
        out.stage = "execution"
    return out


def wrong_decision(a: Attribution, thresholds: AttributionThresholds = AttributionThresholds()) -> str | None:
    """The first stage whose decision the ground truth says is wrong (segmentation, retrieval, pose
    estimation), whether or not the episode then failed; None when every decision was right or unknown."""
    if a.mask_iou is not None and a.mask_iou < thresholds.mask_iou:
        return "segmentation"
    if a.same_skill is False or a.same_category is False:
        return "retrieval"
    return "pose estimation" if _pose_off(a, thresholds) else None


def _pose_off(a: Attribution, t: AttributionThresholds) -> bool:
    if a.align_error_m is None:
        return False
    if a.align_error_m > t.translation_m:
        return True
    if a.surface_error_m is not None:
        return a.surface_error_m > t.surface_m
    return a.align_error_deg > t.rotation_deg


class SegmentationAudit:
    """A Segmenter that forwards to `inner` and keeps, per episode (`start(target)`), the IoU of its
    first mask with the simulator's mask of `target` (observation.masks; the method never sees it)."""

    def __init__(self, inner: Any):
        self.inner = inner
        self.name = getattr(inner, "name", type(inner).__name__)
        self.target: str | None = None
        self.first_iou: float | None = None

    def start(self, target: str) -> None:
        self.target, self.first_iou = target, None

    def segment(self, observation: Any, object_name: str, prefer: Any = None) -> np.ndarray:
        mask = segment_with(self.inner, observation, object_name, prefer)
        truth = (observation.masks or {}).get(self.target) if self.target is not None else None
        if self.first_iou is None and truth is not None:
            union = int(np.logical_or(mask, truth).sum())
            self.first_iou = float(np.logical_and(mask, truth).sum() / union) if union else 0.0
        return mask
