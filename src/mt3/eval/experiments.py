"""The paper's controlled experiments (Fig. 4): dataset size and dataset diversity, all five methods on the
same demos.

An experiment is a `Protocol`: micro skills, instances and a list of `Regime`s. Each regime is one bench
run (`run_bench`, so the bench's worker pool or a Ray cluster, and its journal): the run records the
regime's scripted demos, trains every BC method on exactly those demos with the protocol's recipe, and
evaluates MT3 and the four BC methods on fresh scenes (target yaw over +-180 deg). Regimes are run with
`resume`, so a killed experiment goes on where it stopped, and a finished regime is only re-read.

    size:      4 micro skills x (3 seen + 2 unseen tasks), 1, 3, 5, 10, 20 and 50 demos per seen task
    diversity: 10 micro skills, 150 demos in all over 10, 30 and 50 seen tasks (15, 5, 3 per task), 2 unseen
               tasks per micro skill

Each has a "full" preset (the paper's protocol; BC trains on CUDA when there is one) and a "cpu" preset
(fewer regimes and demos, the tiny network) sized for 2 cores. Outputs: `mt3.eval.experiment_report`.
"""
from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Callable

from mt3.errors import ConfigError

#: Every method of the comparison (paper, Fig. 2B).
METHODS = ("mt3", "mtact", "bc-bc", "bc-ret", "ret-bc")
SEEN_INDICES = (0, 1, 2, 3, 5)    # the suite's seen instances in order (mt3.tasks.suite.split_indices)
UNSEEN_INDICES = (4, 9)

#: The paper's size experiment: articulated, deformable, scooping and insertion. The zipper pouch is the
#: closest deformable substitute here (a slider on a fabric-like pouch; the cloth is a hinged stand-in).
SIZE_SKILLS = ("open drawer", "unzip zipper pouch", "scoop sugar from bowl", "insert peg into hole")
DIVERSITY_SKILLS = ("pick up mug", "open drawer", "close drawer", "press button", "push box forward",
                    "turn on faucet", "place mug in bowl", "stack block on notepad", "hang ring on hook rack",
                    "insert peg into hole")


@dataclass(frozen=True)
class Regime:
    """One data regime: `demos_per_task` demos on each of `tasks_per_skill` seen tasks per micro skill."""

    demos_per_task: int
    tasks_per_skill: int

    def __post_init__(self) -> None:
        if self.demos_per_task < 1 or not 1 <= self.tasks_per_skill <= len(SEEN_INDICES):
            raise ConfigError(f"a regime needs >= 1 demo per task and 1..{len(SEEN_INDICES)} seen tasks per "
                              f"micro skill, got {self.demos_per_task} and {self.tasks_per_skill}")

    @property
    def label(self) -> str:
        return f"{self.tasks_per_skill}x{self.demos_per_task}"


@dataclass(frozen=True)
class Protocol:
    """An experiment: its micro skills, regimes and evaluation. `axis`: what Fig. 4A plots success against
    ("demos per task" or "tasks"). `bc`: the BC recipe (`BenchConfig.bc`)."""

    name: str
    preset: str
    skills: tuple[str, ...]
    regimes: tuple[Regime, ...]
    axis: str
    bc: dict[str, Any] = field(default_factory=dict)
    unseen: tuple[int, ...] = UNSEEN_INDICES
    rollouts: int = 3
    yaw_range_deg: float = 180.0
    max_steps: int = 900

    def n_tasks(self, regime: Regime) -> int:
        """Seen tasks of a regime."""
        return regime.tasks_per_skill * len(self.skills)

    def x(self, regime: Regime) -> int:
        """The regime's position on the Fig. 4A axis."""
        return regime.demos_per_task if self.axis == "demos per task" else self.n_tasks(regime)


#: BC recipes (BenchConfig.bc): the paper's (ACT's network, 1,000 synthetic alignment trajectories per
#: demo, a long epoch budget with early stopping) and the 2-core one (the tiny network, a short budget).
FULL_BC = {"size": "act", "trajectories_per_demo": 1000, "epochs": 50.0, "steps": 100_000, "min_steps": 5000,
           "val_fraction": 0.1, "patience": 10, "eval_every": 500}
CPU_BC = {"size": "tiny", "trajectories_per_demo": 20, "epochs": 20.0, "steps": 1500, "min_steps": 500,
          "val_fraction": 0.2, "patience": 5, "eval_every": 100}


def _diversity(tasks_per_skill: tuple[int, ...], total: int, skills: tuple[str, ...]) -> tuple[Regime, ...]:
    return tuple(Regime(total // (k * len(skills)), k) for k in tasks_per_skill)


PROTOCOLS: dict[tuple[str, str], Protocol] = {
    ("size", "full"): Protocol("size", "full", SIZE_SKILLS, tuple(Regime(d, 3) for d in (1, 3, 5, 10, 20, 50)),
                               "demos per task", FULL_BC),
    ("size", "cpu"): Protocol("size", "cpu", SIZE_SKILLS, (Regime(1, 3), Regime(5, 3)), "demos per task", CPU_BC),
    ("diversity", "full"): Protocol("diversity", "full", DIVERSITY_SKILLS, _diversity((1, 3, 5), 150, DIVERSITY_SKILLS),
                                    "tasks", FULL_BC),
    # 30 demos in all over 10 and 30 tasks (3 and 1 per task)
    ("diversity", "cpu"): Protocol("diversity", "cpu", DIVERSITY_SKILLS, _diversity((1, 3), 30, DIVERSITY_SKILLS),
                                   "tasks", CPU_BC),
}
EXPERIMENTS = tuple(dict.fromkeys(name for name, _ in PROTOCOLS))
PRESETS = tuple(dict.fromkeys(preset for _, preset in PROTOCOLS))


def protocol(name: str, preset: str = "cpu", **changes: Any) -> Protocol:
    """The named experiment's protocol under a preset, with `changes` (Protocol fields) applied."""
    if (name, preset) not in PROTOCOLS:
        raise ConfigError(f"unknown experiment {name!r} / preset {preset!r}; experiments: {', '.join(EXPERIMENTS)}; "
                          f"presets: {', '.join(PRESETS)}")
    return dataclasses.replace(PROTOCOLS[(name, preset)], **changes)


def regime_config(proto: Protocol, regime: Regime, seed: int, out: Path, methods: tuple[str, ...] = METHODS,
                  workers: int = 1, ray_address: str | None = None):
    """The BenchConfig of one regime: its demos, every method trained and evaluated on them."""
    from mt3.eval.runner import BenchConfig

    return BenchConfig(name=f"{proto.name}-{regime.label}", seed=seed, methods=methods, skills=proto.skills,
                       indices=SEEN_INDICES[:regime.tasks_per_skill] + proto.unseen,
                       demos_per_task=regime.demos_per_task, rollouts=proto.rollouts,
                       yaw_range_deg=proto.yaw_range_deg, max_steps=proto.max_steps, bc=proto.bc, out=str(out / "regimes"),
                       workers=workers, ray_address=ray_address, resume=True)


def regime_result(proto: Protocol, regime: Regime, results: dict[str, Any]) -> dict[str, Any]:
    """One regime's row of results.json: {method: {split: [successes, episodes]}} and its sizes."""
    from mt3.eval.experiment_report import success_counts

    return {"regime": regime.label, "x": proto.x(regime), "demos_per_task": regime.demos_per_task,
            "n_tasks": proto.n_tasks(regime), "n_demos": results["config"].get("n_demos"),
            "success": success_counts(results["episodes"]), "wall_time_s": results["config"].get("wall_time_s"),
            "phase_s": results["config"].get("execution", {}).get("phase_s")}


def run_experiment(proto: Protocol, seed: int = 0, out: str | Path = "runs/experiments", name: str | None = None,
                   methods: tuple[str, ...] = METHODS, workers: int = 1, ray_address: str | None = None,
                   progress: Callable[[str, int], Any] | None = None) -> Path:
    """Run (or go on with) every regime of `proto`; write `out/<name>/` (default name: "<experiment>-<preset>-s<seed>")
    with results.json, the Fig. 4 plots and summary.md. Returns that directory."""
    from mt3.eval.experiment_report import write_experiment
    from mt3.eval.runner import run_bench

    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"unknown method(s) {unknown}; the experiments compare {', '.join(METHODS)}")
    exp_dir = Path(out) / (name or f"{proto.name}-{proto.preset}-s{seed}")
    exp_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for regime in proto.regimes:
        run_dir = run_bench(regime_config(proto, regime, seed, exp_dir, tuple(methods), workers, ray_address), progress)
        rows.append(regime_result(proto, regime, json.loads((run_dir / "results.json").read_text())))
    meta = {"experiment": proto.name, "preset": proto.preset, "seed": seed, "axis": proto.axis,
            "protocol": dataclasses.asdict(proto), "methods": list(methods)}
    write_experiment(exp_dir, meta, rows)
    return exp_dir
