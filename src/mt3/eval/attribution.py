"""Failure attribution against simulator ground truth: retrieval, pose estimation, planning or execution."""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mt3.eval.rollout import Rollout
from mt3.geometry import se3

STAGES = ("retrieval", "segmentation", "pose estimation", "planning", "execution")


@dataclass(frozen=True)
class Truth:
    """Ground truth of one scene: the target's micro skill, category, instance and pose (world)."""

    skill: str
    category: str
    instance: str
    T_world_obj: np.ndarray  # (4, 4)


@dataclass(frozen=True)
class AttributionThresholds:
    """An alignment pose further than this from the true transferred pose counts as a pose failure."""

    translation_m: float = 0.015
    rotation_deg: float = 8.0


@dataclass
class Attribution:
    stage: str | None  # None: the episode succeeded
    same_skill: bool | None = None
    same_category: bool | None = None
    same_instance: bool | None = None
    align_error_m: float | None = None
    align_error_deg: float | None = None

    def to_json(self) -> dict[str, Any]:
        return dict(self.__dict__)


def alignment_error(
    T_world_ee_align: np.ndarray, T_world_ee_demo0: np.ndarray, demo_truth: Truth, live_truth: Truth
) -> tuple[float, float]:
    """Distance (m, deg) from the policy's alignment pose to the one the true object motion implies.

    True transfer: T_delta = T_world_obj_live @ inv(T_world_obj_demo); target = T_delta @ T_world_ee_demo0.
    """
    T_delta_true = live_truth.T_world_obj @ se3.inverse(demo_truth.T_world_obj)
    T_target = T_delta_true @ T_world_ee_demo0
    return (
        float(se3.translation_distance(T_world_ee_align, T_target)),
        float(np.degrees(se3.rotation_distance(T_world_ee_align, T_target))),
    )


def attribute(
    rollout: Rollout,
    success: bool,
    live_truth: Truth,
    demo_truth: Truth | None = None,
    T_world_ee_demo0: np.ndarray | None = None,
    thresholds: AttributionThresholds = AttributionThresholds(),
) -> Attribution:
    """Class an episode's failure by the first stage that went wrong.

    Retrieval is wrong when the retrieved demo is of another micro skill or object category;
    pose estimation when the alignment pose is off by more than the thresholds; planning when
    motion planning raised; execution otherwise (everything upstream was right but the task failed).
    """
    out = Attribution(stage=None)
    plan = rollout.plan
    if demo_truth is not None:
        out.same_skill = demo_truth.skill == live_truth.skill
        out.same_category = demo_truth.category == live_truth.category
        out.same_instance = demo_truth.instance == live_truth.instance
        if plan is not None and plan.T_world_ee_align is not None and T_world_ee_demo0 is not None:
            out.align_error_m, out.align_error_deg = alignment_error(
                plan.T_world_ee_align, T_world_ee_demo0, demo_truth, live_truth
            )
    if success:
        return out
    if rollout.error_stage in ("retrieval", "segmentation"):
        out.stage = rollout.error_stage
    elif out.same_skill is False or out.same_category is False:
        out.stage = "retrieval"
    elif rollout.error_stage == "pose estimation" or (
        out.align_error_m is not None
        and (out.align_error_m > thresholds.translation_m or out.align_error_deg > thresholds.rotation_deg)
    ):
        out.stage = "pose estimation"
    elif rollout.error_stage == "planning":
        out.stage = "planning"
    else:
        out.stage = "execution"
    return out
