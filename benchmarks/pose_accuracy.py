"""Pose accuracy of the estimators on rendered view pairs, for relative yaw within +-45 deg and +-180 deg:
registration only (RegistrationPoseEstimator: exhaustive yaw search, symmetric 4-DoF ICP, GICP),
regressor only, and regressor + GICP (LearnedPoseEstimator). Both refined estimators refuse through
the same overlap check (a refusal counts as a miss).

Run: `MUJOCO_GL=egl .venv/bin/python benchmarks/pose_accuracy.py` (about 3-6 min on 2 CPU cores).

Pairs are two noisy partial views of one procedural instance at random task-space positions, the
live yaw drawn within the range of the demo's (data seed unseen by training). Errors: rotation =
geodesic angle between estimated and true T_delta; translation = distance between where each maps
the demo cloud centroid. Both are measured against the nearest yaw-symmetric equivalent of the truth
(`mt3.geometry.symmetry`: a square peg turned by 90 deg, a bowl by any yaw, is right); the "raw" rate
ignores symmetry. Rows "asymmetric" keep only objects without yaw symmetry (mugs, drawers). A
RegistrationFailed counts as a miss. Also times each call on the CPU.
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import torch
from rich.console import Console
from rich.table import Table

from mt3.errors import RegistrationFailed
from mt3.geometry.symmetry import symmetric_pose_error
from mt3.perception.learned import DEFAULT_POSE_PATH, LearnedPoseEstimator, resample
from mt3.perception.pose import RegistrationPoseEstimator
from mt3.sim.perception_data import PerceptionDataConfig, ViewPair, generate_pairs, procedural_sources


def errors(T_est: np.ndarray, pair: ViewPair, symmetric: bool = True) -> tuple[float, float]:
    """(rotation error deg, translation error m at the demo centroid), modulo the object's yaw symmetry
    unless ``symmetric`` is False."""
    return symmetric_pose_error(T_est, pair.T_delta, pair.T_world_obj_demo, pair.symmetry_order if symmetric else 1,
                                pair.points_demo.astype(np.float64).mean(0))


def run(name: str, fn, pairs: list[ViewPair]) -> dict[str, dict[str, float]]:
    rows: dict[str, list[tuple[float, ...]]] = {}
    for p in pairs:
        t0 = time.perf_counter()
        try:
            T, ok = fn(p.points_demo, p.points_live), True
        except RegistrationFailed:
            T, ok = None, False
        dt = time.perf_counter() - t0
        r, t = errors(T, p) if ok else (np.inf, np.inf)
        r_raw, t_raw = errors(T, p, symmetric=False) if ok else (np.inf, np.inf)
        row = (r, t, ok, dt, r_raw, t_raw)
        rows.setdefault(p.split, []).append(row)
        rows.setdefault("all", []).append(row)
        if p.symmetry_order == 1:
            rows.setdefault("asymmetric", []).append(row)
    out = {}
    for k, v in rows.items():
        a = np.array(v, dtype=float)
        done = a[:, 2] > 0
        rot, tr = a[done, 0], a[done, 1]
        pct = lambda x, q: float(np.percentile(x, q)) if len(x) else float("nan")  # noqa: E731
        out[k] = {"within_1cm_5deg": float(np.mean((a[:, 0] <= 5) & (a[:, 1] <= 0.01))),
                  "within_1cm_5deg_raw": float(np.mean((a[:, 4] <= 5) & (a[:, 5] <= 0.01))),
                  "failed": float(np.mean(~done)), "rot_deg_p50": pct(rot, 50), "rot_deg_p90": pct(rot, 90),
                  "trans_mm_p50": pct(tr * 1e3, 50), "trans_mm_p90": pct(tr * 1e3, 90),
                  "ms_per_call": float(np.mean(a[:, 3]) * 1e3), "n": len(v)}
    return out


def timing(estimators: dict, pair: ViewPair, n_points: int = 2048, repeats: int = 10) -> dict[str, float]:
    """Mean CPU ms (process time, so other load on a shared machine does not count) per call on one
    pair resampled to exactly n_points per cloud."""
    demo, live = resample(pair.points_demo, n_points, 0), resample(pair.points_live, n_points, 1)
    out = {}
    for name, fn in estimators.items():
        for _ in range(2):
            try:
                fn(demo, live)
            except RegistrationFailed:
                pass
        t0 = time.process_time()
        for _ in range(repeats):
            try:
                fn(demo, live)
            except RegistrationFailed:
                pass
        out[name] = (time.process_time() - t0) / repeats * 1e3
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regressor", type=Path, default=DEFAULT_POSE_PATH)
    ap.add_argument("--n-per-category", type=int, default=10)
    ap.add_argument("--pairs-per-object", type=int, default=3)
    ap.add_argument("--seed", type=int, default=2000, help="data seed (training used 0)")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    learned = LearnedPoseEstimator(args.regressor)
    analytic = RegistrationPoseEstimator()
    estimators = {
        "registration only": lambda d, l: analytic.estimate(d, l).T_delta,
        "regressor only": lambda d, l: learned.regress(d, l, k=1)[0],
        "regressor + GICP": lambda d, l: learned.estimate(d, l).T_delta,
    }
    sources = procedural_sources(args.n_per_category, seed=0)
    cfg = PerceptionDataConfig(n_per_category=args.n_per_category, views_per_object=2, seed=args.seed, use_robosuite=False)
    results: dict = {}
    console = Console(width=150)
    for yaw_deg in (45, 180):
        pairs = generate_pairs(cfg, sources, args.pairs_per_object, np.radians(yaw_deg))
        res = {name: run(name, fn, pairs) for name, fn in estimators.items()}
        results[f"yaw+-{yaw_deg}"] = res
        table = Table(title=f"relative yaw within +-{yaw_deg} deg ({len(pairs)} pairs, data seed {args.seed})")
        for col in ("split", "estimator", "n", "<=1cm & <=5deg", "raw (no symmetry)", "failed", "rot p50/p90 deg",
                    "trans p50/p90 mm", "ms/call"):
            table.add_column(col)
        for split in ("train", "val_instance", "val_category", "asymmetric", "all"):
            for name, r in res.items():
                if split in r:
                    s = r[split]
                    table.add_row(split, name, str(s["n"]), f"{s['within_1cm_5deg']:.3f}",
                                  f"{s['within_1cm_5deg_raw']:.3f}", f"{s['failed']:.3f}",
                                  f"{s['rot_deg_p50']:.1f} / {s['rot_deg_p90']:.1f}",
                                  f"{s['trans_mm_p50']:.1f} / {s['trans_mm_p90']:.1f}", f"{s['ms_per_call']:.0f}")
        console.print(table)
    results["timing_ms_2048_points"] = timing(estimators, pairs[0])
    console.print("CPU (process) time per call at 2,048 points per cloud (1 torch thread): " +
                  ", ".join(f"{k} {v:.1f} ms" for k, v in results["timing_ms_2048_points"].items()))
    console.print("splits: train = seen instances, val_instance = unseen instances, val_category = held-out category")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
