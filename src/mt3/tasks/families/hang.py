"""Hang the held ring (a loop in its working y-z plane, gripped by a tab on top) on a hook rack's peg.

Rack frame: the peg runs along +x at height `peg_z` (radius `peg_r`) from the post to a knob.
The ring is carried with its plane square to the peg in front of the knob, high enough for the
loop's inner top edge to clear it, slid along -x over the peg to 55% of its length, lowered until
that edge is 4 mm above the peg, and released: it drops onto the peg and hangs from it.
Success (read after the 1 s settle): the ring touches the rack's hook geoms (peg, knob) and
nothing else (no table, post, base, gripper or other object), and is still.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3
from mt3.tasks.families.common import carry, still, touched_geoms
from mt3.tasks.family import FAST, SLOW, Family, SkillContext

CLEAR = 0.016   # m the loop's inner top edge passes above the peg's axis while threading
DROP = 0.002    # m above the peg's top where the ring is released


def _ring_at(x: float, inner_top: float, ring) -> np.ndarray:
    """T_rack_work: the ring's working frame square to the peg, the loop's inner top edge at inner_top."""
    return se3.make(np.eye(3), np.array([x, 0.0, inner_top - 2 * ring.R]))


def demo(rack, ring, _skill=None):
    front = rack.peg_len + 0.012 + 0.03 + ring.r
    on = 0.012 + 0.55 * rack.peg_len
    thread = rack.peg_z + rack.peg_r + CLEAR
    hang = rack.peg_z + rack.peg_r + DROP
    poses = [_ring_at(front, thread + 0.06, ring), _ring_at(front, thread, ring), _ring_at(on, thread, ring),
             _ring_at(on, hang, ring), _ring_at(on, hang + 0.08, ring)]
    return carry(poses, ring.work_grasp, [FAST, FAST, SLOW, SLOW, FAST], [0, 0, 0, 0.5, 1.0], release=3)


def success(world, ctx: SkillContext) -> bool:
    hooks = {f"{ctx.target}/{g}" for g in ctx.params.hook_geoms}
    touched = touched_geoms(world, ctx.secondary)
    return bool(touched and touched <= hooks and still(world, ctx.secondary))


FAMILIES = (
    Family("hang", "hang", demo, success,
           ("hang the {secondary} on the {target}", "put the {secondary} on the {target}'s peg",
            "hook the {secondary} onto the {target}", "hang the {secondary} up on the {target}"),
           secondary_grasp=lambda ring: ring.hold_pose),
)
