"""Shape blocks and the receptacles they fit: a shape sorter box and a grab board.

A block is a prism whose cross-section is a convex outline (square, rectangle, hexagon, octagon,
circle), built from boxes (a regular 2k-gon is the union of k rotated boxes) or a cylinder.
Object frame: origin at the block's bottom centre, z along the prism, a flat face toward +y.

A receptacle is welded to the table with a blind hole of the same outline; a suite makes each
hole fit its held block with a clearance per side (`fitted_to`), so only a yaw-aligned block
goes in. Object frame: origin on the table under the hole's centre, the hole from `height` down
to `floor`.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CYLINDER, Category, add_geom, quat_z, sample_rgba, topdown

#: shape -> number of sides of its outline (a circle is checked as a 24-gon around it).
SIDES = {"square": 4, "rectangle": 4, "hexagon": 6, "octagon": 8, "circle": 24}
WALL = 0.015   # m, receptacle wall thickness


def outline(shape: str, apothem: float, aspect: float = 1.0) -> np.ndarray:
    """(n, 2) vertices, counter-clockwise, of an outline with half width `apothem` across its
    flats along y (and `aspect` x that along x for a rectangle)."""
    n = SIDES[shape]
    angles = np.pi / 2 + np.pi / n + 2 * np.pi * np.arange(n) / n
    v = apothem / np.cos(np.pi / n) * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    if shape == "rectangle":
        v[:, 0] *= aspect
    return v


def half_planes(vertices: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Outward unit normals (n, 2) and offsets (n,) of a CCW convex polygon: inside is n . x <= d."""
    edges = np.roll(vertices, -1, axis=0) - vertices
    normals = np.stack([edges[:, 1], -edges[:, 0]], axis=1)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    return normals, np.einsum("ij,ij->i", normals, vertices)


@dataclass(frozen=True)
class BlockParams:
    """A shape block: outline half width `apothem` (m, across the y flats), `aspect` (rectangle
    length / width), prism `length` (m)."""

    shape: str
    apothem: float
    aspect: float
    length: float
    rgba: tuple[float, float, float, float]
    mass: float = 0.06

    @property
    def outline(self) -> np.ndarray:
        return outline(self.shape, self.apothem, self.aspect)

    @property
    def footprint_radius(self) -> float:
        return float(np.linalg.norm(self.outline, axis=1).max()) + 0.01

    @property
    def height(self) -> float:
        return self.length

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp 1.2 cm below the top, fingers closing across the y flats."""
        return topdown((0.0, 0.0, self.length - 0.012), np.pi / 2)

    @property
    def grasp_width(self) -> float:
        return 2 * self.apothem


@dataclass(frozen=True)
class ReceptacleParams:
    """A block with a blind hole: outer half extent `outer_half`, top `height`, hole bottom `floor`,
    hole outline `hole` ((n, 2) CCW vertices, object frame)."""

    outer_half: float
    height: float
    floor: float
    hole: tuple[tuple[float, float], ...]
    rgba: tuple[float, float, float, float]

    @property
    def depth(self) -> float:
        return self.height - self.floor

    @property
    def footprint_radius(self) -> float:
        return float(np.sqrt(2) * self.outer_half) + 0.01

    def fitted_to(self, block: BlockParams, clearance: float) -> "ReceptacleParams":
        """This receptacle with the hole of `block`'s outline grown by `clearance` per side."""
        hole = outline(block.shape, block.apothem + clearance,
                       (block.aspect * block.apothem + clearance) / (block.apothem + clearance))
        reach = float(np.linalg.norm(hole, axis=1).max())
        return dataclasses.replace(self, hole=tuple(map(tuple, hole)),
                                   outer_half=max(self.outer_half, reach + WALL + 0.01))

    def contains(self, points_xy: np.ndarray, slack: float) -> bool:
        """Whether every (x, y) point lies inside the hole, `slack` m outside it allowed."""
        normals, offsets = half_planes(np.asarray(self.hole))
        return bool(np.all(np.asarray(points_xy) @ normals.T <= offsets + slack))


def sample_block(shape: str):
    def sample(rng: np.random.Generator) -> BlockParams:
        return BlockParams(shape=shape, apothem=float(rng.uniform(0.011, 0.016)),
                           aspect=float(rng.uniform(1.6, 2.0)) if shape == "rectangle" else 1.0,
                           length=float(rng.uniform(0.075, 0.09)), rgba=sample_rgba(rng))
    return sample


def build_block(body: mujoco.MjsBody, prefix: str, p: BlockParams) -> None:
    kw = dict(friction=(1.2, 0.01, 0.001), condim=4)
    z = (0.0, 0.0, p.length / 2)
    if p.shape == "circle":
        add_geom(body, f"{prefix}prism", CYLINDER, (p.apothem, p.length / 2), z, p.rgba, mass=p.mass, **kw)
        return
    if p.shape == "rectangle":
        add_geom(body, f"{prefix}prism", BOX, (p.aspect * p.apothem, p.apothem, p.length / 2), z, p.rgba,
                 mass=p.mass, **kw)
        return
    n = SIDES[p.shape]
    half = (p.apothem * np.tan(np.pi / n), p.apothem, p.length / 2)
    for k in range(n // 2):   # a regular 2k-gon = the union of k boxes turned by 2 pi / n
        add_geom(body, f"{prefix}prism{k}", BOX, half, z, p.rgba, quat=quat_z(2 * np.pi * k / n),
                 mass=p.mass / (n // 2), **kw)


def sample_receptacle(height: tuple[float, float], floor: float):
    """A receptacle sampler with a 16 mm square hole; the insert family refits the hole to its held block (`fitted_to`)."""
    def sample(rng: np.random.Generator) -> ReceptacleParams:
        return ReceptacleParams(outer_half=float(rng.uniform(0.05, 0.07)), height=float(rng.uniform(*height)),
                                floor=floor, hole=tuple(map(tuple, outline("square", 0.016))),
                                rgba=sample_rgba(rng))
    return sample


def build_receptacle(body: mujoco.MjsBody, prefix: str, p: ReceptacleParams) -> None:
    """A floor slab under the hole and one wall box outside each edge of the hole's outline."""
    hole = np.asarray(p.hole)
    normals, offsets = half_planes(hole)
    reach = float(np.linalg.norm(hole, axis=1).max())
    add_geom(body, f"{prefix}floor", BOX, (reach + WALL, reach + WALL, p.floor / 2), (0, 0, p.floor / 2), p.rgba)
    wall_h = (p.height - p.floor) / 2
    for k, (normal, d) in enumerate(zip(normals, offsets)):
        a, b = hole[k], hole[(k + 1) % len(hole)]
        centre = (a + b) / 2 + normal * WALL / 2
        length = float(np.linalg.norm(b - a)) / 2 + WALL
        yaw = float(np.arctan2(normal[1], normal[0]))
        add_geom(body, f"{prefix}wall{k}", BOX, (WALL / 2, length, wall_h), (*centre, p.floor + wall_h), p.rgba,
                 quat=quat_z(yaw))


SHAPES = ("square", "rectangle", "hexagon", "octagon", "circle")
CATEGORIES: dict[str, Category] = {
    **{f"{s}_block": Category(f"{s}_block", sample_block(s), build_block, tags=frozenset({"graspable"}))
       for s in SHAPES},
    "shape_sorter": Category("shape_sorter", sample_receptacle((0.05, 0.055), 0.012), build_receptacle,
                             free=False),
    "grab_board": Category("grab_board", sample_receptacle((0.024, 0.028), 0.004), build_receptacle,
                           free=False),
}
