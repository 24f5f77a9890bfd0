"""DemoStore benchmark: bytes per demo, add latency, and skill-filtered search latency vs. store size.

Run: `.venv/bin/python benchmarks/store.py` (about 2-4 minutes; `--quick` stops at 10,000 demos).
Targets (issue 2): <= 150 KB per 640x480 RGB-D demo with 150 poses, add <= 20 ms, search <= 5 ms at 10,000.

Bytes and add latency use distinct, realistic 640x480 demos (tilted-camera smooth depth, textured
noisy RGB, a spherical-object blob mask, 150 poses, 32-float sim state). Search sizes 100 .. 100,000
are filled with `add_many` of small demos (search reads only the id/skill/embedding columns, so
image size does not change it) with random 128-d embeddings over 20 skills.
"""
from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from rich.console import Console
from rich.table import Table

from mt3.data import DemoStore, codec
from mt3.data.synthetic import synthetic_demo

SIZES = (100, 1_000, 10_000, 100_000)
N_SKILLS = 20
DIM = 128
SKILLS = [f"skill {k:02d} object" for k in range(N_SKILLS)]


def ms(seconds: float) -> str:
    return f"{seconds * 1e3:.2f} ms"


def bench_bytes_and_add(root: Path, rgb_format: str, n_demos: int, rng: np.random.Generator) -> dict[str, float]:
    demos = [synthetic_demo(rng, height=480, width=640, n=150, skill=SKILLS[i % N_SKILLS]) for i in range(n_demos)]
    store = DemoStore(root / f"bytes-{rgb_format}", rgb_format=rgb_format)
    store.add(demos[0], embedding=rng.normal(size=DIM))  # warm-up (first commit opens files)
    times, cpu = [], []
    for demo in demos[1:]:
        t0, c0 = time.perf_counter(), time.process_time()
        store.add(demo, embedding=rng.normal(size=DIM), encoder="bench")
        times.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    report = store.compact()
    d = demos[1]
    parts = {"rgb": len(codec.encode_rgb(d.rgb, rgb_format, store.jpeg_quality)), "depth": len(codec.encode_depth(d.depth)),
             "mask": len(codec.encode_mask(d.mask)), "points": d.points_world(store.voxel_size).nbytes,
             "poses": d.n * 12 * 8}
    return {"before": report["bytes_before"] / n_demos, "after": report["bytes_after"] / n_demos,
            "files_before": report["files_before"], "files_after": report["files_after"],
            "add_median": statistics.median(times), "add_p90": float(np.quantile(times, 0.9)),
            "add_cpu": statistics.median(cpu), **parts}


def bench_search(root: Path, sizes: tuple[int, ...], rng: np.random.Generator, n_queries: int = 200) -> list[dict]:
    small = [synthetic_demo(rng, height=12, width=16, n=2, skill=s, with_sim_state=False) for s in SKILLS]
    store = DemoStore(root / "search")
    rows, results = 0, []
    for size in sizes:
        fill_t0 = time.perf_counter()
        while rows < size:
            batch = min(5_000, size - rows)
            demos = [small[(rows + i) % N_SKILLS] for i in range(batch)]
            store.add_many(demos, embeddings=rng.normal(size=(batch, DIM)).astype(np.float32), encoder="bench")
            rows += batch
        fill_s = time.perf_counter() - fill_t0
        t0 = time.perf_counter()
        store.search(rng.normal(size=DIM), skill=SKILLS[0], k=5)  # cold: loads the mirror
        cold = time.perf_counter() - t0
        queries = rng.normal(size=(n_queries, DIM))
        times, times_all, cpu = [], [], []
        for q in queries:
            t0, c0 = time.perf_counter(), time.process_time()
            hits = store.search(q, skill=SKILLS[int(rng.integers(N_SKILLS))], k=5)
            times.append(time.perf_counter() - t0)
            cpu.append(time.process_time() - c0)
        for q in queries[:50]:
            t0 = time.perf_counter()
            store.search(q, k=5)
            times_all.append(time.perf_counter() - t0)
        assert len(hits) == 5
        t0 = time.perf_counter()
        version_checks = 100
        for _ in range(version_checks):
            store.version
        results.append({"size": size, "median": statistics.median(times), "p90": float(np.quantile(times, 0.9)),
                        "cpu": statistics.median(cpu),
                        "unfiltered": statistics.median(times_all), "cold": cold, "fill": fill_s,
                        "version": (time.perf_counter() - t0) / version_checks})
        print(f"  search at {size:,} demos done (fill {fill_s:.1f} s)", file=sys.stderr, flush=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="search sizes up to 10,000 only")
    parser.add_argument("--demos", type=int, default=30, help="640x480 demos for bytes/add latency")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()
    rng = np.random.default_rng(args.seed)
    sizes = SIZES[:3] if args.quick else SIZES
    console = Console(width=120)
    t_start, load_start = time.perf_counter(), os.getloadavg()[0]
    with tempfile.TemporaryDirectory(prefix="mt3-store-bench-") as tmp:
        root = Path(tmp)
        per_format = {fmt: bench_bytes_and_add(root, fmt, args.demos, rng) for fmt in ("jpeg", "png")}
        search = bench_search(root, sizes, rng)

    table = Table(title=f"DemoStore benchmark (640x480 RGB-D, 150 poses; {args.demos} demos; {N_SKILLS} skills; "
                        f"{DIM}-d embeddings)")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("target", justify="right")
    for fmt, r in per_format.items():
        label = "RGB JPEG q90 (default)" if fmt == "jpeg" else "RGB PNG (lossless)"
        table.add_row(f"bytes/demo, {label}, after compact()", f"{r['after'] / 1024:.1f} KB", "<= 150 KB" if fmt == "jpeg" else "")
        table.add_row(f"bytes/demo, {label}, before compact()", f"{r['before'] / 1024:.1f} KB", "")
        table.add_row(f"  parts: rgb / depth / mask / points / poses",
                      " / ".join(f"{r[k] / 1024:.1f}" for k in ("rgb", "depth", "mask", "points", "poses")) + " KB", "")
        table.add_row(f"  files before -> after compact()", f"{r['files_before']} -> {r['files_after']}", "")
        table.add_row(f"add latency, {label} (wall median / p90 / CPU median)",
                      f"{ms(r['add_median'])} / {ms(r['add_p90'])} / {ms(r['add_cpu'])}",
                      "<= 20 ms" if fmt == "jpeg" else "")
    for r in search:
        target = "<= 5 ms" if r["size"] == 10_000 else ""
        table.add_row(f"search k=5 filtered by skill, {r['size']:,} demos (wall median / p90 / CPU median)",
                      f"{ms(r['median'])} / {ms(r['p90'])} / {ms(r['cpu'])}", target)
        table.add_row(f"  unfiltered search / mirror reload / version check",
                      f"{ms(r['unfiltered'])} / {ms(r['cold'])} / {ms(r['version'])}", "")
    console.print(table)
    console.print(f"total benchmark time {time.perf_counter() - t_start:.0f} s; {os.cpu_count()} CPUs, "
                  f"load average {load_start:.1f} at start, {os.getloadavg()[0]:.1f} at end (wall times inflate under load)")


if __name__ == "__main__":
    main()
