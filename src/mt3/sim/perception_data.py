"""Training data for the learned perception models, rendered with MuJoCo.

Objects come from the clean seed stream (instances at seeds >= `TRAINING_SEED`, which no benchmark
suite uses) of every category of the object library, plus robosuite's mesh objects. Each *view* is
one object placed at a random task-space pose (yaw in [-pi, pi)), rendered as a partial single-view
cloud with segmentation and depth noise, plus labelled query points for the occupancy of the FULL
object (world frame). With `randomization` (the default) every object gets its own camera (distance,
elevation, azimuth, FOV, resolution) and world frame (robot base anywhere, table height), and each
view one of several depth- and mask-noise models (`mt3.sim.randomization`); without it, the home
scene's head camera renders every view. Pairs of views of the
same object give relative 4-DoF targets: T_delta = T_world_obj_live @ inv(T_world_obj_demo); each object's
yaw-symmetry order (``mt3.geometry.symmetry``, measured on its surface) says which other T_delta are as right.
Splits: "train" (seen instances of training categories), "val_instance" (unseen instances of
training categories) and "val_category" (every instance of the held-out categories).
"""
from __future__ import annotations

import hashlib
import json
import xml.etree.ElementTree as ET
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Callable

import mujoco
import numpy as np
from scipy import ndimage

from mt3.config import plain_fields
from mt3.errors import ConfigError, SimError
from mt3.geometry import pointcloud
from mt3.sim import assets, objects, surface
from mt3.geometry import se3
from mt3.sim.camera import CameraConfig, CameraRenderer, DepthNoise, mujoco_camera_quat_wxyz
from mt3.sim.objects.base import TRAINING_SEED
from mt3.sim.randomization import DomainRandomization, noisy_depth, noisy_mask, sample_camera, sample_world_offset
from mt3.sim.scene import TABLE_HEIGHT, TASK_SPACE_XY_HI, TASK_SPACE_XY_LO

SPLITS = ("train", "val_instance", "val_category")
ROBOSUITE_OBJECTS = ("bottle", "bread", "can", "cereal", "lemon", "milk", "round-nut", "square-nut")
Builder = Callable[[mujoco.MjSpec, mujoco.MjsBody, str], None]


@dataclass(frozen=True)
class ObjectSource:
    """An object to render: ``build(spec, body, prefix)`` fills ``body`` (object frame, z up)."""

    id: str
    category: str
    split: str  # "seen" or "unseen" instance
    build: Builder


def procedural_sources(n_per_category: int, seed: int = 0, categories: tuple[str, ...] | None = None) -> list[ObjectSource]:
    """The first ``n_per_category`` instances at ``seed`` of each category (default: the six core ones)."""
    out = []
    for cat in categories or tuple(objects.CORE):
        for inst in objects.make_instances(cat, n_per_category, seed=seed):
            build = inst.builder()
            out.append(ObjectSource(inst.id, cat, inst.split, lambda spec, body, prefix, b=build: b(body, prefix)))
    return out


def robosuite_sources(names: tuple[str, ...] = ROBOSUITE_OBJECTS) -> list[ObjectSource]:
    """robosuite's shipped mesh objects (collision geoms only), each its own category, all "seen"."""
    folder = assets.robosuite_assets_dir() / "objects"
    return [ObjectSource(f"robosuite-{n}", f"robosuite_{n}", "seen",
                         lambda spec, body, prefix, p=folder / f"{n}.xml": _build_mjcf_object(spec, body, prefix, p))
            for n in names if (folder / f"{n}.xml").is_file()]


def _build_mjcf_object(spec: mujoco.MjSpec, body: mujoco.MjsBody, prefix: str, path: Path) -> None:
    """Copy the collision geoms (and their meshes) of a robosuite object MJCF into ``body``."""
    root = ET.parse(path).getroot()
    for mesh in root.iter("mesh"):
        m = spec.add_mesh()
        m.name = prefix + mesh.get("name", "")
        m.file = str((path.parent / mesh.get("file", "")).resolve())
        if mesh.get("scale"):
            m.scale = [float(v) for v in mesh.get("scale").split()]
    obj = next((b for b in root.iter("body") if b.get("name") == "object"), None)
    if obj is None:
        raise SimError(f"{path} has no body named 'object'")
    for k, g in enumerate(obj.iter("geom")):
        if g.get("group", "0") != "0":
            continue
        geom = body.add_geom()
        geom.name = f"{prefix}g{k}"
        if g.get("mesh"):
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = prefix + g.get("mesh")
        else:
            geom.type = getattr(mujoco.mjtGeom, f"mjGEOM_{g.get('type', 'sphere').upper()}")
            size = [float(v) for v in g.get("size", "0.01").split()]
            geom.size = size + [0.0] * (3 - len(size))
        geom.pos = [float(v) for v in g.get("pos", "0 0 0").split()]
        if g.get("quat"):
            geom.quat = [float(v) for v in g.get("quat").split()]
        geom.rgba = [0.7, 0.6, 0.5, 1.0]


@dataclass
class PerceptionDataConfig:
    """What to render. Objects: the first ``n_per_category`` instances at ``instance_seed`` (>=
    TRAINING_SEED) of ``categories`` (None: every category of the library). ``val_categories`` are
    held out of training. ``seed`` draws the views. ``randomization``: per-object camera and world
    frame and per-view noise models (None: the home head camera at width x height, D415-like depth
    noise, ``mask_noise_px`` erosion/dilation and ``pixel_dropout``)."""

    n_per_category: int = 5
    views_per_object: int = 16
    n_points: int = 1024
    n_queries: int = 1024
    width: int = 320
    height: int = 240
    use_robosuite: bool = True
    val_categories: tuple[str, ...] = ("button", "kettle", "shoe", "colander", "toggle_switch")
    seed: int = TRAINING_SEED
    instance_seed: int = TRAINING_SEED
    categories: tuple[str, ...] | None = None
    randomization: DomainRandomization | None = field(default_factory=DomainRandomization)
    mask_noise_px: int = 2
    pixel_dropout: float = 0.05
    min_points: int = 64
    symmetry_tolerance_m: float = 0.004  # surface deviation under which a yaw turn counts as a symmetry

    def __post_init__(self) -> None:
        plain_fields(self)
        self.val_categories = tuple(self.val_categories)
        self.categories = None if self.categories is None else tuple(self.categories)
        if self.instance_seed < TRAINING_SEED:
            raise ConfigError(f"training objects come from instance seeds >= {TRAINING_SEED} (the clean stream; "
                              f"benchmark suites use seeds below it), got instance_seed={self.instance_seed}")
        if self.n_per_category < 1 or self.views_per_object < 2:
            raise ConfigError("PerceptionDataConfig: n_per_category >= 1 and views_per_object >= 2 needed")
        if self.n_points < 16 or self.n_queries < 16:
            raise ConfigError("PerceptionDataConfig: n_points and n_queries must be >= 16")
        if not 0 <= self.pixel_dropout < 1:
            raise ConfigError(f"pixel_dropout must be in [0, 1), got {self.pixel_dropout}")

    def key(self) -> str:
        """Short hash naming the cache file of this configuration."""
        return hashlib.sha1(json.dumps(asdict(self), sort_keys=True).encode()).hexdigest()[:12]


@dataclass
class PerceptionDataset:
    """V views: ``points_world`` (V, P, 3) float32 partial clouds, ``queries_world`` (V, Q, 3) float32,
    ``occupancy`` (V, Q) bool (full object), ``T_world_obj`` (V, 4, 4) float64, ``object_index`` (V,)
    into ``object_ids`` / ``categories`` / ``splits`` (per object: one of SPLITS) / ``symmetry_orders``
    (per object: yaw-symmetry order, 0 = any yaw, 1 = none)."""

    points_world: np.ndarray
    queries_world: np.ndarray
    occupancy: np.ndarray
    T_world_obj: np.ndarray
    object_index: np.ndarray
    object_ids: list[str] = field(default_factory=list)
    categories: list[str] = field(default_factory=list)
    splits: list[str] = field(default_factory=list)
    symmetry_orders: list[int] = field(default_factory=list)

    def __len__(self) -> int:
        return int(self.points_world.shape[0])

    def select(self, split: str) -> "PerceptionDataset":
        """Views of objects in ``split`` (object tables are kept, indices unchanged)."""
        if split not in SPLITS:
            raise ConfigError(f"unknown split {split!r}; use one of {SPLITS}")
        return self.subset(np.array([self.splits[i] == split for i in self.object_index], dtype=bool))

    def subset(self, keep: np.ndarray) -> "PerceptionDataset":
        """The views where ``keep`` (V,) bool is True (object tables are kept, indices unchanged)."""
        return PerceptionDataset(self.points_world[keep], self.queries_world[keep], self.occupancy[keep],
                                 self.T_world_obj[keep], self.object_index[keep], self.object_ids,
                                 self.categories, self.splits, self.symmetry_orders)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, points_world=self.points_world, queries_world=self.queries_world,
                            occupancy=self.occupancy, T_world_obj=self.T_world_obj, object_index=self.object_index,
                            meta=np.array(json.dumps({"object_ids": self.object_ids, "categories": self.categories,
                                                      "splits": self.splits, "symmetry_orders": self.symmetry_orders})))
        return path

    @classmethod
    def load(cls, path: str | Path) -> "PerceptionDataset":
        with np.load(Path(path)) as f:
            meta = json.loads(str(f["meta"]))
            if "symmetry_orders" not in meta:
                raise ConfigError(f"{path} predates symmetry labels; delete it to regenerate")
            return cls(f["points_world"], f["queries_world"], f["occupancy"], f["T_world_obj"],
                       f["object_index"], meta["object_ids"], meta["categories"], meta["splits"],
                       meta["symmetry_orders"])


def object_split(source: ObjectSource, val_categories: tuple[str, ...]) -> str:
    if source.category in val_categories:
        return "val_category"
    return "val_instance" if source.split == "unseen" else "train"


def default_sources(config: PerceptionDataConfig) -> list[ObjectSource]:
    """The training objects of ``config``: the clean stream's instances, plus robosuite's meshes."""
    out = procedural_sources(config.n_per_category, seed=config.instance_seed,
                             categories=config.categories or tuple(objects.CATEGORIES))
    return out + (robosuite_sources() if config.use_robosuite else [])


def generate(config: PerceptionDataConfig, sources: list[ObjectSource] | None = None,
             progress: Callable[[int, int], None] | None = None) -> PerceptionDataset:
    """Render every source ``views_per_object`` times; deterministic from ``config.seed``."""
    sources = default_sources(config) if sources is None else sources
    if not sources:
        raise ConfigError("no object sources to render")
    cols: dict[str, list] = {k: [] for k in ("points", "queries", "occ", "T", "idx")}
    orders = []
    for i, src in enumerate(sources):
        rng = np.random.default_rng([config.seed, i])
        scene = open_scene(src, config, rng)
        try:
            orders.append(scene.symmetry_order(config.symmetry_tolerance_m))
            for _ in range(config.views_per_object):
                view, scene = _with_redraws(src, config, rng, scene, lambda sc: sc.sample_view(config, rng))
                for k, v in zip(("points", "queries", "occ", "T", "idx"), (*view, i)):
                    cols[k].append(v)
        finally:
            scene.close()
        if progress is not None:
            progress(i + 1, len(sources))
    return PerceptionDataset(np.stack(cols["points"]), np.stack(cols["queries"]), np.stack(cols["occ"]),
                             np.stack(cols["T"]), np.asarray(cols["idx"], dtype=np.int64),
                             [s.id for s in sources], [s.category for s in sources],
                             [object_split(s, config.val_categories) for s in sources], orders)


def _with_redraws(source: ObjectSource, config: PerceptionDataConfig, rng: np.random.Generator,
                  scene: "_ObjectScene", render: Callable[["_ObjectScene"], object], redraws: int = 3):
    """(render(scene), scene): when the scene's camera cannot see the object (SimError), up to
    `redraws` new scenes (new cameras) are drawn; the one that rendered is returned, open."""
    for attempt in range(redraws + 1):
        try:
            return render(scene), scene
        except SimError:
            if attempt == redraws:
                scene.close()
                raise
            scene.close()
            scene = open_scene(source, config, rng)
    raise AssertionError("unreachable")


def training_splits(data: PerceptionDataset) -> tuple[PerceptionDataset, dict[str, PerceptionDataset]]:
    """(train views, {"val_instance": ..., "val_category": ...}) as the training functions take them;
    empty validation splits are left out."""
    val = {s: data.select(s) for s in SPLITS[1:]}
    return data.select("train"), {k: v for k, v in val.items() if len(v)}


def recognizer_splits(data: PerceptionDataset) -> tuple[PerceptionDataset, dict[str, PerceptionDataset]]:
    """(train views, {"val_instance": ...}) for the shape recognizer: it must know every category, so the
    held-out categories train it too; the unseen instances validate it."""
    unseen = np.array([data.splits[i] == "val_instance" for i in data.object_index], dtype=bool)
    return data.subset(~unseen), {"val_instance": data.subset(unseen)}


def load_or_generate(config: PerceptionDataConfig, cache_dir: str | Path,
                     progress: Callable[[int, int], None] | None = None) -> PerceptionDataset:
    """The cached dataset ``cache_dir/perception_<key>.npz``, generated (and cached) if missing."""
    path = Path(cache_dir) / f"perception_{config.key()}.npz"
    if path.is_file():
        return PerceptionDataset.load(path)
    data = generate(config, progress=progress)
    data.save(path)
    return data


def open_scene(source: ObjectSource, config: PerceptionDataConfig, rng: np.random.Generator) -> "_ObjectScene":
    """The object's scene: the home head camera, or (with ``config.randomization``) a random world
    offset and a random camera that sees the object (up to 8 cameras are drawn)."""
    dr = config.randomization
    if dr is None:
        return _ObjectScene(source, config_camera(config))
    T_world_scene = sample_world_offset(dr, rng)
    centre = np.array([*(np.add(TASK_SPACE_XY_LO, TASK_SPACE_XY_HI) / 2), TABLE_HEIGHT])
    for _ in range(8):
        scene = _ObjectScene(source, sample_camera(dr, centre, rng), T_world_scene)
        try:
            scene.render_random(config, rng)
            return scene
        except SimError:
            scene.close()
    raise SimError(f"object {source.id}: none of 8 random cameras sees it; widen DomainRandomization")


class _ObjectScene:
    """One object on a table top with a camera; renders views and labels occupancy. The scene is
    built in its own frame; ``T_world_scene`` reports clouds and poses in the world frame."""

    def __init__(self, source: ObjectSource, camera: CameraConfig, T_world_scene: np.ndarray | None = None):
        self.T_world_scene = np.eye(4) if T_world_scene is None else np.asarray(T_world_scene, float)
        spec = mujoco.MjSpec()
        spec.visual.map.znear = 0.01
        spec.visual.global_.offwidth = max(640, camera.width)
        spec.visual.global_.offheight = max(480, camera.height)
        spec.stat.extent = 2.0
        w = spec.worldbody
        w.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.6, 0.8, 0.02],
                   pos=[0.65, 0.0, TABLE_HEIGHT - 0.02], rgba=[0.6, 0.5, 0.4, 1])
        w.add_camera(name="cam", fovy=camera.fovy_deg, pos=list(camera.position_world),
                     quat=list(mujoco_camera_quat_wxyz(camera.T_world_cam())))
        body = w.add_body(name="obj")
        source.build(spec, body, "o/")
        try:
            self.model = spec.compile()
        except ValueError as exc:
            raise SimError(f"object {source.id}: MuJoCo could not compile it: {exc}") from exc
        self.data = mujoco.MjData(self.model)
        self.body = self.model.body("obj").id
        root = self.model.body_rootid
        self.geoms = np.array([g for g in range(self.model.ngeom) if root[self.model.geom_bodyid[g]] == self.body])
        if self.geoms.size == 0:
            raise SimError(f"object {source.id} has no geoms to render")
        self.hulls = surface.mesh_hulls(self.model, self.geoms)
        mujoco.mj_forward(self.model, self.data)
        self.z_lift = TABLE_HEIGHT - self.scene_aabb()[0][2]  # put the lowest point on the table
        self.radius = float(np.max(np.abs(self.scene_aabb()[:, :2])))
        self.renderer = CameraRenderer(self.model, "cam", camera.width, camera.height)
        self.K, self.T_scene_cam = camera.K(), camera.T_world_cam()
        self.noise = DepthNoise()
        # where the object may stand: the task space, within the camera's view around its target
        r = min(self.radius, 0.15)
        lo, hi = np.array(TASK_SPACE_XY_LO) + r, np.array(TASK_SPACE_XY_HI) - r
        target = np.asarray(camera.target_world, float)
        half = 0.6 * np.linalg.norm(target - camera.position_world) * np.tan(np.radians(
            min(camera.hfov_deg, camera.fovy_deg)) / 2)
        self.place_lo = np.minimum(np.maximum(lo, target[:2] - half), hi)
        self.place_hi = np.maximum(np.minimum(hi, target[:2] + half), self.place_lo)

    def to_world(self, points_scene: np.ndarray) -> np.ndarray:
        """(N, 3) scene-frame points in the world frame (float32)."""
        return se3.apply(self.T_world_scene, points_scene.astype(np.float64)).astype(np.float32)

    def close(self) -> None:
        """Free the renderer (idempotent)."""
        if self.renderer is not None:
            self.renderer.close()
            self.renderer = None

    def set_pose(self, T_world_obj: np.ndarray) -> None:
        q = np.zeros(4)
        mujoco.mju_mat2Quat(q, np.ascontiguousarray(T_world_obj[:3, :3]).reshape(-1))
        self.model.body_pos[self.body] = T_world_obj[:3, 3]
        self.model.body_quat[self.body] = q
        mujoco.mj_forward(self.model, self.data)

    def scene_aabb(self) -> np.ndarray:
        """(2, 3) lo/hi corners of the object's geoms in the world frame at the current pose."""
        return surface.aabb(self.model, self.data, self.geoms, np.eye(4))

    def inside(self, points_world: np.ndarray) -> np.ndarray:
        """(N,) bool: point inside any object geom (meshes by their convex hull)."""
        return surface.inside(self.model, self.data, self.geoms, self.hulls, points_world)

    def surface_obj(self, spacing_m: float = 0.002) -> np.ndarray:
        """Dense sample (N, 3) of the object's surface in its own frame (`mt3.sim.surface.surface_sample`)."""
        self.set_pose(np.eye(4))
        return surface.surface_sample(self.model, self.data, self.geoms, self.hulls, np.eye(4), spacing_m)

    def symmetry_order(self, tolerance_m: float) -> int:
        """Yaw-symmetry order of the object about its z axis (0 = any yaw, 1 = none; `mt3.sim.surface`)."""
        self.set_pose(np.eye(4))
        return surface.symmetry_order(self.model, self.data, self.geoms, self.hulls, np.eye(4), tolerance_m)

    def random_pose(self, rng: np.random.Generator, yaw: float | None = None) -> np.ndarray:
        """T_scene_obj (4, 4) on the table at a random xy the camera sees (random yaw unless given)."""
        yaw = rng.uniform(-np.pi, np.pi) if yaw is None else yaw
        T = np.eye(4)
        T[:2, :2] = [[np.cos(yaw), -np.sin(yaw)], [np.sin(yaw), np.cos(yaw)]]
        T[:3, 3] = [*rng.uniform(self.place_lo, self.place_hi), self.z_lift]
        return T

    def render(self, T_scene_obj: np.ndarray, config: PerceptionDataConfig, rng: np.random.Generator) -> np.ndarray | None:
        """Noisy segmented partial cloud (N, 3) float32 (scene frame) of the object at T_scene_obj, or
        None when the camera sees fewer than ``config.min_points`` object pixels."""
        self.set_pose(T_scene_obj)
        mask = np.isin(self.renderer.geom_ids(self.data), self.geoms)
        depth = self.renderer.depth(self.data)
        dr = config.randomization
        if dr is None:
            depth = self.noise.apply(depth, rng)
            mask = _noisy_mask(mask, config, rng) & (depth > 0)
        else:
            depth = noisy_depth(depth, dr, rng)
            mask = noisy_mask(mask, dr, rng, config.min_points) & (depth > 0)
        if mask.sum() < config.min_points:
            return None
        return pointcloud.depth_to_points_world(depth, self.K, self.T_scene_cam, mask)

    def render_random(self, config: PerceptionDataConfig, rng: np.random.Generator,
                      yaw: float | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(cloud (N, 3), T_scene_obj), both scene frame, at a random visible pose (fixed ``yaw`` if given)."""
        for _ in range(20):
            T = self.random_pose(rng, yaw)
            pts = self.render(T, config, rng)
            if pts is not None:
                return pts, T
        raise SimError("could not place the object where the camera sees it; check the camera")

    def sample_view(self, config: PerceptionDataConfig, rng: np.random.Generator):
        """One noisy partial view at a random pose, world frame: points (P,3), queries (Q,3),
        occupancy (Q,), T_world_obj (4,4)."""
        pts, T = self.render_random(config, rng)
        pts = pts[rng.choice(len(pts), config.n_points, replace=len(pts) < config.n_points)]
        box = self.scene_aabb()
        n_box = config.n_queries // 2
        q_box = rng.uniform(box[0] - 0.03, box[1] + 0.03, (n_box, 3))
        near = pts[rng.integers(0, len(pts), config.n_queries - n_box)]
        q = np.concatenate([q_box, near + rng.normal(0, 0.008, near.shape)]).astype(np.float32)
        occ = self.inside(q.astype(np.float64))
        return self.to_world(pts), self.to_world(q), occ, self.T_world_scene @ T


@dataclass
class ViewPair:
    """Two partial views of one object: ``points_demo`` / ``points_live`` (N_i, 3) float32 world frame
    (full resolution, not resampled), the truth ``T_delta`` (4, 4): live ≈ apply(T_delta, demo), the
    object's demo pose ``T_world_obj_demo`` (4, 4) and its yaw-symmetry order (0 = any yaw, 1 = none)."""

    object_id: str
    split: str
    points_demo: np.ndarray
    points_live: np.ndarray
    T_delta: np.ndarray
    T_world_obj_demo: np.ndarray
    symmetry_order: int


def generate_pairs(config: PerceptionDataConfig, sources: list[ObjectSource], pairs_per_object: int,
                   max_yaw: float) -> list[ViewPair]:
    """Evaluation pairs: live yaw = demo yaw + U(-max_yaw, max_yaw), both xy random, one camera and
    world frame per object (``config.randomization``); deterministic."""
    out = []
    for i, src in enumerate(sources):
        rng = np.random.default_rng([config.seed, 7919, i])
        scene = open_scene(src, config, rng)
        try:
            order = scene.symmetry_order(config.symmetry_tolerance_m)
            for _ in range(pairs_per_object):
                def two_views(sc):
                    demo, T_demo = sc.render_random(config, rng)
                    yaw = np.arctan2(T_demo[1, 0], T_demo[0, 0]) + rng.uniform(-max_yaw, max_yaw)
                    return demo, T_demo, *sc.render_random(config, rng, yaw=yaw)

                (demo, T_demo, live, T_live), scene = _with_redraws(src, config, rng, scene, two_views)
                W = scene.T_world_scene
                T_delta = W @ T_live @ np.linalg.inv(T_demo) @ np.linalg.inv(W)
                out.append(ViewPair(src.id, object_split(src, config.val_categories), scene.to_world(demo),
                                    scene.to_world(live), T_delta, W @ T_demo, order))
        finally:
            scene.close()
    return out


def config_camera(config: PerceptionDataConfig) -> CameraConfig:
    """The head camera (scene default placement) at the configured image size."""
    return CameraConfig(width=config.width, height=config.height)


def _noisy_mask(mask: np.ndarray, config: PerceptionDataConfig, rng: np.random.Generator) -> np.ndarray:
    """Random erosion or dilation by up to mask_noise_px and random pixel dropout."""
    k = int(rng.integers(-config.mask_noise_px, config.mask_noise_px + 1))
    if k > 0:
        mask = ndimage.binary_dilation(mask, iterations=k)
    elif k < 0:
        eroded = ndimage.binary_erosion(mask, iterations=-k)
        mask = eroded if eroded.sum() >= config.min_points else mask
    return mask & (rng.random(mask.shape) >= config.pixel_dropout)
