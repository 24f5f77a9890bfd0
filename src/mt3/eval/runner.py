"""The benchmark: record one scripted demo per seen task, teach, evaluate every method on fresh scenes.

`run_bench(BenchConfig(...))` writes `runs/<name>/` with the demo store, `results.json`,
`report.md`, `success_by_macro.png` and `timings.csv`. Everything derives from `config.seed`:
the suite's instances, the demo scenes and the evaluation scenes (`TaskSuite.scene_rng`).

Each demo and each episode is one job (`mt3.eval.parallel`): in this process with `workers=1`, else
Ray tasks, whose worker processes build the policies themselves from the run's store and config.
An episode's result depends on its own seeds only (scenes, and OMPL per plan:
`mt3.robot.planning`), so any number of workers gives the results of one. Finished episodes go to
`episodes.jsonl` (`mt3.eval.journal`) as they come; `resume=True` keeps the run's demo store and
checkpoints, skips the journaled episodes and runs the rest. A store whose recording did not finish
(no `demos.json`) is recorded again from scratch: demo recording is deterministic, so the same demos.
"""
from __future__ import annotations

import csv
import dataclasses
import functools
import json
import shutil
import time
import uuid
import zlib
from contextlib import nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mt3.api import (CAMERA_CHECK_CHOICES, DEFAULT_CAMERA_CHECK, DEFAULT_ENCODER, DEFAULT_ESTIMATOR,
                     DEFAULT_RECOGNIZER, DEFAULT_SEGMENTER, ENCODER_CHOICES,
                     ESTIMATOR_CHOICES, RECOGNIZER_CHOICES, SEGMENTER_CHOICES, default_components, derived_workspace,
                     embed_store)
from mt3.config import plain_fields
from mt3.data.track import load_tracks
from mt3.errors import ConfigError, JournalError, SegmentationFailed, SimError
from mt3.eval.attribution import SegmentationAudit
from mt3.eval.evaluation import EpisodeSetup, evaluate_episode, fault_applies
from mt3.eval.faults import FaultySegmenter, break_store, check_faults
from mt3.eval.frames import shifted_demo, shifted_track, world_shift
from mt3.eval.journal import EpisodeJournal, episode_key, plain_record
from mt3.eval.parallel import executor
from mt3.eval.report import write_report
from mt3.robot.protocol import Observation

#: BenchConfig fields that say how a run executes, not what it computes (a resumed run may change them).
EXECUTION_FIELDS = ("workers", "ray_address", "resume", "out", "record_rerun")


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
    allocation: str | None = None  # "paper": the paper's task counts (mt3.tasks.suite.paper_allocation)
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
    bc: dict[str, Any] = field(default_factory=dict)  # the recipe of BC trained here: BCConfig fields, and "size"
    encoder: str = DEFAULT_ENCODER  # geometry encoder of every retrieving method (mt3.api.ENCODER_CHOICES)
    estimator: str = DEFAULT_ESTIMATOR  # pose estimator of MT3 and Ret-BC (mt3.api.ESTIMATOR_CHOICES)
    segmenter: str = DEFAULT_SEGMENTER  # of every method, demos included (mt3.api.SEGMENTER_CHOICES)
    recognizer: str = DEFAULT_RECOGNIZER  # shape check of every retrieving method (mt3.api.RECOGNIZER_CHOICES)
    camera_check: str = DEFAULT_CAMERA_CHECK  # camera drift check of every retrieving method (CAMERA_CHECK_CHOICES)
    planning_scene: str = "observed"  # what rollouts plan around (mt3.sim.observed_scene.PLANNING_SCENES)
    world_shift: tuple[float, float, float, float] | None = None  # (x, y, z m, yaw deg): see mt3.eval.frames
    workers: int = 1  # parallel jobs: 1 runs in process, more on a local Ray instance (mt3.eval.parallel)
    ray_address: str | None = None  # join this Ray cluster instead ("auto" or "host:port")
    resume: bool = False  # keep the run's store and journal; run only the episodes not yet journaled
    safety: bool = True  # every command through mt3.robot.safety.SafetyMonitor (default limits, the known table)
    faults: tuple[str, ...] = ()  # each also runs every episode again under it (mt3.eval.faults.FAULTS)
    record_rerun: int = 0  # Rerun recordings of each method's first N clean episodes (runs/<name>/rerun/)

    def __post_init__(self) -> None:
        plain_fields(self)
        from mt3.policies.registry import METHODS

        self.methods = tuple(self.methods)
        unknown = [m for m in self.methods if m not in METHODS]
        if unknown:
            raise ConfigError(f"unknown method(s) {unknown}; choose from {', '.join(METHODS)}")
        for key in ("n_instances", "demos_per_task", "rollouts", "max_steps", "demo_attempts", "workers"):
            if getattr(self, key) < 1:
                raise ConfigError(f"BenchConfig.{key} must be >= 1, got {getattr(self, key)}")
        if self.record_rerun < 0:
            raise ConfigError(f"BenchConfig.record_rerun must be >= 0, got {self.record_rerun}")
        if self.skills is not None:
            self.skills = tuple(self.skills)
        if self.indices is not None:
            self.indices = tuple(self.indices)
        self.faults = check_faults(tuple(self.faults))
        self.bc = dict(self.bc)
        bc_recipe(self.bc)   # a wrong recipe fails here, not after the demos are recorded
        if self.world_shift is not None:
            self.world_shift = tuple(float(v) for v in self.world_shift)
            if len(self.world_shift) != 4:
                raise ConfigError(f"BenchConfig.world_shift is (x, y, z, yaw_deg), got {self.world_shift}")
        from mt3.sim.observed_scene import PLANNING_SCENES

        for key, choices in (("encoder", ENCODER_CHOICES), ("estimator", ESTIMATOR_CHOICES),
                             ("segmenter", SEGMENTER_CHOICES), ("recognizer", RECOGNIZER_CHOICES),
                             ("camera_check", CAMERA_CHECK_CHOICES),
                             ("planning_scene", PLANNING_SCENES)):
            if getattr(self, key) not in choices:
                raise ConfigError(f"BenchConfig.{key}={getattr(self, key)!r}; choose one of {', '.join(choices)}")

    def suite_config(self):
        from mt3.tasks.suite import SuiteConfig

        return SuiteConfig(seed=self.seed, n_instances=self.n_instances, skills=self.skills,
                           per_macro=self.per_macro, indices=self.indices, allocation=self.allocation,
                           perturb_grasp=self.perturb_grasp,
                           yaw_range_deg=self.yaw_range_deg, distractors=self.distractors, split="all")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["suite"] = self.suite_config().to_dict()
        return out

    def n_jobs(self) -> int:
        """Demos to record plus episodes to run (what `mt3.eval.parallel.default_workers` sizes for)."""
        from mt3.tasks.suite import TaskSuite

        suite = TaskSuite(self.suite_config())
        seen = sum(t.split == "seen" for t in suite)
        episodes = sum(fault_applies(f, t) for f in (None, *self.faults) for t in suite)
        return seen * self.demos_per_task + episodes * self.rollouts * len(self.methods)

    def identity(self) -> dict[str, Any]:
        """What the run computes (to_dict without EXECUTION_FIELDS), as JSON reads it back: a resumed
        run must have the same."""
        return json.loads(json.dumps({k: v for k, v in self.to_dict().items() if k not in EXECUTION_FIELDS}))


#: Named presets for `mt3 bench --suite`: a suite preset of `mt3.tasks.suite.SUITES` plus the
#: rollouts per task. "quick" is the default main job (<= 5 min on 2 cores).
PRESETS: dict[str, dict[str, Any]] = {"quick": dict(rollouts=2), "standard": dict(rollouts=1),
                                      "controlled": dict(rollouts=2), "thousand": dict(rollouts=2),
                                      "all": dict(rollouts=2)}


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
    log = []
    for task in tasks:
        for k in range(demos_per_task):
            demo, _, entries = record_task_demo(suite, task, k, demos_per_task, attempts, depth_noise, T_new_world,
                                                segmenter)
            log += _stored(store, demo, entries)
            advance()
    return log


def record_task_demo(suite, task, k: int, demos_per_task: int, attempts: int, depth_noise: bool = True,
                     T_new_world: np.ndarray | None = None, segmenter: Any = None, track_every: int = 0
                     ) -> tuple[Any, Any, list[dict]]:
    """Demo k of `task` (scene k, else k + demos_per_task, ... up to `attempts` scenes), its `ObjectTrack`
    (with `track_every` > 0, else None) and its log entries; the demo is None when every scene was
    rejected. Nothing is stored (see `record_demos`)."""
    from mt3.tasks.demonstrator import record_tracked_demo

    log = []
    for attempt in range(attempts):
        rng = suite.scene_rng(task, k + attempt * demos_per_task)
        try:
            demo, track = record_tracked_demo(task, rng, depth_noise=depth_noise, track_every=track_every)
            if segmenter is not None:
                demo.mask = demo_mask(segmenter, demo)
                demo.metadata["segmenter"] = getattr(segmenter, "name", type(segmenter).__name__)
        except (SimError, SegmentationFailed) as exc:  # rejected, or a scene that could not be built: next scene
            log.append({"task": task.id, "demo": k, "attempt": attempt, "rejected": str(exc)})
            continue
        log.append({"task": task.id, "demo": k, "attempt": attempt})
        if T_new_world is not None:
            demo, track = shifted_demo(demo, T_new_world), track and shifted_track(track, T_new_world)
        return demo, track, log
    return None, None, log


def _stored(store, demo, log: list[dict], track: Any = None, tracks_dir: Path | None = None) -> list[dict]:
    """Add `demo` (if any) to `store`, and its track (if any) to `tracks_dir`; the log with the stored id on
    its last entry."""
    if demo is not None:
        log[-1] = {**log[-1], "id": store.add(demo)}
        if track is not None and tracks_dir is not None:
            track.save(tracks_dir / f"{log[-1]['id']}.npz")
    return log


def demo_mask(segmenter: Any, demo) -> np.ndarray:
    """The segmenter's mask of the demo's object in its first frame; of several objects of the noun,
    the one nearest the gripper's first pose (where the demonstrated motion goes)."""
    from mt3.perception.instance_choice import segment_near

    return segment_near(segmenter, demo_observation(demo), demo.object_name, demo.T_world_ee[0, :3, 3])


def demo_observation(demo) -> Observation:
    """The demo's first frame as an Observation (no masks: what a segmenter may look at)."""
    return Observation(rgb=demo.rgb, depth=demo.depth, K=demo.K, T_world_cam=demo.T_world_cam,
                       T_world_ee=demo.T_world_ee[0], gripper=float(demo.gripper[0]))


def run_bench(config: BenchConfig, progress: ProgressFn | None = None) -> Path:
    """Run the whole benchmark (or, with `config.resume`, what a killed run left); return the run directory."""
    from mt3.data.store import DemoStore
    from mt3.tasks.suite import TaskSuite

    progress = progress or (lambda description, total: nullcontext(_Counter()))
    suite = TaskSuite(config.suite_config())
    seen = [t for t in suite if t.split == "seen"]
    if not seen:
        raise ConfigError("the suite has no seen instances to demonstrate; raise n_instances")
    run_dir = Path(config.out) / config.name
    journal = EpisodeJournal(run_dir / "episodes.jsonl")
    _start_run(run_dir, config, journal)
    started = time.time()
    try:
        with executor(config.workers, config.ray_address) as ex:
            marks = [time.time()]   # executor up, demos stored, checkpoints ready, episodes done
            recorded = _load_json(run_dir / "demos.json") if config.resume else None
            if recorded is None:   # record (again): deterministic, so a rerun records the same demos
                if (run_dir / "store").exists():
                    shutil.rmtree(run_dir / "store")
                journal.clear()    # (empty unless demos.json was removed by hand: its demo ids are gone)
                store = DemoStore(run_dir / "store")
                shutil.rmtree(run_dir / "tracks", ignore_errors=True)
                demo_log = _record(ex, config, suite, seen, store, progress, run_dir / "tracks")
            else:
                store, demo_log = DemoStore(run_dir / "store", create=False), recorded["demos"]
            workspace = derived_workspace(store)   # the methods see the demos' workspace, not the simulator's
            if workspace is None:
                raise ConfigError("no scripted demo succeeded, so there is nothing to teach; see the demo log")
            embed_store(store, default_components(config.encoder, "registration", "truth", workspace)["encoder"])
            if recorded is None:   # the store is complete: a resumed run keeps it
                recorded = {"token": uuid.uuid4().hex, "demos": demo_log}
                (run_dir / "demos.json").write_text(json.dumps(recorded))
            marks.append(time.time())
            checkpoints = _checkpoints(config, store, run_dir)
            marks.append(time.time())
            records = _evaluate(ex, config, suite, run_dir, recorded["token"], checkpoints, journal, progress)
            marks.append(time.time())
            execution = {"backend": ex.backend, "workers": ex.workers,
                         "worker_memory_mb": {str(pid): mb for pid, mb in ex.memory_mb.items()},
                         "phase_s": dict(zip(("start", "demos", "training", "episodes"),
                                             np.diff([started, *marks]).round(2).tolist()))}
    finally:
        _PARTS.clear()   # this process's cached policies of the run
    meta = {**config.to_dict(), "demos": demo_log, "n_demos": len(store), "wall_time_s": time.time() - started,
            "workspace": workspace.to_dict(), "execution": execution}
    write_report(run_dir, records, meta)
    _write_timings(run_dir / "timings.csv", records)
    return run_dir


def _start_run(run_dir: Path, config: BenchConfig, journal: EpisodeJournal) -> None:
    """A fresh run clears what an earlier run of that name left (nothing trained on old demos may stay);
    a resumed one checks that the run directory holds this very run (`run.json`)."""
    identity = config.identity()
    previous = _load_json(run_dir / "run.json")
    if config.resume and previous is not None:
        if previous != identity:
            changed = sorted(k for k in set(previous) | set(identity) if previous.get(k) != identity.get(k))
            raise JournalError(f"{run_dir} holds a run with other settings ({', '.join(changed)} differ); resume "
                               "it with the same options, or start a new run (another --name, or no --resume)")
        return
    if config.resume and journal.path.exists():
        raise JournalError(f"{run_dir} has an episode journal but no run.json, so it cannot be resumed safely; "
                           "rerun without --resume")
    for stale in ("store", "checkpoints", "tracks"):
        if (run_dir / stale).exists():
            shutil.rmtree(run_dir / stale)
    for stale in ("demos.json", "run.json"):
        (run_dir / stale).unlink(missing_ok=True)
    journal.clear()
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "run.json").write_text(json.dumps(identity, indent=1))


def _load_json(path: Path) -> Any:
    return json.loads(path.read_text()) if path.exists() else None


def _record(ex, config: BenchConfig, suite, seen: list, store, progress: ProgressFn, tracks_dir: Path) -> list[dict]:
    """Record every seen task's demos as jobs; store them in task order, whatever order they finish in (with
    their object tracks in `tracks_dir`, when the run trains closed-loop BC: `tracks_needed`)."""
    jobs = [(config, task.id, k) for task in seen for k in range(config.demos_per_task)]
    log: list[dict] = []
    with progress("recording demos", len(jobs)) as bar:
        for demo, track, entries in _in_order(ex.map(_demo_job, jobs)):
            log += _stored(store, demo, entries, track, tracks_dir)
            bar.advance()
    return log


#: Control periods between the captures of a demo's object track (10 Hz at 30 Hz control).
TRACK_EVERY = 3


def untrained_methods(config: BenchConfig) -> list[str]:
    """The run's BC methods without a given checkpoint: trained here, on the run's demos."""
    return [m for m in config.methods if m != "mt3" and m not in config.checkpoints]


def tracks_needed(config: BenchConfig) -> bool:
    """Whether the run trains a closed-loop BC policy here (its demos then record object tracks)."""
    return bool(untrained_methods(config)) and bc_recipe(config.bc).closed_loop


def _in_order(results) -> Any:
    """(index, result) pairs in any order -> results in index order, as soon as each is next."""
    waiting, nxt = {}, 0
    for index, result in results:
        waiting[index] = result
        while nxt in waiting:
            yield waiting.pop(nxt)
            nxt += 1


def _checkpoints(config: BenchConfig, store, run_dir: Path) -> dict[str, str]:
    """Every BC method's checkpoint: given, or trained here on the run's demos (resuming a training
    a killed run left)."""
    checkpoints = dict(config.checkpoints)
    untrained = untrained_methods(config)
    if untrained:  # BC baselines learn from the same demos, with the small default recipe
        from mt3.policies.bc.train import train_methods

        trained = train_methods(untrained, store, run_dir / "checkpoints", bc_recipe(config.bc),
                                tracks=load_tracks(run_dir / "tracks"), progress=True)
        checkpoints.update({m: str(path) for m, path in trained.items()})
    return {m: str(Path(path).resolve()) for m, path in checkpoints.items()}   # for workers elsewhere


def bc_recipe(recipe: dict[str, Any]) -> Any:
    """The BCConfig of a recipe: BCConfig fields, with "size" a `MODEL_SIZES` preset applied first."""
    from mt3.policies.bc.config import BCConfig

    fields_ = dict(recipe)
    size = fields_.pop("size", None)
    base = BCConfig() if size is None else BCConfig().sized(size)
    return base.replace(**fields_)


def _evaluate(ex, config: BenchConfig, suite, run_dir: Path, token: str, checkpoints: dict[str, str],
              journal: EpisodeJournal, progress: ProgressFn) -> list[dict[str, Any]]:
    """Every (method, task, rollout, fault) episode not yet in the journal, as jobs in a fixed shuffled order,
    journaled as they finish; returns all of the run's records in (fault, method, task, rollout) order, clean
    episodes first."""
    order = episode_order(config, suite)
    done = {episode_key(r): r for r in journal.read() if episode_key(r) in order}
    # Run in a fixed shuffled order, so that the journal of a run killed part way is a uniform sample of it.
    todo = sorted((key for key in order if key not in done), key=lambda key: zlib.crc32(repr(key).encode()))
    where = str(run_dir.resolve())   # a worker's working directory may be another
    recorded = rerun_paths(config, run_dir.resolve(), list(order))
    jobs = [(config, where, token, m, checkpoints.get(m), task, k, f or None, recorded.get((m, task, k, f)))
            for m, task, k, f in todo]
    with progress("evaluating " + ", ".join(config.methods), len(order)) as bar:
        for _ in done:
            bar.advance()
        for _, record in ex.map(_episode_job, jobs):
            journal.append(record)
            done[episode_key(record)] = record
            bar.advance()
    return [done[key] for key in sorted(done, key=order.__getitem__)]


def config_of_run(run_dir: Path) -> BenchConfig:
    """The BenchConfig a run was made with (its run.json); ConfigError when the directory holds no run."""
    identity = _load_json(Path(run_dir) / "run.json")
    if identity is None:
        raise ConfigError(f"{run_dir} holds no bench run (no run.json); run `mt3 bench` first")
    names = {f.name for f in dataclasses.fields(BenchConfig)}
    return BenchConfig(**{k: tuple(v) if isinstance(v, list) else v for k, v in identity.items() if k in names},
                       out=str(Path(run_dir).parent))


def replay_episode(run_dir: Path, record: dict[str, Any], rerun_path: Path) -> dict[str, Any]:
    """Run a journaled episode (`record`: method, task, rollout, fault) again with its run's settings, store
    and checkpoint, recording it into `rerun_path`; returns the new record (episodes are seeded, so it
    should equal the old one)."""
    config = config_of_run(run_dir)
    method = record["method"]
    if record.get("fault") == "store-unreadable":
        raise ConfigError("an episode under the store-unreadable fault has no decision to record")
    checkpoint = config.checkpoints.get(method)
    if checkpoint is None and method != "mt3":
        checkpoint = str(Path(run_dir) / "checkpoints" / method)
    ev = _Evaluator(config, Path(run_dir) / "store", method, checkpoint)
    suite = _suite(config)
    return plain_record(evaluate_episode(ev.policy, method, suite, suite[record["task"]], int(record["rollout"]),
                                         ev.store, ev.setup(config, record.get("fault"), str(rerun_path))))


def episode_order(config: BenchConfig, suite) -> dict[tuple, int]:
    """{(method, task id, rollout, fault or ""): index} of every episode of a run, in report order: clean
    episodes first, then per fault, method, task and rollout."""
    return {(m, t.id, k, f or ""): i for i, (f, m, t, k) in enumerate(
        (f, m, t, k) for f in (None, *config.faults) for m in config.methods for t in suite
        for k in range(config.rollouts) if fault_applies(f, t))}


def report_journal(run_dir: Path) -> Path:
    """Write the report of a run from its episode journal -- a run still going, or killed part way (its
    episodes ran in a shuffled order, so a partial journal is a uniform sample); returns report.md."""
    run_dir = Path(run_dir)
    config = config_of_run(run_dir)
    from mt3.tasks.suite import TaskSuite

    order = episode_order(config, TaskSuite(config.suite_config()))
    journal = EpisodeJournal(run_dir / "episodes.jsonl")
    journaled = {episode_key(r): r for r in journal.read() if episode_key(r) in order}
    records = [journaled[key] for key in sorted(journaled, key=order.__getitem__)]   # report order, as `mt3 bench`
    if not records:
        raise ConfigError(f"{run_dir} has no journaled episodes yet")
    total = len(order)
    recorded = _load_json(run_dir / "demos.json") or {}
    meta = {**config.to_dict(), "demos": recorded.get("demos", [])}
    if len(records) < total:
        meta["partial"] = f"{len(records)} of {total} episodes"
    return write_report(run_dir, records, meta)["report"]


def rerun_paths(config: BenchConfig, run_dir: Path, keys: list[tuple]) -> dict[tuple, str]:
    """The `.rrd` file of each recorded episode: each method's first `config.record_rerun` clean episodes
    (in run order), as runs/<name>/rerun/<method>-<index>-<task>-<rollout>.rrd."""
    out: dict[tuple, str] = {}
    taken: dict[str, int] = {}
    for i, (method, task, k, fault) in enumerate(keys):
        if fault or taken.get(method, 0) >= config.record_rerun:
            continue
        taken[method] = taken.get(method, 0) + 1
        name = "".join(c if c.isalnum() or c in "-_" else "_" for c in f"{method}-{i:04d}-{task}-{k}")
        out[(method, task, k, fault)] = str(run_dir / "rerun" / f"{name}.rrd")
    return out


# ---------------------------------------------------------------------- jobs (run in any worker process)
#: This process's parts of the runs it works on: suites, segmenters, policies (a Ray worker builds
#: its own from the run's store and config; nothing heavy is shipped). A few entries at most.
_PARTS: dict[tuple, Any] = {}
_PARTS_KEPT = 4


def _part(key: tuple, build: Callable[[], Any]) -> Any:
    _worker_setup()
    if key not in _PARTS:
        while len(_PARTS) >= _PARTS_KEPT:
            _PARTS.pop(next(iter(_PARTS)))
        _PARTS[key] = build()
    return _PARTS[key]


@functools.cache
def _worker_setup() -> None:
    """Once per process that runs jobs: no MuJoCo asset cache (each world compiles its own meshes
    anyway, as fast; the cache would only keep ~80 MB per worker)."""
    import mujoco

    mujoco.mj_setCacheCapacity(mujoco.mj_getCache(), 0)


def _config_key(config: BenchConfig) -> str:
    return json.dumps(config.identity(), sort_keys=True)


def _suite(config: BenchConfig):
    from mt3.tasks.suite import TaskSuite

    return _part(("suite", _config_key(config)), lambda: TaskSuite(config.suite_config()))


def _demo_job(config: BenchConfig, task_id: str, k: int) -> tuple[Any, Any, list[dict]]:
    """Record demo k of a task and its object track if the run needs one (`record_task_demo`); the demos'
    segmenter is built once per process."""
    suite = _suite(config)
    segmenter = None if config.segmenter == "truth" else _part(   # (no workspace: no encoder is built)
        ("segmenter", config.segmenter), lambda: default_components("voxel", "registration", config.segmenter)["segmenter"])
    T_new_world = None if config.world_shift is None else world_shift(*config.world_shift)
    return record_task_demo(suite, suite[task_id], k, config.demos_per_task, config.demo_attempts,
                            config.depth_noise, T_new_world, segmenter, TRACK_EVERY if tracks_needed(config) else 0)


class _Evaluator:
    """One method's policy over a demo store, with the perception parts `run_bench` gives it: the
    segmenter under a `FaultySegmenter` (mask faults) under a `SegmentationAudit`."""

    def __init__(self, config: BenchConfig, store_dir: Path, method: str, checkpoint: str | None):
        from mt3.data.store import DemoStore
        from mt3.policies.registry import make_policy

        self.store = DemoStore(store_dir, create=False)
        parts = default_components(config.encoder, config.estimator, config.segmenter, recognizer=config.recognizer,
                                   camera_check=config.camera_check)
        self.faulty = FaultySegmenter(parts["segmenter"])
        self.audit = SegmentationAudit(self.faulty)
        self.workspace = derived_workspace(self.store)
        perception = default_components(config.encoder, parts["estimator"], self.audit, self.workspace,
                                        parts["recognizer"] or "none", parts["camera_check"] or "none")
        self.policy = make_policy(method, self.store, checkpoint=checkpoint, **perception)

    def setup(self, config: BenchConfig, fault: str | None, rerun_path: str | None = None) -> EpisodeSetup:
        return EpisodeSetup(config.max_steps, config.depth_noise,
                            None if config.world_shift is None else world_shift(*config.world_shift),
                            config.planning_scene, self.workspace if config.safety else None, self.audit,
                            self.faulty, fault, rerun_path)


def _episode_job(config: BenchConfig, run_dir: str, token: str, method: str, checkpoint: str | None,
                 task_id: str, k: int, fault: str | None = None, rerun_path: str | None = None) -> dict[str, Any]:
    """Evaluation rollout k of a task with `method` (`evaluate_episode`), under `fault` if given, as a
    plain JSON record. The policy is built once per process and run (`token` names the run's recorded
    store); under "store-unreadable" a fresh one is built over a copy of the store, whose data files are
    then truncated."""
    suite = _suite(config)
    ev = _part(("policy", _config_key(config), run_dir, token, method, checkpoint),
               lambda: _Evaluator(config, Path(run_dir) / "store", method, checkpoint))
    if fault != "store-unreadable":
        return plain_record(evaluate_episode(ev.policy, method, suite, suite[task_id], k, ev.store,
                                             ev.setup(config, fault, rerun_path)))
    import tempfile

    with tempfile.TemporaryDirectory(prefix="mt3-broken-store-") as tmp:
        copy = Path(tmp) / "store"
        shutil.copytree(Path(run_dir) / "store", copy)
        broken = _Evaluator(config, copy, method, checkpoint)
        break_store(copy)
        return plain_record(evaluate_episode(broken.policy, method, suite, suite[task_id], k, ev.store,
                                             broken.setup(config, fault)))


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
