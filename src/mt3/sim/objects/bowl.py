"""Bowl: a flat floor and a ring of wall segments (free body, heavy enough to stay put)."""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CYLINDER, add_geom, quat_z, sample_rgba, topdown


@dataclass(frozen=True)
class BowlParams:
    """Object frame: bowl axis is z; floor top at `floor_height`; opening radius `inner_radius`."""

    inner_radius: float
    wall_height: float
    wall_thickness: float
    flare: float             # outward tilt of the walls, rad
    n_segments: int
    rgba: tuple[float, float, float, float]
    mass: float = 0.6
    floor_height: float = 0.01

    @property
    def footprint_radius(self) -> float:
        return self.inner_radius + self.wall_thickness + self.wall_height * np.sin(self.flare) + 0.01

    @property
    def height(self) -> float:
        return self.floor_height + self.wall_height * np.cos(self.flare)

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp pinching the rim wall on +x (wall segment 0) from above, fingers along x.

        The bowl is too wide to grasp across; one finger goes inside, one outside that wall."""
        z = self.height - 0.013                                   # pads just below the rim
        r = self.inner_radius + self.wall_thickness / 2 + (z - self.floor_height) * np.tan(self.flare)
        return topdown((r, 0.0, z), 0.0)

    @property
    def grasp_width(self) -> float:
        return self.wall_thickness / np.cos(self.flare)   # the tilted wall's span along x


def sample(rng: np.random.Generator) -> BowlParams:
    return BowlParams(
        inner_radius=float(rng.uniform(0.072, 0.095)),
        wall_height=float(rng.uniform(0.035, 0.05)),
        wall_thickness=float(rng.uniform(0.006, 0.01)),
        flare=float(rng.uniform(0.0, 0.35)),
        n_segments=int(rng.integers(12, 19)),
        rgba=sample_rgba(rng),
    )


def build(body: mujoco.MjsBody, prefix: str, p: BowlParams) -> None:
    # Visual round floor; collisions use an octagon of two crossed boxes (cylinder contacts jitter).
    add_geom(body, f"{prefix}floor_visual", CYLINDER, (p.inner_radius + p.wall_thickness, p.floor_height / 2),
             (0, 0, p.floor_height / 2), p.rgba, mass=0.0, contype=0, conaffinity=0)
    half = (p.inner_radius + p.wall_thickness) * np.cos(np.pi / 8)
    side = half * np.tan(np.pi / 8)
    for k in range(4):
        add_geom(body, f"{prefix}floor{k}", BOX, (half, side, p.floor_height / 2), (0, 0, p.floor_height / 2),
                 p.rgba, quat=quat_z(k * np.pi / 4), mass=p.mass * 0.1, group=3)
    n = p.n_segments
    seg_half = (p.inner_radius + p.wall_thickness) * np.tan(np.pi / n) + 0.002
    per = p.mass * 0.6 / n
    for k in range(n):
        a = 2 * np.pi * k / n
        r = p.inner_radius + p.wall_thickness / 2 + np.sin(p.flare) * p.wall_height / 2
        # Rotate about z by a, then tilt outward about the local y axis by flare.
        qz = quat_z(a)
        qy = np.array([np.cos(p.flare / 2), 0.0, np.sin(p.flare / 2), 0.0])
        q = np.empty(4)
        mujoco.mju_mulQuat(q, qz, qy)
        add_geom(body, f"{prefix}wall{k}", BOX, (p.wall_thickness / 2, seg_half, p.wall_height / 2),
                 (r * np.cos(a), r * np.sin(a), p.floor_height + p.wall_height / 2), p.rgba, quat=q, mass=per)
