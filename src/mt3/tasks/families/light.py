"""Light a candle: hold the lighter's nozzle tip at the candle's wick for >= 1 s.

Candle frame: wick point `wick` on its axis above the wax. Lighter frame: handle along +x, the
nozzle's end at `tip`. The demonstration carries the lighter level, nozzle along the candle's
+x (away from the robot), brings the tip 5 mm above the wick, holds 1.6 s and withdraws. A monitor
times how long the tip stays continuously within REACH of the wick while the lighter is held.
Success: a stretch of >= DWELL.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3
from mt3.tasks import predicates as P
from mt3.tasks.families.common import Monitor, carry, monitor_reached, point
from mt3.tasks.family import FAST, SLOW, Family

REACH = 0.01   # m tip-to-wick
DWELL = 1.0    # s
HOVER, DEMO_DWELL = 0.005, 1.6


class TipAtWick(Monitor):
    def __init__(self, ctx):
        super().__init__(ctx)
        self.run = self.best = 0.0

    def distance(self, world) -> float:
        tip = point(world.object_pose(self.ctx.secondary), self.ctx.secondary_params.tip)
        wick = point(world.object_pose(self.ctx.target), self.ctx.params.wick)
        return float(np.linalg.norm(tip - wick))

    def update(self, world) -> None:
        near = self.distance(world) <= REACH and P.in_gripper(world, self.ctx.secondary)
        self.run = self.run + self.dt if near else 0.0
        self.best = max(self.best, self.run)


def demo(candle, lighter, _skill=None):
    def tip_at(d) -> np.ndarray:      # T_candle_lighter with its tip at wick + d
        return se3.make(np.eye(3), candle.wick + np.asarray(d, float) - lighter.tip)

    poses = [tip_at((-0.04, 0.0, 0.07)), tip_at((-0.02, 0.0, 0.03)), tip_at((0.0, 0.0, HOVER)),
             tip_at((-0.02, 0.0, 0.08))]
    return carry(poses, lighter.grasp_pose, [FAST, FAST, SLOW, FAST], [0.0, 0.0, DEMO_DWELL, 0.2])


FAMILIES = (
    Family("light", "light", demo, monitor_reached("best", DWELL),
           ("light the {target} with the {secondary}", "use the {secondary} to light the {target}",
            "hold the {secondary} to the {target}'s wick", "light the {target}"),
           secondary_grasp=lambda lighter: lighter.grasp_pose, monitor=TipAtWick,
           secondary_tags=frozenset({"graspable"})),
)
