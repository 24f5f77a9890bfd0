"""Push an item across its goal mat into the marked zone / pull an item toward the robot by its handle.

Target: a `special_library.Rider` on a mat (welded, front +x toward the robot); its item (body
f"{label}/item", frame at its bottom centre) starts on the mat's origin, so the item's pose in
the mat frame is its displacement. Push: closed fingers lowered behind the item (+x side, 8 mm
above the table) move it along -x by |path|; the zone, drawn on the mat, spans 10-15 cm along -x
and +-3 cm across. Pull: the handle bar on the item's +x side is pinched and drawn along +x by
`path`; success needs >= `distance` (skill param, default 10 cm) along +x. Both: upright <= 15 deg.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks.families.common import item, rel, upright
from mt3.tasks.family import (CLOSED, FAST, GRIP_WAIT, OPEN, TIP_BEYOND_TCP, Family, Keyframe,
                              SkillContext, shift, topdown, up)

ZONE = (0.10, 0.15)   # m along -x of the mat's origin
ZONE_HALF_WIDTH = 0.03
PUSH_SPEED = 0.05
FINGER_HALF = 0.01    # m: half the closed fingers' depth along the push


def displacement(world, ctx: SkillContext) -> np.ndarray:
    """T_mat_item: the item's pose in the mat frame (its start is the identity)."""
    return rel(world, ctx.target, world.body_pose(item(ctx.target)))


def demo_push(p, _secondary=None, _skill=None):
    z = TIP_BEYOND_TCP + 0.008
    behind = topdown((p.ix / 2 + FINGER_HALF + 0.012, 0.0, z), np.pi / 2)
    end = shift(behind, (p.path - 0.012, 0.0, 0.0))
    back = shift(end, (0.03, 0.0, 0.0))
    return [Keyframe(up(behind, 0.10), CLOSED), Keyframe(behind, CLOSED, FAST),
            Keyframe(end, CLOSED, PUSH_SPEED, 0.2), Keyframe(back, CLOSED, FAST),
            Keyframe(up(back, 0.08), CLOSED, FAST)]


def success_push(world, ctx: SkillContext) -> bool:
    T = displacement(world, ctx)
    along, across = -float(T[0, 3]), float(T[1, 3])
    return bool(ZONE[0] <= along <= ZONE[1] and abs(across) <= ZONE_HALF_WIDTH
                and upright(world.body_pose(item(ctx.target))))


def demo_pull(p, _secondary=None, _skill=None):
    g = p.grasp_pose
    pulled = shift(g, (p.path, 0.0, 0.0))
    return [Keyframe(up(g, 0.10), OPEN), Keyframe(g, CLOSED, 0.03, GRIP_WAIT),
            Keyframe(pulled, CLOSED, PUSH_SPEED, 0.2), Keyframe(pulled, OPEN, FAST, GRIP_WAIT),
            Keyframe(up(pulled, 0.08), OPEN, FAST)]


def success_pull(world, ctx: SkillContext) -> bool:
    T = displacement(world, ctx)
    return bool(float(T[0, 3]) >= float(ctx.skill_params.get("distance", 0.10))
                and upright(world.body_pose(item(ctx.target))))


FAMILIES = (
    Family("push", "push", demo_push, success_push,
           ("push the {target} forward", "push the {target} into the marked zone",
            "slide the {target} forward into the zone", "shove the {target} away onto the marked area")),
    Family("pull", "pull", demo_pull, success_pull,
           ("pull the {target} toward you", "pull the {target} closer by its handle",
            "drag the {target} toward the robot", "pull the {target} in")),
)
