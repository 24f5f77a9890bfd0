"""`mt3 explain`: images that show why an episode went the way it did.

1. scene_vs_demo.png: the live head-camera view and the retrieved demo's first frame, target masks tinted.
2. registration.png: top-down and side views of the demo cloud before and after `T_delta`, over the live cloud.
3. trajectory.png: the transferred trajectory (`T_delta @ T_world_ee_demo`) projected into the live view.
The episode's scene is rebuilt from the run's seed, so nothing but results.json and the store is needed.
`rerun_recording` runs the episode again with the run's settings and records it as a Rerun `.rrd`
(`mt3.eval.rerun_log`).
"""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from mt3.errors import ConfigError
from mt3.geometry import se3
from mt3.geometry.pointcloud import depth_to_points_world

PALETTE = np.array([[230, 25, 75], [60, 180, 75], [0, 130, 200], [245, 130, 48], [145, 30, 180],
                    [70, 240, 240], [240, 50, 230], [210, 245, 60], [250, 190, 212], [0, 128, 128]], np.uint8)


def mask_overlay(rgb: np.ndarray, masks: dict[str, np.ndarray] | np.ndarray, alpha: float = 0.5) -> np.ndarray:
    """rgb (H, W, 3) uint8 with each mask (H, W) bool tinted in its own colour."""
    out = rgb.astype(np.float32).copy()
    items = masks.values() if isinstance(masks, dict) else [masks]
    for i, mask in enumerate(items):
        out[mask] = (1 - alpha) * out[mask] + alpha * PALETTE[i % len(PALETTE)]
    return out.astype(np.uint8)


def project_world(points_world: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray) -> np.ndarray:
    """(N, 3) world points to (N, 2) pixels (u, v); points behind the camera become NaN."""
    p = se3.apply(se3.inverse(T_world_cam), np.asarray(points_world, dtype=np.float64))
    uv = np.full((len(p), 2), np.nan)
    front = p[:, 2] > 1e-6
    uv[front] = (p[front, :2] / p[front, 2:3]) * [K[0, 0], K[1, 1]] + [K[0, 2], K[1, 2]]
    return uv


def _load_episode(run: Path, index: int):
    """(config, episode record) of a bench run; ConfigError when results.json is missing, corrupt or incomplete."""
    path = run / "results.json"
    try:
        results = json.loads(path.read_text())
        config, episodes = results["config"], list(results["episodes"])
        n = len(episodes)
        record = episodes[index] if 0 <= index < n else None
        if record is not None:
            config["suite"], record["task"], record["rollout"]   # what explain_episode reads
    except OSError as exc:
        raise ConfigError(f"{run} is not a bench run directory: cannot read {path} ({exc.strerror or exc})") from exc
    except (ValueError, KeyError, TypeError, IndexError) as exc:
        raise ConfigError(f"{path} is corrupt or not written by `mt3 bench` ({type(exc).__name__}: {exc}); "
                          "rerun the bench") from exc
    if record is None:
        raise ConfigError(f"episode {index} is not in {path} (it has {n} episodes, 0..{n - 1})")
    return config, record


def explain_episode(run: Path, index: int, out: Path | None = None) -> list[Path]:
    """Rebuild episode `index` of a bench run and write the three explanation images."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from mt3.data.store import DemoStore
    from mt3.eval.frames import shifted_observation, world_shift
    from mt3.eval.evaluation import EVAL_STREAM
    from mt3.tasks.episode import make_episode
    from mt3.tasks.suite import SuiteConfig, TaskSuite

    run = Path(run)
    config, record = _load_episode(run, index)
    plan = record.get("plan") or {}
    if not plan.get("demo_id"):
        raise ConfigError(f"episode {index} made no retrieval decision ({record.get('error') or 'no plan'}); nothing to explain")
    suite = TaskSuite(SuiteConfig.from_dict(config["suite"]))
    task = suite[record["task"]]
    seed = (record.get("seeds") or {}).get("scene") or suite.scene_seed(task, EVAL_STREAM + record["rollout"])
    episode = make_episode(task, np.random.default_rng(seed), depth_noise=config.get("depth_noise", False))
    try:
        obs = episode.world.capture()
    finally:
        episode.world.close()
    if config.get("world_shift"):   # the run's methods saw this world frame (mt3.eval.frames)
        obs = shifted_observation(obs, world_shift(*config["world_shift"]))
    demo = DemoStore(run / "store", create=False).get(plan["demo_id"])
    out = Path(out) if out is not None else run / "explain" / str(index)
    out.mkdir(parents=True, exist_ok=True)
    T_delta = np.asarray(plan["T_delta"]) if plan.get("T_delta") is not None else np.eye(4)
    label = record["command"]
    verdict = "success" if record["success"] else f"failure: {record['failure']}"

    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    live_mask = obs.masks.get(demo.object_name, np.zeros(obs.depth.shape, bool))
    axes[0].imshow(mask_overlay(obs.rgb, live_mask))
    axes[0].set_title(f"live: {label!r} ({record['instance']}) — {verdict}")
    axes[1].imshow(mask_overlay(demo.rgb, demo.mask))
    axes[1].set_title(f"retrieved demo {plan['demo_id'][:8]} ({demo.metadata.get('instance', '?')}), score {plan.get('score', 0):.3f}")
    for ax in axes:
        ax.axis("off")
    paths = [out / "scene_vs_demo.png"]
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    live = depth_to_points_world(obs.depth, obs.K, obs.T_world_cam, live_mask) if live_mask.any() else np.zeros((0, 3))
    demo_pts = demo.points_world()
    moved = se3.apply(T_delta, demo_pts)
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.6))
    views = [("before: top-down (x, y)", demo_pts, (0, 1)), ("after T_delta: top-down (x, y)", moved, (0, 1)),
             ("after T_delta: side (x, z)", moved, (0, 2))]
    for ax, (title, pts, (a, b)) in zip(axes, views):
        ax.scatter(live[:, a], live[:, b], s=1, c="0.6", label="live")
        ax.scatter(pts[:, a], pts[:, b], s=1, c="tab:red", label="demo")
        ax.set_title(title)
        ax.set_aspect("equal")
        ax.legend(markerscale=8)
    fig.suptitle(f"registration: fitness {plan.get('fitness') or 0:.3f}, inlier RMSE {1000 * (plan.get('inlier_rmse') or 0):.1f} mm")
    paths.append(out / "registration.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)

    trajectory = T_delta @ demo.T_world_ee
    uv = project_world(trajectory[:, :3, 3], obs.K, obs.T_world_cam)
    closed = demo.gripper >= 0.5
    fig, ax = plt.subplots(figsize=(8, 6))
    ax.imshow(obs.rgb)
    ax.plot(uv[:, 0], uv[:, 1], "-", c="yellow", lw=2, label="transferred trajectory")
    ax.scatter(uv[closed, 0], uv[closed, 1], s=6, c="tab:red", label="gripper closed", zorder=3)
    ax.scatter(uv[:1, 0], uv[:1, 1], s=60, marker="*", c="cyan", label="alignment pose", zorder=4)
    ax.set_xlim(0, obs.rgb.shape[1])
    ax.set_ylim(obs.rgb.shape[0], 0)
    ax.axis("off")
    ax.legend(loc="lower left")
    ax.set_title(f"{label!r}: transferred demo trajectory")
    paths.append(out / "trajectory.png")
    fig.tight_layout()
    fig.savefig(paths[-1], dpi=100)
    plt.close(fig)
    return paths


def rerun_recording(run: Path, index: int, out: Path | None = None) -> tuple[Path, bool]:
    """Episode `index` of a bench run, run again (`mt3.eval.runner.replay_episode`) and recorded into
    `<out>/episode.rrd`; returns the file and whether the replay ended as the recorded episode did."""
    from mt3.eval.runner import replay_episode

    run = Path(run)
    _, record = _load_episode(run, index)
    out = Path(out) if out is not None else run / "explain" / str(index)
    path = out / "episode.rrd"
    again = replay_episode(run, record, path)
    return path, (again["success"], again["failure"]) == (record["success"], record["failure"])
