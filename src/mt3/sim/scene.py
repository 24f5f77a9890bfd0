"""Build a tabletop MuJoCo world on `mujoco.MjSpec`: floor, table, lights, Sawyer + Robotiq 2F-85,
a head camera, and caller-supplied objects (`SceneObject`).

World frame = robot base (z up, x forward). The table top is at `TABLE_HEIGHT`; the 80 x 45 cm task
space lies in front of the robot: x in [0.40, 0.85], y in [-0.40, 0.40] (metres).
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Callable

import mujoco
import numpy as np

from mt3.errors import SimError
from mt3.sim import assets
from mt3.sim.camera import CameraConfig, mujoco_camera_quat_wxyz

TABLE_HEIGHT = -0.10
TASK_SPACE_XY_LO = (0.40, -0.40)
TASK_SPACE_XY_HI = (0.85, 0.40)
#: Task-space height above the table (m): objects and interactions live below this.
TASK_SPACE_HEIGHT = 0.40
TABLE_X = (0.20, 1.10)
TABLE_Y = (-0.70, 0.70)
TABLE_THICKNESS = 0.04
FLOOR_Z = -0.85
HEAD_CAMERA = "head_camera"
#: Visual geoms of distractors ("distractor_<k>") are put in this geom group, so a render without
#: it shows what they hide (`SimWorld.hidden_fraction`).
DISTRACTOR_GROUP = 2
TIMESTEP = 0.002
RESERVED_NAMES = frozenset({"world", "table", "floor", "pedestal", "robot", "gripper", HEAD_CAMERA})
_NAME_RE = re.compile(r"^[a-z][a-z0-9_]*$")


@dataclass
class SceneObject:
    """One object to put in the scene.

    name: label, the category noun ("drawer") or "distractor_<k>"; lowercase [a-z0-9_].
    build(body, prefix): adds geoms / child bodies / joints / sites into `body` (body frame ==
        object frame: origin on the table surface under the object, z up), naming every element
        with `prefix` = f"{name}/". It may return a callable(spec) that adds the object's
        spec-level elements (a cloth's flex and its equality); None otherwise.
    T_world_obj: (4, 4) initial pose (world frame). free: add a freejoint (movable) or weld.
    """

    name: str
    build: Callable[[mujoco.MjsBody, str], None]
    T_world_obj: np.ndarray
    free: bool = True
    category: str = ""

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not _NAME_RE.match(self.name):
            raise SimError(f"object name {self.name!r} must be lowercase [a-z][a-z0-9_]* (no '/')")
        if self.name in RESERVED_NAMES or self.name.startswith("right_"):
            raise SimError(f"object name {self.name!r} is reserved by the scene; pick another label")
        if not callable(self.build):
            raise SimError(f"object {self.name!r}: build must be callable(body, prefix)")
        T = np.asarray(self.T_world_obj, dtype=np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise SimError(f"object {self.name!r}: T_world_obj must be a finite (4, 4) pose")
        R = T[:3, :3]
        if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
            raise SimError(f"object {self.name!r}: T_world_obj rotation is not a proper rotation")
        self.T_world_obj = T


@dataclass
class SceneConfig:
    """Fixed scene layout (rarely changed): camera, table colour, light."""

    camera: CameraConfig = field(default_factory=CameraConfig)
    table_rgba: tuple[float, float, float, float] = (0.62, 0.50, 0.38, 1.0)
    floor_rgba: tuple[float, float, float, float] = (0.35, 0.37, 0.40, 1.0)


def pose_to_pos_quat(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(4, 4) pose -> position (3,), quaternion wxyz (4,)."""
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(T[:3, :3]).reshape(-1))
    return T[:3, 3].copy(), q


def _add_environment(spec: mujoco.MjSpec, config: SceneConfig) -> None:
    spec.option.timestep = TIMESTEP
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    spec.visual.quality.shadowsize = 0  # no shadow maps: RGB ~11 ms instead of ~50 ms on CPU
    spec.visual.quality.offsamples = 0  # no MSAA: halves CPU render time; crisp depth and ids
    spec.visual.headlight.ambient = [0.35, 0.35, 0.35]
    spec.visual.headlight.diffuse = [0.45, 0.45, 0.45]
    spec.visual.headlight.specular = [0.0, 0.0, 0.0]
    spec.visual.map.znear = 0.01
    spec.stat.extent = 2.0
    spec.stat.center = [0.4, 0.0, 0.0]
    world = spec.worldbody
    world.add_light(name="key_light", pos=[0.6, 0.0, 2.0], dir=[0, 0, -1],
                    type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL,
                    castshadow=False, diffuse=[0.5, 0.5, 0.5], specular=[0.1, 0.1, 0.1])
    world.add_geom(name="floor", type=mujoco.mjtGeom.mjGEOM_PLANE, size=[3, 3, 0.1],
                   pos=[0, 0, FLOOR_Z], rgba=list(config.floor_rgba))
    table = world.add_body(name="table", pos=[sum(TABLE_X) / 2, sum(TABLE_Y) / 2,
                                              TABLE_HEIGHT - TABLE_THICKNESS / 2])
    hx, hy = (TABLE_X[1] - TABLE_X[0]) / 2, (TABLE_Y[1] - TABLE_Y[0]) / 2
    table.add_geom(name="table/top", type=mujoco.mjtGeom.mjGEOM_BOX,
                   size=[hx, hy, TABLE_THICKNESS / 2], rgba=list(config.table_rgba),
                   friction=[1.0, 0.005, 0.0001])
    leg_h = (TABLE_HEIGHT - TABLE_THICKNESS - FLOOR_Z) / 2
    for i, (sx, sy) in enumerate([(1, 1), (1, -1), (-1, 1), (-1, -1)]):
        table.add_geom(name=f"table/leg{i}", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[0.025, 0.025, leg_h], rgba=[0.3, 0.25, 0.2, 1],
                       pos=[sx * (hx - 0.05), sy * (hy - 0.05), -TABLE_THICKNESS / 2 - leg_h],
                       contype=0, conaffinity=0)
    world.add_geom(name="pedestal", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
                   size=[0.11, (-0.005 - FLOOR_Z) / 2, 0], pos=[0, 0, (FLOOR_Z - 0.005) / 2],
                   rgba=[0.15, 0.15, 0.15, 1], contype=0, conaffinity=0)
    cam = config.camera
    mount = world.add_body(name="head_camera_mount", pos=list(cam.position_world))
    mount.add_camera(name=HEAD_CAMERA, fovy=cam.fovy_deg, pos=[0, 0, 0],
                     quat=list(mujoco_camera_quat_wxyz(cam.T_world_cam())))


def _add_object(spec: mujoco.MjSpec, obj: SceneObject) -> None:
    pos, quat = pose_to_pos_quat(obj.T_world_obj)
    body = spec.worldbody.add_body(name=obj.name, pos=list(pos), quat=list(quat))
    if obj.free:
        body.add_freejoint(name=f"{obj.name}/free")
    try:
        spec_level = obj.build(body, f"{obj.name}/")
        if callable(spec_level):
            spec_level(spec)
    except SimError:
        raise
    except Exception as exc:  # a builder bug: say which object
        raise SimError(f"building object {obj.name!r} failed: {exc!r}") from exc
    if obj.free and not _subtree_has_geom(body):
        raise SimError(f"free object {obj.name!r} has no geoms (needs mass); add geoms in build()")
    if obj.name.startswith("distractor_"):
        for geom in body.find_all(mujoco.mjtObj.mjOBJ_GEOM):
            if geom.group < DISTRACTOR_GROUP:
                geom.group = DISTRACTOR_GROUP


def _subtree_has_geom(body: mujoco.MjsBody) -> bool:
    return len(body.find_all(mujoco.mjtObj.mjOBJ_GEOM)) > 0


def build_spec(objects: list[SceneObject], config: SceneConfig | None = None) -> mujoco.MjSpec:
    """The uncompiled scene spec (arm + gripper + environment + objects)."""
    config = config or SceneConfig()
    names = [o.name for o in objects]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise SimError(f"object labels must be unique per scene; duplicated: {dup}")
    spec = assets.arm_spec()
    spec.modelname = "mt3_tabletop"
    _add_environment(spec, config)
    for obj in objects:
        _add_object(spec, obj)
    return spec
