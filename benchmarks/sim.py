"""Simulator timings: scene build, reset (set_state), physics step, capture (rgb/depth/seg),
servo, plan_to, rollouts per minute of a scripted top-down reach-and-grasp of a box, and the
benchmark's own costs: a task episode with 20 distractors built and reset (`make_episode`), and
one scripted demonstration recorded (`record_demo`), medians over seeded scenes.

Run: MUJOCO_GL=egl .venv/bin/python benchmarks/sim.py [--rollouts 10] < /dev/null
"""
from __future__ import annotations

import argparse
import time

import mt3  # noqa: F401  (first: it makes rendering headless before mujoco is imported)
import mujoco
import numpy as np

from mt3.sim.robot import SimRobot
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world

HALF = 0.02


def box(half: float, rgba=(0.8, 0.2, 0.2, 1.0)):
    def build(body: mujoco.MjsBody, prefix: str) -> None:
        body.add_geom(name=f"{prefix}box", type=mujoco.mjtGeom.mjGEOM_BOX, size=[half] * 3,
                      pos=[0, 0, half], rgba=list(rgba), mass=0.1)
    return build


def pose(x: float, y: float, yaw: float = 0.0, z: float = TABLE_HEIGHT) -> np.ndarray:
    T = np.eye(4)
    c, s = np.cos(yaw), np.sin(yaw)
    T[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    T[:3, 3] = [x, y, z]
    return T


def top_down(x: float, y: float, z: float, yaw: float = 0.0) -> np.ndarray:
    T = pose(x, y, yaw, z)
    T[:3, :3] = T[:3, :3] @ np.diag([1.0, -1.0, -1.0])
    return T


def scene(rng: np.random.Generator, n_distractors: int = 5) -> list[SceneObject]:
    objs = [SceneObject("cube", box(HALF), pose(*rng.uniform([0.5, -0.25], [0.75, 0.25]),
                                                 yaw=rng.uniform(-np.pi / 4, np.pi / 4)))]
    for k in range(n_distractors):
        x, y = rng.uniform([0.42, -0.38], [0.83, 0.38])
        if abs(y - objs[0].T_world_obj[1, 3]) < 0.1 and abs(x - objs[0].T_world_obj[0, 3]) < 0.1:
            y = -y if abs(y) > 0.15 else y + 0.25
        objs.append(SceneObject(f"distractor_{k}", box(0.015, (0.2, 0.5, 0.8, 1)), pose(x, y)))
    return objs


def grasp_rollout(robot: SimRobot, T_world_cube: np.ndarray) -> bool:
    """Plan above the box, descend, close, lift 15 cm: success if the box is held up."""
    world = robot.world
    x, y = T_world_cube[:2, 3]
    yaw = float(np.arctan2(T_world_cube[1, 0], T_world_cube[0, 0]))
    z = TABLE_HEIGHT + 0.03
    robot.plan_to(top_down(x, y, z + 0.12, yaw))
    for k in range(30):
        robot.servo(top_down(x, y, z + 0.12 * (1 - (k + 1) / 30), yaw))
    robot.gripper("close")
    for k in range(45):
        robot.servo(top_down(x, y, z + 0.15 * (k + 1) / 45, yaw))
    robot.hold(10)
    return world.grasped("cube") and world.object_pose("cube")[2, 3] > TABLE_HEIGHT + 0.12


def timeit(fn, n: int) -> tuple[float, float]:
    """(wall ms, process CPU ms) per call; CPU time is less sensitive to a shared machine."""
    t, c = time.perf_counter(), time.process_time()
    for _ in range(n):
        fn()
    return ((time.perf_counter() - t) / n * 1000.0, (time.process_time() - c) / n * 1000.0)


def median_ms(fn, n: int) -> tuple[float, float]:
    """(median wall ms, median process CPU ms) of n calls fn(i)."""
    wall, cpu = [], []
    for i in range(n):
        t, c = time.perf_counter(), time.process_time()
        fn(i)
        wall.append(time.perf_counter() - t)
        cpu.append(time.process_time() - c)
    return float(np.median(wall)) * 1000, float(np.median(cpu)) * 1000


def task_rows(n: int) -> list[tuple[str, tuple[float, float], str]]:
    """Episode build + reset with 20 distractors, and a scripted demo, over the quick suite's tasks."""
    from mt3.tasks.demonstrator import record_demo
    from mt3.tasks.episode import make_episode
    from mt3.tasks.suite import TaskSuite, suite_config

    crowded = TaskSuite(suite_config("quick", distractors=(20, 20)))
    quick = TaskSuite(suite_config("quick"))

    def episode(i: int) -> None:
        task = crowded[i % len(crowded)]
        make_episode(task, crowded.scene_rng(task, 5000 + i)).world.close()

    def demo(i: int) -> None:
        task = quick[i % len(quick)]
        record_demo(task, quick.scene_rng(task, 6000 + i))

    return [(f"task episode, 20 distractors: build + reset (median of {n})", median_ms(episode, n), "ms"),
            (f"scripted demo recorded (median of {n} quick-suite tasks)", median_ms(demo, n), "ms")]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--rollouts", type=int, default=10)
    parser.add_argument("--episodes", type=int, default=20, help="task episodes and demos timed")
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    rows: list[tuple[str, float | tuple[float, float], str]] = []

    t, c = time.perf_counter(), time.process_time()
    world = build_world(scene(rng), seed=0)
    rows.append(("first scene build (parse+compile+GL)",
                 ((time.perf_counter() - t) * 1000, (time.process_time() - c) * 1000), "ms"))
    rows.append(("scene build (cached assets)", timeit(lambda: build_world(scene(rng), seed=0,
                                                                           render=False), 3), "ms"))
    state = world.get_state()
    rows.append(("reset (set_state)", timeit(lambda: world.set_state(state), 200), "ms"))
    rows.append(("physics step (2 ms)", timeit(lambda: world.step(1), 500), "ms"))
    r = world._renderer
    world.capture()
    rows.append(("render rgb 640x480", timeit(lambda: r.rgb(world.data), 20), "ms"))
    rows.append(("render depth", timeit(lambda: r.depth(world.data), 20), "ms"))
    rows.append(("render segmentation", timeit(lambda: r.geom_ids(world.data), 20), "ms"))
    rows.append(("capture (rgb+depth+masks)", timeit(world.capture, 20), "ms"))
    robot = SimRobot(world)
    T = robot.ee_pose()
    rows.append(("servo (IK + 1/30 s physics)", timeit(lambda: robot.servo(T), 60), "ms"))

    plan_times, n_ok, t0 = [], 0, time.perf_counter()
    for i in range(args.rollouts):
        objs = scene(rng)
        w = build_world(objs, seed=i, render=False)
        rb = SimRobot(w, seed=i)
        try:
            t1 = time.perf_counter()
            ok = grasp_rollout(rb, objs[0].T_world_obj)
            plan_times.append(time.perf_counter() - t1)
        except Exception as exc:  # report, keep going
            print(f"rollout {i}: {type(exc).__name__}: {exc}")
            ok = False
        n_ok += ok
    minutes = (time.perf_counter() - t0) / 60.0
    world.reset()
    times, cpu = [], []
    for i in range(5):
        world.reset()
        x, y = rng.uniform([0.45, -0.3], [0.8, 0.3])
        c = time.process_time()
        times.append(robot.plan_to(top_down(x, y, 0.05)).planning_time_s)
        cpu.append(time.process_time() - c)
    rows.append(("plan_to planning time, median of 5 (IK + RRTConnect)",
                 (float(np.median(times)) * 1000, float(np.median(cpu)) * 1000), "ms"))
    rows.append((f"grasp-and-lift success ({args.rollouts} seeded scenes)",
                 100.0 * n_ok / max(1, args.rollouts), "%"))
    rows.append(("grasp rollouts per minute (incl. scene build)", args.rollouts / minutes, "/min"))
    rows += task_rows(args.episodes)
    width = max(len(r[0]) for r in rows)
    print(f"{'what':<{width}} |       wall |   CPU (process)")
    print(f"{'-' * width}-|------------|----------------")
    for name, value, unit in rows:
        wall, cpu_ = value if isinstance(value, tuple) else (value, None)
        cpu_s = f"{cpu_:9.2f} {unit}" if cpu_ is not None else ""
        print(f"{name:<{width}} | {wall:8.2f} {unit:<4}| {cpu_s}")


if __name__ == "__main__":
    main()
