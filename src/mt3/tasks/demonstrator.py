"""Scripted demonstrator: turns a task's object-frame keyframes into an MT3 `Demo`.

Like a human demonstrator for MT3 (paper, Methods): the robot is first brought to the start
pose of the interaction (teleported by IK; not recorded); there the first RGB-D frame, the
target mask, K, T_world_cam and the sim state are captured; then the EE poses and gripper
states are recorded at 30 Hz while the robot servos through the keyframes (linear/slerp
interpolation at each keyframe's speed). A demo whose rollout fails the task's success
check raises DemoRejected.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable, Iterator

import numpy as np

from mt3.data.demo import Demo
from mt3.data.track import ObjectTrack
from mt3.errors import DemoRejected, InvalidPointCloud, PlanningFailed
from mt3.geometry import se3
from mt3.tasks.episode import Episode, make_episode, teleport_arm
from mt3.tasks.family import Keyframe
from mt3.tasks.suite import Task, TaskSuite

ROBOT_NAME = "sawyer+robotiq85"
MAX_ROT_SPEED = 1.0        # rad/s during interpolation
MIN_MASK_PIXELS = 50
GRIP_TIMEOUT = 2.0         # s at most for the fingers to settle after a gripper command


@dataclass
class ScriptedTrajectory:
    """World-frame keyframes of one rollout (after the wrist-flip normalisation)."""

    T_world_ee: np.ndarray    # (K, 4, 4)
    keyframes: list[Keyframe]


def world_keyframes(task: Task, T_world_obj: np.ndarray, T_tcp_held: np.ndarray | None = None
                    ) -> ScriptedTrajectory:
    """Keyframes mapped to the world.

    With a held object, the family's keyframes assume its nominal grasp; they are corrected for
    the grasp actually held (`T_tcp_held`, the object in the TCP frame), so the object follows its
    intended path: T_world_tcp = T_world_tcp_nominal @ T_tcp_obj_nominal @ T_obj_tcp_held.
    Without one, poses are turned by pi about the EE z axis when that keeps the wrist nearer its
    home yaw (a parallel gripper is symmetric, the object frame is not)."""
    sec = task.secondary.params if task.secondary is not None else None
    keys = task.skill.demonstrator(task.instance.params, sec)
    Ts = np.stack([T_world_obj @ k.T_obj_ee for k in keys])
    if T_tcp_held is not None:
        T_tcp_obj_nominal = se3.inverse(task.skill.secondary_grasp(sec))
        return ScriptedTrajectory(Ts @ T_tcp_obj_nominal @ se3.inverse(T_tcp_held), keys)
    # Ready posture: fingers close along world x (EE y = world x); keep EE y within 90 deg of it.
    if Ts[0][0, 1] < 0:
        Ts = Ts @ se3.make(np.diag([-1.0, -1.0, 1.0]), np.zeros(3))
    return ScriptedTrajectory(Ts, keys)


def _segment(T0: np.ndarray, T1: np.ndarray, speed: float, rate_hz: float) -> np.ndarray:
    """(n, 4, 4) interpolated poses from T0 (excluded) to T1 (included)."""
    dist = float(se3.translation_distance(T0, T1))
    ang = float(se3.rotation_distance(T0, T1))
    n = max(1, int(np.ceil(max(dist / speed, ang / MAX_ROT_SPEED) * rate_hz)))
    return se3.interpolate(T0, T1, np.arange(1, n + 1) / n)


def drive(episode: Episode, traj: ScriptedTrajectory) -> Iterator[None]:
    """Servo through the keyframes from the current pose, yielding after every control period.

    After each keyframe the gripper command is applied; the robot holds the pose while the
    fingers move (until they settle, at most GRIP_TIMEOUT) and then for the keyframe's `wait`.
    """
    robot, world = episode.robot, episode.world
    rate = robot.control_hz
    T_prev = traj.T_world_ee[0]
    for i, (T_key, key) in enumerate(zip(traj.T_world_ee, traj.keyframes)):
        if i > 0:
            for T in _segment(T_prev, T_key, key.speed, rate):
                robot.servo(T)
                yield
        if key.gripper != world.gripper_command:
            world.set_gripper(key.gripper)
            prev = world.gripper_state
            for k in range(int(GRIP_TIMEOUT * rate)):
                robot.servo(T_key)
                yield
                now = world.gripper_state
                if k >= 3 and abs(now - prev) < 2e-3:
                    break
                prev = now
        for _ in range(int(round(key.wait * rate))):
            robot.servo(T_key)
            yield
        T_prev = T_key


def execute(episode: Episode, traj: ScriptedTrajectory, observe: Callable[[int], None] | None = None
            ) -> tuple[np.ndarray, np.ndarray]:
    """`drive` through the keyframes; returns the recorded (T_world_ee (N,4,4), gripper (N,)), one sample
    before the motion and one after every control period. `observe(i)` runs after sample i is taken."""
    world = episode.world
    poses, grips = [world.T_world_ee], [world.gripper_command]
    if observe is not None:
        observe(0)
    for _ in drive(episode, traj):
        poses.append(world.T_world_ee)
        grips.append(world.gripper_command)
        if observe is not None:
            observe(len(poses) - 1)
    return np.stack(poses), np.asarray(grips, dtype=np.float64)


class TrackRecorder:
    """`observe` for `execute`: the target's cloud (simulator mask, `object_points_world`) every `every`-th
    sample; frames where it shows fewer than MIN_MASK_PIXELS are skipped (hidden by the arm)."""

    def __init__(self, episode: Episode, every: int, voxel_size: float = 0.005):
        self.episode, self.every, self.voxel_size = episode, every, voxel_size
        self.steps: list[int] = []
        self.clouds: list[np.ndarray] = []

    def __call__(self, i: int) -> None:
        from mt3.perception.rgbd import masked_points_world

        if i % self.every:
            return
        world = self.episode.world
        depth, geom_ids = world.depth_and_geom_ids()   # no colour: the cloud needs depth and the mask only
        mask = world.geom_label[geom_ids + 1] == world.labels.index(self.episode.task.target) + 1
        if int(mask.sum()) < MIN_MASK_PIXELS:
            return
        try:
            self.clouds.append(masked_points_world(depth, world.K, world.T_world_cam, mask, self.voxel_size))
        except InvalidPointCloud:
            return
        self.steps.append(i)

    def track(self) -> ObjectTrack | None:
        return ObjectTrack(self.steps, self.clouds) if self.steps else None


def go_to_start(episode: Episode, traj: ScriptedTrajectory) -> None:
    """Teleport the arm (and any held object) to the first keyframe, set its gripper, settle."""
    task, world, robot = episode.task, episode.world, episode.robot
    carry = task.secondary.category if task.secondary is not None else None
    try:
        teleport_arm(world, robot, traj.T_world_ee[0], carry=carry)
    except PlanningFailed as exc:
        raise DemoRejected(f"task {task.id}: start pose unreachable: {exc}") from exc
    if traj.keyframes[0].gripper != world.gripper_command:
        robot.gripper("close" if traj.keyframes[0].gripper > 0.5 else "open", timeout_s=GRIP_TIMEOUT)
    for _ in range(10):
        robot.servo(traj.T_world_ee[0])


def record_demo(task: Task, rng: np.random.Generator, depth_noise: bool = False) -> Demo:
    """One scripted demonstration of `task` in a fresh random scene (D415-like depth noise on the
    captured frame if `depth_noise`). Raises DemoRejected."""
    return record_tracked_demo(task, rng, depth_noise)[0]


def demo_scene(task: Task, rng: np.random.Generator, depth_noise: bool = False) -> tuple[int, Episode]:
    """(scene seed, the rendered Episode) that `record_tracked_demo` records in for this `rng`, before
    any motion (its first frame is the demo's stored one). The caller closes `episode.world`."""
    seed = int(rng.integers(2**31))
    return seed, make_episode(task, np.random.default_rng(seed), render=True, depth_noise=depth_noise, phrasing=0)


def record_tracked_demo(task: Task, rng: np.random.Generator, depth_noise: bool = False,
                        track_every: int = 0) -> tuple[Demo, ObjectTrack | None]:
    """`record_demo`, and with `track_every` > 0 the target's `ObjectTrack` through it (a capture every
    `track_every` control periods; None when the target was hidden in all of them, or not asked for).
    The same scene and motion as `record_demo` for the same `rng`."""
    t0 = time.perf_counter()
    seed, episode = demo_scene(task, rng, depth_noise)
    try:
        tracker = TrackRecorder(episode, track_every) if track_every > 0 else None
        demo = _record(task, episode, seed, t0, tracker)
        return demo, tracker.track() if tracker is not None else None
    finally:
        episode.world.close()  # release its GL context now, not whenever it is garbage-collected


def _record(task: Task, episode: Episode, seed: int, t0: float, observe: TrackRecorder | None = None) -> Demo:
    """The demo of one built episode (see `record_tracked_demo`)."""
    world = episode.world
    traj = world_keyframes(task, world.object_pose(task.target), episode.T_tcp_held)
    # The first frame is taken with the arm still at home, as at test time, so the arm does not
    # occlude the object it is about to touch; recording then starts at the start pose.
    obs = world.capture()
    T_world_obj = world.object_pose(task.target)  # ground truth at the first frame
    mask = obs.masks.get(task.target)
    if mask is None or int(mask.sum()) < MIN_MASK_PIXELS:
        raise DemoRejected(f"task {task.id}: target {task.target!r} barely visible "
                           f"({0 if mask is None else int(mask.sum())} px) from the head camera")
    go_to_start(episode, traj)
    sim_state = world.get_state()
    T_world_ee, gripper = execute(episode, traj, observe)
    if not episode.settle_and_check():
        raise DemoRejected(f"task {task.id}: scripted rollout failed its success check (scene seed {seed})")
    return Demo(
        description=episode.command, skill=task.skill.name, object_name=task.target,
        rgb=obs.rgb, depth=obs.depth, mask=mask, K=obs.K, T_world_cam=obs.T_world_cam,
        T_world_ee=T_world_ee, gripper=gripper, rate_hz=episode.robot.control_hz, sim_state=sim_state,
        metadata={"task": task.id, "instance": task.instance.id, "category": task.instance.category,
                  "split": task.split, "seed": seed, "source": "scripted", "robot": ROBOT_NAME,
                  "camera": "head_camera", "T_world_obj": T_world_obj.tolist(), "secondary_instance": task.secondary.id if task.secondary else None,
                  "T_tcp_held": None if episode.T_tcp_held is None else episode.T_tcp_held.tolist(),
                  "record_time_s": round(time.perf_counter() - t0, 3)},
    )


def record_suite(suite: TaskSuite, demos_per_task: int = 1, max_tries: int = 3):
    """Yield (task, Demo) for every task of a suite, `demos_per_task` each, scenes from
    `suite.scene_rng(task, k)`; a rejected scene is retried with the next scene (at most
    `max_tries` rejections per demo, then that demo is skipped and (task, DemoRejected) is yielded)."""
    for task in suite:
        scene = 0
        for _ in range(demos_per_task):
            last: DemoRejected | None = None
            for _ in range(max_tries):
                rng = suite.scene_rng(task, scene)
                scene += 1
                try:
                    yield task, record_demo(task, rng)
                    last = None
                    break
                except DemoRejected as exc:
                    last = exc
            if last is not None:
                yield task, last
