"""Button: a base box welded to the table with a spring-loaded cap on a slide joint.

Pressing the cap pushes a latch (`{prefix}latch` slide joint with friction, no spring)
down with it; the latch stays down after the cap springs back, so "pressed" is a
physical toggled state read from the latch joint. Object frame: base centred on
the origin, cap on top at z = `base_height`.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CYLINDER, SLIDE, add_geom, sample_rgba


@dataclass(frozen=True)
class ButtonParams:
    base_half: float
    base_height: float
    cap_radius: float
    cap_height: float
    travel: float
    stiffness: float
    base_rgba: tuple[float, float, float, float]
    cap_rgba: tuple[float, float, float, float]

    @property
    def footprint_radius(self) -> float:
        return float(np.sqrt(2) * self.base_half) + 0.01

    @property
    def cap_top(self) -> float:
        return self.base_height + self.cap_height


def sample(rng: np.random.Generator) -> ButtonParams:
    return ButtonParams(
        base_half=float(rng.uniform(0.04, 0.06)), base_height=float(rng.uniform(0.03, 0.05)),
        cap_radius=float(rng.uniform(0.016, 0.026)), cap_height=float(rng.uniform(0.012, 0.02)),
        travel=float(rng.uniform(0.008, 0.012)), stiffness=float(rng.uniform(150.0, 300.0)),
        base_rgba=sample_rgba(rng), cap_rgba=sample_rgba(rng),
    )


def _slide(body: mujoco.MjsBody, name: str, lo: float, hi: float) -> mujoco.MjsJoint:
    j = body.add_joint()
    j.name = name
    j.type = SLIDE
    j.axis = np.array([0.0, 0.0, 1.0])
    j.range = np.array([lo, hi])
    j.limited = 1
    return j


def build(body: mujoco.MjsBody, prefix: str, p: ButtonParams) -> None:
    # Base: a lower block plus a collar of four walls around a square well the cap slides into.
    well = p.cap_radius + 0.003
    zb = p.base_height - p.travel - 0.02            # top of the lower block (bottom of the well)
    add_geom(body, f"{prefix}base", BOX, (p.base_half, p.base_half, zb / 2), (0, 0, zb / 2), p.base_rgba)
    wall = (p.base_half - well) / 2
    cz, hz = (zb + p.base_height) / 2, (p.base_height - zb) / 2
    for k, (sx, sy) in enumerate(((1, 0), (-1, 0), (0, 1), (0, -1))):
        if sx:
            size, pos = (wall, p.base_half, hz), (sx * (well + wall), 0, cz)
        else:
            size, pos = (well, wall, hz), (0, sy * (well + wall), cz)
        add_geom(body, f"{prefix}collar{k}", BOX, size, pos, p.base_rgba)
    cap = body.add_body()
    cap.name = f"{prefix}cap"
    j = _slide(cap, f"{prefix}press", -p.travel, 0.0)
    j.stiffness = [p.stiffness, 0.0, 0.0]
    j.springref = 0.0
    j.damping = [1.0, 0.0, 0.0]
    add_geom(cap, f"{prefix}cap", CYLINDER, (p.cap_radius, p.cap_height / 2), (0, 0, p.cap_top - p.cap_height / 2),
             p.cap_rgba, mass=0.02, friction=(1.0, 0.01, 0.001))
    # Latch: sits in the well under the cap; friction holds it wherever the cap pushed it.
    latch = body.add_body()
    latch.name = f"{prefix}latch"
    latch.gravcomp = 1.0  # only the cap moves it (friction alone would creep under gravity)
    lj = _slide(latch, f"{prefix}latch", -p.travel - 0.003, 0.0)
    lj.frictionloss = 0.3
    lj.damping = [2.0, 0.0, 0.0]
    top, bottom = p.base_height - 0.0005, zb + p.travel + 0.004
    add_geom(latch, f"{prefix}latch", BOX, (0.006, 0.006, (top - bottom) / 2), (0, 0, (top + bottom) / 2),
             (0.9, 0.1, 0.1, 1), mass=0.01)
