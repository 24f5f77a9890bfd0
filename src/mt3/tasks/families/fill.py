"""Fill the held container with water from the sink's tap (a stream of drops, `mt3.sim.stream`).

Sink frame: the spout over the origin (`particle_library.Sink`, fitted to the held container by
`common.fit_sink`). The tap runs from the episode's start (the family's monitor). The
demonstration carries the container in under the spout from beside the stream (CLEAR beyond its
reach toward +x), holds it there FILL_WAIT s and carries it back out. Success (state only): >= n (a skill param, default N) of the sink's drops lie inside the
container (centre within its inner radius, between its floor and its rim).
"""
from __future__ import annotations

from mt3.tasks.families.common import Running, carry, fit_sink, grain_positions, held_extent, under_spout
from mt3.tasks.families.pour import inside
from mt3.tasks.family import FAST, SLOW, Family, shift

N = 10
FILL_WAIT = 2.5      # s under the spout
CLEAR = 0.03         # m between the stream and the container's edge before and after


def demo(sink, held, _skill=None, wait: float = FILL_WAIT, offset=(0.0, 0.0, 0.0)):
    T = shift(under_spout(sink, held), offset)
    out = shift(T, (held_extent(held) + CLEAR, 0.0, 0.0))
    return carry([out, T, out], held.grasp_pose, [FAST, SLOW, SLOW], [0.0, wait, 0.2])


def success(world, ctx) -> bool:
    pts = grain_positions(world, ctx.target, ctx.params.drops, frame=ctx.secondary)
    return bool(inside(ctx.secondary_params, pts).sum() >= ctx.skill_params.get("n", N))


FAMILIES = (
    Family("fill", "fill", demo, success,
           ("fill the {secondary} with water", "fill the {secondary} with water from the {target}",
            "hold the {secondary} under the tap to fill it", "put some water in the {secondary}"),
           secondary_grasp=lambda held: held.grasp_pose, fit=fit_sink, monitor=Running,
           secondary_tags=frozenset({"graspable", "container"})),
)
