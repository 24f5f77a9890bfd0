"""Scripted-demo success table: every micro skill x 20 seeded scenes (instances cycled).

    MUJOCO_GL=egl .venv/bin/python benchmarks/scripted_demos.py [--scenes 20] [--seed 0] [--skills ...]

Prints skill, successes / scenes, success rate and mean seconds per demo (build + record).
"""
from __future__ import annotations

import argparse
import time

import numpy as np

from mt3.errors import MT3Error
from mt3.tasks.demonstrator import record_demo
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite


def run(scenes: int, seed: int, skills: list[str]) -> list[tuple[str, int, int, float, list[str]]]:
    suite = TaskSuite(SuiteConfig(seed=seed, n_instances=5, skills=tuple(skills)))
    rows = []
    for skill in skills:
        tasks = [t for t in suite if t.skill.name == skill]
        ok, times, failures = 0, [], []
        for k in range(scenes):
            task = tasks[k % len(tasks)]
            t0 = time.perf_counter()
            try:
                record_demo(task, np.random.default_rng(1000 + k))
                ok += 1
            except MT3Error as exc:  # a rejected demo, or a scene that could not be built
                failures.append(f"scene {k} {task.id}: {exc}")
            times.append(time.perf_counter() - t0)
        rows.append((skill, ok, scenes, float(np.mean(times)), failures))
        print(f"{skill:24s} {ok:3d}/{scenes:<3d} {100 * ok / scenes:6.1f}%  {np.mean(times):6.2f} s/demo", flush=True)
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scenes", type=int, default=20)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--skills", nargs="*", default=sorted(SKILLS))
    ap.add_argument("--verbose", action="store_true", help="print every rejected demo")
    args = ap.parse_args()
    print(f"{'micro skill':24s} {'ok':>7s} {'rate':>7s}  time")
    rows = run(args.scenes, args.seed, args.skills)
    total = sum(r[1] for r in rows), sum(r[2] for r in rows)
    print(f"{'all':24s} {total[0]:3d}/{total[1]:<3d} {100 * total[0] / total[1]:6.1f}%")
    if args.verbose:
        for r in rows:
            for f in r[4]:
                print("  ", f)


if __name__ == "__main__":
    main()
