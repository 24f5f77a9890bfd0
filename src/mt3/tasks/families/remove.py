"""Remove an item (toast, pen, knife, block, ...) from its holder and lift it clear.

Target: a `special_library.Rider` holder (welded; a slot, a round hole or a bin) whose item
(body f"{label}/item", frame at its bottom centre) stands in it; the micro skill's `item` param
names it in the command ("remove the toast from the toaster"). The motion: pinch the item
at its `grasp_pose` (above the rim where it sticks out, inside a bin otherwise), lift it straight
up until its bottom is 5 cm above the rim, hold. Success: the item held by both fingers and its
bottom (item origin, holder frame) at least 2 cm above the rim -- so out of the holder.
"""
from __future__ import annotations

from mt3.tasks.families.common import held, item, pick_and_lift, rel
from mt3.tasks.family import Family, SkillContext

CLEAR = 0.02   # m above the rim the item's bottom must be
LIFT = 0.05    # m above the rim the demonstration lifts it to


def demo(p, _secondary=None, _skill=None):
    return pick_and_lift(p.grasp_pose, p.rim - p.item_z + LIFT, speed=0.05)


def success(world, ctx: SkillContext) -> bool:
    body = item(ctx.target)
    bottom = float(rel(world, ctx.target, world.body_pose(body))[2, 3])
    return bool(held(world, body) and bottom >= ctx.params.rim + CLEAR)


FAMILIES = (
    Family("remove", "remove", demo, success,
           ("remove the {item} from the {target}", "take the {item} out of the {target}",
            "pull the {item} out of the {target}", "lift the {item} out of the {target}")),
)
