"""Insert the held peg into a hole made to fit it with `clearance` per side (<= 2 mm).

The square peg fits only yaw-aligned (modulo its 90 deg symmetry): at 1.5 mm clearance a 12 mm
peg jams beyond about 7 deg. Success: the peg's bottom face inside the hole's square, past 60% of
its depth, upright and released.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, Family, Keyframe, SkillContext, topdown

DEFAULT_CLEARANCE = 0.0015  # m per side
DEPTH_FRACTION = 0.6


def fit(hole, peg, skill) -> object:
    """The hole sized to the peg: half side = peg half side + clearance."""
    clearance = float(skill.get("clearance", DEFAULT_CLEARANCE))
    if not 0.0 < clearance <= 0.002:
        raise ValueError(f"insert clearance must be in (0, 2 mm], got {clearance * 1000:.1f} mm")
    return dataclasses.replace(hole, hole_half=peg.half_side + clearance)


def demo(p, peg, _skill=None) -> list[Keyframe]:
    """Over the hole, lower to the rim, insert slowly, release, retreat (nominal grasp)."""
    def tcp(bottom_z: float) -> np.ndarray:
        return topdown((0.0, 0.0, bottom_z + peg.grasp_height), 0.0)

    return [Keyframe(tcp(p.height + 0.06), CLOSED), Keyframe(tcp(p.height + 0.01), CLOSED, FAST),
            Keyframe(tcp(p.floor + 0.004), OPEN, 0.02, GRIP_WAIT), Keyframe(tcp(p.height + 0.12), OPEN, FAST, 0.3)]


def success(world, ctx: SkillContext) -> bool:
    """Every corner of the peg's bottom face inside the hole's square (0.5 mm of numerical slack,
    so a peg 1 mm off the centre or turned a few degrees, which no real hole would admit, fails),
    the bottom past 60% of the depth, the peg upright within 10 deg, and released."""
    hole, peg = ctx.params, ctx.secondary_params
    T_hole_peg = np.linalg.inv(world.object_pose(ctx.target)) @ world.object_pose(ctx.secondary)
    a = peg.half_side
    corners = np.array([[a, a, 0, 1], [a, -a, 0, 1], [-a, a, 0, 1], [-a, -a, 0, 1]]) @ T_hole_peg.T
    inside = np.abs(corners[:, :2]).max() <= hole.hole_half + 0.0005
    deep = corners[:, 2].max() <= hole.height - DEPTH_FRACTION * hole.depth
    upright = float(T_hole_peg[2, 2]) >= np.cos(np.deg2rad(10.0))
    return bool(inside and deep and upright and P.released(world, ctx.secondary))


FAMILIES = (
    Family("insert_peg", "insert", demo, success,
           ("insert the {secondary} into the {target}", "put the {secondary} in the {target}",
            "push the {secondary} down into the {target}", "fit the {secondary} into the {target}"),
           secondary_grasp=lambda peg: topdown((0.0, 0.0, peg.grasp_height), 0.0), fit=fit,
           targets=frozenset(), secondary_tags=frozenset({"graspable"})),
)
