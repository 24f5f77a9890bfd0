"""Pose accuracy of the estimators on rendered view pairs, in the home scene and in shifted worlds,
for relative yaw within +-45 deg and +-180 deg: registration only (RegistrationPoseEstimator: exhaustive
yaw search, symmetric 4-DoF ICP, GICP), regressor only, the default LearnedPoseEstimator (regressor +
GICP, falling back to the registration search when its proposals fail the overlap check), and what a
user would otherwise write: Open3D's FPFH + RANSAC global registration refined by point-to-plane ICP
(6-DoF, never refuses). The refining estimators refuse through the same overlap check (a refusal
counts as a miss).

Run: `MUJOCO_GL=egl .venv/bin/python benchmarks/pose_accuracy.py` (about 10 min on 2 CPU cores).

Objects are benchmark instances (suite seed `--instance-seed`, default 0; never training objects,
which come from seeds >= 10000) of the core categories and of articulated and asymmetric library
categories. Pairs are two noisy partial views of one object at random positions, the live yaw within
the range of the demo's. **home**: the scene's head camera. **shifted**: per object a random camera
(distance 0.5-1.6 m, elevation 25-80 deg, front-half azimuth, FOV 45-90 deg, 320x240 to 1280x720) and
the whole world translated by up to 1 m, raised or lowered and turned about z, with random depth and
mask noise models (`mt3.sim.randomization`, view seed `--seed`, unseen by training). Errors:
rotation = geodesic angle between estimated and true T_delta; translation = distance between where
each maps the demo cloud centroid, both against the nearest yaw-symmetric equivalent of the truth
(`mt3.geometry.symmetry`); "raw" ignores symmetry; "asymmetric" keeps objects without yaw symmetry.
Time: CPU (process) time per call, median over the pairs (1 torch thread, OMP_NUM_THREADS=1).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np
import open3d as o3d
import torch
from rich.console import Console
from rich.table import Table

from mt3.errors import RegistrationFailed
from mt3.geometry.symmetry import symmetric_pose_error
from mt3.perception.learned import DEFAULT_POSE_PATH, LearnedPoseConfig, LearnedPoseEstimator
from mt3.perception.pose import RegistrationPoseEstimator
from mt3.sim.perception_data import PerceptionDataConfig, ViewPair, generate_pairs, procedural_sources
from mt3.sim.randomization import DomainRandomization


def errors(T_est: np.ndarray, pair: ViewPair, symmetric: bool = True) -> tuple[float, float]:
    """(rotation error deg, translation error m at the demo centroid), modulo the object's yaw symmetry
    unless ``symmetric`` is False."""
    return symmetric_pose_error(T_est, pair.T_delta, pair.T_world_obj_demo, pair.symmetry_order if symmetric else 1,
                                pair.points_demo.astype(np.float64).mean(0))


def run(fn, pairs: list[ViewPair]) -> dict[str, dict[str, float]]:
    """Per subset ("all", "asymmetric"): success within 1 cm and 5 deg (and without symmetry), refusals,
    error percentiles of the answered pairs and the median CPU ms per call."""
    rows: dict[str, list[tuple[float, ...]]] = {}
    for p in pairs:
        t0 = time.process_time()
        try:
            T, ok = fn(p.points_demo, p.points_live), True
        except RegistrationFailed:
            T, ok = None, False
        dt = time.process_time() - t0
        r, t = errors(T, p) if ok else (np.inf, np.inf)
        r_raw, t_raw = errors(T, p, symmetric=False) if ok else (np.inf, np.inf)
        row = (r, t, ok, dt, r_raw, t_raw)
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
                  "refused": float(np.mean(~done)), "rot_deg_p50": pct(rot, 50), "rot_deg_p90": pct(rot, 90),
                  "trans_mm_p50": pct(tr * 1e3, 50), "trans_mm_p90": pct(tr * 1e3, 90),
                  "cpu_ms_median": float(np.median(a[:, 3]) * 1e3), "n": len(v)}
    return out


def fpfh_ransac_icp(points_demo: np.ndarray, points_live: np.ndarray, voxel: float = 0.005) -> np.ndarray:
    """Open3D's global registration recipe: voxelise, normals, FPFH, RANSAC on feature matches, then
    point-to-plane ICP. Returns T_delta (4, 4) (6-DoF)."""
    reg = o3d.pipelines.registration
    clouds, feats = [], []
    for pts in (points_demo, points_live):
        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(pts.astype(np.float64))).voxel_down_sample(voxel)
        pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * voxel, max_nn=30))
        feats.append(reg.compute_fpfh_feature(pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=5 * voxel, max_nn=100)))
        clouds.append(pcd)
    gate = 1.5 * voxel
    coarse = reg.registration_ransac_based_on_feature_matching(
        clouds[0], clouds[1], feats[0], feats[1], True, gate, reg.TransformationEstimationPointToPoint(False), 3,
        [reg.CorrespondenceCheckerBasedOnEdgeLength(0.9), reg.CorrespondenceCheckerBasedOnDistance(gate)],
        reg.RANSACConvergenceCriteria(100000, 0.999))
    fine = reg.registration_icp(clouds[0], clouds[1], voxel, coarse.transformation,
                                reg.TransformationEstimationPointToPlane())
    return np.asarray(fine.transformation)


#: Benchmark categories: the core six, articulated ones (where the old regressor refused most) and
#: asymmetric ones with small features.
CATEGORIES = ("mug", "bowl", "drawer", "peg", "hole", "button", "cabinet_door", "box_lid", "knob", "toggle_switch",
              "kettle", "shoe", "key", "cup")


def main(argv: list[str] | None = None) -> dict:
    o3d.utility.set_verbosity_level(o3d.utility.VerbosityLevel.Error)
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--regressor", type=Path, default=DEFAULT_POSE_PATH)
    ap.add_argument("--n-per-category", type=int, default=4)
    ap.add_argument("--pairs-per-object", type=int, default=2)
    ap.add_argument("--instance-seed", type=int, default=0, help="benchmark instances (suite seed)")
    ap.add_argument("--seed", type=int, default=2000, help="view seed (training used >= 10000)")
    ap.add_argument("--worlds", default="home,shifted")
    ap.add_argument("--fallback-below", type=float, default=0.8, help="the cautious row's fallback fitness")
    ap.add_argument("--json", type=Path, default=None)
    args = ap.parse_args(argv)
    torch.set_num_threads(1)
    learned = LearnedPoseEstimator(args.regressor)
    cautious = LearnedPoseEstimator(learned.model, LearnedPoseConfig(fallback_below=args.fallback_below))
    analytic = RegistrationPoseEstimator()
    estimators = {
        "registration only": lambda d, l: analytic.estimate(d, l).T_delta,
        "regressor only": lambda d, l: learned.regress(d, l, k=1)[0],
        "LearnedPoseEstimator (default)": lambda d, l: learned.estimate(d, l).T_delta,
        f"... fallback also below fitness {args.fallback_below}": lambda d, l: cautious.estimate(d, l).T_delta,
        "FPFH + RANSAC + ICP (Open3D)": fpfh_ransac_icp,
    }
    sources = procedural_sources(args.n_per_category, seed=args.instance_seed, categories=CATEGORIES)
    results: dict = {}
    console = Console(width=160)
    for world in args.worlds.split(","):
        cfg = PerceptionDataConfig(views_per_object=2, seed=args.seed, use_robosuite=False,
                                   randomization=DomainRandomization() if world == "shifted" else None)
        for yaw_deg in (45, 180):
            pairs = generate_pairs(cfg, sources, args.pairs_per_object, np.radians(yaw_deg))
            res = {name: run(fn, pairs) for name, fn in estimators.items()}
            results[f"{world}/yaw+-{yaw_deg}"] = res
            table = Table(title=f"{world} world, relative yaw within +-{yaw_deg} deg ({len(pairs)} pairs, "
                                f"instance seed {args.instance_seed}, view seed {args.seed})")
            for col in ("subset", "estimator", "n", "<=1cm & <=5deg", "raw (no symmetry)", "refused",
                        "rot p50/p90 deg", "trans p50/p90 mm", "CPU ms/call (median)"):
                table.add_column(col)
            for subset in ("all", "asymmetric"):
                for name, r in res.items():
                    if subset in r:
                        q = r[subset]
                        table.add_row(subset, name, str(q["n"]), f"{q['within_1cm_5deg']:.3f}",
                                      f"{q['within_1cm_5deg_raw']:.3f}", f"{q['refused']:.3f}",
                                      f"{q['rot_deg_p50']:.1f} / {q['rot_deg_p90']:.1f}",
                                      f"{q['trans_mm_p50']:.1f} / {q['trans_mm_p90']:.1f}", f"{q['cpu_ms_median']:.0f}")
            console.print(table)
            d, r, f = (res[k]["all"] for k in ("LearnedPoseEstimator (default)", "registration only",
                                               "FPFH + RANSAC + ICP (Open3D)"))
            console.print(f"default vs registration: success {d['within_1cm_5deg']:.3f} vs {r['within_1cm_5deg']:.3f}, "
                          f"refused {d['refused']:.3f} vs {r['refused']:.3f}; vs FPFH+RANSAC: "
                          f"{f['cpu_ms_median'] / max(d['cpu_ms_median'], 1e-9):.1f}x faster, success "
                          f"{d['within_1cm_5deg']:.3f} vs {f['within_1cm_5deg']:.3f}")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))
    return results


if __name__ == "__main__":
    main(sys.argv[1:])
