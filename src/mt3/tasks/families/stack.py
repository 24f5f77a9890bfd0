"""Stack the held block/box on another of a stackable kind (both carry the "surface" tag).

The demonstration is a placement on the lower object's `top_height` (`place._placement`). Success:
the held object's origin (its bottom face centre) within the lower one's `top_radius` of its axis,
its bottom within 1.5 cm above the lower one's top (5 mm below allows for contact penetration),
upright within 30 deg, still, and released; the episode holds 1 s before the check.
"""
from __future__ import annotations

from mt3.tasks import predicates as P
from mt3.tasks.families.place import _placement
from mt3.tasks.family import Family, SkillContext

ON_TOP = 0.015   # m above the lower object's top the upper one's bottom may rest


def demo(p, secondary, _skill=None):
    return _placement(p.top_height, p.top_height, secondary)


def success(world, ctx: SkillContext) -> bool:
    p = ctx.params
    return (P.resting_in(world, ctx.secondary, ctx.target, p.top_radius, p.top_height - 0.005,
                         p.top_height + ON_TOP)
            and P.released(world, ctx.secondary))


_STACKABLE = frozenset({"surface"})
FAMILIES = (
    Family("stack", "stack", demo, success,
           ("stack the {secondary} on the {target}", "put the {secondary} on top of the {target}",
            "place the {secondary} onto the {target} to make a stack", "stack the {secondary} onto the {target}"),
           secondary_grasp=lambda s: s.grasp_pose, targets=_STACKABLE,
           secondary_tags=_STACKABLE | {"graspable"}),
)
