"""Place the held object in a container, on a surface or next to another object; success = resting
there, released, still.

The episode starts with the secondary (held) object in the closed gripper at its `grasp_pose`
(perturbed per episode); keyframes are where the EE must be for the NOMINAL grasp, and the
demonstrator corrects them for the grasp it actually holds (`mt3.tasks.demonstrator`).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe, SkillContext, shift, up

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


# --------------------------------------------------------------------------- place next to
NEXT_GAP = 0.03    # m between the two footprints where the demonstration puts the held object
NEXT_BAND = 0.08   # m beyond touching footprints that still counts as "next to"


@dataclass(frozen=True)
class Beside:
    """A target's params (`inner`, to which every other attribute is delegated) whose footprint
    also covers the free spot beside it where the held object (footprint `held_radius`) goes, so
    that scenes keep distractors off that spot. `spot`: (x, y) of that spot, target frame, on the
    target's +y side at NEXT_GAP between the footprints."""

    inner: Any
    held_radius: float

    def __getattr__(self, name: str):
        if name in ("inner", "held_radius") or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def own_center(self) -> np.ndarray:
        return np.asarray(getattr(self.inner, "footprint_center", (0.0, 0.0)), float)

    @property
    def spot(self) -> np.ndarray:
        return self.own_center + np.array([0.0, self.inner.footprint_radius + self.held_radius + NEXT_GAP])

    @property
    def footprint_radius(self) -> float:
        return (self.inner.footprint_radius + self.held_radius + float(np.linalg.norm(self.spot - self.own_center))) / 2

    @property
    def footprint_center(self) -> tuple:
        c, s = self.own_center, self.spot
        k = (self.footprint_radius - self.inner.footprint_radius) / float(np.linalg.norm(s - c))
        return tuple(c + k * (s - c))


def fit_next_to(target, held, _skill=None) -> Beside:
    return Beside(target.inner if isinstance(target, Beside) else target, float(held.footprint_radius))


def demo_next_to(p: Beside, secondary, _skill=None) -> list[Keyframe]:
    """Carry the held object over the spot beside the target, lower it to DROP above the table, open."""
    x, y = (p if isinstance(p, Beside) else fit_next_to(p, secondary)).spot
    keys = _placement(0.0, float(secondary.height), secondary)
    return [Keyframe(shift(k.T_obj_ee, (x, y, 0.0)), k.gripper, k.speed, k.wait) for k in keys]


def success_next_to(world, ctx: SkillContext) -> bool:
    """The held object's origin (its bottom centre) between touching footprints and NEXT_BAND
    beyond them from the target's footprint centre (xy), its bottom within 1.5 cm of the table,
    upright within 30 deg, still and released (touching the target is allowed)."""
    held = ctx.secondary
    p = ctx.params if isinstance(ctx.params, Beside) else fit_next_to(ctx.params, ctx.secondary_params)
    T_t, T_h = world.object_pose(ctx.target), world.object_pose(held)
    c = (T_t @ np.array([*p.own_center, 0.0, 1.0]))[:2]
    lo = p.inner.footprint_radius + p.held_radius
    d = float(np.linalg.norm(T_h[:2, 3] - c))
    on_table = -0.005 <= float(T_h[2, 3]) - ctx.rest_z <= 0.015
    upright = float(T_h[2, 2]) > np.cos(np.deg2rad(30))
    return bool(lo <= d <= lo + NEXT_BAND and on_table and upright
                and P.object_speed(world, held) < P.LOW_SPEED and P.released(world, held))


FAMILIES = FAMILIES + (
    Family("place_next_to", "place", demo_next_to, success_next_to,
           ("place the {secondary} next to the {target}", "put the {secondary} beside the {target}",
            "set the {secondary} down next to the {target}", "place the {secondary} by the {target}"),
           secondary_grasp=_held_grasp, fit=fit_next_to, secondary_tags=frozenset({"graspable"})),
)
