"""The `mt3` command line: bench (the main job), sim, demos, explain, train, experiment."""
from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path
from typing import Iterator, Optional

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")
os.environ.setdefault("TOKENIZERS_PARALLELISM", "false")

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, TimeRemainingColumn

from mt3.errors import ConfigError, MT3Error

app = typer.Typer(help="MT3: learn a manipulation task from one demonstration.", no_args_is_help=True,
                  pretty_exceptions_enable=False)
sim_app = typer.Typer(help="The simulated tabletop world.", no_args_is_help=True)
demos_app = typer.Typer(help="Record and inspect demonstrations.", no_args_is_help=True)
train_app = typer.Typer(help="Train the learned models.", no_args_is_help=True)
app.add_typer(sim_app, name="sim")
app.add_typer(demos_app, name="demos")
app.add_typer(train_app, name="train")
console = Console()


class _Bar:
    def __init__(self, progress: Progress, task_id):
        self._progress, self._task = progress, task_id

    def advance(self) -> None:
        self._progress.advance(self._task)


@contextmanager
def rich_progress(description: str, total: int) -> Iterator[_Bar]:
    """A rich progress bar usable as `with rich_progress("demos", n) as bar: bar.advance()`."""
    columns = (TextColumn("[bold]{task.description}"), BarColumn(), MofNCompleteColumn(),
               TimeElapsedColumn(), TimeRemainingColumn())
    with Progress(*columns, console=console, transient=False) as progress:
        yield _Bar(progress, progress.add_task(description, total=total))


def _fail(exc: Exception) -> None:
    console.print(f"[red]error:[/red] {exc}")
    raise typer.Exit(code=2)


def _csv(value: Optional[str]) -> Optional[tuple[str, ...]]:
    return tuple(v.strip() for v in value.split(",") if v.strip()) if value else None


def _floats(text: Optional[str], n: int, option: str) -> Optional[tuple[float, ...]]:
    """"a,b,c" -> (a, b, c) with exactly n numbers, or None; a ConfigError names the option otherwise."""
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        values = ()
    if len(values) != n:
        from mt3.errors import ConfigError

        raise ConfigError(f"{option} takes {n} comma-separated numbers, got {text!r}")
    return values


def _checkpoints(values: list[str]) -> Optional[dict[str, str]]:
    """--checkpoint METHOD=DIR values -> {method: dir} (None if none); a ConfigError, before any work
    starts, when one is malformed or DIR is not a directory."""
    out = {}
    for value in values:
        method, _, where = value.partition("=")
        if not method.strip() or not where.strip() or not Path(where).is_dir():
            from mt3.errors import ConfigError

            raise ConfigError(f"--checkpoint takes METHOD=DIR, DIR an existing directory written by "
                              f"`mt3 train --method METHOD --out DIR`, got {value!r}")
        out[method.strip()] = where
    return out or None


def _fault_names() -> list[str]:
    from mt3.eval.faults import FAULTS

    return list(FAULTS)


@app.command()
def bench(
    suite: str = typer.Option("quick", help="Preset: quick (default, <= 10 min), standard, controlled (yaw ±180°), "
                                                 "thousand (the paper's 1,000 seen + 100 unseen tasks)."),
    methods: str = typer.Option("mt3", "--methods", "--method", help="Comma-separated: mt3, mtact, bc-bc, bc-ret, ret-bc."),
    skills: Optional[str] = typer.Option(None, help="Comma-separated micro skills (default: all)."),
    instances: Optional[int] = typer.Option(None, help="Instances per category (every fifth is unseen)."),
    rollouts: Optional[int] = typer.Option(None, help="Evaluation rollouts per task, each on a fresh scene."),
    demos_per_task: Optional[int] = typer.Option(None, help="Scripted demos recorded per seen task."),
    yaw: Optional[float] = typer.Option(None, help="Target yaw randomisation, ± degrees."),
    seed: int = typer.Option(0, help="Seed of the whole run."),
    depth_noise: bool = typer.Option(True, help="D415-like depth noise on every capture."),
    perturb_grasp: bool = typer.Option(True, help="Held objects start at a grasp perturbed per episode."),
    max_steps: Optional[int] = typer.Option(None, help="Control steps per episode before it counts as failed (default 900)."),
    name: Optional[str] = typer.Option(None, help="Run name (default: the preset name)."),
    out: str = typer.Option("runs", help="Parent directory of the run directory."),
    checkpoint: list[str] = typer.Option([], help="METHOD=DIR of a trained BC policy (repeatable)."),
    encoder: Optional[str] = typer.Option(None, help="Geometry encoder of the retrieving methods: voxel or learned (default: mt3.api's)."),
    estimator: Optional[str] = typer.Option(None, help="Pose estimator of mt3 and ret-bc: registration or learned (default: mt3.api's)."),
    world_shift: Optional[str] = typer.Option(None, help="X,Y,Z,YAW_DEG: the methods see the robot, camera and demos in a world frame moved by this."),
    segmenter: Optional[str] = typer.Option(None, help="Target segmentation of every method, demos included: truth (simulator masks) or learned (default: mt3.api's)."),
    recognizer: Optional[str] = typer.Option(None, help="Shape check of the segmented object before any motion (mt3 and the retrieving BC hybrids): shape (the shipped classifier; default) or none."),
    camera_check: Optional[str] = typer.Option(None, "--camera-check", help="Camera drift check of the live scene against the retrieved demo's first frame, correcting a small drift and refusing a large one (mt3 and the retrieving BC hybrids): demo (default) or none (demos from another workcell)."),
    planning_scene: Optional[str] = typer.Option(None, help="What rollouts plan around: observed (head-camera depth cloud + the known table; default) or truth (the simulator's geometry)."),
    workers: Optional[int] = typer.Option(None, help="Parallel demo and episode jobs. 1 runs in this process; more run as Ray tasks on a local Ray instance (about 10 s to start and warm up). Default: the machine's cores, at most one per 2 GiB of memory and per 12 demos + episodes (a small run stays in process). Results do not depend on it."),
    ray_address: Optional[str] = typer.Option(None, help="Join this Ray cluster (auto or HOST:PORT) instead of starting one; its CPUs set the parallelism. Needs mt3 on every node and --out on a shared file system."),
    resume: bool = typer.Option(False, help="Go on with a killed run of this --name: keep its demos and checkpoints, skip the episodes in its episodes.jsonl."),
    faults: Optional[str] = typer.Option(None, help="Comma-separated faults, each run on every applicable episode again: " + ", ".join(_fault_names()) + " (mt3.eval.faults)."),
    safety: bool = typer.Option(True, help="Check every command with the safety monitor (mt3.robot.safety) and vet open-loop plans before they move."),
    record_rerun: int = typer.Option(0, help="Write Rerun recordings (.rrd) of each method's first N episodes to <run>/rerun/."),
) -> None:
    """Record one demo per task, teach MT3 (and any other method), evaluate on fresh scenes, write a report."""
    from mt3.eval.parallel import default_workers
    from mt3.eval.runner import preset, run_bench

    try:
        config = preset(suite, name=name or suite, methods=_csv(methods), skills=_csv(skills),
                        n_instances=instances, rollouts=rollouts, demos_per_task=demos_per_task,
                        yaw_range_deg=yaw, seed=seed, out=out, depth_noise=depth_noise, max_steps=max_steps,
                        perturb_grasp=perturb_grasp,
                        checkpoints=_checkpoints(checkpoint), encoder=encoder,
                        estimator=estimator, world_shift=_floats(world_shift, 4, "--world-shift"),
                        segmenter=segmenter, recognizer=recognizer, camera_check=camera_check,
                        planning_scene=planning_scene, workers=workers,
                        ray_address=ray_address, resume=resume, faults=_csv(faults), safety=safety,
                        record_rerun=record_rerun)
        if workers is None:
            config.workers = default_workers(config.n_jobs())
        run_dir = run_bench(config, progress=rich_progress)
    except MT3Error as exc:
        _fail(exc)
    console.print((run_dir / "report.md").read_text())
    console.print(f"[green]wrote[/green] {run_dir}/report.md, results.json, success_by_macro.png, "
                  "failure_causes.png, timings.csv" + (", rerun/*.rrd" if record_rerun else ""))


@app.command()
def experiment(
    name: str = typer.Argument(..., help="size (demos per task) or diversity (tasks for a fixed demo budget)."),
    preset: str = typer.Option("cpu", help="cpu (fewer regimes and demos, the tiny BC network; for 2 cores) or full "
                                           "(the paper's protocol; BC trains on CUDA when there is one)."),
    seed: int = typer.Option(0, help="Seed of the whole experiment (instances, demo and evaluation scenes)."),
    methods: str = typer.Option(",".join(("mt3", "mtact", "bc-bc", "bc-ret", "ret-bc")), help="Comma-separated methods."),
    run_name: Optional[str] = typer.Option(None, "--name", help="Directory under --out (default: NAME-PRESET-sSEED)."),
    out: str = typer.Option("runs/experiments", help="Parent directory of the experiment directory."),
    workers: int = typer.Option(1, help="Parallel demo and episode jobs per regime (more: a local Ray instance)."),
    ray_address: Optional[str] = typer.Option(None, help="Join this Ray cluster (auto or HOST:PORT) instead."),
) -> None:
    """The paper's controlled experiments (Fig. 4): every method on the same demos, regime by regime; resumable
    (rerun the same command to go on)."""
    from mt3.eval.experiments import protocol, run_experiment

    try:
        exp_dir = run_experiment(protocol(name, preset), seed=seed, out=out, name=run_name, methods=_csv(methods),
                                 workers=workers, ray_address=ray_address, progress=rich_progress)
    except MT3Error as exc:
        _fail(exc)
    console.print((exp_dir / "summary.md").read_text())
    console.print(f"[green]wrote[/green] {exp_dir}/results.json, summary.md, fig4a.png, fig4b.png, fig4c.png, pareto.png")


@sim_app.command("tasks")
def sim_tasks(
    suite: str = typer.Option("all", help="Suite: a preset (quick, standard, controlled, thousand) or all."),
    instances: Optional[int] = typer.Option(None, help="Instances per category (every fifth is unseen)."),
    seed: int = typer.Option(0, help="Seed of the instances."),
    list_tasks: bool = typer.Option(False, "--list", help="Also list every task."),
) -> None:
    """Counts per macro skill, micro skill and category of a suite (and its tasks with --list)."""
    from mt3.tasks.suite import TaskSuite, suite_config

    try:
        the_suite = TaskSuite(suite_config(suite, seed=seed, n_instances=instances))
    except MT3Error as exc:
        _fail(exc)
    counts = the_suite.counts()
    for title, table in (("macro skill", counts["macro"]), ("micro skill", counts["micro"]),
                         ("category", counts["category"])):
        console.print(f"[bold]{len(table)} {title}s[/bold]: " + ", ".join(f"{k} {v}" for k, v in table.items()))
    console.print(f"[bold]{len(the_suite)} tasks[/bold] ({counts['split']['seen']} seen, "
                  f"{counts['split']['unseen']} unseen) over {counts['instances']} object instances")
    from mt3.sim.objects import CATEGORIES

    console.print(f"[bold]object library[/bold]: {len(CATEGORIES)} categories, "
                  f"{sum(c.n_instances for c in CATEGORIES.values())} instances")
    if list_tasks:
        for task in the_suite:
            console.print(f"{task.id:40s} {task.split:7s} \"{task.description}\"")


@sim_app.command("show")
def sim_show(
    task: str = typer.Option(..., help='Task id, e.g. "open drawer/drawer-00" (see `mt3 sim tasks`).'),
    seed: int = typer.Option(0, help="Scene seed."),
    out: Path = typer.Option(Path("head_camera.png"), help="PNG to write."),
    masks: bool = typer.Option(False, help="Also write <out>_masks.png with instance masks."),
) -> None:
    """Save a PNG of the head-camera view of one task's scene."""
    import numpy as np
    from PIL import Image

    from mt3.tasks.episode import make_episode
    from mt3.tasks.suite import SuiteConfig, TaskSuite

    try:
        the_task = TaskSuite(SuiteConfig(seed=0, n_instances=10))[task]
        episode = make_episode(the_task, np.random.default_rng(seed))
        obs = episode.world.capture()
    except MT3Error as exc:
        _fail(exc)
    Image.fromarray(obs.rgb).save(out)
    if masks:
        from mt3.eval.explain import mask_overlay

        Image.fromarray(mask_overlay(obs.rgb, obs.masks)).save(out.with_name(out.stem + "_masks.png"))
    console.print(f"[green]wrote[/green] {out} ({obs.rgb.shape[1]}x{obs.rgb.shape[0]}); objects: {', '.join(obs.masks)}")


@demos_app.command("record")
def demos_record(
    out: Path = typer.Option(..., help="DemoStore directory (created if missing)."),
    suite: str = typer.Option("quick", help="Suite preset (see `mt3 bench --help`)."),
    skills: Optional[str] = typer.Option(None, help="Comma-separated micro skills."),
    instances: Optional[int] = typer.Option(None, help="Instances per category."),
    per_task: int = typer.Option(1, help="Demos per seen task."),
    seed: int = typer.Option(0),
    robot: Optional[str] = typer.Option(None, help="pkg.module:make_robot -- record one demo from this robot while a person moves the arm, instead of scripted demos."),
    description: Optional[str] = typer.Option(None, help="With --robot: the task, e.g. 'open the drawer'."),
    target: Optional[str] = typer.Option(None, "--object", help="With --robot: the target object's noun (needed when the description names two)."),
    segmenter: Optional[str] = typer.Option(None, help="With --robot: segmenter of the first frame (default: mt3.api's; grounding-dino-sam on a real robot)."),
    duration: Optional[float] = typer.Option(None, help="With --robot: record this many seconds from the start, without waiting for Enter."),
) -> None:
    """Fill a DemoStore with scripted demos of the suite's seen tasks, or (--robot) record one demo on a robot."""
    from mt3.data.store import DemoStore
    from mt3.eval.runner import preset, record_demos
    from mt3.tasks.suite import TaskSuite

    if robot is not None:
        return _record_on_robot(out, robot, description, target, segmenter, duration)
    try:
        config = preset(suite, skills=_csv(skills), n_instances=instances, seed=seed)
        the_suite = TaskSuite(config.suite_config())
        seen = [t for t in the_suite if t.split == "seen"]
        store = DemoStore(out)
        with rich_progress("recording demos", len(seen) * per_task) as bar:
            log = record_demos(the_suite, seen, store, per_task, config.demo_attempts, bar.advance)
    except MT3Error as exc:
        _fail(exc)
    rejected = sum("rejected" in entry for entry in log)
    console.print(f"[green]stored[/green] {len(store)} demos in {out} ({rejected} scripted attempts rejected)")


def _record_on_robot(out: Path, factory: str, description: Optional[str], target: Optional[str],
                     segmenter: Optional[str], duration: Optional[float]) -> None:
    """`mt3 demos record --robot`: the first frame, then the person's demonstration at 30 Hz, into the store."""
    import importlib
    import threading

    from mt3.api import MT3, default_components
    from mt3.data.recorder import DemoRecorder
    from mt3.data.store import DemoStore

    try:
        if not description:
            raise ConfigError("--robot needs --description, e.g. --description 'open the drawer'")
        module, sep, attr = factory.partition(":")
        if not sep or not module or not attr:
            raise ConfigError(f"--robot takes pkg.module:make_robot, got {factory!r}")
        try:
            make_robot = getattr(importlib.import_module(module), attr)
        except (ImportError, AttributeError) as exc:
            raise ConfigError(f"cannot load --robot {factory!r}: {exc}") from exc
        the_robot = make_robot()
        seg = default_components(segmenter=segmenter)["segmenter"] if segmenter else None
        recorder = DemoRecorder(the_robot, description, object_name=target, segmenter=seg)
        interactive = duration is None
        if interactive:
            input("Move the arm out of the camera's view of the object, then press Enter for the first frame.")
        first = the_robot.capture()
        if interactive:
            input("Bring the arm to the start (alignment) pose, then press Enter and demonstrate.")
        recorder.start(first)
        done = threading.Event()
        if interactive:
            console.print("recording at 30 Hz; press Enter to stop")
            threading.Thread(target=lambda: (input(), done.set()), daemon=True).start()
        demo = recorder.record_for(duration, stop=done.is_set)
        demo_id = MT3(DemoStore(out)).add_demo(demo)
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]stored[/green] demo {demo_id} ({demo.skill!r}, {demo.n} samples, {demo.duration:.1f} s) in {out}")


@demos_app.command("list")
def demos_list(store: Path = typer.Option(..., help="DemoStore directory."), skill: Optional[str] = None) -> None:
    """List the demos in a store, by micro skill."""
    from mt3.data.store import DemoStore

    try:
        s = DemoStore(store, create=False)
        for name in s.skills():
            if skill is None or name == skill:
                console.print(f"[bold]{name}[/bold]: {len(s.list(skill=name))} demos")
    except MT3Error as exc:
        _fail(exc)


@demos_app.command("export")
def demos_export(
    directory: Path = typer.Argument(..., help="Output folder (new or empty)."),
    store: Path = typer.Option(..., help="DemoStore directory."),
    fmt: str = typer.Option("lerobot", "--format", help="lerobot (a LeRobotDataset v3.0) or npz (one .npz per demo)."),
    skill: Optional[str] = typer.Option(None, help="Only this micro skill's demos."),
) -> None:
    """Export a store's demos as a LeRobotDataset (v3.0) or as .npz files."""
    from mt3.data.io import export_demos
    from mt3.data.lerobot import export_store
    from mt3.data.store import DemoStore

    try:
        if fmt not in ("lerobot", "npz"):
            raise ConfigError(f"--format must be 'lerobot' or 'npz', got {fmt!r}")
        s = DemoStore(store, create=False)
        n = len(s.list(skill))
        if fmt == "lerobot":
            export_store(s, directory, skill)
        else:
            export_demos(s, directory, skill)
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]exported[/green] {n} demos to {directory} ({fmt})")


@demos_app.command("import")
def demos_import(
    directory: Path = typer.Argument(..., help="A folder written by `mt3 demos export` (LeRobot or npz)."),
    store: Path = typer.Option(..., help="DemoStore directory (created if missing)."),
    rgb_format: str = typer.Option("jpeg", help="How the store encodes RGB: jpeg (lossy, small) or png (lossless)."),
) -> None:
    """Add the demos of an export (a LeRobotDataset from mt3, or .npz files) to a store, embedded by mt3.api's encoder."""
    from mt3.api import MT3
    from mt3.data.lerobot import read_demos
    from mt3.data.store import DemoStore

    try:
        demos = read_demos(directory)
        ids = MT3(DemoStore(store, rgb_format=rgb_format)).add_demos(demos)
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]imported[/green] {len(ids)} demos from {directory} into {store}")


@demos_app.command("repair")
def demos_repair(store: Path = typer.Option(..., help="DemoStore directory (no other process may write to it meanwhile).")) -> None:
    """Restore the newest intact version of a damaged store; damaged files move to its quarantine/ folder."""
    from mt3.data.repair import repair_store

    try:
        report = repair_store(store)
    except MT3Error as exc:
        _fail(exc)
    console.print(report.summary(), markup=False, highlight=False, soft_wrap=True)


@app.command()
def report(run: Path = typer.Option(..., help="Run directory written by `mt3 bench` (finished, running or killed).")) -> None:
    """Write report.md of a run from its episode journal (a partial run's report says how much has run)."""
    from mt3.eval.runner import report_journal

    try:
        path = report_journal(run)
    except MT3Error as exc:
        _fail(exc)
    console.print(path.read_text())
    console.print(f"[green]wrote[/green] {path}")


@app.command()
def explain(
    run: Path = typer.Option(..., help="Run directory written by `mt3 bench`."),
    episode: int = typer.Option(..., help="Episode index in results.json."),
    out: Optional[Path] = typer.Option(None, help="Output directory (default: <run>/explain/<episode>)."),
    rerun: bool = typer.Option(False, "--rerun", help="Also run the episode again, recording it as a Rerun .rrd."),
) -> None:
    """Save images explaining one episode's decision: scene vs demo, registration, transferred trajectory."""
    from mt3.eval.explain import explain_episode, rerun_recording

    try:
        paths = explain_episode(run, episode, out)
        if rerun:
            path, same = rerun_recording(run, episode, out)
            paths.append(path)
            if not same:
                console.print("[yellow]the replayed episode ended differently from the recorded one[/yellow]")
    except MT3Error as exc:
        _fail(exc)
    for p in paths:
        console.print(f"[green]wrote[/green] {p}")


@train_app.callback(invoke_without_command=True)
def train(
    ctx: typer.Context,
    method: Optional[str] = typer.Option(None, help="BC method to train: mtact, bc-bc, bc-ret, ret-bc."),
    store: Optional[Path] = typer.Option(None, help="DemoStore with the demonstrations."),
    out: Optional[Path] = typer.Option(None, help="Checkpoint directory (give it to `mt3 bench --checkpoint METHOD=DIR`)."),
    steps: Optional[int] = typer.Option(None, help="Gradient steps per policy (default: BCConfig.steps); with --epochs, the cap."),
    epochs: Optional[float] = typer.Option(None, help="Budget in passes over the training samples (scales with the data)."),
    val_fraction: Optional[float] = typer.Option(None, help="Demos held out for validation; the best validated weights are kept."),
    patience: Optional[int] = typer.Option(None, help="Stop after this many validations without improvement (0: never)."),
    size: Optional[str] = typer.Option(None, help="Network preset: tiny, cpu (default) or act (ACT's sizes, a GPU's)."),
    trajectories_per_demo: Optional[int] = typer.Option(None, help="Synthetic alignment trajectories per demo (paper: 1,000)."),
    device: Optional[str] = typer.Option(None, help="cpu or cuda (default: cuda when available)."),
    resume: bool = typer.Option(True, help="Resume from the checkpoint in --out if there is one."),
) -> None:
    """Train a BC baseline on a DemoStore (`mt3 train --method mtact --store S --out D`), or a perception model (subcommands)."""
    if ctx.invoked_subcommand is not None:
        return
    if method is None or store is None or out is None:
        console.print(ctx.get_help())
        raise typer.Exit(code=0 if method is None and store is None and out is None else 2)
    from mt3.data.store import DemoStore
    from mt3.policies.bc.config import BCConfig
    from mt3.policies.bc.train import train as train_bc

    overrides = {k: v for k, v in {"steps": steps, "epochs": epochs, "val_fraction": val_fraction, "patience": patience,
                                   "trajectories_per_demo": trajectories_per_demo}.items() if v is not None}
    try:
        config = BCConfig(**overrides)
        config = config.sized(size) if size else config
        path = train_bc(method, DemoStore(store, create=False), out, config, resume=resume, device=device)
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]trained[/green] {method} -> {path}; evaluate with: mt3 bench --methods mt3,{method} --checkpoint {method}={path}")


def _train_perception(which: str, out: Path, cache: Path, steps: int | None, minutes: float, seed: int,
                      resume: bool, views: int) -> None:
    from dataclasses import replace

    from mt3.perception.training import (EncoderTrainConfig, PoseTrainConfig, RecognizerTrainConfig, train_encoder,
                                         train_pose, train_recognizer)
    from mt3.sim.objects.base import TRAINING_SEED
    from mt3.sim.perception_data import PerceptionDataConfig, load_or_generate, recognizer_splits, training_splits

    try:  # the clean stream's objects, every library category, domain-randomised views
        data = load_or_generate(PerceptionDataConfig(views_per_object=views, seed=TRAINING_SEED + seed), cache,
                                progress=lambda i, n: console.print(f"rendered {i}/{n} objects") if i % 50 == 0 else None)
        train_views, val_views = (recognizer_splits if which == "recognizer" else training_splits)(data)
        budget = {"seed": seed, "max_time_s": minutes * 60, **({"steps": steps} if steps is not None else {})}
        cfg, train = {"encoder": (EncoderTrainConfig, train_encoder), "pose": (PoseTrainConfig, train_pose),
                      "recognizer": (RecognizerTrainConfig, train_recognizer)}[which]
        cfg = cfg()
        cfg.train = replace(cfg.train, **budget)
        result = train(cfg, out, train_views, val_views, resume=resume)
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]trained[/green] {which}: {result}")


def _perception_command(which: str, doc: str):
    """A `mt3 train <which>` command (encoder, pose and recognizer share their options)."""

    def command(
        out: Path = typer.Option(Path(f"runs/train/{which}"), help="Output directory (model.pt, log.csv, checkpoint.pt)."),
        cache: Path = typer.Option(Path("runs/perception_data"), help="Cache of rendered training views."),
        steps: Optional[int] = typer.Option(None, help="Optimiser steps (default: the model's training config)."),
        minutes: float = typer.Option(60.0, help="Wall-clock budget."),
        seed: int = typer.Option(0, help="Training seed; views are drawn at 10000 + seed."),
        resume: bool = typer.Option(True),
        views: int = typer.Option(8, help="Rendered views per training object."),
    ) -> None:
        _train_perception(which, out, cache, steps, minutes, seed, resume, views)

    command.__doc__ = doc
    return command


train_app.command("encoder")(_perception_command(
    "encoder", "Train the PointNet++ occupancy geometry encoder on domain-randomised views of the object library."))
train_app.command("pose")(_perception_command(
    "pose", "Train the 4-DoF pose regressor (yaw bins + residual + translation) on pairs of domain-randomised views."))
train_app.command("recognizer")(_perception_command(
    "recognizer", "Train the shape recognizer (PointNet++ classifier over the library's nouns) with which MT3 "
                  "checks that the segmented object resembles the retrieved demo's before any motion."))


@train_app.command("segmenter")
def train_segmenter_command(
    out: Path = typer.Option(Path("runs/train/segmenter"), help="Output directory (model.pt, log.csv, checkpoint.pt)."),
    cache: Path = typer.Option(Path("runs/segmentation_data"), help="Cache of rendered training scenes."),
    steps: Optional[int] = typer.Option(None, help="Optimiser steps (default: the segmenter's training config)."),
    minutes: float = typer.Option(60.0, help="Wall-clock budget."),
    seed: int = typer.Option(0, help="Training seed; scenes are drawn at 10000 + seed."),
    resume: bool = typer.Option(True),
    scenes: int = typer.Option(700, help="Rendered training scenes (4 views each; 60 more for validation)."),
) -> None:
    """Train the image + noun -> mask segmenter on cluttered renders of the object library's clean stream."""
    from dataclasses import replace

    from mt3.perception.models.segmenter_net import noun_text
    from mt3.perception.segmenter_training import SegmenterTrainConfig, train_segmenter
    from mt3.retrieval.text_embedding import TextEmbedder
    from mt3.sim.objects import CATEGORIES
    from mt3.sim.objects.base import TRAINING_SEED
    from mt3.sim.segmentation_data import SegmentationDataConfig, load_or_generate

    try:
        data_cfg = SegmentationDataConfig(n_scenes=scenes, seed=TRAINING_SEED + seed)
        report = lambda split: lambda i, n: console.print(f"{split}: rendered {i}/{n} scenes") if i % 50 == 0 else None  # noqa: E731
        val = load_or_generate(replace(data_cfg, n_scenes=60), cache, "val", report("val"))
        train = load_or_generate(data_cfg, cache, "train", report("train"))
        names = sorted(CATEGORIES)
        nouns = dict(zip(names, TextEmbedder().embed([noun_text(c) for c in names])))
        cfg = SegmenterTrainConfig()
        cfg.train = replace(cfg.train, seed=seed, max_time_s=minutes * 60, **({"steps": steps} if steps else {}))
        result = train_segmenter(cfg, out, train, nouns, {"val_instance": val}, resume=resume,
                                 metadata={"data": data_cfg.key(), "train_views": len(train), "val_views": len(val),
                                           "categories": names})
    except MT3Error as exc:
        _fail(exc)
    console.print(f"[green]trained[/green] segmenter: {result}")


def main() -> None:  # pragma: no cover
    app()


if __name__ == "__main__":  # pragma: no cover
    main()
