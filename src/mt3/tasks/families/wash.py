"""Wash the held object under the sink's running tap (`mt3.sim.stream`): >= 1 s in the stream.

Sink frame: the spout over the origin (`particle_library.Sink`, fitted to the held object). The
tap runs from the episode's start. The stream's volume is the vertical cylinder of the drops'
radius from the spout down to the basin. A monitor casts RAYS rays down that cylinder every control
period and adds the period to `time_in` when one of them passes through a geom of the held
object while it is in the gripper. Success: time_in >= WASH_S. The demonstration holds the
object's wash point (a vessel's centre, a tool's head) under the spout and scrubs it +-SCRUB
across the stream, then carries it out.
"""
from __future__ import annotations

import mujoco
import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.families.common import Running, carry, fit_sink, held_extent, monitor_reached, under_spout
from mt3.tasks.family import FAST, SLOW, Family, shift

WASH_S = 1.0
SCRUB = 0.02
RAYS = 5


def wash_point(held) -> tuple[float, float]:
    """(x, y) of the part washed, object frame: a tool's head centre, else the origin (a vessel's axis)."""
    if hasattr(held, "head_length"):
        return (held._x0 + held.handle_length + held.head_length / 2, 0.0)
    return (0.0, 0.0)


class InStream(Running):
    def __init__(self, ctx):
        super().__init__(ctx)
        self.time_in = 0.0
        self.geoms = None

    def watch(self, world) -> None:
        m, d, label = world.model, world.data, self.ctx.secondary
        if self.geoms is None:
            mask = world.subtree_bodies(label)
            self.geoms = [g for g in range(m.ngeom) if mask[m.geom_bodyid[g]] and m.geom_contype[g]]
        if not P.in_gripper(world, label):
            return
        p = self.ctx.params
        T = world.object_pose(self.ctx.target)
        r = 0.7 * p.drop_r
        offsets = [(0.0, 0.0)] + [(r * np.cos(a), r * np.sin(a)) for a in np.arange(RAYS - 1) * 2 * np.pi / (RAYS - 1)]
        down = -T[:3, 2]
        length = p.spout[2] - p.floor
        for dx, dy in offsets:
            start = T[:3, :3] @ (p.spout + np.array([dx, dy, 0.0])) + T[:3, 3]
            for g in self.geoms:
                dist = mujoco.mju_rayGeom(d.geom_xpos[g], d.geom_xmat[g], m.geom_size[g], start, down, m.geom_type[g])
                if 0.0 <= dist <= length:
                    self.time_in += self.dt
                    return


def demo(sink, held, _skill=None, offset=(0.0, 0.0, 0.0), scrubs: int = 2):
    T = shift(under_spout(sink, held, wash_point(held)), offset)
    out = shift(T, (held_extent(held) + 0.03, 0.0, 0.0))   # clear of the stream
    path = [shift(T, (0.0, s * SCRUB, 0.0)) for _ in range(scrubs) for s in (1, -1)]
    return carry([out, T, *path, T, out], held.grasp_pose, [FAST, FAST] + [SLOW] * len(path) + [SLOW, FAST],
                 [0.0, 0.2] + [0.0] * len(path) + [0.0, 0.2])


FAMILIES = (
    Family("wash", "wash", demo, monitor_reached("time_in", WASH_S),
           ("wash the {secondary} with water", "rinse the {secondary} under the tap",
            "hold the {secondary} under the running water", "wash the {secondary} in the {target}"),
           secondary_grasp=lambda held: held.grasp_pose, fit=fit_sink, monitor=InStream,
           secondary_tags=frozenset({"graspable"})),
)
