"""Speed-up of `mt3 bench` from 1 to 2 workers on the same small suite, run one after the other.

Each run is a fresh `mt3 bench` process (so its wall time includes Python's imports, and for 2
workers Ray's start, each worker's imports and policy building, and Ray's shutdown); the run's own
`wall_time_s` (results.json, from the start of run_bench) is reported too, with its phases: Ray's
start, demo recording (which includes the workers' first imports), episodes (each worker builds its
policy on its first episode). Per worker it prints the peak resident set (which counts
shared-library pages, shared between the workers) and the private resident memory left after its
jobs. It also checks that both runs decided the same (success and failure stage per episode). The
machine's load average is printed before and after: other jobs on a shared machine slow the
2-worker run more than the 1-worker one. For the 1-worker run (everything in the one `mt3` process)
it prints the CPU time (user + system, imports and model loading included) and its share per task
(the task's demo when it is seen, and its rollouts): Ray's workers are not its children, so their
CPU time is not counted and the figure is left out for more workers.

    .venv/bin/python benchmarks/scaling.py                       # 6 quick-suite micro skills, 1 rollout
    .venv/bin/python benchmarks/scaling.py --skills "pick up mug,open drawer" --workers 1 2
"""
from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

SKILLS = "pick up mug,open drawer,close drawer,press button,push box forward,turn on faucet"


def _children_cpu_s() -> float:
    """User + system CPU seconds of this process's finished children."""
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def run(workers: int, args: argparse.Namespace, out: Path) -> dict:
    """One `mt3 bench` process with `workers`; its wall time, results and memory."""
    name = f"scaling-w{workers}"
    env = {**os.environ, "MUJOCO_GL": "egl", "OMP_NUM_THREADS": "1", "HF_HUB_OFFLINE": "1",
           "TOKENIZERS_PARALLELISM": "false"}
    cmd = [sys.executable, "-m", "mt3.cli", "bench", "--suite", args.suite, "--skills", args.skills,
           "--rollouts", str(args.rollouts), "--seed", str(args.seed), "--workers", str(workers),
           "--out", str(out), "--name", name]
    t0, cpu0 = time.perf_counter(), _children_cpu_s()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True)
    wall, cpu = time.perf_counter() - t0, _children_cpu_s() - cpu0
    if proc.returncode != 0:
        sys.exit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stdout[-2000:]}\n{proc.stderr[-4000:]}")
    results = json.loads((out / name / "results.json").read_text())
    return {"workers": workers, "wall_s": wall, "cpu_s": cpu, "bench_s": results["config"]["wall_time_s"],
            "episodes": [(e["method"], e["task"], e["rollout"], e["success"], e["failure"]) for e in results["episodes"]],
            "n_demos": results["config"]["n_demos"], "memory": results["config"]["execution"]["worker_memory_mb"],
            "backend": results["config"]["execution"]["backend"], "phase_s": results["config"]["execution"]["phase_s"]}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--suite", default="quick")
    parser.add_argument("--skills", default=SKILLS, help="comma-separated micro skills")
    parser.add_argument("--rollouts", type=int, default=1)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--out", type=Path, default=None, help="parent of the run directories (default: a temp dir)")
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="mt3-scaling-"))
    print(f"cores {os.cpu_count()}, load average before {os.getloadavg()[0]:.2f}; suite {args.suite}, skills "
          f"{args.skills}, {args.rollouts} rollout(s); runs in {out}")
    runs = [run(w, args, out) for w in args.workers]
    print(f"load average after {os.getloadavg()[0]:.2f}")
    base = runs[0]
    print(f"{len(base['episodes'])} episodes, {base['n_demos']} demos per run")
    print("| workers | backend | process wall (s) | run_bench wall (s) | of which: start / demos / episodes (s) "
          "| speed-up: process | run_bench | episodes phase |")
    print("|---|---|---|---|---|---|---|---|")
    for r in runs:
        p = r["phase_s"]
        print(f"| {r['workers']} | {r['backend']} | {r['wall_s']:.1f} | {r['bench_s']:.1f} | "
              f"{p['start']:.1f} / {p['demos']:.1f} / {p['episodes']:.1f} | {base['wall_s'] / r['wall_s']:.2f}x | "
              f"{base['bench_s'] / r['bench_s']:.2f}x | {base['phase_s']['episodes'] / p['episodes']:.2f}x |")
    for r in runs:
        if r["workers"] == 1:
            tasks = len({task for _, task, *_ in r["episodes"]})
            print(f"workers=1: {r['cpu_s']:.1f} s of CPU for {tasks} tasks ({r['n_demos']} demos, "
                  f"{len(r['episodes'])} rollouts): {r['cpu_s'] / tasks:.2f} s per task")
    for r in runs:
        memory = ", ".join(f"pid {pid}: peak RSS {m['peak_rss']:.0f} MB, private {m.get('anon', float('nan')):.0f} MB"
                           for pid, m in r["memory"].items())
        print(f"workers={r['workers']}: {memory}")
    same = all(r["episodes"] == base["episodes"] for r in runs)
    print("same outcomes (success, failure stage) in every run:", same)


if __name__ == "__main__":
    main()
