"""Does BC learn? MT-ACT+ and BC-BC trained on 1, 5, 20 and 50 scripted demos of one micro skill.

Each regime is one `mt3 bench` run (`run_bench`) on "pick up mug" over its seen instances (1 instance for
one demo, else 5 with demos spread evenly): it records the demos, trains every BC method on exactly
those demos with the recipe given (an epoch budget, early stopping on held-out demos, the best weights
kept), and evaluates each method on fresh scenes of the same seen instances (seeds the demos did not
use), ~`--episodes` per regime. MT3 runs beside them from the same demos, as the reference. Prints the
success curve with Wilson intervals, the gradient steps each policy took and the training time of
this invocation (a regime resumed from its checkpoints only re-reads them), and the offline closed-loop
check of each regime's alignment policy (`mt3.policies.bc.alignment_check`: does it reach its own goals
from its own start distribution, with a perfect controller? does its first step turn towards the goal's
yaw?); writes `<out>/bc_sanity.json` and `<out>/bc_sanity.png`.

    .venv/bin/python benchmarks/bc_sanity.py                            # 1, 5, 20, 50 demos, seed 0
    .venv/bin/python benchmarks/bc_sanity.py --demos 1 5 --episodes 10  # a quicker look
"""
from __future__ import annotations

import argparse
import json
import math
import os
import time
from pathlib import Path

SKILL = "pick up mug"
SEEN = (0, 1, 2, 3, 5)   # the suite's seen instance indices (every fifth, 4, is unseen)


def regime(n_demos: int, args: argparse.Namespace):
    """The BenchConfig of one regime: n_demos over the seen instances, ~args.episodes rollouts."""
    from mt3.eval.runner import BenchConfig

    indices = SEEN[:1] if n_demos < len(SEEN) else SEEN
    if n_demos % len(indices):
        raise SystemExit(f"--demos {n_demos}: use 1 or a multiple of {len(SEEN)} (demos are spread over the instances)")
    recipe = {"size": args.size, "epochs": args.epochs, "steps": args.max_steps, "min_steps": args.min_steps,
              "patience": args.patience,
              "val_fraction": args.val_fraction if n_demos > 1 else 0.0, "eval_every": args.eval_every,
              "trajectories_per_demo": args.trajectories}
    return BenchConfig(name=f"bc-sanity-s{args.seed}-{n_demos}", seed=args.seed, methods=("mt3", *args.methods),
                       skills=(SKILL,), indices=indices, demos_per_task=n_demos // len(indices),
                       rollouts=math.ceil(args.episodes / len(indices)), bc=recipe, out=str(args.out), workers=1,
                       resume=args.resume)


def seen_success(results: dict) -> dict[str, tuple[int, int]]:
    """{method: (successes, episodes)} over the seen tasks of a run's results.json."""
    from mt3.eval.experiment_report import success_counts

    return {m: tuple(cells["seen"]) for m, cells in success_counts(results["episodes"]).items()}


def training_summary(run_dir: Path) -> dict[str, dict]:
    """Per trained policy: steps, budget, best step and its validation loss (from the saved checkpoints)."""
    from mt3.perception.models.checkpoint import load_checkpoint

    out = {}
    for path in sorted((run_dir / "checkpoints" / "policies").glob("*.pt")):
        meta = load_checkpoint(path)["metadata"]
        out[path.stem] = {k: meta.get(k) for k in ("n_demos", "n_val_demos", "n_samples", "steps", "budget",
                                                      "best_step", "best_val")}
    return out


def alignment_check(run_dir: Path, n: int) -> dict | None:
    """The offline closed-loop check (`mt3.policies.bc.alignment_check`) of the regime's alignment policy
    on its held-out demos (its training demos when none were held out); None without one."""
    from mt3.data.store import DemoStore
    from mt3.policies.bc.alignment_check import check_alignment, summarise, turns_towards_goal
    from mt3.policies.bc.model import BCModel
    from mt3.policies.bc.train import load_sources, split_demos
    from mt3.retrieval.text_embedding import TextEmbedder

    path = run_dir / "checkpoints" / "policies" / "alignment.pt"
    if not path.is_file():
        return None
    model = BCModel.from_pretrained(path, device="cpu").eval()
    sources = load_sources(DemoStore(run_dir / "store", create=False), None, model.config.cloud_voxel_m)
    train, val = split_demos(sources, model.config.val_fraction, model.config.seed)
    embedder = TextEmbedder()
    return {"demos": "held out" if val else "training",
            **summarise(check_alignment(model, val or train, embedder, n=n, seed=model.config.seed)),
            "turns_towards_goal": turns_towards_goal(model, val or train, embedder, seed=model.config.seed)}


def plot(rows: list[dict], methods: list[str], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mt3.eval.experiment_report import errorbar
    from mt3.eval.stats import wilson_interval

    fig, ax = plt.subplots(figsize=(5, 3.5))
    for method in methods:
        errorbar(ax, [r["demos"] for r in rows], [wilson_interval(*r["success"][method]) for r in rows], label=method)
    ax.set_xscale("log")
    ax.set_xticks([r["demos"] for r in rows], [str(r["demos"]) for r in rows])
    ax.axhline(70, color="grey", ls=":", lw=1)
    ax.set(xlabel=f"demos of '{SKILL}'", ylabel="success on seen instances (%)", ylim=(-5, 105))
    ax.legend()
    fig.tight_layout()
    fig.savefig(path, dpi=120)


def parse_args(argv: list[str] | None = None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--demos", type=int, nargs="+", default=[1, 5, 20, 50])
    parser.add_argument("--methods", nargs="+", default=["mtact", "bc-bc"])
    parser.add_argument("--episodes", type=int, default=20, help="evaluation episodes per method and regime")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--size", default="cpu", help="BC network preset (tiny, cpu, act)")
    parser.add_argument("--epochs", type=float, default=30.0, help="budget in passes over the training samples")
    parser.add_argument("--max-steps", type=int, default=6000, help="cap on gradient steps per policy")
    parser.add_argument("--min-steps", type=int, default=1000, help="floor on gradient steps per policy")
    parser.add_argument("--patience", type=int, default=6, help="validations without improvement before stopping")
    parser.add_argument("--eval-every", type=int, default=100)
    parser.add_argument("--val-fraction", type=float, default=0.2)
    parser.add_argument("--trajectories", type=int, default=20, help="synthetic alignment trajectories per demo")
    parser.add_argument("--out", type=Path, default=Path("runs/bc_sanity"))
    parser.add_argument("--resume", action="store_true", help="keep finished regimes' runs (same settings)")
    return parser.parse_args(argv)


def main() -> None:
    args = parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    from mt3.eval.experiment_report import percent
    from mt3.eval.runner import run_bench
    from mt3.eval.stats import wilson_interval

    args.out.mkdir(parents=True, exist_ok=True)
    rows = []
    for n in args.demos:
        config = regime(n, args)
        cpu0, t0 = time.process_time(), time.perf_counter()
        run_dir = run_bench(config)
        results = json.loads((run_dir / "results.json").read_text())
        phase = results["config"]["execution"]["phase_s"]
        rows.append({"demos": n, "success": seen_success(results), "training_s": phase.get("training"),
                     "run_wall_s": round(time.perf_counter() - t0, 1), "run_cpu_s": round(time.process_time() - cpu0, 1),
                     "policies": training_summary(run_dir), "alignment_check": alignment_check(run_dir, args.episodes),
                     "run": str(run_dir)})
        print(f"{n} demos: " + ", ".join(f"{m} {s}/{k}" for m, (s, k) in rows[-1]["success"].items())
              + f"; training {phase.get('training', 0):.0f} s", flush=True)
    methods = ["mt3", *args.methods]
    print(f"\n'{SKILL}', seed {args.seed}, BC recipe {config.bc}")
    print("| demos | " + " | ".join(methods) + " | BC steps (full / alignment / interaction) | training (s, this run) "
          "| alignment check: reached, final mm / deg (median) |")
    print("|---|" + "---|" * len(methods) + "---|---|---|")
    for row in rows:
        cells = [percent(wilson_interval(*row["success"][m])) for m in methods]
        steps = " / ".join(str(row["policies"].get(p, {}).get("steps", "-")) for p in ("full", "alignment", "interaction"))
        check = row["alignment_check"]
        checked = "-" if check is None else (f"{check['reached']:.0%} of {check['n']}, "
                                             f"{check['final_mm_median']:.0f} / {check['final_deg_median']:.0f}")
        print(f"| {row['demos']} | " + " | ".join(cells) + f" | {steps} | {row['training_s'] or 0:.0f} | {checked} |")
    for row in rows:
        if row["alignment_check"] is not None:
            turns = row["alignment_check"]["turns_towards_goal"]
            print(f"{row['demos']} demos: the alignment policy's first step turns towards the goal's yaw in "
                  + ", ".join(f"{share:.0%} from {100 * h:.0f} cm above it" for h, share in turns.items())
                  + " (chance: 50%)")
    (args.out / "bc_sanity.json").write_text(json.dumps({"skill": SKILL, "seed": args.seed, "recipe": config.bc,
                                                         "rows": rows}, indent=1))
    plot(rows, methods, args.out / "bc_sanity.png")
    print(f"wrote {args.out / 'bc_sanity.json'}, {args.out / 'bc_sanity.png'}")


if __name__ == "__main__":
    main()
