"""Learned perception against ground truth: successes of `mt3 bench --segmenter learned` runs over those of
`--segmenter truth` runs of the same suites and seeds, overall and split by whether the scene holds other
instances of the target's category (the command's noun names them too; ground-truth masks say which one is
meant, learned ones cannot).

The split reads the truth runs' `same_category` (for a run from before episodes recorded it, each
episode's scene is made again from `run.json`'s suite and the episode's scene stream: a few minutes per
run on one core). Only clean episodes (no fault) of method mt3 count.

Run: MUJOCO_GL=egl .venv/bin/python benchmarks/perception_ratio.py --learned RUN_S0 RUN_S1 ... --truth RUN_S0 RUN_S1 ...
"""
from __future__ import annotations

import argparse
import json
from pathlib import Path

import mt3  # noqa: F401  (first: it makes rendering headless before mujoco is imported)

from mt3.eval.evaluation import evaluation_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite


def episodes(run: Path) -> dict[tuple[str, int], dict]:
    """(task, rollout) -> the run's clean mt3 record."""
    return {(r["task"], r["rollout"]): r for r in map(json.loads, (run / "episodes.jsonl").open())
            if r["method"] == "mt3" and not r.get("fault")}


def with_same_category(run: Path, records: dict[tuple[str, int], dict]) -> dict[tuple[str, int], dict]:
    """The records, each with `same_category`: rebuilt from the episode's scene where the run predates it."""
    missing = [key for key, r in records.items() if r.get("same_category") is None]
    if missing:
        suite = TaskSuite(SuiteConfig(**json.loads((run / "run.json").read_text())["suite"]))
        tasks = {task.id: task for task in suite}
        for task_id, k in missing:
            episode, _, _ = evaluation_episode(suite, tasks[task_id], k, planning_scene="truth")
            records[task_id, k]["same_category"] = episode.info["same_category"]
            episode.world.close()
    return records


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--learned", type=Path, nargs="+", required=True, help="run directories, one per seed")
    ap.add_argument("--truth", type=Path, nargs="+", required=True, help="the same seeds' ground-truth runs, in order")
    args = ap.parse_args()
    if len(args.learned) != len(args.truth):
        ap.error("give one --truth run per --learned run")
    print("| runs (learned / truth) | episodes | all | with another instance | without |\n|---|---|---|---|---|")
    totals = {"all": [0, 0], "with": [0, 0], "without": [0, 0]}
    for learned_dir, truth_dir in zip(args.learned, args.truth):
        learned, truth = episodes(learned_dir), with_same_category(truth_dir, episodes(truth_dir))
        keys = sorted(set(learned) & set(truth))
        cells = []
        for part, keep in (("all", lambda k: True), ("with", lambda k: truth[k]["same_category"] > 0),
                           ("without", lambda k: truth[k]["same_category"] == 0)):
            mine = [k for k in keys if keep(k)]
            ok = [sum(bool(runs[k]["success"]) for k in mine) for runs in (learned, truth)]
            totals[part][0] += ok[0]
            totals[part][1] += ok[1]
            cells.append(f"{ok[0]} / {ok[1]} ({ok[0] / max(ok[1], 1):.1%})")
        print(f"| {learned_dir.name} / {truth_dir.name} | {len(keys)} | " + " | ".join(cells) + " |", flush=True)
    print("| **total** | | " + " | ".join(f"{a} / {b} (**{a / max(b, 1):.1%}**)" for a, b in totals.values()) + " |")


if __name__ == "__main__":
    main()
