"""The planner's collision scene from what the head camera sees (`SimRobot(planning_scene="observed")`).

Each plan starts from a fresh head-camera depth frame, back-projected to world points. Removed:
- the robot's own pixels. In the simulator these are the pixels whose rendered geom belongs to
  the arm or the gripper, which is what a real robot's self-filter gives when it renders its known
  model at its current joints (the simulator's per-pixel geom labels stand in for that render);
- the pixels of objects the gripper holds (they move with the gripper, see below);
- points at or below the known table top + `table_margin` (the table stays a known box).
The rest is voxelised on a grid with cell boundaries on the table top, and every occupied cell
becomes a box obstacle. Space the camera does not see (behind surfaces, under objects, behind the
arm) counts as free, like an OctoMap planner with unknown = free.

A held object's observed points are voxelised in the EE frame (`held_voxels_ee`) and move with
the gripper while planning. A held object with fewer than `min_held_points` observed points is
listed in `held_unseen`; the caller decides what stands in for it (`SimRobot` uses its true shape).

The boxes live in fixed pools compiled into the planning model (`add_voxel_pools`, `VoxelPools`):
one static body per scene box (MuJoCo builds a body's collision tree over its geoms at compile
time, so boxes may not move inside one body) and one free body whose child boxes carry the held
points. Unused boxes are parked far below the floor with their collision bits off.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import mujoco
import numpy as np

from mt3.errors import ConfigError, SimError
from mt3.geometry import se3
from mt3.geometry.pointcloud import depth_to_points_world

#: `SimRobot(planning_scene=...)` / `BenchConfig.planning_scene`: what the planner collides with.
PLANNING_SCENES = ("observed", "truth")
SCENE_POOL = "observed_scene/voxel_"   # + index: the static body of one scene box
HELD_POOL = "observed_scene/held"      # the free body whose children carry the held boxes
POOL_GROUP = 5                         # a geom group the head camera never renders
PARK_Z = -10.0                         # m: unused boxes wait here, well below the floor
_GAP = 1e-4                            # m: a box is this much smaller than its cell on each side


def check_planning_scene(name: str) -> str:
    """`name` if it is one of PLANNING_SCENES; ConfigError otherwise."""
    if name not in PLANNING_SCENES:
        raise ConfigError(f"planning_scene={name!r}; choose one of {', '.join(PLANNING_SCENES)} (observed: "
                          "the head camera's depth cloud + the known table; truth: the simulator's geometry)")
    return name


@dataclass
class ObservedSceneConfig:
    """voxel_size: cell edge (m). max_voxels / max_held_voxels: boxes in the scene / held pools (more
    occupied cells keep the ones holding the most points). table_margin: points up to this far above
    the table top (m) count as table. min_points: points a cell needs to be occupied.
    min_held_points: observed points a held object needs to be represented by them."""

    voxel_size: float = 0.02
    max_voxels: int = 1024
    max_held_voxels: int = 128
    table_margin: float = 0.01
    min_points: int = 2
    min_held_points: int = 30

    def __post_init__(self) -> None:
        if not 0.002 <= self.voxel_size <= 0.2:
            raise ConfigError(f"ObservedSceneConfig.voxel_size={self.voxel_size} m outside [0.002, 0.2]")
        for key in ("max_voxels", "max_held_voxels", "min_points", "min_held_points"):
            if int(getattr(self, key)) < 1:
                raise ConfigError(f"ObservedSceneConfig.{key} must be >= 1, got {getattr(self, key)}")
        if not 0.0 <= self.table_margin <= 0.1:
            raise ConfigError(f"ObservedSceneConfig.table_margin={self.table_margin} m outside [0, 0.1]")


@dataclass
class ObservedScene:
    """One observation turned into obstacles. voxels_world: (M, 3) scene box centres (world);
    held_voxels_ee: (H, 3) held box centres in the EE frame at capture time; held_seen /
    held_unseen: held objects with / without enough observed points; n_points: obstacle points;
    n_dropped: occupied cells left out because the pool was full."""

    voxels_world: np.ndarray
    held_voxels_ee: np.ndarray = field(default_factory=lambda: np.zeros((0, 3)))
    held_seen: tuple[str, ...] = ()
    held_unseen: tuple[str, ...] = ()
    n_points: int = 0
    n_dropped: int = 0


def voxel_centres(points: np.ndarray, voxel_size: float, origin: np.ndarray, min_points: int = 1,
                  max_voxels: int | None = None) -> tuple[np.ndarray, int]:
    """Centres (M, 3) float64 of the cells (edge voxel_size, one corner at origin (3,), the points'
    frame) holding >= min_points of points (N, 3); beyond max_voxels, the cells holding the most
    points are kept (ties: the lower cell index). Also returns how many occupied cells were dropped."""
    pts = np.asarray(points, np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return np.zeros((0, 3)), 0
    origin = np.asarray(origin, np.float64)
    ijk = np.floor((pts - origin) / voxel_size).astype(np.int64)
    lo = ijk.min(axis=0)
    span = tuple(int(s) for s in ijk.max(axis=0) - lo + 1)
    cells, counts = np.unique(np.ravel_multi_index(tuple((ijk - lo).T), span), return_counts=True)
    keep = counts >= min_points
    cells, counts = cells[keep], counts[keep]
    dropped = 0
    if max_voxels is not None and len(cells) > max_voxels:
        dropped = len(cells) - max_voxels
        cells = cells[np.sort(np.argsort(-counts, kind="stable")[:max_voxels])]
    occupied = np.stack(np.unravel_index(cells, span), axis=1) + lo
    return origin + (occupied + 0.5) * voxel_size, dropped


def observe(world, held: list[str], config: ObservedSceneConfig,
            rng: np.random.Generator | None = None) -> ObservedScene:
    """Capture the head camera of SimWorld `world` now and turn it into obstacles (module docstring).

    held: labels of the objects in the gripper. rng draws the depth noise (the world's when None).
    """
    depth, geom_ids = world.depth_and_geom_ids(rng)
    body = np.where(geom_ids >= 0, world.model.geom_bodyid[np.maximum(geom_ids, 0)], -1)

    def inside(bodies: np.ndarray) -> np.ndarray:
        """(H, W) bool: pixels showing a geom of one of `bodies` ((nbody,) bool)."""
        return np.where(body >= 0, bodies[np.maximum(body, 0)], False)

    valid = np.isfinite(depth) & (depth > 0)
    obstacle = valid & ~inside(world.robot_bodies)
    T_ee_world = se3.inverse(world.T_world_ee)
    held_pts, seen, unseen = [], [], []
    for name in held:
        pixels = inside(world.subtree_bodies(name))
        obstacle &= ~pixels
        n = int((pixels & valid).sum())
        if n < config.min_held_points:
            unseen.append(name)
            continue
        seen.append(name)
        held_pts.append(se3.apply(T_ee_world, depth_to_points_world(depth, world.K, world.T_world_cam,
                                                                    pixels & valid)))
    points = np.zeros((0, 3), np.float32)
    if obstacle.any():
        points = depth_to_points_world(depth, world.K, world.T_world_cam, obstacle)
        points = points[points[:, 2] > world.table_height + config.table_margin]
    origin = np.array([0.0, 0.0, world.table_height])
    voxels, dropped = voxel_centres(points, config.voxel_size, origin, config.min_points, config.max_voxels)
    held_voxels, held_dropped = voxel_centres(np.concatenate(held_pts) if held_pts else np.zeros((0, 3)),
                                              config.voxel_size, np.zeros(3), 1, config.max_held_voxels)
    return ObservedScene(voxels, held_voxels, tuple(seen), tuple(unseen), len(points), dropped + held_dropped)


def _parked(i: np.ndarray | int, voxel_size: float) -> np.ndarray:
    """(..., 3) parking spots: a row far below the floor, 3 cells apart (parked boxes never overlap)."""
    i = np.asarray(i, np.float64)
    return np.stack([3.0 * voxel_size * i, np.zeros_like(i), np.full_like(i, PARK_Z)], axis=-1)


def add_voxel_pools(spec: mujoco.MjSpec, config: ObservedSceneConfig) -> None:
    """Append the scene pool (config.max_voxels static bodies of one box each) and the held pool (a
    free body with config.max_held_voxels child boxes) to spec's worldbody. They come after every
    other body, so the scene's own body, geom and joint ids are those of the spec without them."""
    half = [config.voxel_size / 2 - _GAP] * 3
    box = mujoco.mjtGeom.mjGEOM_BOX
    for i in range(config.max_voxels):
        body = spec.worldbody.add_body(name=f"{SCENE_POOL}{i}", pos=_parked(i, config.voxel_size).tolist())
        body.add_geom(type=box, size=half, group=POOL_GROUP, contype=4, conaffinity=0)
    root = spec.worldbody.add_body(name=HELD_POOL, pos=[0.0, 0.0, PARK_Z], mass=1e-3,
                                   inertia=[1e-6] * 3, explicitinertial=True)
    root.add_freejoint(name=f"{HELD_POOL}/free")
    for i in range(config.max_held_voxels):
        child = root.add_body(pos=_parked(i, config.voxel_size).tolist())
        child.add_geom(type=box, size=half, group=POOL_GROUP, contype=2, conaffinity=4, mass=1e-3)


def _switch(model: mujoco.MjModel, bodies: np.ndarray, geoms: np.ndarray, n: int,
            bits: tuple[int, int]) -> None:
    """Collision bits `bits` (contype, conaffinity) on the first n pool entries, off on the rest."""
    for arr, value in ((model.body_contype, bits[0]), (model.body_conaffinity, bits[1]),
                       (model.geom_contype, bits[0]), (model.geom_conaffinity, bits[1])):
        idx = bodies if arr.shape[0] == model.nbody else geoms
        arr[idx[:n]], arr[idx[n:]] = value, 0


class VoxelPools:
    """The pools of a planning model compiled with `add_voxel_pools`: writes an `ObservedScene` into
    them. scene_bits / held_bits: the (contype, conaffinity) of an active scene / held box."""

    def __init__(self, model: mujoco.MjModel, config: ObservedSceneConfig,
                 scene_bits: tuple[int, int] = (4, 0), held_bits: tuple[int, int] = (2, 4)):
        self.model, self.config = model, config
        self.scene_bits, self.held_bits = scene_bits, held_bits
        first = model.body(f"{SCENE_POOL}0").id
        self.scene_bodies = np.arange(first, first + config.max_voxels)
        self.held_root = model.body(HELD_POOL).id
        self.held_bodies = np.arange(self.held_root + 1, self.held_root + 1 + config.max_held_voxels)
        if (self.held_root != self.scene_bodies[-1] + 1 or self.held_bodies[-1] != model.nbody - 1
                or np.any(model.body_geomnum[self.scene_bodies] != 1)
                or np.any(model.body_geomnum[self.held_bodies] != 1)):
            raise SimError("the planning model's voxel pools are not laid out as add_voxel_pools makes them")
        self.scene_geoms = model.body_geomadr[self.scene_bodies]
        self.held_geoms = model.body_geomadr[self.held_bodies]
        self.held_qpos_adr = int(model.jnt_qposadr[model.body_jntadr[self.held_root]])
        self.n_scene = self.n_held = 0
        self.place(ObservedScene(np.zeros((0, 3))))

    def place(self, scene: ObservedScene) -> None:
        """Move the first boxes of each pool onto the scene's voxels, park and switch off the rest."""
        m, size = self.model, self.config.voxel_size
        for bodies, geoms, centres, bits in ((self.scene_bodies, self.scene_geoms, scene.voxels_world,
                                              self.scene_bits),
                                             (self.held_bodies, self.held_geoms, scene.held_voxels_ee,
                                              self.held_bits)):
            n = len(centres)
            if n > len(bodies):
                raise SimError(f"{n} voxels do not fit a pool of {len(bodies)} boxes")
            m.body_pos[bodies[:n]] = centres
            m.body_pos[bodies[n:]] = _parked(np.arange(n, len(bodies)), size)
            _switch(m, bodies, geoms, n, bits)
        self.n_scene, self.n_held = len(scene.voxels_world), len(scene.held_voxels_ee)

    def carry(self, data: mujoco.MjData, T_world_ee: np.ndarray) -> None:
        """Put the held boxes at the EE pose T_world_ee (4, 4) in `data` (run kinematics after)."""
        quat = np.empty(4)
        mujoco.mju_mat2Quat(quat, np.ascontiguousarray(T_world_ee[:3, :3]).reshape(-1))
        a = self.held_qpos_adr
        data.qpos[a:a + 3], data.qpos[a + 3:a + 7] = T_world_ee[:3, 3], quat
