"""Press a button: closed fingertips pushed onto the cap past its travel; success = latched."""
from __future__ import annotations

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import (APPROACH, CLOSED, FAST, GRIP_WAIT, TIP_BEYOND_TCP, Family, Keyframe,
                              SkillContext, topdown, up)


def demo(p, _secondary=None, _skill=None) -> list[Keyframe]:
    top = topdown((0.0, 0.0, p.cap_top + TIP_BEYOND_TCP), np.pi / 2)   # fingertips touching the cap
    return [Keyframe(up(top, APPROACH), CLOSED, wait=GRIP_WAIT), Keyframe(up(top, 0.015), CLOSED, FAST),
            Keyframe(up(top, -p.travel - 0.004), CLOSED, 0.02, 0.3), Keyframe(up(top, APPROACH), CLOSED, FAST, 0.3)]


def success(world, ctx: SkillContext) -> bool:
    """The latch joint is down past half of its travel (it stays down once pushed)."""
    lo, _ = world.model.joint(f"{ctx.target}/latch").range
    return P.joint_value(world, f"{ctx.target}/latch") <= 0.5 * (lo + 0.003)


FAMILIES = (
    Family("press_button", "press", demo, success,
           ("press the {target}", "push the {target}", "push down on the {target}"),
           targets=frozenset({"articulated"})),
)
