"""Benchmark RegistrationPoseEstimator and VoxelOccupancyEncoder on ray-cast partial views.

    OMP_NUM_THREADS=1 .venv/bin/python benchmarks/pose_registration.py --n 20 --points 2048 [--sim 2]

Scenes: an L-shaped block and a mug-like cylinder with a handle, seen from a camera placed like the
simulator's head camera; the live object is the demo object rotated by a random yaw in the regime
(+-45 or +-180 deg) about its centre and shifted up to 10 cm. Success: <= 5 mm at the object centre
and <= 2 deg. Prints success rates, wall-clock times (median, p90) and CPU time per call (CPU time is the
fairer number on a shared machine; OMP_NUM_THREADS=1 keeps Open3D from spinning idle threads).
`--sim N` adds view pairs of the simulator's objects rendered by MuJoCo; there "ADD-S" (mean distance
of each moved demo point to the nearest truly moved one) also counts symmetric objects (bowl, square
peg/hole/button) as solved when the estimate is one of their equivalent poses.
"""
from __future__ import annotations

import argparse
import time

import numpy as np
import open3d as o3d

from mt3.errors import RegistrationFailed
from mt3.geometry import pointcloud as pc
from mt3.geometry import raycast, se3
from mt3.perception.encoders import VoxelOccupancyEncoder
from mt3.perception.pose import RegistrationConfig, RegistrationPoseEstimator
from mt3.robot.workspace import Workspace

H, W = 240, 320
K = np.array([[300.0, 0.0, 160.0], [0.0, 300.0, 120.0], [0.0, 0.0, 1.0]])
T_WORLD_CAM = raycast.look_at([0.02, 0.0, 0.8], [0.62, 0.0, -0.1])
HOME_SPACE = Workspace((0.35, -0.45, -0.11), (0.90, 0.45, 0.29))   # the scenes' table top


def shapes() -> dict[str, o3d.geometry.TriangleMesh]:
    l_block = o3d.geometry.TriangleMesh.create_box(0.14, 0.04, 0.06) + o3d.geometry.TriangleMesh.create_box(0.04, 0.08, 0.06)
    body = o3d.geometry.TriangleMesh.create_cylinder(0.04, 0.10, resolution=40).translate([0, 0, 0.05])
    handle = o3d.geometry.TriangleMesh.create_box(0.03, 0.012, 0.06).translate([0.04, -0.006, 0.02])
    return {"l_block": l_block, "mug": body + handle}


def view(mesh, T_world_obj, rng, n_points):
    depth = raycast.raycast_depth([raycast.place(mesh, T_world_obj)], K, T_WORLD_CAM, H, W)
    depth = np.where(depth > 0, depth + rng.normal(0.0, 0.001, depth.shape), 0.0).astype(np.float32)
    pts = pc.depth_to_points_world(depth, K, T_WORLD_CAM)
    return pts[rng.choice(len(pts), n_points, replace=len(pts) < n_points)]


def sim_pairs_benchmark(n_per_category: int, pairs_per_object: int) -> None:
    """Pairs of MuJoCo head-camera views of the simulator's objects (exact masks, depth noise)."""
    from scipy.spatial import cKDTree

    from mt3.sim import perception_data

    cfg = perception_data.PerceptionDataConfig(n_per_category=n_per_category, use_robosuite=False,
                                               mask_noise_px=0, width=640, height=480, randomization=None)
    sources = perception_data.procedural_sources(n_per_category, seed=0)   # benchmark instances, home camera
    for regime in (45.0, 180.0):
        est = RegistrationPoseEstimator(RegistrationConfig(yaw_range_deg=regime))
        rows: dict[str, list] = {}
        for pair in perception_data.generate_pairs(cfg, sources, pairs_per_object, np.deg2rad(regime)):
            demo = pc.voxel_downsample(pc.remove_outliers(pair.points_demo), 0.005)
            live = pc.voxel_downsample(pc.remove_outliers(pair.points_live), 0.005)
            c = demo.mean(axis=0).astype(np.float64)
            c0 = time.process_time()
            try:
                res = est.estimate(demo, live)
            except RegistrationFailed:
                rows.setdefault(pair.object_id.split("-")[0], []).append((False, False, True, time.process_time() - c0))
                continue
            cpu = time.process_time() - c0
            t_err = np.linalg.norm(se3.apply(res.T_delta, c[None]) - se3.apply(pair.T_delta, c[None]))
            r_err = se3.rotation_distance(res.T_delta, pair.T_delta)
            truth = se3.apply(pair.T_delta, demo.astype(np.float64))
            adds = cKDTree(truth).query(se3.apply(res.T_delta, demo.astype(np.float64)))[0].mean()
            rows.setdefault(pair.object_id.split("-")[0], []).append(
                (t_err <= 0.005 and r_err <= np.deg2rad(2.0), adds <= 0.005, False, cpu))
        for cat, r in rows.items():
            a = np.array(r, dtype=float)
            print(f"sim yaw +-{regime:.0f} deg  {cat:8s}  pose ok {int(a[:, 0].sum())}/{len(a)}  "
                  f"ADD-S<=5mm {int(a[:, 1].sum())}/{len(a)}  refused {int(a[:, 2].sum())}  "
                  f"CPU median {np.median(a[:, 3]) * 1000:.1f} ms")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=20, help="scenes per shape and regime")
    ap.add_argument("--points", type=int, default=2048, help="points per cloud")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--sim", type=int, default=0, metavar="N",
                    help="also run N instances per simulator category (3 view pairs each)")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    encoder = VoxelOccupancyEncoder(HOME_SPACE)
    enc_times = []
    for regime in (45.0, 180.0):
        est = RegistrationPoseEstimator(RegistrationConfig(yaw_range_deg=regime))
        for name, mesh in shapes().items():
            ok, times, cpu, refused = 0, [], [], 0
            for _ in range(args.n):
                T_demo = se3.make_4dof(rng.uniform(0.5, 0.75), rng.uniform(-0.25, 0.25), 0.03, rng.uniform(-np.pi, np.pi))
                c = T_demo[:3, 3]
                yaw = np.deg2rad(rng.uniform(-regime, regime))
                T_delta = se3.compose(se3.make_4dof(rng.uniform(-0.1, 0.1), rng.uniform(-0.1, 0.1), 0.0, 0.0),
                                      se3.make_4dof(*c, 0.0), se3.make_4dof(0, 0, 0, yaw), se3.make_4dof(*(-c), 0.0))
                demo = view(mesh, T_demo, rng, args.points)
                live = view(mesh, se3.compose(T_delta, T_demo), rng, args.points)
                t0 = time.perf_counter()
                encoder.encode(live)
                enc_times.append(time.perf_counter() - t0)
                t0, c0 = time.perf_counter(), time.process_time()
                try:
                    res = est.estimate(demo, live)
                except RegistrationFailed:
                    refused += 1
                    continue
                finally:
                    times.append(time.perf_counter() - t0)
                    cpu.append(time.process_time() - c0)
                t_err = np.linalg.norm(se3.apply(res.T_delta, c[None]) - se3.apply(T_delta, c[None]))
                r_err = se3.rotation_distance(res.T_delta, T_delta)
                ok += int(t_err <= 0.005 and r_err <= np.deg2rad(2.0))
            ms, cpu_ms = np.array(times) * 1000.0, np.array(cpu) * 1000.0
            print(f"yaw +-{regime:.0f} deg  {name:8s}  success {ok}/{args.n}  refused {refused}  "
                  f"wall median {np.median(ms):.1f} ms  p90 {np.percentile(ms, 90):.1f} ms  "
                  f"CPU median {np.median(cpu_ms):.1f} ms")
    ems = np.array(enc_times) * 1000.0
    print(f"VoxelOccupancyEncoder ({args.points} points): median {np.median(ems):.2f} ms  p90 {np.percentile(ems, 90):.2f} ms")
    if args.sim:
        sim_pairs_benchmark(args.sim, 3)


if __name__ == "__main__":
    main()
