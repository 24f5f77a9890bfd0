"""Insert the held object (a peg, a shape block) into a receptacle made to fit it with `clearance`
per side (<= 2 mm; `fitted_to`).

A block fits only yaw-aligned (modulo its symmetry): at 1.5 mm clearance a 12 mm square peg jams
beyond about 7 deg. Success: every corner of the held object's bottom face inside the hole's
outline (0.5 mm of numerical slack, so a block 1 mm off the centre or turned a few degrees,
which no real hole would admit, fails), the bottom past 60% of the hole's depth, the object
upright within 10 deg, and released.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, Family, Keyframe, SkillContext

DEFAULT_CLEARANCE = 0.0015  # m per side
DEPTH_FRACTION = 0.6
SLACK = 0.0005


def fit(hole, held, skill) -> object:
    """The receptacle with its hole sized to the held object."""
    clearance = float(skill.get("clearance", DEFAULT_CLEARANCE))
    if not 0.0 < clearance <= 0.002:
        raise ValueError(f"insert clearance must be in (0, 2 mm], got {clearance * 1000:.1f} mm")
    return hole.fitted_to(held, clearance)


def demo(p, held, _skill=None) -> list[Keyframe]:
    """Over the hole, lower to the rim, insert slowly, release, retreat (nominal grasp)."""
    def tcp(bottom_z: float) -> np.ndarray:
        T = held.grasp_pose.copy()
        T[:2, 3] = 0.0
        T[2, 3] = bottom_z + held.grasp_pose[2, 3]
        return T

    return [Keyframe(tcp(p.height + 0.06), CLOSED), Keyframe(tcp(p.height + 0.01), CLOSED, FAST),
            Keyframe(tcp(p.floor + 0.004), OPEN, 0.02, GRIP_WAIT), Keyframe(tcp(p.height + 0.12), OPEN, FAST, 0.3)]


def success(world, ctx: SkillContext) -> bool:
    hole, held = ctx.params, ctx.secondary_params
    T = np.linalg.inv(world.object_pose(ctx.target)) @ world.object_pose(ctx.secondary)
    bottom = np.c_[held.outline, np.zeros(len(held.outline)), np.ones(len(held.outline))] @ T.T
    inside = hole.contains(bottom[:, :2], SLACK)
    deep = bottom[:, 2].max() <= hole.height - DEPTH_FRACTION * hole.depth
    upright = float(T[2, 2]) >= np.cos(np.deg2rad(10.0))
    return bool(inside and deep and upright and P.released(world, ctx.secondary))


FAMILIES = (
    Family("insert_peg", "insert", demo, success,
           ("insert the {secondary} into the {target}", "put the {secondary} in the {target}",
            "push the {secondary} down into the {target}", "fit the {secondary} into the {target}"),
           secondary_grasp=lambda held: held.grasp_pose, fit=fit,
           targets=frozenset(), secondary_tags=frozenset({"graspable"})),
)
