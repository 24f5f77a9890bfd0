"""Drawer: a cabinet welded to the table with one prismatic drawer and a bar handle.

Object frame: the cabinet's front faces +x; the drawer slides out along +x on joint
`{prefix}slide` (qpos 0 closed, `travel` fully open). The handle is a horizontal bar
along y, `handle_standoff` in front of the drawer front, for a top-down grasp.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, SLIDE, add_geom, sample_rgba

WALL = 0.01


@dataclass(frozen=True)
class DrawerParams:
    width: float             # cabinet extent along y
    depth: float             # cabinet extent along x
    height: float            # cabinet height (z)
    travel: float            # drawer slide range, metres
    handle_width: float      # bar length along y
    handle_standoff: float   # bar centre distance in front of the drawer front (x)
    handle_drop: float       # bar centre below the cabinet top
    body_rgba: tuple[float, float, float, float]
    front_rgba: tuple[float, float, float, float]

    @property
    def footprint_center(self) -> tuple[float, float]:
        """Object-frame xy centre of the footprint (cabinet + fully open drawer)."""
        return (self.travel / 2 + WALL, 0.0)

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.depth / 2 + self.travel / 2 + WALL, self.width / 2)) + 0.02

    @property
    def front_x(self) -> float:
        """x of the closed drawer's front face."""
        return self.depth / 2 + WALL + 0.001

    @property
    def handle_pos(self) -> np.ndarray:
        """(3,) handle bar centre with the drawer closed, object frame."""
        return np.array([self.front_x + self.handle_standoff, 0.0, self.height - self.handle_drop])


def sample(rng: np.random.Generator) -> DrawerParams:
    return DrawerParams(
        width=float(rng.uniform(0.2, 0.3)),
        depth=float(rng.uniform(0.2, 0.26)),
        height=float(rng.uniform(0.11, 0.16)),
        travel=float(rng.uniform(0.11, 0.15)),
        handle_width=float(rng.uniform(0.07, 0.13)),
        handle_standoff=float(rng.uniform(0.068, 0.078)),
        handle_drop=float(rng.uniform(0.035, 0.045)),
        body_rgba=sample_rgba(rng), front_rgba=sample_rgba(rng),
    )


def build(body: mujoco.MjsBody, prefix: str, p: DrawerParams) -> None:
    hx, hy, h = p.depth / 2, p.width / 2, p.height
    c = p.body_rgba
    # Cabinet shell: bottom, top, two sides, back; open at +x.
    add_geom(body, f"{prefix}bottom", BOX, (hx, hy, WALL / 2), (0, 0, WALL / 2), c)
    add_geom(body, f"{prefix}top", BOX, (hx, hy, WALL / 2), (0, 0, h - WALL / 2), c)
    for k, sy in enumerate((-1, 1)):
        add_geom(body, f"{prefix}side{k}", BOX, (hx, WALL / 2, h / 2), (0, sy * (hy - WALL / 2), h / 2), c)
    add_geom(body, f"{prefix}back", BOX, (WALL / 2, hy, h / 2), (-hx + WALL / 2, 0, h / 2), c)
    # Drawer tray on a slide joint.
    drawer = body.add_body()
    drawer.name = f"{prefix}drawer"
    j = drawer.add_joint()
    j.name = f"{prefix}slide"
    j.type = SLIDE
    j.axis = np.array([1.0, 0.0, 0.0])
    j.range = np.array([0.0, p.travel])
    j.limited = 1
    j.damping = [3.0, 0.0, 0.0]
    j.frictionloss = 0.3
    j.armature = 0.05
    gap = 0.004
    ix, iy = hx - WALL - gap, hy - WALL - gap          # tray half extents inside the shell
    z0, z1 = WALL + gap, h - WALL - gap                 # tray floor bottom / top of its walls
    tray_h = (z1 - z0) * 0.8
    f = p.front_rgba
    add_geom(drawer, f"{prefix}tray_floor", BOX, (ix, iy, WALL / 2), (0, 0, z0 + WALL / 2), c, mass=0.3)
    for k, sy in enumerate((-1, 1)):
        add_geom(drawer, f"{prefix}tray_side{k}", BOX, (ix, WALL / 2, tray_h / 2),
                 (0, sy * (iy - WALL / 2), z0 + tray_h / 2), c, mass=0.1)
    add_geom(drawer, f"{prefix}tray_back", BOX, (WALL / 2, iy, tray_h / 2), (-ix + WALL / 2, 0, z0 + tray_h / 2),
             c, mass=0.1)
    # Front panel covers the opening; flush with the shell's front edge.
    add_geom(drawer, f"{prefix}front", BOX, (WALL / 2, hy, (h - 0.002) / 2), (hx + WALL / 2 + 0.001, 0, h / 2), f, mass=0.2)
    hp = p.handle_pos
    add_geom(drawer, f"{prefix}handle", BOX, (0.006, p.handle_width / 2, 0.006), hp, (0.15, 0.15, 0.15, 1),
             mass=0.05, friction=(1.5, 0.01, 0.001), condim=4)
    for k, sy in enumerate((-1, 1)):
        add_geom(drawer, f"{prefix}handle_post{k}", BOX, (p.handle_standoff / 2, 0.005, 0.005),
                 (p.front_x + p.handle_standoff / 2, sy * (p.handle_width / 2 - 0.005), hp[2]),
                 (0.15, 0.15, 0.15, 1), mass=0.02)
