"""The camera drift check under the bench's extrinsic fault: the error it leaves at the object, and its time.

For each seed, the suite's tasks (quick by default) are built as `mt3 bench` builds them. Each task's
evaluation scene 0 is captured at its first frame, and its camera pose is reported off by the
`extrinsic` fault's parameters for that episode, as `mt3 bench --faults extrinsic` draws them (1 cm and 1 deg about random axes, `mt3.eval.faults`).
`CameraDriftCheck` compares it with the first frame of the demo scene of the first seen task of its
skill, which is the demo MT3 retrieves for a seen task. The target's pixels are left out, as in
MT3. The error is measured at the target's true position: how far the reported camera pose moves it
(before) and how far it stays after the correction (after). Times are per check, with the demo's
reference cloud built each time (MT3 caches it per demo); wall-clock and process CPU time.

Run: MUJOCO_GL=egl .venv/bin/python benchmarks/camera_drift.py [--suite quick] [--seeds 1 2] < /dev/null
"""
from __future__ import annotations

import argparse
import dataclasses
import time
from types import SimpleNamespace

import mt3  # noqa: F401  (first: it makes rendering headless before mujoco is imported)
import numpy as np

from mt3.errors import CameraMoved, SimError
from mt3.eval.evaluation import evaluation_episode
from mt3.geometry import se3
from mt3.perception.camera_drift import CameraDriftCheck
from mt3.tasks.demonstrator import demo_scene
from mt3.tasks.suite import TaskSuite, suite_config


def demo_frames(suite: TaskSuite) -> dict[str, SimpleNamespace]:
    """{skill: the depth, K, T_world_cam and target mask of its first seen task's demo scene's first frame}."""
    out: dict[str, SimpleNamespace] = {}
    for task in suite:
        if task.split != "seen" or task.skill.name in out:
            continue
        try:
            _, episode = demo_scene(task, suite.scene_rng(task, 0), depth_noise=True)
        except SimError:
            continue
        try:
            obs = episode.world.capture()   # what the store keeps of a demo's first frame
            out[task.skill.name] = SimpleNamespace(depth=obs.depth, K=obs.K, T_world_cam=obs.T_world_cam,
                                                   mask=obs.masks.get(task.target))
        finally:
            episode.world.close()
    return out


def rows(suite: TaskSuite, check: CameraDriftCheck) -> list[dict]:
    demos = demo_frames(suite)
    out = []
    for task in suite:
        if task.skill.name not in demos:
            continue
        try:
            episode, _, fault = evaluation_episode(suite, task, 0, True, "observed", "extrinsic")
        except SimError:
            continue
        try:
            obs, truth = episode.world.capture(), episode.world.object_pose(task.target)[:3, 3]
        finally:
            episode.world.close()
        wrong = dataclasses.replace(obs, T_world_cam=obs.T_world_cam @ fault.params["T_error"])
        demo = demos[task.skill.name]
        M = wrong.T_world_cam @ se3.inverse(obs.T_world_cam)   # true world -> reported world
        t, c = time.perf_counter(), time.process_time()
        try:
            drift = check.check(wrong, demo, live_mask=obs.masks.get(task.target))
            C, outcome = drift.correction, "applied" if drift.applied else "not applied"
        except CameraMoved:
            C, outcome = None, "refused"
        wall, cpu = time.perf_counter() - t, time.process_time() - c
        before = float(np.linalg.norm(se3.apply(M, truth[None])[0] - truth))
        after = float(np.linalg.norm(se3.apply(C @ M, truth[None])[0] - truth)) if C is not None else float("nan")
        out.append({"task": task.id, "outcome": outcome, "before": before, "after": after, "wall": wall, "cpu": cpu})
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="quick")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    args = ap.parse_args()
    check = CameraDriftCheck()
    print("| seed | scenes | applied / not / refused | error at the object before, mean / p90 mm | after, mean / p90 / max mm "
          "| check ms, median wall / CPU |")
    print("|---|---|---|---|---|---|")
    for seed in args.seeds:
        rs = rows(TaskSuite(suite_config(args.suite, seed=seed, split="all")), check)
        n = {k: sum(r["outcome"] == k for r in rs) for k in ("applied", "not applied", "refused")}
        before = np.array([r["before"] for r in rs]) * 1e3
        after = np.array([r["after"] for r in rs if r["outcome"] == "applied"]) * 1e3
        print(f"| {seed} | {len(rs)} | {n['applied']} / {n['not applied']} / {n['refused']} | {before.mean():.1f} / "
              f"{np.quantile(before, 0.9):.1f} | {after.mean():.1f} / {np.quantile(after, 0.9):.1f} / {after.max():.1f} "
              f"| {1e3 * np.median([r['wall'] for r in rs]):.0f} / {1e3 * np.median([r['cpu'] for r in rs]):.0f} |")


if __name__ == "__main__":
    main()
