"""Procedural clutter: small free primitives (box, cylinder, sphere, capsule), labels "distractor_<k>"."""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CAPSULE, CYLINDER, SPHERE, add_geom, sample_rgba

SHAPES = ("box", "cylinder", "sphere", "capsule")


@dataclass(frozen=True)
class DistractorParams:
    """Object frame: origin on the table under the primitive; sizes in metres."""

    shape: str
    size: tuple[float, float, float]   # half extents (box) / (radius, half height, -)
    rgba: tuple[float, float, float, float]

    @property
    def footprint_radius(self) -> float:
        if self.shape == "box":
            return float(np.hypot(self.size[0], self.size[1])) + 0.005
        if self.shape == "capsule":  # lies along y
            return float(self.size[0] + self.size[1]) + 0.005
        return float(self.size[0]) + 0.005

    @property
    def rest_height(self) -> float:
        """z of the primitive's centre when resting on the table."""
        return {"box": self.size[2], "cylinder": self.size[1], "sphere": self.size[0],
                "capsule": self.size[0]}[self.shape]


def sample(rng: np.random.Generator) -> DistractorParams:
    shape = SHAPES[int(rng.integers(len(SHAPES)))]
    if shape == "box":
        size = tuple(float(v) for v in rng.uniform([0.012, 0.012, 0.01], [0.035, 0.035, 0.03]))
    elif shape == "cylinder":
        size = (float(rng.uniform(0.012, 0.03)), float(rng.uniform(0.01, 0.035)), 0.0)
    elif shape == "sphere":
        size = (float(rng.uniform(0.012, 0.025)), 0.0, 0.0)
    else:  # capsule lying on its side
        size = (float(rng.uniform(0.01, 0.018)), float(rng.uniform(0.015, 0.03)), 0.0)
    return DistractorParams(shape=shape, size=size, rgba=sample_rgba(rng))


def build(body: mujoco.MjsBody, prefix: str, p: DistractorParams) -> None:
    z = p.rest_height
    if p.shape == "box":
        add_geom(body, f"{prefix}geom", BOX, p.size, (0, 0, z), p.rgba, mass=0.05)
    elif p.shape == "cylinder":
        add_geom(body, f"{prefix}geom", CYLINDER, p.size[:2], (0, 0, z), p.rgba, mass=0.05)
    elif p.shape == "sphere":
        add_geom(body, f"{prefix}geom", SPHERE, p.size[:1], (0, 0, z), p.rgba, mass=0.03)
    else:
        add_geom(body, f"{prefix}geom", CAPSULE, p.size[:2], (0, 0, z), p.rgba, mass=0.03,
                 quat=(np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0))
    # Rolling shapes would wander off: give them rolling friction.
    body.geoms[-1].friction = np.array([1.0, 0.02, 0.01])

