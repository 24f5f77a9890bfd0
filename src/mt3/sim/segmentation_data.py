"""Training images for the learned segmenter, rendered with MuJoCo in cluttered table-top scenes.

Each *scene* is the benchmark's world (robot, table, head camera) holding 2-5 library objects of
different categories from the clean seed stream (instances at seeds >= `TRAINING_SEED`, which no
benchmark suite uses), with a chance of 1-2 other instances of one of those categories, and 3-14
clutter primitives packed around them, so objects occlude one another. Each *view* renders the scene
from one camera: the home head camera with jitter, or (with `randomization`) a random camera of
`mt3.sim.randomization` (distance, elevation, azimuth, FOV); every view is resized to
`width x height`, with one of the depth-noise models. Labels: an (H, W) uint8 image of object
indices (0 = background or anything else) and, per scene, the category of each index, so a query
"noun" has as its mask every pixel of every instance of that category.
Splits by instance: "train" scenes draw instance indices below `n_instances`, "val" scenes the next
`n_val_instances` indices (other objects) from another scene stream; both cover every category.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
import torch

from mt3.config import plain_fields
from mt3.errors import ConfigError, SimError
from mt3.geometry import se3
from mt3.perception.models.segmenter_net import nearest_resized, resized_frame
from mt3.sim import objects
from mt3.sim.camera import CameraConfig, mujoco_camera_quat_wxyz
from mt3.sim.objects.base import TRAINING_SEED
from mt3.sim.randomization import DomainRandomization, noisy_depth, sample_camera
from mt3.sim.scene import HEAD_CAMERA, TABLE_HEIGHT, TASK_SPACE_XY_HI, TASK_SPACE_XY_LO, SceneConfig, SceneObject
from mt3.sim.world import build_world

#: Where objects stand: the benchmark's clutter area (world frame, m).
PLACE_XY_LO, PLACE_XY_HI = (0.33, -0.52), (0.95, 0.52)
CLEARANCE = 0.01


@dataclass
class SegmentationDataConfig:
    """What to render: ``n_scenes`` scenes x ``views_per_scene`` views at ``width x height``.
    Objects per scene: ``targets`` library categories (distinct), instance indices below
    ``n_instances`` at ``instance_seed`` (>= TRAINING_SEED; validation scenes use the next
    ``n_val_instances`` indices); ``kin_chance`` of 1-2 more instances of
    one of them; ``clutter`` primitives. ``home_share`` of the views use the home head camera
    (position jittered by ``home_jitter_m``), the rest a camera from ``randomization``."""

    n_scenes: int = 600
    views_per_scene: int = 4
    width: int = 256
    height: int = 192
    targets: tuple[int, int] = (2, 5)
    kin_chance: float = 0.5
    clutter: tuple[int, int] = (3, 14)
    n_instances: int = 7
    n_val_instances: int = 3
    instance_seed: int = TRAINING_SEED
    seed: int = TRAINING_SEED
    home_share: float = 0.5
    home_jitter_m: float = 0.08
    randomization: DomainRandomization = field(default_factory=lambda: DomainRandomization(
        distance_m=(0.5, 1.4), resolutions=((640, 480),)))

    def __post_init__(self) -> None:
        plain_fields(self)
        if self.instance_seed < TRAINING_SEED:
            raise ConfigError(f"training objects come from instance seeds >= {TRAINING_SEED} (the clean stream), "
                              f"got instance_seed={self.instance_seed}")
        if self.n_scenes < 1 or self.views_per_scene < 1 or self.width < 32 or self.height < 32:
            raise ConfigError("SegmentationDataConfig: n_scenes, views_per_scene >= 1 and an image of >= 32 px needed")
        if not 1 <= self.targets[0] <= self.targets[1] or not 0 <= self.clutter[0] <= self.clutter[1]:
            raise ConfigError(f"targets {self.targets} and clutter {self.clutter} must be (lo, hi) ranges, targets >= 1")

    def key(self) -> str:
        """Short hash naming the cache file of this configuration."""
        return hashlib.sha1(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]

    def instance_indices(self, split: str) -> range:
        """Instance indices of "train" or "val" scenes (disjoint)."""
        if split not in ("train", "val"):
            raise ConfigError(f"unknown split {split!r}; use 'train' or 'val'")
        n = self.n_instances
        return range(n) if split == "train" else range(n, n + self.n_val_instances)


@dataclass
class SegmentationDataset:
    """V views: ``rgb`` (V, H, W, 3) uint8, ``depth`` (V, H, W) float16 m (0 = invalid), ``labels``
    (V, H, W) uint8 object index per pixel (0 = none), ``scene`` (V,) into ``scene_categories``
    (per scene: the category of index 1, 2, ...; index k is entry k-1)."""

    rgb: np.ndarray
    depth: np.ndarray
    labels: np.ndarray
    scene: np.ndarray
    scene_categories: list[list[str]]

    def __len__(self) -> int:
        return int(self.rgb.shape[0])

    def categories_of(self, view: int) -> list[str]:
        return self.scene_categories[int(self.scene[view])]

    def mask(self, view: int, category: str) -> np.ndarray:
        """(H, W) bool: every pixel of every instance of ``category`` in the view."""
        ids = [k + 1 for k, c in enumerate(self.categories_of(view)) if c == category]
        return np.isin(self.labels[view], ids)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, rgb=self.rgb, depth=self.depth, labels=self.labels, scene=self.scene,
                            meta=np.array(json.dumps(self.scene_categories)))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "SegmentationDataset":
        with np.load(Path(path)) as f:
            return cls(f["rgb"], f["depth"], f["labels"], f["scene"], json.loads(str(f["meta"])))


def _place(radii: list[float], rng: np.random.Generator) -> list[np.ndarray] | None:
    """Non-overlapping xy (rejection sampling, largest first) for footprints of `radii`; None if one does not fit."""
    lo, hi = np.array(PLACE_XY_LO), np.array(PLACE_XY_HI)
    placed: list[tuple[np.ndarray, float]] = []
    out: list[np.ndarray | None] = [None] * len(radii)
    for i in np.argsort(radii)[::-1]:
        r = radii[i]
        for _ in range(200):
            xy = rng.uniform(lo + min(r, 0.2), hi - min(r, 0.2))
            if all(np.linalg.norm(xy - c) >= r + rc + CLEARANCE for c, rc in placed):
                placed.append((xy, r))
                out[i] = xy
                break
        else:
            return None
    return out  # type: ignore[return-value]


def scene_objects(config: SegmentationDataConfig, indices: range, rng: np.random.Generator
                  ) -> tuple[list[SceneObject], list[str]]:
    """(scene objects, category of each labelled object in order): distinct library categories, maybe
    kin of one of them, then clutter; objects that face the robot are turned toward it."""
    n = int(rng.integers(config.targets[0], config.targets[1] + 1))
    cats = [str(c) for c in rng.choice(sorted(objects.CATEGORIES), size=n, replace=False)]
    if rng.uniform() < config.kin_chance:
        cats += [cats[0]] * int(rng.integers(1, 3))
    picks = [objects.make_instance(c, int(rng.choice(indices)), config.instance_seed) for c in cats]
    clutter = [objects.make_distractor(k, rng) for k in range(int(rng.integers(config.clutter[0], config.clutter[1] + 1)))]
    everything = picks + clutter
    while (xys := _place([o.footprint_radius for o in everything], rng)) is None:
        everything = everything[:-1]  # clutter goes first, then the last library object
        if not everything:
            raise SimError("no object fits the table; lower SegmentationDataConfig.targets")
    out = []
    for k, (inst, xy) in enumerate(zip(everything, xys)):
        yaw = rng.uniform(-np.pi, np.pi)
        if inst.category != "distractor" and objects.CATEGORIES[inst.category].faces_robot:
            yaw = np.arctan2(-xy[1], -xy[0]) + rng.uniform(-0.8, 0.8)
        free = inst.category == "distractor" or objects.CATEGORIES[inst.category].free
        out.append(SceneObject(f"o{k}", inst.builder(), se3.make_4dof(xy[0], xy[1], TABLE_HEIGHT, yaw),
                               free=free, category=inst.category))
    return out, [str(o.category) for o in everything if o.category != "distractor"]


def _set_camera(world, camera: CameraConfig) -> None:
    """Move the world's head camera (pose and FOV; the render size stays) and update kinematics."""
    m = world.model
    cam = m.camera(HEAD_CAMERA).id
    m.body_pos[m.cam_bodyid[cam]] = camera.position_world
    m.cam_quat[cam] = mujoco_camera_quat_wxyz(camera.T_world_cam())
    m.cam_fovy[cam] = camera.fovy_deg
    world.forward()


def _view_camera(config: SegmentationDataConfig, rng: np.random.Generator) -> CameraConfig:
    home = CameraConfig()
    if rng.uniform() < config.home_share:
        jitter = rng.uniform(-config.home_jitter_m, config.home_jitter_m, 3)
        return CameraConfig(position_world=tuple(np.add(home.position_world, jitter)),
                            target_world=tuple(np.add(home.target_world, np.r_[jitter[:2], 0.0])),
                            hfov_deg=float(home.hfov_deg + rng.uniform(-5, 5)))
    centre = np.array([*(np.add(TASK_SPACE_XY_LO, TASK_SPACE_XY_HI) / 2), TABLE_HEIGHT])
    return sample_camera(config.randomization, centre, rng)


def render_scene(config: SegmentationDataConfig, indices: range, rng: np.random.Generator):
    """[(rgb, depth, labels)] views of one random scene, and the category of each label index."""
    scene, cats = scene_objects(config, indices, rng)
    world = build_world(scene, seed=int(rng.integers(2**31)), depth_noise=False, config=SceneConfig())
    try:
        world.step(50)  # free objects settle
        index = {f"o{k}": k + 1 for k in range(len(cats))}
        views = []
        for _ in range(config.views_per_scene):
            _set_camera(world, _view_camera(config, rng))
            obs = world.capture()
            labels = np.zeros(obs.depth.shape, np.uint8)
            for name, k in index.items():
                labels[obs.masks[name]] = k
            depth = noisy_depth(obs.depth, config.randomization, rng)
            rgb_small, depth_small = resized_frame(torch.as_tensor(obs.rgb)[None], torch.as_tensor(depth)[None],
                                                   config.height, config.width)
            views.append((rgb_small[0].numpy(), depth_small[0].numpy().astype(np.float16),
                          nearest_resized(torch.as_tensor(labels)[None], config.height, config.width)[0]
                          .numpy().astype(np.uint8)))
        return views, cats
    finally:
        world.close()


def generate(config: SegmentationDataConfig, split: str = "train",
             progress: Callable[[int, int], None] | None = None) -> SegmentationDataset:
    """Render ``config.n_scenes`` scenes of the split's instances; deterministic from ``config.seed``."""
    indices = config.instance_indices(split)
    cols: dict[str, list] = {"rgb": [], "depth": [], "labels": [], "scene": []}
    scene_cats: list[list[str]] = []
    for i in range(config.n_scenes):
        rng = np.random.default_rng([config.seed, 0 if split == "train" else 1, i])
        for attempt in range(3):
            try:
                views, cats = render_scene(config, indices, rng)
                break
            except SimError:
                if attempt == 2:
                    raise
        for rgb, depth, labels in views:
            for key, value in zip(("rgb", "depth", "labels", "scene"), (rgb, depth, labels, len(scene_cats))):
                cols[key].append(value)
        scene_cats.append(cats)
        if progress is not None:
            progress(i + 1, config.n_scenes)
    return SegmentationDataset(np.stack(cols["rgb"]), np.stack(cols["depth"]), np.stack(cols["labels"]),
                               np.asarray(cols["scene"], np.int64), scene_cats)


def load_or_generate(config: SegmentationDataConfig, cache_dir: str | Path, split: str = "train",
                     progress: Callable[[int, int], None] | None = None) -> SegmentationDataset:
    """The cached dataset ``cache_dir/segmentation_<split>_<key>.npz``, generated (and cached) if missing."""
    path = Path(cache_dir) / f"segmentation_{split}_{config.key()}.npz"
    if path.is_file():
        return SegmentationDataset.load(path)
    data = generate(config, split, progress)
    data.save(path)
    return data
