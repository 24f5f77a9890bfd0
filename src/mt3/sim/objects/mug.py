"""Mug: a cylinder body with a rim, dark inside, and a handle on its side (free body)."""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CAPSULE, CYLINDER, add_geom, quat_z, sample_rgba, topdown


@dataclass(frozen=True)
class MugParams:
    """Object frame: body axis is z through the origin; the handle points along `handle_yaw`."""

    radius: float
    height: float
    handle_yaw: float        # rad, direction of the handle in the object frame
    handle_height: float     # z of the handle centre
    handle_reach: float      # how far the handle sticks out beyond the wall
    rgba: tuple[float, float, float, float]
    mass: float = 0.12

    @property
    def footprint_radius(self) -> float:
        return self.radius + self.handle_reach + 0.01

    @property
    def grasp_height(self) -> float:
        """z of a top-down rim grasp point (fingers straddle the body below the rim)."""
        return self.height - 0.025

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp of that rim grasp, fingers closing across the body, square to the handle."""
        return topdown((0.0, 0.0, self.grasp_height), self.handle_yaw + np.pi / 2)

    @property
    def grasp_width(self) -> float:
        return 2 * self.radius

    @property
    def inner_radius(self) -> float:
        """Radius of the dark opening disc on top (the body is a solid proxy: its inside is that disc)."""
        return self.radius * 0.82

    @property
    def floor_height(self) -> float:
        """z things put "in" the mug rest at: the top of the solid proxy."""
        return self.height


def sample(rng: np.random.Generator) -> MugParams:
    radius = float(rng.uniform(0.026, 0.034))
    height = float(rng.uniform(0.075, 0.105))
    return MugParams(
        radius=radius, height=height,
        handle_yaw=float(rng.uniform(-np.pi, np.pi)),
        handle_height=float(height * rng.uniform(0.4, 0.6)),
        handle_reach=float(rng.uniform(0.018, 0.03)),
        rgba=sample_rgba(rng),
    )


def build(body: mujoco.MjsBody, prefix: str, p: MugParams) -> None:
    add_geom(body, f"{prefix}body", CYLINDER, (p.radius, p.height / 2), (0, 0, p.height / 2), p.rgba,
             mass=p.mass * 0.85, friction=(1.2, 0.01, 0.001), condim=4)
    add_geom(body, f"{prefix}inside", CYLINDER, (p.radius * 0.82, 0.001), (0, 0, p.height + 0.001),
             (0.1, 0.08, 0.06, 1), contype=0, conaffinity=0, mass=0.0)
    # Handle: two short arms and an upright bar, in a frame rotated by handle_yaw.
    c, s = np.cos(p.handle_yaw), np.sin(p.handle_yaw)
    q = quat_z(p.handle_yaw)
    bar_r = p.radius + p.handle_reach
    span = min(0.035, p.height * 0.4)
    add_geom(body, f"{prefix}handle", CAPSULE, (0.006, span / 2), (bar_r * c, bar_r * s, p.handle_height), p.rgba,
             mass=p.mass * 0.05)
    for k, dz in enumerate((-span / 2, span / 2)):
        arm_c = p.radius + p.handle_reach / 2
        add_geom(body, f"{prefix}handle_arm{k}", BOX, (p.handle_reach / 2 + 0.003, 0.005, 0.005),
                 (arm_c * c, arm_c * s, p.handle_height + dz), p.rgba, quat=q, mass=p.mass * 0.05)
