"""Place the held object in a container or on a surface; success = resting there, released, still.

The episode starts with the secondary (held) object in the closed gripper at its `grasp_pose`
(perturbed per episode); keyframes are where the EE must be for the NOMINAL grasp, and the
demonstrator corrects them for the grasp it actually holds (`mt3.tasks.demonstrator`).
"""
from __future__ import annotations

from mt3.tasks import predicates as P
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe, SkillContext, up

DROP = 0.012      # m between the held object's bottom and the floor/top it is released onto
ABOVE = 0.06      # m of clearance over the rim/top on the way in


def _held_z(secondary) -> float:
    """Height of the TCP above the held object's origin (its bottom) for the nominal grasp."""
    return float(secondary.grasp_pose[2, 3])


def _placement(floor: float, rim: float, secondary) -> list[Keyframe]:
    """Over the target's centre (the held object aligned with the target's frame), down until its
    bottom is DROP above `floor`, open, retreat. The held object's frame ends on the target's."""
    low = secondary.grasp_pose.copy()      # T_obj_tcp with the held object's frame on the target's
    low[2, 3] = floor + DROP + _held_z(secondary)
    above = up(low, rim - floor + ABOVE)
    return [Keyframe(above, CLOSED), Keyframe(low, OPEN, SLOW, GRIP_WAIT), Keyframe(up(low, 0.12), OPEN, FAST, 0.5)]


def demo_in(p, secondary, _skill=None) -> list[Keyframe]:
    return _placement(p.floor_height, p.height, secondary)


def demo_on(p, secondary, _skill=None) -> list[Keyframe]:
    return _placement(p.top_height, p.top_height, secondary)


def success_in(world, ctx: SkillContext) -> bool:
    """Held object's origin within the target's `inner_radius` of its axis, its bottom within 3 cm
    above the inner floor, upright, released and still."""
    p = ctx.params
    return (P.resting_in(world, ctx.secondary, ctx.target, p.inner_radius, p.floor_height - 0.005,
                         p.floor_height + 0.03)
            and P.released(world, ctx.secondary))


def success_on(world, ctx: SkillContext) -> bool:
    """Held object's origin within the target's `top_radius`, resting on its top (within 1.5 cm),
    upright, released and still."""
    p = ctx.params
    return (P.resting_in(world, ctx.secondary, ctx.target, p.top_radius, p.top_height - 0.005,
                         p.top_height + 0.015)
            and P.released(world, ctx.secondary))


def _held_grasp(secondary):
    return secondary.grasp_pose


FAMILIES = (
    Family("place_in", "place", demo_in, success_in,
           ("place the {secondary} in the {target}", "put the {secondary} into the {target}",
            "drop the {secondary} inside the {target}", "set the {secondary} down in the {target}"),
           secondary_grasp=_held_grasp, targets=frozenset({"container"}),
           secondary_tags=frozenset({"graspable"})),
    Family("place_on", "place", demo_on, success_on,
           ("place the {secondary} on the {target}", "put the {secondary} onto the {target}",
            "set the {secondary} down on top of the {target}", "rest the {secondary} on the {target}"),
           secondary_grasp=_held_grasp, targets=frozenset({"surface"}),
           secondary_tags=frozenset({"graspable"})),
)
