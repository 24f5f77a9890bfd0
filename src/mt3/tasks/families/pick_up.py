"""Pick up: a top-down pinch at the target's `grasp_pose`, then lift; success = lifted and held."""
from __future__ import annotations

from mt3.tasks import predicates as P
from mt3.tasks.family import APPROACH, CLOSED, GRIP_WAIT, OPEN, SLOW, Family, Keyframe, SkillContext, up

LIFT = 0.15  # m the demonstration lifts the object by


def demo(p, _secondary=None, _skill=None) -> list[Keyframe]:
    g = p.grasp_pose
    return [Keyframe(up(g, APPROACH), OPEN), Keyframe(g, CLOSED, SLOW, GRIP_WAIT),
            Keyframe(up(g, LIFT), CLOSED, SLOW, 0.3)]


def success(world, ctx: SkillContext) -> bool:
    """The object's origin >= 5 cm above the table and both fingers on it."""
    return P.lifted(world, ctx.target, ctx.rest_z) and P.in_gripper(world, ctx.target)


FAMILIES = (
    Family("pick_up", "pick up", demo, success,
           ("pick up the {target}", "lift the {target}", "grab the {target} and raise it",
            "pick the {target} up"),
           targets=frozenset({"graspable"})),
)
