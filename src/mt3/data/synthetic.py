"""Synthetic but physically consistent demos for tests and benchmarks (no simulator needed).

A camera 1 m above a table looks straight down; the target object is a spherical cap whose mask
and depth agree, the RGB is a smooth textured pattern with sensor noise, and the trajectory is a
smooth descend-and-turn with the gripper closing halfway.
"""
from __future__ import annotations

import numpy as np

from mt3.data.demo import Demo
from mt3.geometry import se3, so3

CAMERA_HEIGHT_M = 1.0


def camera_looking_down(height_m: float = CAMERA_HEIGHT_M, tilt_rad: float = 0.0) -> np.ndarray:
    """T_world_cam (4,4): OpenCV camera above the world origin looking down, pitched by `tilt_rad` about
    its x axis and placed so that its optical axis still hits the origin at distance `height_m`."""
    R_down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    c, s = np.cos(tilt_rad), np.sin(tilt_rad)
    R_world_cam = R_down @ np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
    return se3.make(R_world_cam, -height_m * R_world_cam[:, 2])


def synthetic_demo(rng: np.random.Generator | int, *, skill: str = "pick up mug", object_name: str | None = None,
                   height: int = 48, width: int = 64, n: int = 20, radius_m: float | None = None,
                   center_xy: tuple[float, float] | None = None, noise: float = 4.0, tilt_rad: float = 0.4,
                   with_sim_state: bool = True) -> Demo:
    """A valid Demo of a spherical object on a table; object size/position drawn from `rng` unless given."""
    rng = np.random.default_rng(rng)
    object_name = object_name or skill.split()[-1]
    f = 0.9 * width
    K = np.array([[f, 0.0, (width - 1) / 2], [0.0, f, (height - 1) / 2], [0.0, 0.0, 1.0]])
    T_world_cam = camera_looking_down(CAMERA_HEIGHT_M, tilt_rad)
    radius = float(radius_m if radius_m is not None else rng.uniform(0.05, 0.1))
    cx, cy = center_xy if center_xy is not None else rng.uniform(-0.05, 0.05, size=2)
    v, u = np.mgrid[0:height, 0:width].astype(np.float64)
    d_cam = np.stack([(u - K[0, 2]) / f, (v - K[1, 2]) / f, np.ones_like(u)], -1)  # ray per unit depth
    d = d_cam @ T_world_cam[:3, :3].T  # world-frame ray directions, depth = ray parameter
    o = T_world_cam[:3, 3]
    t_table = np.where(d[..., 2] < 0, -o[2] / np.minimum(d[..., 2], -1e-9), 0.0)  # table plane z = 0
    oc = o - np.array([cx, cy, 0.0])  # sphere centred on the table at (cx, cy, 0)
    a, b = (d * d).sum(-1), d @ oc
    disc = b * b - a * (oc @ oc - radius * radius)
    t_sphere = np.where(disc > 0, (-b - np.sqrt(np.clip(disc, 0, None))) / a, np.inf)
    mask = (disc > 0) & (t_sphere < t_table)
    depth = np.where(mask, t_sphere, t_table).astype(np.float32)
    base = np.stack([128 + 60 * np.sin(u / 37.0), 128 + 60 * np.cos(v / 23.0), 128 + 40 * np.sin((u + v) / 51.0)], -1)
    checker = ((u // 16 + v // 16) % 2)[..., None] * 30.0
    shade = np.where(mask[..., None], np.array([200.0, 60.0, 40.0]) * (1.2 - depth[..., None]), base + checker)
    rgb = np.clip(shade + rng.normal(0.0, noise, shade.shape), 0, 255).astype(np.uint8)
    s = np.linspace(0.0, 1.0, n)
    yaw = rng.uniform(-np.pi, np.pi) + 0.5 * s
    R_down = np.array([[1.0, 0.0, 0.0], [0.0, -1.0, 0.0], [0.0, 0.0, -1.0]])
    R = so3.rot_z(yaw) @ R_down
    t = np.stack([np.full(n, cx), np.full(n, cy), radius + 0.1 - 0.08 * s], -1)
    T_world_ee = se3.make(R, t)
    gripper = (s >= 0.5).astype(np.float64)
    sim_state = rng.normal(size=32) if with_sim_state else None
    words = skill.split()
    return Demo(description=" ".join(words[:-1] + ["the", words[-1]]), skill=skill,
                object_name=object_name, rgb=rgb, depth=depth, mask=mask, K=K, T_world_cam=T_world_cam,
                T_world_ee=T_world_ee, gripper=gripper, sim_state=sim_state,
                metadata={"robot": "synthetic", "camera": "pinhole", "source": "mt3.data.synthetic",
                          "radius_m": radius, "center_xy": [float(cx), float(cy)]})
