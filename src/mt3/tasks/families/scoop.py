"""Scoop grains out of the target container with the held scoop.

Container frame (a `particle_library.Filled` container: grains heaped on its floor, rim at
`height`). Scoop frame (`particle_library.Scoop`): its back wall's foot at the origin, the open
front toward -x. The sugar bowl is wide with its heap toward +x (`particle_library.wide_bowl`),
so the demonstration can turn the scoop's front toward +x, set its floor on the container's
floor beside the heap (NECK_CLEAR inside the -x wall), push it through the heap to the far wall
and lift it straight up.
Success (state only): the scoop's floor (its origin) >= ABOVE over the container's rim and >= 1
grain in the scoop's bowl (over its floor, between its walls).
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import carry, grain_positions, rel
from mt3.tasks.family import FAST, SLOW, Family

ABOVE = 0.05          # m of the scoop's floor over the rim
LIFT = 0.08           # m the demonstration lifts it over the rim
MIN_GRAINS = 1
NECK_CLEAR = 0.026    # m from the scoop's back wall to the container's wall: its rising neck clears the rim
FRONT_CLEAR = 0.012   # m from the scoop's front to the far wall at the end of the push
TILT = np.deg2rad(15.0)   # rad the scoop's front is raised (about its back wall's foot) before the lift


def demo(c, scoop, _skill=None, lift: float = LIFT):
    """Lower the scoop (front toward +x) onto the floor NECK_CLEAR inside the -x wall, push it
    across to FRONT_CLEAR short of the +x wall (through the heap), raise its front by TILT (the
    grains roll back against its back wall) and lift it so, its floor `lift` over the rim."""
    R = so3.exp(np.array([0.0, 0.0, np.pi]))
    z = c.floor_height + 0.001
    x0 = -(c.inner_radius - NECK_CLEAR)
    x1 = c.inner_radius - scoop.bl - FRONT_CLEAR

    def at(x: float, h: float, tilt: float = 0.0) -> np.ndarray:
        return se3.make(so3.exp(np.array([0.0, -tilt, 0.0])) @ R, np.array([x, 0.0, h]))

    seq = [at(x0, c.height + 0.04), at(x0, z), at(x1, z), at(x1, z, TILT), at(x1, c.height + lift, TILT)]
    return carry(seq, scoop.work_grasp, [FAST, SLOW, SLOW, SLOW, 0.04], [0.0, 0.2, 0.2, 0.2, 0.3])


def scooped(world, ctx) -> int:
    """How many of the container's grains lie in the scoop's bowl."""
    pts = grain_positions(world, ctx.target, ctx.params.grains, frame=ctx.secondary)
    s = ctx.secondary_params
    return sum(s.inside(p, ctx.params.grain_r) for p in pts)


def success(world, ctx) -> bool:
    floor_z = rel(world, ctx.target, world.object_pose(ctx.secondary))[2, 3]
    return bool(floor_z >= ctx.params.height + ABOVE and scooped(world, ctx) >= MIN_GRAINS)


FAMILIES = (
    Family("scoop", "scoop", demo, success,
           ("scoop {grain} from the {target}", "scoop some {grain} out of the {target} with the {secondary}",
            "use the {secondary} to scoop {grain} from the {target}", "take a scoop of {grain} from the {target}"),
           secondary_grasp=lambda scoop: scoop.hold_pose, targets=frozenset({"container"})),
)
