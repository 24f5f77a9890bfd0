"""Geometry retrieval accuracy: learned occupancy encoder vs. the voxel baseline, side by side.

Run: `MUJOCO_GL=egl .venv/bin/python benchmarks/retrieval_accuracy.py` (about 1-3 min on 2 CPU cores).

For every procedural instance (10 per category by default; index 4 and 9 are unseen by training,
"button" is a held-out category) it renders `--store-views` demo views and `--query-views` query
views at random task-space poses (yaw +-180 deg) with a data seed the encoder never trained on.
Each query retrieves, among the demo views of its own category (what language matching leaves),
the one with the highest cosine similarity. Reported per split: how often the retrieved demo is of
(a) the same instance and (b) within 30 deg yaw of the query, modulo the query object's yaw symmetry
(`mt3.geometry.symmetry`: any yaw of a bowl, 90 deg turns of a square peg), and both; plus encode time.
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

from mt3.geometry import se3
from mt3.geometry.symmetry import yaw_difference
from mt3.perception.encoders import VoxelOccupancyEncoder
from mt3.perception.learned import DEFAULT_ENCODER_PATH, LearnedGeometryEncoder
from mt3.robot.workspace import Workspace
from mt3.sim.perception_data import PerceptionDataConfig, generate, procedural_sources


def evaluate(encoder, data, store_views: int) -> dict[str, dict[str, float]]:
    """Per split (and "all"): same-instance rate, within-30-deg rate, both, number of queries."""
    t0 = time.process_time()  # CPU time: other load on a shared machine does not count
    emb = np.stack([encoder.encode(p) for p in data.points_world])
    enc_ms = (time.process_time() - t0) / len(emb) * 1e3
    obj = data.object_index
    view_no = np.concatenate([np.arange(np.sum(obj == o)) for o in np.unique(obj)])
    is_store = view_no < store_views
    cat = np.array([data.categories[o] for o in obj])
    split = np.array([data.splits[o] for o in obj])
    yaw = se3.yaw_of(data.T_world_obj)
    rows: dict[str, list[tuple[bool, bool]]] = {}
    for q in np.flatnonzero(~is_store):
        cand = np.flatnonzero(is_store & (cat == cat[q]))
        best = cand[np.argmax(emb[cand] @ emb[q])]
        dyaw = yaw_difference(yaw[best], yaw[q], data.symmetry_orders[obj[q]])
        rows.setdefault(split[q], []).append((obj[best] == obj[q], dyaw <= np.radians(30)))
    rows["all"] = [r for k in list(rows) for r in rows[k]]
    out = {}
    for k, r in rows.items():
        a = np.array(r, dtype=bool)
        out[k] = {"same_instance": float(a[:, 0].mean()), "within_30deg": float(a[:, 1].mean()),
                  "both": float(np.mean(a[:, 0] & a[:, 1])), "n_queries": len(a)}
    out["encode_ms"] = {"mean": enc_ms}
    return out


def main(argv: list[str] | None = None) -> dict:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--encoder", type=Path, default=DEFAULT_ENCODER_PATH)
    ap.add_argument("--n-per-category", type=int, default=10)
    ap.add_argument("--store-views", type=int, default=8)
    ap.add_argument("--query-views", type=int, default=4)
    ap.add_argument("--seed", type=int, default=1000, help="data seed (training used 0)")
    ap.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    cfg = PerceptionDataConfig(n_per_category=args.n_per_category, views_per_object=args.store_views + args.query_views,
                               n_points=2048, n_queries=16, seed=args.seed, use_robosuite=False, randomization=None)
    t0 = time.perf_counter()
    data = generate(cfg, procedural_sources(args.n_per_category, seed=0))
    gen_s = time.perf_counter() - t0
    space = Workspace.from_points(list(data.points_world))     # the demos' workspace, as MT3 derives it
    encoders = {"voxel (baseline)": VoxelOccupancyEncoder(space), "learned": LearnedGeometryEncoder(args.encoder)}
    results = {name: evaluate(enc, data, args.store_views) for name, enc in encoders.items()}
    table = Table(title=f"Retrieval among same-category demos ({args.store_views} demo views / instance, "
                        f"{args.n_per_category} instances / category, data seed {args.seed})")
    for col in ("split", "encoder", "same instance", "within 30 deg", "both", "queries"):
        table.add_column(col)
    for split in ("train", "val_instance", "val_category", "all"):
        for name, res in results.items():
            if split in res:
                r = res[split]
                table.add_row(split, name, f"{r['same_instance']:.3f}", f"{r['within_30deg']:.3f}",
                              f"{r['both']:.3f}", str(r["n_queries"]))
    console = Console(width=150)
    console.print(table)
    for name, res in results.items():
        console.print(f"{name}: encode {res['encode_ms']['mean']:.1f} CPU ms / call (2,048 points, 1 thread)")
    console.print(f"data generation {gen_s:.0f} s; splits: train = seen instances, val_instance = unseen "
                  "instances of trained categories, val_category = held-out category")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
