"""The shape recognizer on a bench suite's clean and wrong-object scenes: how often it refuses each.

For each seed, the suite's tasks (quick by default) are built as `mt3 bench` builds them:
- demo clouds: the first frame of each seen task's demo scene (demo 0, `record_tracked_demo`'s
  scene; the scripted motion is not run, since only the first frame is stored);
- clean live clouds: the first frame of each task's evaluation rollouts 0 and 1;
- wrong-object live clouds: the same scenes under the `wrong-object` fault (movable targets only).
Masks are the simulator's (privileged, as `mt3 bench --segmenter truth`), or with `--segmenter learned`
the learned segmenter's (a demo's: the candidate nearest its first keyframe, as the bench takes it; a
live one's: the most probable, where the bench's rollouts take the candidate most like a demo by
retrieval score; a cloud it cannot find is counted as "not found", and a wrong-object cloud whose mask
lies on another object of the noun is left out of the wrong-object rate). Each live cloud is compared
with every demo of its skill and the most similar is kept (retrieval picks by geometry, so this is
what MT3 compares with when retrieval picks the most similar demo). A clean refusal is a false alarm;
a wrong-object pass would be an unsafe motion if the rest of MT3 accepted it.

Prints, per seed, the refusal rates at the shipped thresholds and on a grid of thresholds.

Run: MUJOCO_GL=egl .venv/bin/python benchmarks/recognition.py [--suite quick] [--seeds 1 2]
     [--segmenter learned] < /dev/null
"""
from __future__ import annotations

import argparse
import dataclasses
import time

import mt3  # noqa: F401  (first: it makes rendering headless before mujoco is imported)
import numpy as np

from mt3.errors import SegmentationFailed, SimError
from mt3.eval.evaluation import evaluation_episode, fault_applies
from mt3.perception.instance_choice import segment_near
from mt3.perception.learned_segmentation import LearnedSegmenter
from mt3.perception.recognition import ShapeRecognizer, noun_key
from mt3.perception.rgbd import object_points_world
from mt3.perception.segmentation import segment_with
from mt3.tasks.demonstrator import demo_scene, world_keyframes
from mt3.tasks.suite import TaskSuite, suite_config


def first_cloud(episode, label: str, segmenter=None, near: np.ndarray | None = None
                ) -> tuple[np.ndarray | None, bool]:
    """(the target's cloud (N, 3) world frame in the episode's first frame, None if hidden or not found;
    whether the mask lies on the object labelled `label`, IoU >= 0.5). segmenter None: the truth mask;
    otherwise its mask of the noun, the candidate nearest `near` (3,) when given."""
    try:
        obs = episode.world.capture()
        if segmenter is None:
            mask = obs.masks.get(label)
            truth = mask
        else:
            truth = obs.masks.get(label, np.zeros(obs.depth.shape, bool))
            pixels = dataclasses.replace(obs, masks={})   # what a segmenter may look at
            try:
                mask = (segment_with(segmenter, pixels, label) if near is None
                        else segment_near(segmenter, pixels, label, near))
            except SegmentationFailed:
                return None, False
        if mask is None or mask.sum() < 20:
            return None, False
        on_target = (mask & truth).sum() >= 0.5 * (mask | truth).sum()
        return object_points_world(obs, mask, voxel_size=0.005), bool(on_target)
    finally:
        episode.world.close()


def demo_clouds(suite: TaskSuite, segmenter=None) -> dict[str, list[np.ndarray]]:
    """{skill: the object clouds of its seen tasks' demo scenes}."""
    out: dict[str, list[np.ndarray]] = {}
    for task in suite:
        if task.split != "seen":
            continue
        try:
            _, episode = demo_scene(task, suite.scene_rng(task, 0), depth_noise=True)
        except SimError:
            continue
        start = world_keyframes(task, episode.world.object_pose(task.target), episode.T_tcp_held).T_world_ee[0, :3, 3]
        cloud, _ = first_cloud(episode, task.target, segmenter, start)
        if cloud is not None:
            out.setdefault(task.skill.name, []).append(cloud)
    return out


def live_rows(suite: TaskSuite, demos: dict, recognizer: ShapeRecognizer, segmenter=None) -> list[dict]:
    """One row per live cloud: wrong (bool), best similarity over the skill's demos, and that demo's ratio;
    a cloud the segmenter does not find gives a row with `found` False; `on_target`: its mask lies on the
    scene's target (under wrong-object, the swapped-in object), not on another object of the noun."""
    rows = []
    for task in suite:
        for k in (0, 1):
            for fault in (None, "wrong-object"):
                if fault is not None and not fault_applies(fault, task) or task.skill.name not in demos:
                    continue
                try:
                    episode, _, _ = evaluation_episode(suite, task, k, True, "observed", fault)
                except SimError:
                    continue
                cloud, on_target = first_cloud(episode, task.target, segmenter)
                if cloud is None or len(cloud) < 10:
                    if segmenter is not None:
                        rows.append({"wrong": fault is not None, "found": False, "noun": noun_key(task.target)})
                    continue
                best = None
                for i, demo in enumerate(demos[task.skill.name]):
                    r = recognizer.recognise(cloud, demo, task.target, demo_key=f"{task.skill.name}/{i}")
                    if best is None or r.similarity > best.similarity:
                        best = r
                rows.append({"wrong": fault is not None, "found": True, "on_target": on_target,
                             "similarity": best.similarity, "ratio": best.ratio, "size_ratio": best.size_ratio,
                             "noun": noun_key(task.target), "looks_like": best.live_best})
    return rows


def refused(row: dict, min_similarity: float, min_ratio: float, max_size_ratio: float) -> bool:
    return (row["similarity"] < min_similarity or row["ratio"] < min_ratio   # nan ratio: not judged
            or row["size_ratio"] > max_size_ratio)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--suite", default="quick")
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2])
    ap.add_argument("--model", default=None, help="weights (default: the shipped shape_recognizer.pt)")
    ap.add_argument("--segmenter", choices=("truth", "learned"), default="truth",
                    help="whose masks: the simulator's (privileged) or the shipped learned segmenter's")
    args = ap.parse_args()
    recognizer = ShapeRecognizer(args.model)
    segmenter = None if args.segmenter == "truth" else LearnedSegmenter()
    grid = [(s, r, z) for s in (0.3, 0.4, 0.5) for r in (0.02, 0.05, 0.1) for z in (1.2, 1.3, 1.5, np.inf)]
    print(f"Masks: {args.segmenter}.\n")
    print("| seed | clean clouds | wrong-object clouds | not found (clean, wrong) | wrong: mask on another object | "
          "clean refused (shipped thresholds) | wrong refused | time s |")
    print("|---|---|---|---|---|---|---|---|")
    per_seed = {}
    for seed in args.seeds:
        t = time.perf_counter()
        suite = TaskSuite(suite_config(args.suite, seed=seed, split="all"))
        every = live_rows(suite, demo_clouds(suite, segmenter), recognizer, segmenter)
        # a wrong-object cloud counts where the mask is on the swapped-in object (a learned mask may fall
        # on another object of the noun instead, which is no wrong object)
        rows = per_seed[seed] = [r for r in every if r["found"] and (r["on_target"] or not r["wrong"])]
        lost = [sum(not r["found"] and r["wrong"] == w for r in every) for w in (False, True)]
        elsewhere = sum(r["found"] and r["wrong"] and not r["on_target"] for r in every)
        clean, wrong = [r for r in rows if not r["wrong"]], [r for r in rows if r["wrong"]]
        rate = lambda rs, s, q, z: sum(refused(r, s, q, z) for r in rs) / max(len(rs), 1)  # noqa: E731
        shipped = (recognizer.min_similarity, recognizer.min_ratio, recognizer.max_size_ratio)
        print(f"| {seed} | {len(clean)} | {len(wrong)} | {lost[0]}, {lost[1]} | {elsewhere} | "
              f"{rate(clean, *shipped):.3f} | {rate(wrong, *shipped):.3f} "
              f"| {time.perf_counter() - t:.0f} |")
    print("\nGrid (all seeds pooled): min_similarity, min_ratio, max_size_ratio -> clean refused, wrong refused")
    rows = [r for rs in per_seed.values() for r in rs]
    clean, wrong = [r for r in rows if not r["wrong"]], [r for r in rows if r["wrong"]]
    for s, q, z in grid:
        print(f"  {s:.1f}, {q:.2f}, {z:.1f} -> {np.mean([refused(r, s, q, z) for r in clean]):.3f}, "
              f"{np.mean([refused(r, s, q, z) for r in wrong]):.3f}")
    missed = [r for r in wrong if not refused(r, *shipped)]
    print("\nWrong objects passed at the shipped thresholds: " +
          "; ".join(f"{r['noun']} (looks like {r['looks_like']}, similarity {r['similarity']:.2f}, widths {r['size_ratio']:.2f}x)"
                     for r in missed))


if __name__ == "__main__":
    main()
