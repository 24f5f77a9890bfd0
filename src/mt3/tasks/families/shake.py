"""Shake a bottle/shaker: pick it up, swing it along the object y axis, keep holding it.

A monitor follows the object's origin (world) while it is held (both fingers) and >= 3 cm above
the table: a swing is counted when the object turns back after travelling >= 2 x AMPLITUDE from
the previous turning point; a cycle is two swings. Success: >= CYCLES full back-and-forth
cycles of >= AMPLITUDE (4 cm) amplitude while held. The demonstration swings +-5 cm, 4 cycles.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.families.common import Monitor, monitor_reached
from mt3.tasks.family import CLOSED, Family, Keyframe, shift, up

AMPLITUDE = 0.04   # m (half the peak-to-peak swing)
CYCLES = 3
TURN_BACK = 0.01   # m back from the farthest point that marks a turn
SWING, SPEED, LIFT = 0.05, 0.25, 0.12


class SwingCounter(Monitor):
    def __init__(self, ctx):
        super().__init__(ctx)
        self.anchor = self.far = None
        self.swings = 0

    @property
    def cycles(self) -> int:
        return self.swings // 2

    def update(self, world) -> None:
        label = self.ctx.target
        p = world.object_pose(label)[:3, 3]
        if not (P.in_gripper(world, label) and P.lifted(world, label, self.ctx.rest_z, 0.03)):
            self.anchor = self.far = None    # a swing counts only while held up
            return
        if self.anchor is None:
            self.anchor = self.far = p
            return
        if np.linalg.norm(p - self.anchor) > np.linalg.norm(self.far - self.anchor):
            self.far = p
        elif np.linalg.norm(p - self.far) >= TURN_BACK:
            if np.linalg.norm(self.far - self.anchor) >= 2 * AMPLITUDE:
                self.swings += 1
            self.anchor = self.far
            self.far = p


def demo(p, _secondary=None, _skill=None):
    g = p.grasp_pose
    top = up(g, LIFT)
    keys = [Keyframe(up(g, 0.10), 0.0), Keyframe(g, CLOSED, 0.03, 0.3), Keyframe(top, CLOSED, 0.05, 0.2)]
    for k in range(2 * (CYCLES + 1)):
        keys.append(Keyframe(shift(top, (0.0, SWING if k % 2 == 0 else -SWING, 0.0)), CLOSED, SPEED))
    return keys + [Keyframe(top, CLOSED, SPEED, 0.3)]


FAMILIES = (
    Family("shake", "shake", demo, monitor_reached("cycles", CYCLES),
           ("shake the {target}", "pick up the {target} and shake it", "give the {target} a good shake",
            "shake the {target} back and forth"),
           monitor=SwingCounter, targets=frozenset({"graspable"})),
)
