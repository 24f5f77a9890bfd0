"""The benchmark: record one scripted demo per seen task, teach, evaluate every method on fresh scenes.

`run_bench(BenchConfig(...))` writes `runs/<name>/` with the demo store, `results.json`,
`report.md`, `success_by_macro.png` and `timings.csv`. Everything derives from `config.seed`:
the suite's instances, the demo scenes and the evaluation scenes (`TaskSuite.scene_rng`).
"""
from __future__ import annotations

import csv
import shutil
import time
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mt3.api import (DEFAULT_ENCODER, DEFAULT_ESTIMATOR, DEFAULT_SEGMENTER, ENCODER_CHOICES, ESTIMATOR_CHOICES,
                     SEGMENTER_CHOICES, default_components, derived_workspace, embed_store)
from mt3.config import plain_fields
from mt3.errors import ConfigError, SegmentationFailed, SimError
from mt3.eval.frames import ShiftedRobot, shifted_demo, world_shift
from mt3.eval.attribution import SegmentationAudit, Truth, attribute
from mt3.eval.rollout import run_policy
from mt3.eval.report import write_report
from mt3.robot.protocol import Observation

#: Scene streams: demo k of a task uses scene_rng(task, k); evaluation rollout k uses EVAL_STREAM + k.
EVAL_STREAM = 1000
RETRY_STREAM = 500      # a redrawn evaluation scene uses EVAL_STREAM + k + RETRY_STREAM * attempt
SCENE_ATTEMPTS = 3


@dataclass
class BenchConfig:
    """What `mt3 bench` runs. `n_instances` per category: every fifth instance is unseen."""

    name: str = "quick"
    seed: int = 0
    methods: tuple[str, ...] = ("mt3",)
    skills: tuple[str, ...] | None = None
    n_instances: int = 5
    per_macro: int | None = None
    indices: tuple[int, ...] | None = None
    perturb_grasp: bool = True
    demos_per_task: int = 1
    rollouts: int = 1
    yaw_range_deg: float = 45.0
    distractors: tuple[int, int] = (5, 20)
    depth_noise: bool = True  # D415-like depth noise on every capture, demos and rollouts alike
    max_steps: int = 900
    demo_attempts: int = 3
    out: str = "runs"
    checkpoints: dict[str, str] = field(default_factory=dict)  # BC method -> trained checkpoint dir
    encoder: str = DEFAULT_ENCODER  # geometry encoder of every retrieving method (mt3.api.ENCODER_CHOICES)
    estimator: str = DEFAULT_ESTIMATOR  # pose estimator of MT3 and Ret-BC (mt3.api.ESTIMATOR_CHOICES)
    segmenter: str = DEFAULT_SEGMENTER  # of every method, demos included (mt3.api.SEGMENTER_CHOICES)
    planning_scene: str = "observed"  # what rollouts plan around (mt3.sim.observed_scene.PLANNING_SCENES)
    world_shift: tuple[float, float, float, float] | None = None  # (x, y, z m, yaw deg): see mt3.eval.frames

    def __post_init__(self) -> None:
        plain_fields(self)
        from mt3.policies.registry import METHODS

        self.methods = tuple(self.methods)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ConfigError(f"unknown method(s) {unknown}; choose from {', '.join(METHODS)}")
        for key in ("n_instances", "demos_per_task", "rollouts", "max_steps", "demo_attempts"):
            if getattr(self, key) < 1:
                raise ConfigError(f"BenchConfig.{key} must be >= 1, got {getattr(self, key)}")
        if self.skills is not None:
            self.skills = tuple(self.skills)
        if self.indices is not None:
            self.indices = tuple(self.indices)
        if self.world_shift is not None:
            self.world_shift = tuple(float(v) for v in self.world_shift)
            if len(self.world_shift) != 4:
                raise ConfigError(f"BenchConfig.world_shift is (x, y, z, yaw_deg), got {self.world_shift}")
        from mt3.sim.observed_scene import PLANNING_SCENES

        for key, choices in (("encoder", ENCODER_CHOICES), ("estimator", ESTIMATOR_CHOICES),
                             ("segmenter", SEGMENTER_CHOICES), ("planning_scene", PLANNING_SCENES)):
            if getattr(self, key) not in choices:
                raise ConfigError(f"BenchConfig.{key}={getattr(self, key)!r}; choose one of {', '.join(choices)}")

    def suite_config(self):
        from mt3.tasks.suite import SuiteConfig

        return SuiteConfig(seed=self.seed, n_instances=self.n_instances, skills=self.skills,
                           per_macro=self.per_macro, indices=self.indices, perturb_grasp=self.perturb_grasp,
                           yaw_range_deg=self.yaw_range_deg, distractors=self.distractors, split="all")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["suite"] = self.suite_config().to_dict()
        return out


#: Named presets for `mt3 bench --suite`: a suite preset of `mt3.tasks.suite.SUITES` plus the
#: rollouts per task. "quick" is the default main job (<= 5 min on 2 cores).
PRESETS: dict[str, dict[str, Any]] = {"quick": dict(rollouts=2), "standard": dict(rollouts=1),
                                      "controlled": dict(rollouts=2), "all": dict(rollouts=2)}


def preset(suite: str, **overrides: Any) -> BenchConfig:
    """The BenchConfig of a named preset, with every non-None override applied
    (`mt3.tasks.suite.preset_fields`)."""
    from mt3.tasks.suite import preset_fields

    if suite not in PRESETS:
        raise ConfigError(f"unknown suite preset {suite!r}; choose from {', '.join(PRESETS)}")
    given = {k: v for k, v in overrides.items() if v is not None}
    return BenchConfig(**preset_fields(suite, **{**PRESETS[suite], "name": suite, **given}))


ProgressFn = Callable[[str, int], Any]  # (phase description, total) -> context manager with .advance()


def record_demos(suite, tasks, store, demos_per_task: int, attempts: int, advance: Callable[[], None],
                 depth_noise: bool = True, T_new_world: np.ndarray | None = None,
                 segmenter: Any = None) -> list[dict]:
    """Record `demos_per_task` scripted demos per task (retrying rejected scenes) into `store`, not yet
    embedded: the encoder's workspace comes from all of them (`embed_store`, or `MT3(store)`).
    With `T_new_world` the demos are stored in that frame (`mt3.eval.frames`). With `segmenter` the
    demo's mask is that segmenter's on the demo's first frame, as on a real robot (a scene it cannot
    segment is rejected); without, the simulator's mask."""
    from mt3.tasks.demonstrator import record_demo

    log = []
    for task in tasks:
        for k in range(demos_per_task):
            for attempt in range(attempts):
                rng = suite.scene_rng(task, k + attempt * demos_per_task)
                try:
                    demo = record_demo(task, rng, depth_noise=depth_noise)
                    if segmenter is not None:
                        demo.mask = segmenter.segment(demo_observation(demo), demo.object_name)
                except (SimError, SegmentationFailed) as exc:  # rejected, or a scene that could not be built: next scene
                    log.append({"task": task.id, "demo": k, "attempt": attempt, "rejected": str(exc)})
                    continue
                demo_id = store.add(demo if T_new_world is None else shifted_demo(demo, T_new_world))
                log.append({"task": task.id, "demo": k, "attempt": attempt, "id": demo_id})
                break
            advance()
    return log


def demo_observation(demo) -> Observation:
    """The demo's first frame as an Observation (no masks: what a segmenter may look at)."""
    return Observation(rgb=demo.rgb, depth=demo.depth, K=demo.K, T_world_cam=demo.T_world_cam,
                       T_world_ee=demo.T_world_ee[0], gripper=float(demo.gripper[0]))


def _truth_of_demo(store, demo_id: str | None) -> tuple[Truth | None, np.ndarray | None, np.ndarray | None]:
    """The retrieved demo's ground truth, first EE pose and object cloud (None when unknown)."""
    if demo_id is None:
        return None, None, None
    demo = store.get(demo_id)
    meta = demo.metadata
    if "T_world_obj" not in meta:
        return None, None, None
    truth = Truth(demo.skill, meta.get("category", ""), meta.get("instance", ""), np.asarray(meta["T_world_obj"]))
    return truth, demo.T_world_ee[0], store.points(demo_id)


def evaluate_episode(policy, method: str, suite, task, k: int, store, max_steps: int,
                     depth_noise: bool = True, T_new_world: np.ndarray | None = None,
                     audit: SegmentationAudit | None = None, planning_scene: str = "observed") -> dict[str, Any]:
    """Run evaluation rollout k of `task` with `policy`; return the episode record. With `T_new_world`
    the policy sees the robot in that frame (`mt3.eval.frames.ShiftedRobot`); the record's poses too.
    `audit`: the policy's segmenter, wrapped, so its first mask is scored against the true target.
    `planning_scene`: what the robot plans around (`mt3.sim.robot.SimRobot`)."""
    from mt3.sim.objects.base import instance_seed
    from mt3.tasks.episode import make_episode

    t0 = time.perf_counter()
    for attempt in range(SCENE_ATTEMPTS):   # a scene that cannot be built is redrawn, seeded
        stream = EVAL_STREAM + k + RETRY_STREAM * attempt
        try:
            episode = make_episode(task, suite.scene_rng(task, stream), depth_noise=depth_noise,
                                   planning_scene=planning_scene)
            break
        except SimError:
            if attempt == SCENE_ATTEMPTS - 1:
                raise
    try:
        G = np.eye(4) if T_new_world is None else T_new_world
        gt = task.ground_truth(episode.world)
        live = Truth(task.skill.name, task.instance.category, task.instance.id, G @ gt["T_world_obj"])
        robot = episode.robot if T_new_world is None else ShiftedRobot(episode.robot, T_new_world)
        if audit is not None:
            audit.start(task.target)
        rollout = run_policy(policy, robot, episode.command, max_steps=max_steps)
        success = episode.settle_and_check() and rollout.completed
    finally:
        episode.world.close()
    demo_truth, T_demo0, points_demo = _truth_of_demo(store, rollout.plan.demo_id if rollout.plan else None)
    attribution = attribute(rollout, success, live, demo_truth, T_demo0, points_demo_world=points_demo,
                            mask_iou=None if audit is None else audit.first_iou)
    timings = {**rollout.timings, "episode_s": time.perf_counter() - t0}
    return {
        "method": method, "task": task.id, "skill": task.skill.name, "macro": task.skill.macro,
        "category": task.instance.category, "instance": task.instance.id, "split": task.split,
        "rollout": k, "command": episode.command, "success": bool(success), "failure": attribution.stage,
        "attribution": attribution.to_json(), "error": rollout.error, "n_steps": rollout.n_steps,
        "timings": timings, "plan": rollout.plan.to_json() if rollout.plan else None,
        "truth": {"T_world_obj": live.T_world_obj.tolist()},
        "seeds": {"instance": instance_seed(task.instance.category, task.instance.index, task.instance.seed),
                  "secondary": None if task.secondary is None else instance_seed(
                      task.secondary.category, task.secondary.index, task.secondary.seed),
                  "scene": suite.scene_seed(task, stream)},
        "hidden_fraction": episode.info.get("hidden_fraction"),
    }


def run_bench(config: BenchConfig, progress: ProgressFn | None = None) -> Path:
    """Run the whole benchmark; return the run directory."""
    from mt3.data.store import DemoStore
    from mt3.policies.registry import make_policy
    from mt3.tasks.suite import TaskSuite

    progress = progress or (lambda description, total: nullcontext(_Counter()))
    suite = TaskSuite(config.suite_config())
    seen = [t for t in suite if t.split == "seen"]
    if not seen:
        raise ConfigError("the suite has no seen instances to demonstrate; raise n_instances")
    run_dir = Path(config.out) / config.name
    for stale in ("store", "checkpoints"):  # a rerun records new demos, so nothing trained on old ones may stay
        if (run_dir / stale).exists():
            shutil.rmtree(run_dir / stale)
    run_dir.mkdir(parents=True, exist_ok=True)
    store = DemoStore(run_dir / "store")
    T_new_world = None if config.world_shift is None else world_shift(*config.world_shift)
    started = time.time()
    parts = default_components(config.encoder, config.estimator, config.segmenter)
    audit = SegmentationAudit(parts["segmenter"])
    with progress("recording demos", len(seen) * config.demos_per_task) as bar:
        demo_log = record_demos(suite, seen, store, config.demos_per_task, config.demo_attempts, bar.advance,
                                config.depth_noise, T_new_world,
                                segmenter=None if config.segmenter == "truth" else parts["segmenter"])
    workspace = derived_workspace(store)   # the methods see the demos' workspace, not the simulator's
    if workspace is None:
        raise ConfigError("no scripted demo succeeded, so there is nothing to teach; see the demo log")
    perception = default_components(config.encoder, parts["estimator"], audit, workspace=workspace)
    embed_store(store, perception["encoder"])
    checkpoints = dict(config.checkpoints)
    untrained = [m for m in config.methods if m != "mt3" and m not in checkpoints]
    if untrained:  # BC baselines learn from the same demos, with the small default recipe
        from mt3.policies.bc.train import train_methods

        trained = train_methods(untrained, store, run_dir / "checkpoints", progress=True)
        checkpoints.update({m: str(path) for m, path in trained.items()})
    records: list[dict[str, Any]] = []
    for method in config.methods:
        policy = make_policy(method, store, checkpoint=checkpoints.get(method), **perception)
        with progress(f"evaluating {method}", len(suite) * config.rollouts) as bar:
            for task in suite:
                for k in range(config.rollouts):
                    records.append(evaluate_episode(policy, method, suite, task, k, store, config.max_steps,
                                                    config.depth_noise, T_new_world, audit, config.planning_scene))
                    bar.advance()
    meta = {**config.to_dict(), "demos": demo_log, "n_demos": len(store), "wall_time_s": time.time() - started,
            "workspace": workspace.to_dict()}
    write_report(run_dir, records, meta)
    _write_timings(run_dir / "timings.csv", records)
    return run_dir


def _write_timings(path: Path, records: list[dict[str, Any]]) -> None:
    keys = ["decision_s", "planning_s", "motion_s", "capture_s", "episode_s"]
    with path.open("w", newline="") as f:
        writer = csv.writer(f)
        writer.writerow(["episode", "method", "task", "rollout", "success", *keys])
        for i, r in enumerate(records):
            writer.writerow([i, r["method"], r["task"], r["rollout"], int(r["success"]),
                             *(f"{r['timings'].get(k, 0.0):.4f}" for k in keys)])


class _Counter:
    def advance(self) -> None:
        pass
