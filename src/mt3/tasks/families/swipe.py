"""Swipe the held card through a card reader's slot from one end to the other.

Reader frame: a slot of half width `slot_half` along y, `ly` long, open at both ends, from the
top (`height`) down to `slot_floor`. Card working frame (`work`): bottom edge centre at the origin,
its long side (`lx`) along x, thickness along y, standing. The demonstration turns the card's long side along the slot,
lowers its bottom edge 9 mm into the slot line beyond the -y end, slides it along +y until it is
clear of the +y end and lifts it. A monitor follows the card in the reader frame: while its bottom
edge is below the top over the reader's footprint it is "in the slot"; a pass counts if, within
one such stay, the card's centre went from beyond one end (|y| >= ly/2) to beyond the other and
its centre stayed within the slot's width (|x| <= slot_half) throughout.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import Monitor, carry, monitor_reached, rel
from mt3.tasks.family import FAST, SLOW, Family

DEPTH = 0.009   # m of card below the reader's top during the demonstration


class SlotPass(Monitor):
    def __init__(self, ctx):
        super().__init__(ctx)
        self.passes, self.span, self.ok = 0, None, True

    def update(self, world) -> None:
        r, c = self.ctx.params, self.ctx.secondary_params
        T = rel(world, self.ctx.target, world.object_pose(self.ctx.secondary)) @ c.work
        x, y, z = T[:3, 3]
        bottom = z - abs(T[2, 0]) * c.lx / 2          # lowest point of a tilted bottom edge
        inside = bottom < r.height - 0.002 and abs(y) < (r.ly + c.lx) / 2 and abs(x) < r.hx
        if inside:
            lo, hi = self.span or (y, y)
            self.span = (min(lo, y), max(hi, y))
            self.ok &= bool(abs(x) <= r.slot_half)
        elif self.span is not None:
            lo, hi = self.span
            self.passes += int(self.ok and lo <= -r.ly / 2 and hi >= r.ly / 2)
            self.span, self.ok = None, True


def demo(r, card, _skill=None):
    along = so3.exp(np.array([0.0, 0.0, np.pi / 2]))      # card x along the slot (reader y)
    end = (r.ly + card.lx) / 2 + 0.015

    def at(y: float, z: float) -> np.ndarray:
        return se3.make(along, np.array([0.0, y, z]))

    low = r.height - DEPTH
    poses = [at(-end, low + 0.06), at(-end, low), at(end, low), at(end, low + 0.08)]
    return carry(poses, card.work_grasp, [FAST, SLOW, 0.05, FAST], [0.0, 0.0, 0.1, 0.2])


FAMILIES = (
    Family("swipe", "swipe", demo, monitor_reached("passes", 1),
           ("swipe the {secondary} through the {target}", "swipe the {secondary} on the {target}",
            "run the {secondary} through the {target}'s slot", "slide the {secondary} through the {target}"),
           secondary_grasp=lambda card: card.hold_pose, monitor=SlotPass),
)
