"""Open / close a drawer: grasp the bar handle and pull along +x; push it shut with closed fingers.

Success reads the drawer's slide joint: open >= 60% of its travel, closed <= 15%.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import (APPROACH, CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe,
                              SkillContext, shift, topdown, up)

OPEN_FRACTION, CLOSED_FRACTION = 0.6, 0.15
START_OPEN = 0.8   # fraction of travel the drawer starts at for "close"


def _handle_grasp(p, q: float) -> np.ndarray:
    """Fingers close along the object x axis around the bar; pad centre just above the bar centre."""
    return topdown(p.handle_pos + np.array([q, 0.0, 0.004]), 0.0)


def demo_open(p, _secondary=None, _skill=None) -> list[Keyframe]:
    g = _handle_grasp(p, 0.0)
    pulled = _handle_grasp(p, 0.85 * p.travel)
    return [Keyframe(up(g, APPROACH), OPEN), Keyframe(g, CLOSED, SLOW, GRIP_WAIT),
            Keyframe(pulled, OPEN, 0.05, GRIP_WAIT), Keyframe(up(pulled, 0.08), OPEN, FAST, 0.3)]


def demo_close(p, _secondary=None, _skill=None) -> list[Keyframe]:
    """Closed fingers lowered in front of the handle bar push it back in along -x, then lift."""
    front = shift(_handle_grasp(p, START_OPEN * p.travel), (0.05, 0.0, 0.0))
    shut = shift(_handle_grasp(p, -0.005), (0.02, 0.0, 0.0))
    back = shift(shut, (0.01, 0.0, 0.0))
    return [Keyframe(up(front, APPROACH), CLOSED), Keyframe(front, CLOSED, FAST),
            Keyframe(shut, CLOSED, 0.05, 0.2), Keyframe(back, CLOSED, SLOW),
            Keyframe(up(back, 0.08), CLOSED, FAST, 0.3)]


def success_open(world, ctx: SkillContext) -> bool:
    return P.joint_fraction(world, f"{ctx.target}/slide") >= OPEN_FRACTION


def success_close(world, ctx: SkillContext) -> bool:
    return P.joint_fraction(world, f"{ctx.target}/slide") <= CLOSED_FRACTION


FAMILIES = (
    Family("open_drawer", "open", demo_open, success_open,
           ("open the {target}", "pull the {target} open", "slide the {target} out"),
           targets=frozenset({"articulated"})),
    Family("close_drawer", "close", demo_close, success_close,
           ("close the {target}", "push the {target} shut", "slide the {target} closed"),
           initial_joints=lambda p, q: {"slide": START_OPEN * p.travel},
           targets=frozenset({"articulated"})),
)
