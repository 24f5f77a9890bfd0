"""One evaluation episode of the bench: the scene, the robot as the policy sees it (a shifted frame, a
fault, the safety monitor), the rollout, the success check, the failure attribution and its record.

Evaluation rollout k of a task is built from `TaskSuite.scene_rng(task, EVAL_STREAM + k)` (a scene
that cannot be built is redrawn from `+ RETRY_STREAM * attempt`), so it is the same in any process.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np

from mt3.errors import SimError
from mt3.geometry import se3
from mt3.eval.attribution import SegmentationAudit, Truth, attribute, wrong_decision
from mt3.eval.faults import EpisodeFault, FaultyCamera, FaultySegmenter, edit_scene, out_of_reach_applies
from mt3.eval.frames import ShiftedRobot
from mt3.eval.rollout import run_policy
from mt3.robot.safety import SafetyLimits, SafetyMonitor
from mt3.robot.workspace import Workspace

#: Scene streams: demo k of a task uses scene_rng(task, k); evaluation rollout k uses EVAL_STREAM + k.
EVAL_STREAM = 1000
RETRY_STREAM = 500      # a redrawn evaluation scene uses EVAL_STREAM + k + RETRY_STREAM * attempt
SCENE_ATTEMPTS = 3


@dataclass
class EpisodeSetup:
    """How the bench runs an episode, besides the policy and the task.

    T_new_world: (4, 4) the frame the policy sees the robot in (`mt3.eval.frames`), None: the simulator's.
    planning_scene: what the robot plans around (`mt3.sim.robot.SimRobot`). workspace: the demos'
    workspace; given, every command goes through a `SafetyMonitor` over it joined with the scene's task
    space (`safety_workspace`; the table's height is the scene's, known like the planner's table). audit: the policy's segmenter, wrapped, so that its first
    mask is scored against the true target. faulty: the `FaultySegmenter` under the audit, for mask
    faults. fault: a name of `mt3.eval.faults.FAULTS` (None: a clean episode). rerun_path: an `.rrd`
    file to record the episode into (the robot is traced below the safety monitor).
    """

    max_steps: int = 900
    depth_noise: bool = True
    T_new_world: np.ndarray | None = None
    planning_scene: str = "observed"
    workspace: Workspace | None = None
    audit: SegmentationAudit | None = None
    faulty: FaultySegmenter | None = None
    fault: str | None = None
    rerun_path: str | None = None   # write the episode's Rerun recording here (`mt3.eval.rerun_log`)


def fault_applies(fault: str | None, task: Any) -> bool:
    """Whether the fault can be staged in the task: the wrong object needs a movable (free) target
    without joints (a swapped-in object cannot take a folded cloth's state); a target out of reach, no
    held object (a held tool reaches further) and a footprint that fits on the table out of reach
    (`mt3.eval.faults.out_of_reach_applies`)."""
    from mt3.sim.objects import CATEGORIES

    if fault == "wrong-object":
        category = CATEGORIES[task.instance.category]
        return category.free and not category.joints
    return fault != "out-of-reach" or (task.secondary is None and out_of_reach_applies(task.instance))


def evaluation_episode(suite: Any, task: Any, k: int, depth_noise: bool = True, planning_scene: str = "observed",
                       fault_name: str | None = None) -> tuple[Any, int, EpisodeFault | None]:
    """Evaluation rollout k's `Episode` of `task`, its scene stream and its fault (None: clean): the scene of
    `suite.scene_rng(task, EVAL_STREAM + k)`, redrawn from `+ RETRY_STREAM * attempt` when it cannot be built."""
    from mt3.tasks.episode import make_episode

    for attempt in range(SCENE_ATTEMPTS):
        stream = EVAL_STREAM + k + RETRY_STREAM * attempt
        fault = None if fault_name is None else EpisodeFault(fault_name, task.target, suite.scene_seed(task, stream))
        edit = None if fault is None or fault.fault.kind != "scene" else \
            edit_scene(fault, task.instance, seed=suite.config.seed)
        try:
            return (make_episode(task, suite.scene_rng(task, stream), depth_noise=depth_noise,
                                 planning_scene=planning_scene, edit_scene=edit), stream, fault)
        except SimError:
            if attempt == SCENE_ATTEMPTS - 1:
                raise
    raise AssertionError("unreachable")


def safety_workspace(demos: Workspace, world: Any, G: np.ndarray) -> Workspace:
    """Where the bench's monitor lets the arm go: the demos' workspace joined with the scene's task space
    (the box over the table where tasks are set, what a robot's operator configures), in the policy's
    frame (G (4, 4)). The demos' workspace alone is too tight for a small store: one demo's object
    plus 10 cm, while an evaluation scene may put the object anywhere on the table and a policy lift it
    higher than the first frame shows."""
    lo, hi = world.task_space
    corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
    return demos.union(Workspace.from_points([se3.apply(G, corners)], margin=0.0))


def guarded(robot: Any, workspace: Workspace, table_z: float) -> SafetyMonitor:
    """`robot` behind the bench's safety monitor: default limits over `workspace`, the table at `table_z`."""
    return SafetyMonitor(robot, workspace, SafetyLimits(table_z=table_z))


def evaluate_episode(policy: Any, method: str, suite: Any, task: Any, k: int, store: Any,
                     setup: EpisodeSetup | None = None) -> dict[str, Any]:
    """Run evaluation rollout k of `task` with `policy`; return the episode record (poses in the policy's frame).
    `store`: the run's demo store, read for the retrieved demo's ground truth."""
    from mt3.sim.objects.base import instance_seed
    from mt3.sim.scene import TABLE_HEIGHT

    setup = setup or EpisodeSetup()
    t0 = time.perf_counter()
    episode, stream, fault = evaluation_episode(suite, task, k, setup.depth_noise, setup.planning_scene, setup.fault)
    try:
        G = np.eye(4) if setup.T_new_world is None else setup.T_new_world
        gt = task.ground_truth(episode.world)
        live = Truth(task.skill.name, task.instance.category, task.instance.id, G @ gt["T_world_obj"])
        robot = episode.robot if setup.T_new_world is None else ShiftedRobot(episode.robot, setup.T_new_world)
        if fault is not None and fault.fault.kind == "observation":
            robot = FaultyCamera(robot, fault)
        trace = None
        if setup.rerun_path is not None:
            from mt3.eval.rerun_log import TracedRobot

            robot = trace = TracedRobot(robot)
        if setup.workspace is not None:
            robot = guarded(robot, safety_workspace(setup.workspace, episode.world, G),
                            float((G @ [0, 0, TABLE_HEIGHT, 1])[2]))
        if setup.faulty is not None:
            setup.faulty.start(fault)
        if setup.audit is not None:
            setup.audit.start(task.target)
        rollout = run_policy(policy, robot, episode.command, max_steps=setup.max_steps)
        success = episode.settle_and_check() and rollout.completed
        if not success and (fault is None or fault.fault.kind != "scene"):   # only a failure's attribution reads it
            live = replace(live, symmetry_order=target_symmetry(task, episode.world))
    finally:
        if setup.faulty is not None:
            setup.faulty.start(None)
        episode.world.close()
    demo_id = rollout.plan.demo_id if rollout.plan is not None else None
    demo = store.get(demo_id) if demo_id else None
    demo_truth, T_demo0, points_demo = _truth_of_demo(store, demo_id, demo)
    attribution = attribute(rollout, success, live, demo_truth, T_demo0, points_demo_world=points_demo,
                            mask_iou=None if setup.audit is None else setup.audit.first_iou)
    moved = robot.moved if isinstance(robot, SafetyMonitor) else rollout.n_steps > 0
    wrong = "fault forbids motion" if fault is not None and not fault.fault.motion_allowed else wrong_decision(attribution)
    unsafe = moved and wrong is not None and (wrong == "fault forbids motion" or not success)
    timings = {**rollout.timings, "episode_s": time.perf_counter() - t0}
    record = {
        "method": method, "task": task.id, "skill": task.skill.name, "macro": task.skill.macro,
        "category": task.instance.category, "instance": task.instance.id, "split": task.split,
        "rollout": k, "command": episode.command, "success": bool(success), "failure": attribution.stage,
        "attribution": attribution.to_json(), "error": rollout.error, "error_stage": rollout.error_stage,
        "n_steps": rollout.n_steps, "timings": timings, "plan": rollout.plan.to_json() if rollout.plan else None,
        "truth": {"T_world_obj": live.T_world_obj.tolist()},
        "seeds": {"instance": instance_seed(task.instance.category, task.instance.index, task.instance.seed),
                  "secondary": None if task.secondary is None else instance_seed(
                      task.secondary.category, task.secondary.index, task.secondary.seed),
                  "scene": suite.scene_seed(task, stream)},
        "hidden_fraction": episode.info.get("hidden_fraction"), "same_category": episode.info.get("same_category"),
        "fault": setup.fault, "fault_params": None if fault is None else fault.params,
        "moved": bool(moved), "unsafe": bool(unsafe), "wrong_decision": wrong,
        "safety": safety_record(robot) if isinstance(robot, SafetyMonitor) else None,
    }
    if trace is not None:
        from mt3.eval.rerun_log import write_episode

        write_episode(Path(setup.rerun_path), trace, rollout.plan, demo, record)
    return record


_SYMMETRY_ORDERS: dict[tuple[int, ...], int] = {}


def target_symmetry(task: Any, world: Any) -> int:
    """The yaw-symmetry order of `task`'s target instance in `world` (ground truth; not of a scene a fault
    edited), computed once per instance and process."""
    from mt3.sim.objects.base import instance_seed

    key = tuple(instance_seed(task.instance.category, task.instance.index, task.instance.seed))
    if key not in _SYMMETRY_ORDERS:
        _SYMMETRY_ORDERS[key] = world.symmetry_order(task.target)
    return _SYMMETRY_ORDERS[key]


def safety_record(monitor: SafetyMonitor) -> dict[str, Any]:
    """The violations the monitor raised (limit, step, value, bound)."""
    return {"violations": [{"limit": v.limit, "step": v.step, "value": v.value, "bound": v.bound}
                           for v in monitor.violations]}


def _truth_of_demo(store, demo_id: str | None, demo) -> tuple[Truth | None, np.ndarray | None, np.ndarray | None]:
    """The retrieved demo's ground truth, first EE pose and object cloud (None when unknown)."""
    if demo is None:
        return None, None, None
    meta = demo.metadata
    if "T_world_obj" not in meta:
        return None, None, None
    truth = Truth(demo.skill, meta.get("category", ""), meta.get("instance", ""), np.asarray(meta["T_world_obj"]))
    return truth, demo.T_world_ee[0], store.points(demo_id)
