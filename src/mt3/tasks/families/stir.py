"""Stir the held spoon in the target container: its tip below the rim, inside, >= 1 revolution.

Container frame: axis z through the origin, inner radius `inner_radius`, floor at `floor_height`,
rim at `height`. Spoon working frame (`work`): tip at the origin, z along the spoon. A monitor
follows the tip in the container frame; while it is inside (within the inner radius, below the rim,
above the floor) it unwraps the tip's angle about the container's axis and keeps the largest span
of one stay inside (leaving resets it). Success: that span >= 2 pi. The demonstration circles the
tip 1.25 times at 0.4 x the inner radius, DEPTH below the rim (or 1.5 cm over the floor).
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3
from mt3.tasks.families.common import TurnMonitor, carry, monitor_reached, rel
from mt3.tasks.family import FAST, Family

REVOLUTION = 2 * np.pi
DEPTH, DEMO_TURNS, STEPS_PER_TURN, SPEED = 0.035, 1.25, 16, 0.03


class TipCircling(TurnMonitor):
    def angle(self, world) -> float | None:
        c = self.ctx.params
        tip = (rel(world, self.ctx.target, world.object_pose(self.ctx.secondary)) @ self.ctx.secondary_params.work)[:3, 3]
        inside = (np.hypot(tip[0], tip[1]) <= c.inner_radius and c.floor_height - 0.005 <= tip[2] <= c.height)
        return float(np.arctan2(tip[1], tip[0])) if inside else None


def tip_z(c) -> float:
    return max(c.floor_height + 0.015, c.height - DEPTH)


def demo(c, spoon, _skill=None, turns: float = DEMO_TURNS, z: float | None = None):
    rc = float(np.clip(0.4 * c.inner_radius, 0.009, 0.03))
    z = tip_z(c) if z is None else z

    def at(a: float, h: float) -> np.ndarray:
        return se3.make(np.eye(3), np.array([rc * np.cos(a), rc * np.sin(a), h]))

    angles = np.linspace(0.0, 2 * np.pi * turns, int(round(STEPS_PER_TURN * turns)) + 1)
    circle = [at(a, z) for a in angles]
    seq = [at(0.0, c.height + 0.06), *circle, at(angles[-1], c.height + 0.08)]
    return carry(seq, spoon.work_grasp, [FAST, 0.04] + [SPEED] * (len(circle) - 1) + [0.05])


FAMILIES = (
    Family("stir", "stir", demo, monitor_reached("best", REVOLUTION),
           ("stir the {secondary} in the {target}", "stir the {target} with the {secondary}",
            "use the {secondary} to stir the {target}", "give the {target} a stir with the {secondary}"),
           secondary_grasp=lambda spoon: spoon.hold_pose, monitor=TipCircling,
           targets=frozenset({"container"})),
)
