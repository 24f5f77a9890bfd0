"""One episode of a task: the world built from a sampled scene (distractors hiding at most 30% of
the target's pixels), the robot at home, the held object in the gripper at a grasp perturbed per
episode (the paper's "inconsistent grasp"), and the command drawn from the micro skill's
phrasings.

Every random choice comes from the generator handed to `make_episode`, so a (suite seed, task,
episode) triple always gives the same episode.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mt3.errors import SimError
from mt3.geometry import se3, so3
from mt3.sim.robot import SimRobot
from mt3.sim.world import build_world
from mt3.tasks.suite import Task

#: Held-object grasp perturbation: offset along the fingers (EE z, m) and turn about the axis the
#: fingers close along (EE y, rad), each uniform in +-.
GRASP_SHIFT = 0.01
GRASP_TURN = np.deg2rad(10.0)
GRASP_TRIES = 5
#: Control periods (1 s at 30 Hz) the robot holds still before the success check, so a check of
#: "at rest" means still after a second, and a falling object has fallen.
SETTLE_STEPS = 30
#: Distractors may hide at most this share of the target's pixels; a scene hiding more is redrawn.
MAX_HIDDEN = 0.3
SCENE_TRIES = 8


@dataclass
class Episode:
    """A built world + robot for one task, ready to run (robot at home, physics settled).

    command: the instruction of this episode; T_tcp_held: (4, 4) the held object's pose in the
    TCP frame after the grasp settled (None without a held object). info: the scene's object count
    (`n_objects`), the share of the target's pixels its distractors hide (`hidden_fraction`) and how many other
    instances of the target's category it holds (`same_category`: objects the command's noun names too)."""

    world: Any
    robot: Any
    task: Task
    command: str = ""
    T_tcp_held: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    def success(self) -> bool:
        """The task's predicate on the current state."""
        return self.task.success(self.world)

    def settle_and_check(self) -> bool:
        """Hold still for SETTLE_STEPS control periods, then check success."""
        self.robot.hold(SETTLE_STEPS)
        return self.success()


def perturbed_grasp(T_obj_tcp: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """(4, 4) T_obj_tcp moved by +-GRASP_SHIFT along the fingers and turned by +-GRASP_TURN about
    their closing axis (both in the TCP frame)."""
    shift = se3.make(np.eye(3), np.array([0.0, 0.0, rng.uniform(-GRASP_SHIFT, GRASP_SHIFT)]))
    turn = se3.make(so3.exp(np.array([0.0, rng.uniform(-GRASP_TURN, GRASP_TURN), 0.0])), np.zeros(3))
    return T_obj_tcp @ shift @ turn


def make_episode(task: Task, rng: np.random.Generator, render: bool = True, depth_noise: bool = False,
                 phrasing: int | None = None, planning_scene: str = "truth",
                 edit_scene: Callable[[list[Any]], list[Any]] | None = None) -> Episode:
    """Build the scene, reset the robot to home, set initial joints, grasp the secondary, settle.

    phrasing: index of the command among the skill's phrasings; None draws one from `rng`
    (demonstrations pass 0, the first phrasing). planning_scene: what the robot's `plan_to`
    collides with, "truth" or "observed" (`mt3.sim.robot.SimRobot`; observed needs render).
    edit_scene: changes the sampled scene objects (the target first) before the world is built, for
    fault injection (`mt3.eval.faults.edit_scene`)."""
    for _ in range(SCENE_TRIES):
        objects = task.make_scene(rng)
        if edit_scene is not None:
            objects = edit_scene(objects)
        world = build_world(objects, seed=int(rng.integers(2**31)), depth_noise=depth_noise, render=render)
        hidden = world.hidden_fraction(task.target) if render else 0.0
        if hidden <= MAX_HIDDEN:
            break
        world.close()
    else:
        raise SimError(f"task {task.id}: distractors hid > {MAX_HIDDEN:.0%} of the target in "
                       f"{SCENE_TRIES} scenes; lower SuiteConfig.distractors")
    robot = SimRobot(world, seed=int(rng.integers(2**31)), planning_scene=planning_scene)
    phrasings = task.skill.descriptions
    k = int(rng.integers(len(phrasings))) if phrasing is None else int(phrasing)
    grasp_rng = np.random.default_rng(int(rng.integers(2**31)))
    for suffix, q in task.skill.initial_joints(task.instance.params).items():
        world.data.joint(f"{task.target}/{suffix}").qpos[0] = q
    world.forward()
    T_tcp_held = None
    if task.secondary is not None:
        T_tcp_held = hold_secondary(world, robot, task, grasp_rng)
    robot.hold(10)
    if task.skill.family.monitor is not None:   # watches the episode from here on
        monitor = task.skill.family.monitor(task.context(world))
        monitor.task_id = task.id
        world.monitors.append(monitor)
    kin = sum(o.category == task.instance.category for o in objects[1:])   # the command cannot tell these apart
    return Episode(world, robot, task, phrasings[k], T_tcp_held,
                   {"n_objects": len(objects), "hidden_fraction": round(hidden, 3), "same_category": int(kin)})


def teleport_arm(world: Any, robot: Any, T_world_ee: np.ndarray, carry: str | None = None) -> None:
    """Move the arm to T_world_ee by IK without simulating the motion; a held object (`carry`)
    keeps its pose relative to the EE. Raises IKFailed if unreachable."""
    T_ee_obj = None
    if carry is not None:
        T_ee_obj = se3.inverse(world.T_world_ee) @ world.object_pose(carry)
    q = robot.solve_ik(T_world_ee)[0]
    world.set_arm_qpos(q)
    if T_ee_obj is not None:
        world.set_object_pose(carry, world.T_world_ee @ T_ee_obj)


def hold_secondary(world: Any, robot: SimRobot, task: Task, rng: np.random.Generator) -> np.ndarray:
    """The secondary object in the closed gripper at its nominal grasp, perturbed when the task
    says so; a perturbation the object slips out of (a pad off a short object's top) is drawn
    again, up to GRASP_TRIES times. Returns the settled in-hand pose T_tcp_obj (4, 4)."""
    nominal = task.skill.secondary_grasp(task.secondary.params)
    for attempt in range(GRASP_TRIES if task.perturb_grasp else 1):
        T_obj_tcp = perturbed_grasp(nominal, rng) if task.perturb_grasp else nominal
        try:
            return grasp_secondary(world, robot, task, T_obj_tcp)
        except SimError:
            if attempt == GRASP_TRIES - 1 or not task.perturb_grasp:
                raise
            world.set_gripper(0.0)
            robot.hold(15)
    raise AssertionError("unreachable")


def grasp_secondary(world: Any, robot: SimRobot, task: Task, T_obj_tcp: np.ndarray) -> np.ndarray:
    """Put the secondary object between the open fingers at the home pose (out of the head
    camera's view) so that the TCP sits at `T_obj_tcp` in its frame, close the gripper on it and
    return the settled in-hand pose T_tcp_obj (4, 4)."""
    label = task.secondary.category
    T_world_obj = world.T_world_ee @ se3.inverse(T_obj_tcp)
    world.set_gripper(1.0)
    prev = world.gripper_state
    for k in range(60):            # pin the object while the fingers close (until they settle)
        world.set_object_pose(label, T_world_obj)
        robot.hold(1)
        now = world.gripper_state
        if k >= 5 and abs(now - prev) < 1e-3:
            break
        prev = now
    robot.hold(10)
    if not world.grasped(label):
        raise SimError(f"task {task.id}: the {label} did not stay in the gripper at reset")
    return se3.inverse(world.T_world_ee) @ world.object_pose(label)
