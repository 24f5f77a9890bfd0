"""Reorient: stand a bottle/can that lies on its side upright (`special_library.Lying`).

Object frame: the cylinder lies along x with its top toward -x and its bottom face (centre
(length/2, 0, radius)) toward +x, which faces the robot. The demonstration pinches the body near
the top, lifts it, turns it by +90 deg about the object y axis around the grasp point (the top
end up, the gripper ending level, pointing away from the robot), lowers it until its bottom is
6 mm above the table, releases and backs off. Success: its axis (object -x, bottom to top)
within 15 deg of vertical, the bottom face centre within 1 cm of the table, still and released.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks import predicates as P
from mt3.tasks.families.common import point, still, upright
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe, SkillContext, shift, up

TILT = 15.0   # deg


def demo(p, _secondary=None, _skill=None):
    g = p.grasp_pose
    arm = p.length / 2 - p.grasp_x        # grasp point -> bottom face, along the axis
    turn = se3.make(so3.exp(np.array([0.0, np.pi / 2, 0.0])), np.zeros(3))
    pivot = se3.make(np.eye(3), g[:3, 3])
    lift = up(g, arm + 0.03 - p.radius)

    def turned(z: float) -> np.ndarray:          # EE after the turn, grasp point at height z
        T = pivot @ turn @ np.linalg.inv(pivot) @ g
        T[2, 3] = z
        return T

    low = turned(arm + 0.006)
    back = shift(low, (0.06, 0.0, 0.0))          # out along the (now level) approach axis
    return [Keyframe(up(g, 0.10), OPEN), Keyframe(g, CLOSED, SLOW, GRIP_WAIT), Keyframe(lift, CLOSED, FAST),
            Keyframe(turned(lift[2, 3]), CLOSED, FAST), Keyframe(low, OPEN, SLOW, GRIP_WAIT),
            Keyframe(back, OPEN, FAST), Keyframe(up(back, 0.08), OPEN, FAST, 0.3)]


def success(world, ctx: SkillContext) -> bool:
    p, T = ctx.params, world.object_pose(ctx.target)
    bottom = point(T, (p.length / 2, 0.0, p.radius))
    return bool(upright(T, TILT, axis=(-1.0, 0.0, 0.0)) and abs(float(bottom[2]) - ctx.rest_z) <= 0.01
                and still(world, ctx.target) and P.released(world, ctx.target))


FAMILIES = (
    Family("reorient_upright", "reorient", demo, success,
           ("reorient the {target}", "reorient the {target} to stand upright", "stand the {target} up",
            "turn the {target} so it stands on its base"),
           targets=frozenset({"graspable"})),
)
