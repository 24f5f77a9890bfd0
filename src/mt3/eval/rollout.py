"""One closed- or open-loop episode of any `Policy` on any `Robot`, with timings and the failure stage."""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

from mt3.errors import (
    PlanningFailed,
    RegistrationFailed,
    RetrievalFailed,
    SafetyViolation,
    SegmentationFailed,
    StoreError,
    UnknownSkillError,
)
from mt3.policies.base import Plan, Policy
from mt3.robot.protocol import GRIPPER_CLOSED, GRIPPER_OPEN, Robot
from mt3.robot.safety import SafetyMonitor

# Which pipeline stage an exception means failed. Order matters: subclasses first.
FAILURE_STAGES: tuple[tuple[type[Exception], str], ...] = (
    (UnknownSkillError, "retrieval"),
    (RetrievalFailed, "retrieval"),
    (StoreError, "retrieval"),   # the retrieved demo could not be read
    (SegmentationFailed, "segmentation"),
    (RegistrationFailed, "pose estimation"),
    (PlanningFailed, "planning"),
    (SafetyViolation, "safety"),
)


@dataclass
class Rollout:
    """What happened in one episode (success is judged by the caller, e.g. the simulator)."""

    plan: Plan | None
    completed: bool  # the policy signalled done (or ran all its actions) without an error
    error_stage: str | None = None  # pipeline stage of a raised error (see FAILURE_STAGES)
    error: str = ""
    n_steps: int = 0
    timings: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        return {
            "plan": self.plan.to_json() if self.plan is not None else None,
            "completed": self.completed,
            "error_stage": self.error_stage,
            "error": self.error,
            "n_steps": self.n_steps,
            "timings": self.timings,
        }


def _stage_of(exc: Exception) -> str | None:
    for cls, stage in FAILURE_STAGES:
        if isinstance(exc, cls):
            return stage
    return None


def run_policy(policy: Policy, robot: Robot, command: str, *, max_steps: int = 900) -> Rollout:
    """Run `policy` on `robot` for one command until it signals done or `max_steps` control steps.

    The first observation is always captured. Afterwards an open-loop policy
    (`policy.closed_loop == False`) gets the first images with the current EE pose, so the
    camera is not rendered every step; a closed-loop policy gets a fresh capture each step where its last
    action asks for one (`Action.observe`: BC asks before each of its decisions, not while it interpolates).
    On a `SafetyMonitor` the plan's committed open-loop motion is vetted after `reset`, before any
    motion, and every command is checked as it goes (a SafetyViolation ends the episode, "safety").
    Pipeline errors (see FAILURE_STAGES) end the episode and are recorded with their stage;
    anything else is a bug and propagates.
    """
    timings: dict[str, float] = {"decision_s": 0.0, "planning_s": 0.0, "motion_s": 0.0, "capture_s": 0.0}
    closed_loop = getattr(policy, "closed_loop", True)
    t = time.perf_counter()
    observation = robot.capture()
    timings["capture_s"] += time.perf_counter() - t
    plan: Plan | None = None
    gripper_state = observation.gripper
    steps = 0
    try:
        t = time.perf_counter()
        plan = policy.reset(observation, command)
        timings["decision_s"] += time.perf_counter() - t
        if isinstance(robot, SafetyMonitor):
            t = time.perf_counter()
            robot.check_plan(plan)
            timings["safety_s"] = time.perf_counter() - t
        while steps < max_steps:
            t = time.perf_counter()
            action = policy.act(observation)
            timings["decision_s"] += time.perf_counter() - t
            t = time.perf_counter()
            if action.mode == "plan":
                report = robot.plan_to(action.T_world_ee)
                timings["planning_s"] += report.planning_time_s
                timings["motion_s"] += report.execution_time_s
            else:
                robot.servo(action.T_world_ee)
                timings["motion_s"] += time.perf_counter() - t
            wanted = GRIPPER_CLOSED if action.gripper >= 0.5 else GRIPPER_OPEN
            if wanted != gripper_state:
                robot.gripper("close" if wanted == GRIPPER_CLOSED else "open")
                gripper_state = wanted
            steps += 1
            if action.done:
                break
            t = time.perf_counter()
            if closed_loop and action.observe:
                observation = robot.capture()
            else:
                observation.T_world_ee = robot.ee_pose()
                observation.gripper = gripper_state
            timings["capture_s"] += time.perf_counter() - t
        else:
            return Rollout(plan, False, "execution", f"no terminal action within {max_steps} steps", steps, timings)
    except Exception as exc:  # noqa: BLE001 - classified below, re-raised if unknown
        stage = _stage_of(exc)
        if stage is None:
            raise
        plan = plan or getattr(policy, "current_plan", None)  # what was decided before the refusal
        return Rollout(plan, False, stage, f"{type(exc).__name__}: {exc}", steps, timings)
    return Rollout(plan, True, None, "", steps, timings)
