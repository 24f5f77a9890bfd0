"""Decision latency of MT3: language + hierarchical retrieval + pose estimation, per store size.

Times `PhasedPolicy.reset` of the MT3 policy (skill matching, ground-truth segmentation and
back-projection, geometry embedding, skill-filtered cosine search, reading the retrieved demo,
registration and trajectory transfer); rendering and motion planning are excluded.
Demos are synthetic: ray-cast RGB-D of box / prism objects (about 2,000 object pixels) at random
4-DoF poses, spread over many micro skills, in a fresh DemoStore per size. Timings are steady
state: the first query is a warm-up and each skill's target noun has been looked up once.
Failed decisions (e.g. RegistrationFailed) are timed too and counted by type. Wall-clock and process
CPU time are both reported (the CPU figure is the fairer one on a shared, oversubscribed machine).

    .venv/bin/python benchmarks/decision_latency.py --sizes 10 1000 10000 --queries 30
"""
from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
from synthetic_rgbd import SPACE, Camera, box_object, cylinder_object, make_demo, make_observation  # noqa: E402

from mt3.api import default_components  # noqa: E402
from mt3.data.demo import Demo  # noqa: E402
from mt3.data.store import DemoStore  # noqa: E402
from mt3.geometry import se3  # noqa: E402
from mt3.policies.mt3 import make_mt3_policy  # noqa: E402
from mt3.retrieval.language import describe  # noqa: E402

VERBS = ["pick up", "open", "close", "push", "press", "lift", "twist", "shake", "pull", "reorient"]
NOUNS = ["mug", "box", "drawer", "bowl", "kettle", "bottle", "jar", "toaster", "lamp", "shoe", "plate", "pan",
         "tray", "shelf", "knob", "button", "cup", "can", "teapot", "basket"]
CAMERA = Camera(width=320, height=240, f=330.0)


def _skills(n: int) -> list[str]:
    verbs = [v for v in VERBS if v != "lift"]  # "lift X" is a synonym of "pick up X"
    return [f"{v} {o}" for o in NOUNS for v in verbs][:n]


def _instances() -> list:
    return [box_object((0.08, 0.06, 0.07)), box_object((0.12, 0.08, 0.10)), box_object((0.07, 0.07, 0.15)),
            box_object((0.16, 0.10, 0.06)), cylinder_object(0.04, 0.12), cylinder_object(0.055, 0.09)]


def _random_pose(rng: np.random.Generator) -> np.ndarray:
    return se3.make_4dof(rng.uniform(0.52, 0.68), rng.uniform(-0.12, 0.12), 0.0, rng.uniform(-np.pi / 4, np.pi / 4))


def build_store(path: Path, n_demos: int, rng: np.random.Generator, encoder, pool_size: int = 48):
    """A store of n_demos over max(2, n_demos // 50) skills; scenes come from a pool of rendered demos."""
    skills = _skills(max(2, min(len(VERBS[:-1]) * len(NOUNS), n_demos // 50)))
    instances = _instances()
    pool = []
    for i in range(pool_size):
        parts = instances[i % len(instances)]
        T = _random_pose(rng)
        demo = make_demo("pick up mug", "mug", parts, T, CAMERA)
        pool.append((parts, T, demo, encoder.encode(demo.points_world())))
    store = DemoStore(path)
    rows, embs, keys, pool_of = [], [], [], {}
    for i in range(n_demos):
        skill = skills[i % len(skills)]
        parts, T, base, emb = pool[(i // len(skills) + i) % pool_size]
        noun = skill.split()[-1]
        demo = Demo(description=describe(skill), skill=skill, object_name=noun, rgb=base.rgb,
                    depth=base.depth, mask=base.mask, K=base.K, T_world_cam=base.T_world_cam,
                    T_world_ee=base.T_world_ee, gripper=base.gripper, metadata={"source": "bench"})
        rows.append(demo)
        embs.append(emb)
        keys.append((skill, (i // len(skills) + i) % pool_size))
        if len(rows) == 500 or i == n_demos - 1:
            ids = store.add_many(rows, embeddings=embs, encoder=encoder.name)
            pool_of.update(zip(ids, (p for _, p in keys[-len(ids):])))
            rows, embs = [], []
    return store, skills, pool, keys, pool_of


def run(sizes: list[int], n_queries: int, seed: int) -> list[dict]:
    components = default_components(workspace=SPACE)
    encoder = components["encoder"]
    results = []
    for n in sizes:
        rng = np.random.default_rng(seed)
        with tempfile.TemporaryDirectory() as tmp:
            t = time.perf_counter()
            store, skills, pool, keys, pool_of = build_store(Path(tmp) / "store", n, rng, encoder)
            build_s = time.perf_counter() - t
            policy = make_mt3_policy(store, **components)
            retriever = policy.alignment.retrieval.retriever
            for skill in skills:  # steady state: each skill's target noun looked up once (cached per skill)
                retriever.object_name(skill)
            stored = sorted(set(keys))
            queries = []
            for q in range(n_queries + 1):
                skill, p = stored[rng.integers(len(stored))]
                parts, T_demo, _, _ = pool[p]
                T_delta = se3.make_4dof(*rng.uniform(-0.03, 0.03, 2), 0.0, rng.uniform(-0.3, 0.3))
                scene = {skill.split()[-1]: (parts, T_delta @ T_demo),
                         "distractor_0": (box_object((0.05, 0.05, 0.05), False), se3.make_4dof(0.45, 0.3, 0.0, 0.3))}
                queries.append((describe(skill), make_observation(scene, CAMERA), T_delta @ T_demo, p))
            decision, cpu, stages, failures, errors, same_instance = [], [], {}, {}, [], 0
            for q, (command, obs, T_world_obj, p_query) in enumerate(queries):
                t, c = time.perf_counter(), time.process_time()
                try:
                    plan = policy.reset(obs, command)
                except Exception as exc:  # noqa: BLE001 - counted and reported by type (and timed)
                    if q > 0:
                        decision.append(time.perf_counter() - t)
                        cpu.append(time.process_time() - c)
                        failures[type(exc).__name__] = failures.get(type(exc).__name__, 0) + 1
                    continue
                dt, dc = time.perf_counter() - t, time.process_time() - c
                if q == 0:
                    continue  # warm-up (first search loads the store's embedding mirror)
                decision.append(dt)
                cpu.append(dc)
                # Error of T_delta against the truth for the demo actually retrieved.
                p = pool_of[plan.demo_id]
                same_instance += pool[p][0] is pool[p_query][0]
                T_true = T_world_obj @ se3.inverse(pool[p][1])
                errors.append(float(se3.translation_distance(plan.T_delta, T_true)))
                for k, v in plan.timings.items():
                    stages.setdefault(k, []).append(v)
            ms = np.array(decision) * 1000
            row = {"n_demos": n, "n_skills": len(skills), "queries": len(ms), "failures": failures,
                   "median_ms": float(np.median(ms)), "p90_ms": float(np.percentile(ms, 90)),
                   "cpu_median_ms": float(np.median(cpu) * 1000),
                   "stage_median_ms": {k: float(np.median(v) * 1000) for k, v in stages.items()},
                   "median_T_delta_error_mm": float(np.median(errors) * 1000) if errors else None,
                   "same_instance_retrieved": same_instance, "build_store_s": build_s}
            results.append(row)
            print(json.dumps(row), flush=True)
    return results


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", type=int, nargs="+", default=[10, 1000, 10000])
    parser.add_argument("--queries", type=int, default=30)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--json", type=Path, default=None, help="also write the results here")
    args = parser.parse_args()
    results = run(args.sizes, args.queries, args.seed)
    stage_names = ["language", "segment", "embed", "retrieve", "pose"]
    print("\n| demos | skills | median ms | p90 ms | CPU median ms | "
          + " | ".join(f"{s} ms" for s in stage_names) + " | failures |")
    print("|---:|---:|---:|---:|---:|" + "---:|" * len(stage_names) + "---:|")
    for r in results:
        st = " | ".join(f"{r['stage_median_ms'].get(s, float('nan')):.1f}" for s in stage_names)
        head = f"| {r['n_demos']} | {r['n_skills']} | {r['median_ms']:.1f} | {r['p90_ms']:.1f} | {r['cpu_median_ms']:.1f}"
        print(f"{head} | {st} | {sum(r['failures'].values())} |")
    if args.json:
        args.json.write_text(json.dumps(results, indent=2))


if __name__ == "__main__":
    main()
