"""Sharpen the held pencil: insert its tip into the sharpener's hole and turn it >= 180 deg.

Sharpener frame: a vertical round hole of radius `hole_r` at the origin from the top (`height`)
down to `floor`. Pencil working frame (`work`): tip at the origin, z along the pencil. A monitor
follows the tip in the sharpener frame; while it is inserted (>= INSERT below the top, within the
hole's radius, the pencil within 15 deg of vertical) it unwraps the pencil's turn about the hole
axis (the angle of its working x axis in the sharpener's x-y plane) and keeps the largest turn span of one insertion.
Success: that span >= 180 deg (pulling out resets the current insertion).
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import TurnMonitor, carry, monitor_reached, rel, upright
from mt3.tasks.family import FAST, Family

INSERT = 0.015                 # m the tip must be below the hole's top
TURN = np.pi                   # rad
DEMO_DEPTH, DEMO_TURN, STEP = 0.022, np.deg2rad(225.0), np.deg2rad(45.0)


class TurnInHole(TurnMonitor):
    def angle(self, world) -> float | None:
        s = self.ctx.params
        T = rel(world, self.ctx.target, world.object_pose(self.ctx.secondary)) @ self.ctx.secondary_params.work
        tip = T[:3, 3]
        inside = (tip[2] <= s.height - INSERT and np.hypot(tip[0], tip[1]) <= s.hole_r and upright(T, 15.0))
        return float(np.arctan2(T[1, 0], T[0, 0])) if inside else None


def demo(s, pencil, _skill=None):
    def at(z: float, yaw: float = 0.0) -> np.ndarray:
        return se3.make(so3.exp(np.array([0.0, 0.0, yaw])), np.array([0.0, 0.0, z]))

    down = s.height - DEMO_DEPTH
    turns = [at(down, a) for a in np.arange(STEP, DEMO_TURN + 1e-9, STEP)]
    poses = [at(s.height + 0.06), at(s.height + 0.01), at(down), *turns, at(s.height + 0.08, DEMO_TURN)]
    speeds = [FAST, FAST, 0.02] + [0.02] * len(turns) + [0.05]
    return carry(poses, pencil.work_grasp, speeds)


FAMILIES = (
    Family("sharpen", "sharpen", demo, monitor_reached("best", TURN),
           ("sharpen the {secondary} with the {target}", "sharpen the {secondary} in the {target}",
            "put the {secondary} in the {target} and turn it", "twist the {secondary} in the {target} to sharpen it"),
           secondary_grasp=lambda pencil: pencil.hold_pose, monitor=TurnInHole),
)
