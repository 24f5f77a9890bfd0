"""Peg-and-hole: a square peg (free) and a receptacle block with a square hole (welded).

Peg object frame: origin at the peg's bottom face centre, z along the peg.
Hole object frame: origin on the table under the hole centre; the hole runs along z
from `height` down to `floor` (blind hole).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, add_geom, sample_rgba, topdown


@dataclass(frozen=True)
class PegParams:
    half_side: float
    length: float
    rgba: tuple[float, float, float, float]
    mass: float = 0.05

    @property
    def footprint_radius(self) -> float:
        return float(np.sqrt(2) * self.half_side) + 0.01

    @property
    def grasp_height(self) -> float:
        """z (peg frame) of the top-down grasp point."""
        return self.length - 0.018

    @property
    def height(self) -> float:
        return self.length

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp at `grasp_height`, fingers closing across the x faces."""
        return topdown((0.0, 0.0, self.grasp_height), 0.0)

    @property
    def grasp_width(self) -> float:
        return 2 * self.half_side

    @property
    def outline(self) -> np.ndarray:
        """(4, 2) the bottom face's corners (object frame)."""
        a = self.half_side
        return np.array([[a, a], [-a, a], [-a, -a], [a, -a]])


@dataclass(frozen=True)
class HoleParams:
    outer_half: float        # half side of the block
    height: float            # block height
    hole_half: float         # half side of the square hole
    floor: float             # hole bottom height (blind hole)
    rgba: tuple[float, float, float, float]

    @property
    def footprint_radius(self) -> float:
        return float(np.sqrt(2) * self.outer_half) + 0.01

    @property
    def depth(self) -> float:
        return self.height - self.floor

    def fitted_to(self, held, clearance: float) -> "HoleParams":
        """This block with its square hole sized to a held object with a square `outline`
        (a peg, a square block): half side = the object's + clearance."""
        half = float(np.abs(np.asarray(held.outline)).max())
        return dataclasses.replace(self, hole_half=half + clearance,
                                   outer_half=max(self.outer_half, half + clearance + 0.02))

    def contains(self, points_xy: np.ndarray, slack: float) -> bool:
        """Whether every (x, y) point lies inside the square hole, `slack` m outside it allowed."""
        return bool(np.abs(np.asarray(points_xy)).max() <= self.hole_half + slack)


def sample_peg(rng: np.random.Generator) -> PegParams:
    return PegParams(half_side=float(rng.uniform(0.011, 0.015)), length=float(rng.uniform(0.09, 0.12)),
                     rgba=sample_rgba(rng))


def sample_hole(rng: np.random.Generator) -> HoleParams:
    height = float(rng.uniform(0.04, 0.055))
    return HoleParams(outer_half=float(rng.uniform(0.045, 0.06)), height=height,
                      hole_half=float(rng.uniform(0.0205, 0.0235)), floor=float(rng.uniform(0.008, 0.012)),
                      rgba=sample_rgba(rng))


def build_peg(body: mujoco.MjsBody, prefix: str, p: PegParams) -> None:
    add_geom(body, f"{prefix}shaft", BOX, (p.half_side, p.half_side, p.length / 2), (0, 0, p.length / 2), p.rgba,
             mass=p.mass, friction=(1.2, 0.01, 0.001), condim=4)


def build_hole(body: mujoco.MjsBody, prefix: str, p: HoleParams) -> None:
    o, h, a = p.outer_half, p.height, p.hole_half
    add_geom(body, f"{prefix}floor", BOX, (o, o, p.floor / 2), (0, 0, p.floor / 2), p.rgba)
    wall = (o - a) / 2
    wz = (p.floor + h) / 2
    hz = (h - p.floor) / 2
    for k, (sx, sy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        if sx:
            size, pos = (wall, o, hz), (sx * (a + wall), 0, wz)
        else:
            size, pos = (a, wall, hz), (0, sy * (a + wall), wz)
        add_geom(body, f"{prefix}wall{k}", BOX, size, pos, p.rgba)
