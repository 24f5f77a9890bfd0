"""BC training samples built from demonstrations: interaction, synthetic alignment, or both joined.

Every sample is a handful of indices into one pose table (world-frame waypoints): the current pose,
its k future poses (the action chunk, with terminal flags) and its h past poses (the history), plus
an object cloud (world frame) and its task description. The cloud is the demo's first frame, or with
`config.closed_loop` and a demo `ObjectTrack` the frame seen at that waypoint (interaction waypoints;
synthetic alignment waypoints keep the first frame, as the object has not moved yet). Labels are
computed per batch by `processor.make_labels`, after augmentation, so a perturbed current pose is
relabelled consistently (actions, history and the EE-frame cloud all move with it).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Sequence

import numpy as np

from mt3.data.track import ObjectTrack
from mt3.errors import ConfigError
from mt3.policies.bc import alignment_data
from mt3.policies.bc.config import BCConfig
from mt3.policies.bc.processor import (
    binarize_gripper,
    chunk_indices,
    drop_clusters,
    history_indices,
    jitter_history,
    make_labels,
    perturb_pose,
    relative_vecs,
    resample,
    subsample_indices,
)


@dataclass
class DemoSource:
    """What BC needs from one demo: T_world_ee (N,4,4), gripper (N,), object cloud (P,3) world, text, and
    optionally the object's `ObjectTrack` through the demo."""

    T_world_ee: np.ndarray
    gripper: np.ndarray
    points_world: np.ndarray
    description: str
    skill: str = ""
    object_name: str = ""
    track: ObjectTrack | None = None

    @classmethod
    def from_demo(cls, demo: Any, voxel_size: float = 0.005, track: ObjectTrack | None = None) -> DemoSource:
        return cls(demo.T_world_ee, demo.gripper, demo.points_world(voxel_size), demo.description,
                   demo.skill, demo.object_name, track)


@dataclass
class _Builder:
    k: int
    h: int
    poses: list[np.ndarray] = field(default_factory=list)
    grip: list[np.ndarray] = field(default_factory=list)
    n_poses: int = 0
    rows: dict[str, list] = field(default_factory=lambda: {
        n: [] for n in ("cur", "fut", "term", "past", "cloud", "text", "demonstrated")})

    def add_poses(self, T: np.ndarray, g: np.ndarray) -> int:
        offset = self.n_poses
        self.poses.append(np.asarray(T, dtype=np.float64))
        self.grip.append(np.asarray(g, dtype=np.float32))
        self.n_poses += T.shape[0]
        return offset

    def add_row(self, cur: int, fut: np.ndarray, term: np.ndarray, past: np.ndarray,
                cloud: int, text: int, demonstrated: bool) -> None:
        for name, value in zip(self.rows, (cur, fut, term, past, cloud, text, demonstrated)):
            self.rows[name].append(value)

    def add_trajectory(self, T: np.ndarray, g: np.ndarray, clouds: np.ndarray, text: int,
                       demo_from: int) -> int:
        """Rows for every waypoint of one trajectory (M,4,4), waypoint i seeing cloud clouds[i] (M,);
        waypoints >= demo_from are demonstrated ones (the rest synthetic). Returns the pose-table offset."""
        offset = self.add_poses(T, g)
        M = T.shape[0]
        for i in range(M):
            fut, term = chunk_indices(M, i, self.k)
            self.add_row(offset + i, offset + fut, term, offset + history_indices(i, self.h), int(clouds[i]), text,
                         i >= demo_from)
        return offset

    def add_near_target(self, offset: int, goal: int, poses: np.ndarray, M: int, cloud: int, text: int) -> None:
        """Synthetic rows at perturbed poses (n,4,4) around waypoint `goal` of the M-waypoint trajectory
        at pose-table `offset`: labelled as the step just before the goal, history as seen from the goal."""
        g = np.full(poses.shape[0], self.grip[-1][goal], dtype=np.float32)
        base = self.add_poses(poses, g)
        fut, term = chunk_indices(M, goal - 1, self.k)
        past = offset + history_indices(goal, self.h)
        for j in range(poses.shape[0]):
            self.add_row(base + j, offset + fut, term, past, cloud, text, False)


class BCDataset:
    """Samples for one BC policy (`config.phase`) over a list of `DemoSource`s.

    text_embeddings: (T, D) float32, one row per distinct description (`self.texts`).
    """

    def __init__(self, sources: Sequence[DemoSource], config: BCConfig, text_embeddings: np.ndarray,
                 texts: Sequence[str], rng: np.random.Generator):
        if not sources:
            raise ConfigError("BCDataset needs at least one demonstration; add demos to the store first")
        self.config = config
        self.texts = list(texts)
        self.text_embeddings = np.asarray(text_embeddings, dtype=np.float32)
        if self.text_embeddings.shape[0] != len(self.texts):
            raise ConfigError("text_embeddings needs one row per text")
        self.clouds: list[np.ndarray] = []
        b = _Builder(config.chunk, config.history)
        for src in sources:
            self._add_source(b, src, self.texts.index(src.description), rng)
        self.poses = np.concatenate(b.poses)
        self.gripper = np.concatenate(b.grip)
        self.cur = np.asarray(b.rows["cur"], dtype=np.int64)
        self.fut = np.stack(b.rows["fut"]).astype(np.int64)
        self.term = np.stack(b.rows["term"]).astype(np.float32)
        self.past = np.stack(b.rows["past"]).astype(np.int64)
        self.cloud = np.asarray(b.rows["cloud"], dtype=np.int64)
        self.text = np.asarray(b.rows["text"], dtype=np.int64)
        self.demonstrated = np.asarray(b.rows["demonstrated"], dtype=bool)   # else a synthetic alignment row

    def _waypoint_clouds(self, src: DemoSource, keep: np.ndarray) -> tuple[int, np.ndarray]:
        """Add the source's clouds; (first-frame cloud index, (M,) cloud index per kept interaction waypoint)."""
        first = len(self.clouds)
        self.clouds.append(np.asarray(src.points_world, dtype=np.float32))
        if src.track is None or not self.config.closed_loop or self.config.phase == "alignment":
            return first, np.full(len(keep), first)
        self.clouds += src.track.clouds
        return first, first + 1 + src.track.frame_at(keep)

    def _add_source(self, b: _Builder, src: DemoSource, t: int, rng: np.random.Generator) -> None:
        cfg = self.config
        keep = subsample_indices(src.T_world_ee, src.gripper, cfg.spacing_m, cfg.rot_spacing_rad)
        T_int, g_int = np.asarray(src.T_world_ee)[keep], binarize_gripper(src.gripper)[keep]
        d, c_int = self._waypoint_clouds(src, keep)
        if cfg.phase == "interaction":
            b.add_trajectory(T_int, g_int, c_int, t, demo_from=0)
            return
        if cfg.start_lo is None:
            raise ConfigError("BCConfig.start_lo/start_hi are unset: train through train_methods (which derives "
                              "them from the demos' workspace) or give the start cuboid")
        trajs = alignment_data.alignment_trajectories(
            T_int[0], cfg.trajectories_per_demo, rng, cfg.start_lo, cfg.start_hi, cfg.spacing_m,
            np.deg2rad(cfg.start_yaw_range_deg), np.deg2rad(cfg.start_tilt_deg))
        tr_lo, tr_hi = cfg.near_target_trans_m
        rot = tuple(np.deg2rad(cfg.near_target_rot_deg))
        for T_align in trajs:
            n_align = T_align.shape[0]
            if cfg.phase == "alignment":
                T, g = T_align, np.full(n_align, g_int[0], dtype=np.float32)
                clouds = np.full(n_align, d)
            else:  # full: alignment (minus its duplicate goal) joined to the interaction waypoints
                T = np.concatenate([T_align[:-1], T_int])
                g = np.concatenate([np.full(n_align - 1, g_int[0], dtype=np.float32), g_int])
                clouds = np.concatenate([np.full(n_align - 1, d), c_int])
            goal = n_align - 1
            offset = b.add_trajectory(T, g, clouds, t, demo_from=goal if cfg.phase == "full" else T.shape[0])
            near = alignment_data.near_target_poses(T[goal], n_align, (tr_lo, tr_hi), rot, rng)
            b.add_near_target(offset, goal, near, T.shape[0], int(clouds[goal]), t)

    def __len__(self) -> int:
        return int(self.cur.shape[0])

    def raw_labels(self, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Un-augmented (B, k, 6) actions and (B, h, 6) history for sample indices (B,)."""
        T_cur = self.poses[self.cur[idx]]
        return relative_vecs(T_cur, self.poses[self.fut[idx]]), relative_vecs(T_cur, self.poses[self.past[idx]])

    def batch(self, idx: np.ndarray, rng: np.random.Generator, augment: bool = True) -> dict[str, np.ndarray]:
        """Network inputs/targets for samples idx (B,): points (B,P,3) EE frame, history (B,h,6),
        text (B,D), actions (B,k,6), gripper (B,k), terminal (B,k)."""
        cfg = self.config
        out: dict[str, list] = {n: [] for n in ("points", "history", "text", "actions", "gripper", "terminal")}
        max_rot = np.deg2rad(cfg.perturb_rot_deg)
        for s in np.asarray(idx):
            T_cur = self.poses[self.cur[s]]
            pts = self.clouds[self.cloud[s]]
            if augment:
                if self.demonstrated[s] and (cfg.perturb_trans_m > 0 or max_rot > 0):
                    T_cur = perturb_pose(T_cur, (0.0, cfg.perturb_trans_m), (0.0, max_rot), rng)
                if rng.random() < cfg.drop_prob:
                    pts = drop_clusters(pts, cfg.n_clusters, cfg.n_drop_clusters, rng)
            pts = resample(pts, cfg.n_points, rng)
            lab = make_labels(T_cur, self.poses[self.fut[s]], self.gripper[self.fut[s]], self.term[s],
                              self.poses[self.past[s]], pts)
            history, points = lab.history, lab.points_ee
            if augment:
                points = points + rng.normal(0, cfg.point_noise_m, size=points.shape).astype(np.float32)
                noise = (cfg.history_noise_m, cfg.history_noise_rad) if self.demonstrated[s] else \
                    (cfg.synthetic_history_noise_m, cfg.synthetic_history_noise_rad)
                history = jitter_history(history, *noise, rng)
            for name, value in (("points", points), ("history", history), ("actions", lab.actions),
                                ("gripper", lab.gripper), ("terminal", lab.terminal),
                                ("text", self.text_embeddings[self.text[s]])):
                out[name].append(value)
        return {n: np.stack(v).astype(np.float32) for n, v in out.items()}
