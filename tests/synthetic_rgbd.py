"""Synthetic RGB-D scenes for tests and benchmarks: objects made of boxes, ray cast by a pinhole camera.

An object is a list of boxes `(T_obj_part (4,4), size (3,))` in its own frame, posed by `T_world_obj`.
`render` returns depth (H, W) float32 metres, per-label masks and an RGB image; `make_observation`
and `make_demo` wrap it into the shared `Observation` / `Demo` types. No simulator involved.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.data.demo import Demo
from mt3.geometry import se3, so3
from mt3.robot.protocol import Observation
from mt3.robot.workspace import Workspace

Part = tuple[np.ndarray, np.ndarray]  # (T_obj_part, size xyz)

#: the test scenes' workspace (test data, world frame): x 0.2..1.0, y -0.5..0.5, z -0.15..0.4
SPACE = Workspace((0.2, -0.5, -0.15), (1.0, 0.5, 0.4))


def components(**overrides):
    """mt3.api's default perception components over SPACE (overrides as default_components takes)."""
    from mt3.api import default_components

    return default_components(workspace=SPACE, **overrides)


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """OpenCV T_world_cam (z forward, y down) at `eye` looking at `target`, world z up."""
    z = np.asarray(target, float) - np.asarray(eye, float)
    z /= np.linalg.norm(z)
    x = np.cross(z, [0.0, 0.0, 1.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    return se3.make(np.stack([x, y, z], axis=1), eye)


@dataclass
class Camera:
    width: int = 320
    height: int = 240
    f: float = 280.0
    eye: tuple[float, float, float] = (0.1, 0.0, 0.75)
    target: tuple[float, float, float] = (0.6, 0.0, 0.0)

    @property
    def K(self) -> np.ndarray:
        return np.array([[self.f, 0, (self.width - 1) / 2], [0, self.f, (self.height - 1) / 2], [0, 0, 1.0]])

    @property
    def T_world_cam(self) -> np.ndarray:
        return look_at(np.array(self.eye), np.array(self.target))


def box_object(size: tuple[float, float, float], handle: bool = True) -> list[Part]:
    """A box resting on z=0 (object frame at its bottom centre), optionally with a side handle (breaks symmetry)."""
    sx, sy, sz = size
    parts = [(se3.make(np.eye(3), [0, 0, sz / 2]), np.array(size, float))]
    if handle:
        parts.append((se3.make(np.eye(3), [sx / 2 + 0.015, 0, sz * 0.6]), np.array([0.03, 0.025, sz * 0.4])))
    return parts


def cylinder_object(radius: float, height: float, n_sides: int = 8) -> list[Part]:
    """A vertical prism approximating a cylinder (rotated boxes), with a small tab to break symmetry."""
    side = 2 * radius * np.tan(np.pi / n_sides)
    parts = [(se3.make(so3.rot_z(np.pi * i / n_sides), [0, 0, height / 2]), np.array([2 * radius, side, height]))
             for i in range(n_sides // 2)]
    parts.append((se3.make(np.eye(3), [radius + 0.01, 0, height / 2]), np.array([0.02, 0.02, height * 0.8])))
    return parts


def render(scene: dict[str, tuple[list[Part], np.ndarray]], camera: Camera, table: bool = True
           ) -> tuple[np.ndarray, dict[str, np.ndarray], np.ndarray]:
    """Ray cast labelled objects {label: (parts, T_world_obj)}: depth (H, W) float32, masks, rgb (H, W, 3) uint8."""
    H, W, K, T_world_cam = camera.height, camera.width, camera.K, camera.T_world_cam
    u, v = np.meshgrid(np.arange(W), np.arange(H))
    rays_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones_like(u, float)], -1).reshape(-1, 3)
    origin = T_world_cam[:3, 3]
    rays_world = rays_cam @ T_world_cam[:3, :3].T  # t along these rays is the camera-frame depth
    best = np.full(len(rays_world), np.inf)
    label_of = np.full(len(rays_world), -1)
    labels = list(scene)
    for li, label in enumerate(labels):
        parts, T_world_obj = scene[label]
        for T_obj_part, size in parts:
            T_part_world = se3.inverse(T_world_obj @ T_obj_part)
            o = T_part_world[:3, :3] @ origin + T_part_world[:3, 3]
            d = rays_world @ T_part_world[:3, :3].T
            with np.errstate(divide="ignore", invalid="ignore"):
                t1 = (-size / 2 - o) / d
                t2 = (size / 2 - o) / d
            tmin = np.nanmax(np.minimum(t1, t2), axis=1)
            tmax = np.nanmin(np.maximum(t1, t2), axis=1)
            hit = (tmax >= tmin) & (tmin > 0) & (tmin < best)
            best[hit], label_of[hit] = tmin[hit], li
    if table:
        with np.errstate(divide="ignore", invalid="ignore"):
            t_table = -origin[2] / rays_world[:, 2]
        hit = (t_table > 0) & (t_table < best)
        best[hit], label_of[hit] = t_table[hit], -2
    depth = np.where(np.isfinite(best), best, 0.0).astype(np.float32).reshape(H, W)
    label_img = label_of.reshape(H, W)
    masks = {label: label_img == li for li, label in enumerate(labels)}
    rgb = np.zeros((H, W, 3), np.uint8)
    rgb[label_img == -2] = (150, 120, 90)
    for li in range(len(labels)):
        rgb[label_img == li] = ((53 * li + 80) % 256, (97 * li + 40) % 256, 200)
    return depth, masks, rgb


def make_observation(scene: dict[str, tuple[list[Part], np.ndarray]], camera: Camera | None = None,
                     T_world_ee: np.ndarray | None = None) -> Observation:
    camera = camera or Camera()
    depth, masks, rgb = render(scene, camera)
    ee = T_world_ee if T_world_ee is not None else se3.make(np.diag([1.0, -1.0, -1.0]), [0.3, 0.0, 0.5])
    return Observation(rgb=rgb, depth=depth, K=camera.K, T_world_cam=camera.T_world_cam, T_world_ee=ee, masks=masks)


def ee_trajectory_obj(n: int = 30, grasp_at: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """A top-down approach, grasp and lift in the object frame: T_obj_ee (n, 4, 4), gripper (n,)."""
    R = np.diag([1.0, -1.0, -1.0])  # gripper z pointing down
    z = np.concatenate([np.linspace(0.20, 0.08, grasp_at), np.full(n - grasp_at, 0.08) + np.linspace(0, 0.1, n - grasp_at)])
    T = se3.make(np.broadcast_to(R, (n, 3, 3)), np.stack([np.zeros(n), np.zeros(n), z], -1))
    gripper = (np.arange(n) >= grasp_at).astype(float)
    return T, gripper


def make_demo(skill: str, object_name: str, parts: list[Part], T_world_obj: np.ndarray, camera: Camera | None = None,
              distractors: dict[str, tuple[list[Part], np.ndarray]] | None = None, **metadata) -> Demo:
    """A Demo of `skill` on the object `parts` at `T_world_obj`; the EE trajectory is fixed in the object frame."""
    scene = {object_name: (parts, T_world_obj), **(distractors or {})}
    obs = make_observation(scene, camera)
    T_obj_ee, gripper = ee_trajectory_obj()
    return Demo(description=skill, skill=skill, object_name=object_name, rgb=obs.rgb, depth=obs.depth,
                mask=obs.masks[object_name], K=obs.K, T_world_cam=obs.T_world_cam, T_world_ee=T_world_obj @ T_obj_ee,
                gripper=gripper, metadata={"source": "synthetic", **metadata})
