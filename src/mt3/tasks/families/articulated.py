"""Helpers shared by the articulated families (hinged panels, rotary parts, zippers); not a family itself.

Every articulated params class (`mt3.sim.objects.articulated_library`) offers `grasp_pose_at(q)`:
the (4, 4) T_obj_tcp pinching its grasp feature (a handle, cap, lever tip, tab) with its joint at q
(object frame, metres; EE z = approach, fingers closing along EE y). `drive` turns that into one
generic demonstration: pinch the part, carry the pinch along the part's own path from q0 to q1
(an arc about a hinge, a twist about a cap axis, a straight slide), let go, back off.

Joint levels in a micro skill's params are fractions of the joint range (`key`, 0 = range[0],
1 = range[1]) or, for hinges, degrees (`key_deg`); `level` reads either.
"""
from __future__ import annotations

from typing import Callable, Mapping

import numpy as np

from mt3.sim.objects.base import HINGE
from mt3.tasks import predicates as P
from mt3.tasks.family import APPROACH, CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe

#: Largest joint change between two keyframes of a carried hinge arc (rad): the chord between them
#: strays < 1 mm from a 30 cm arc.
ARC_STEP = 0.1


def back_off(T: np.ndarray, d: float, upward: bool = False) -> np.ndarray:
    """T moved d (m) back along its approach axis (-EE z), or straight up object z with `upward`."""
    out = T.copy()
    out[:3, 3] += np.array([0.0, 0.0, d]) if upward else -d * T[:3, 2]
    return out


def drive(pose: Callable[[float], np.ndarray], q0: float, q1: float, hinge: bool = True, speed: float = SLOW,
          upward: bool = False) -> list[Keyframe]:
    """Object-frame keyframes: above pose(q0) (APPROACH back along its approach axis), down, close,
    carry the pinch through pose(q) for q from q0 to q1 (in ARC_STEP steps on a hinge, one straight
    move on a slide) at `speed` m/s, open, back off (`upward`: straight up)."""
    n = max(1, int(np.ceil(abs(q1 - q0) / ARC_STEP))) if hinge else 1
    path = [Keyframe(pose(q), CLOSED, speed) for q in np.linspace(q0, q1, n + 1)[1:]]
    end = pose(q1)
    return [Keyframe(back_off(pose(q0), APPROACH), OPEN), Keyframe(pose(q0), CLOSED, SLOW, GRIP_WAIT), *path,
            Keyframe(end, OPEN, SLOW, GRIP_WAIT), Keyframe(back_off(end, APPROACH, upward), OPEN, FAST, 0.3)]


def drive_joint(p, q0: float, q1: float, **kw) -> list[Keyframe]:
    """`drive` along the part's own `grasp_pose_at` (any params class of the library)."""
    return drive(p.grasp_pose_at, q0, q1, hinge=p.joint.jtype == HINGE, **kw)


def at(p, fraction: float) -> float:
    """Joint value (rad or m) at `fraction` of the part's joint range."""
    lo, hi = p.joint.range
    return float(lo + fraction * (hi - lo))


def level(p, skill: Mapping, key: str, default: float) -> float:
    """Joint value (rad or m) named by skill params: `key_deg` in degrees, else `key` (or `default`)
    as a fraction of the joint range."""
    if f"{key}_deg" in skill:
        return float(np.deg2rad(skill[f"{key}_deg"]))
    return at(p, float(skill.get(key, default)))


def joint_of(ctx) -> str:
    """Full name of the target's joint ("cabinet_door/hinge")."""
    return f"{ctx.target}/{ctx.params.joint.suffix}"


def q_now(world, ctx) -> float:
    return P.joint_value(world, joint_of(ctx))


def drive_family(name: str, macro: str, phrasings: tuple[str, ...], per_grasp_deg: float | None = None,
                 upward: bool = False, **defaults: float) -> Family:
    """A family that drives the target's joint from level `start` to `goal` by one pinch
    (`drive_joint`); success: the joint at or past level `done` in the sense of travel. `defaults`
    give the three levels (`start=0.8`, `done_deg=70`, see `level`); a micro skill's params
    override them key by key. The part is set to `start` before the episode. `per_grasp_deg`: for a
    rotationally symmetric part (a jar cap) turn at most this much per pinch and re-grasp at the
    same wrist angle (the wrist's range is limited). `upward`: back off straight up after letting go."""

    def levels(p, skill) -> tuple[float, ...]:
        merged = dict(defaults)
        for key, value in (skill or {}).items():
            merged.pop(key.removesuffix("_deg"), None)
            merged.pop(key.removesuffix("_deg") + "_deg", None)
            merged[key] = value
        return tuple(level(p, merged, k, 0.0) for k in ("start", "goal", "done"))

    def demo(p, _secondary=None, skill=None) -> list[Keyframe]:
        q0, q1, _ = levels(p, skill)
        if per_grasp_deg is None:
            return drive_joint(p, q0, q1, upward=upward)
        n = int(np.ceil(abs(q1 - q0) / np.deg2rad(per_grasp_deg)))
        return [k for _ in range(n) for k in drive(p.grasp_pose_at, 0.0, (q1 - q0) / n)]

    def success(world, ctx) -> bool:
        q0, q1, qd = levels(ctx.params, ctx.skill_params)
        return bool((q_now(world, ctx) - qd) * np.sign(q1 - q0) >= 0.0)

    return Family(name, macro, demo, success, phrasings, targets=frozenset({"articulated"}),
                  initial_joints=lambda p, skill: {p.joint.suffix: levels(p, skill)[0]})


__all__ = ["ARC_STEP", "at", "back_off", "drive", "drive_joint", "level", "joint_of", "q_now", "drive_family",
           "FAST", "SLOW"]
