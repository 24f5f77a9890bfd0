"""The learned segmenter on the benchmark's own evaluation scenes: mask quality against the
simulator's ground truth, and time per 640x480 frame.

For each task of a suite (quick by default) at each seed, the first evaluation scene is built as
`mt3 bench` builds it (`EVAL_STREAM`), and the segmenter is asked for the target's noun. A hit is
an IoU >= 0.5 with the true target mask; "other instance" counts masks that fall mostly on another
object of the same category (the command cannot say which one is meant); "refused" counts
SegmentationFailed. Time: median wall and CPU per `segment` call (the MiniLM noun vector cached).

Run: MUJOCO_GL=egl .venv/bin/python benchmarks/segmentation.py [--suite quick] [--seeds 0 1 2] < /dev/null
"""
from __future__ import annotations

import argparse
import time

import mt3  # noqa: F401  (first: it makes rendering headless before mujoco is imported)
import numpy as np

from mt3.errors import SegmentationFailed, SimError
from mt3.eval.evaluation import EVAL_STREAM
from mt3.perception.learned_segmentation import LearnedSegmenter
from mt3.tasks.episode import make_episode
from mt3.tasks.suite import TaskSuite, suite_config


def score(segmenter, suite: TaskSuite) -> dict:
    rows = {"hit": 0, "other instance": 0, "miss": 0, "refused": 0}
    ious, wall, cpu = [], [], []
    for task in suite:
        try:
            episode = make_episode(task, suite.scene_rng(task, EVAL_STREAM), depth_noise=True)
        except SimError:
            continue
        try:
            obs = episode.world.capture()
            kin = [episode.world.objects[n].category == task.instance.category and n != task.target
                   for n in episode.world.labels]
            segmenter.probabilities(obs, task.target)  # warm the noun's text vector
            t, c = time.perf_counter(), time.process_time()
            try:
                mask = segmenter.segment(obs, task.target)
            except SegmentationFailed:
                rows["refused"] += 1
                continue
            finally:
                wall.append(time.perf_counter() - t)
                cpu.append(time.process_time() - c)
            truth = obs.masks[task.target]
            iou = float((mask & truth).sum() / max((mask | truth).sum(), 1))
            ious.append(iou)
            on_kin = sum(int((mask & obs.masks[n]).sum()) for n, k in zip(episode.world.labels, kin) if k)
            if iou >= 0.5:
                rows["hit"] += 1
            elif on_kin > 0.5 * mask.sum():
                rows["other instance"] += 1
            else:
                rows["miss"] += 1
        finally:
            episode.world.close()
    return {**rows, "n": sum(rows.values()), "median_iou": float(np.median(ious)) if ious else 0.0,
            "wall_ms": 1000 * float(np.median(wall)), "cpu_ms": 1000 * float(np.median(cpu))}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--suite", default="quick")
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--model", default=None, help="segmenter weights (default: the shipped ones)")
    args = ap.parse_args()
    segmenter = LearnedSegmenter(args.model)
    print(f"| suite | seed | scenes | hit (IoU >= 0.5) | other instance | miss | refused | median IoU | "
          f"ms / frame (wall, CPU) |\n|---|---|---|---|---|---|---|---|---|")
    for seed in args.seeds:
        r = score(segmenter, TaskSuite(suite_config(args.suite, seed=seed, split="all")))
        print(f"| {args.suite} | {seed} | {r['n']} | {r['hit']} ({r['hit'] / max(r['n'], 1):.1%}) | "
              f"{r['other instance']} | {r['miss']} | {r['refused']} | {r['median_iou']:.3f} | "
              f"{r['wall_ms']:.1f}, {r['cpu_ms']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
