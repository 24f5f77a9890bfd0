"""Fold a flat cloth corner to corner, and unfold a cloth folded that way.

Cloth frame: a `cloth.Cloth` (flex), corners a (-x -y), b, c (+x +y), d counter-clockwise, at rest
flat at `corner_rest`. Fold: the demonstration pinches corner a (the fingers across the diagonal,
FLAP_INSET in from the corner, fingertips just over the table), carries it along an arc over the
b-d diagonal and lays it on corner c, then lets go. Unfold: the cloth starts folded over the
anti-diagonal one row beyond b-d toward c (`folded`: corner a lies one grid step beyond c, the
flap on top); the demonstration pinches the flap's corner and carries it back over the arc to a's
rest. Both are judged from the cloth's vertex positions (object frame), after the gripper let go:
fold: |a - c| <= TOL, b and d within TOL of their rest; unfold: every distance between two
corners within TOL of the flat cloth's and every corner below LOW (lying flat).
"""
from __future__ import annotations

import itertools

import numpy as np

from mt3.sim.objects.cloth import CORNERS
from mt3.tasks.family import CLOSED, GRIP_WAIT, OPEN, SLOW, TIP_BEYOND_TCP, Family, Keyframe, topdown

TOL = 0.03            # m
LOW = 0.02            # m above the table: a corner lying flat (a layer or two)
FLAP_INSET = 0.006   # m from the corner along the diagonal (toward the centre) to the pinch
TIP_GAP = 0.002       # m between the fingertips and the table at the pinch
ARC = 6               # keyframes on the carry arc
LIFT = 0.95           # the carry arc: a circle about the fold line, this share of the flap's radius
CARRY = 0.1           # m/s along the arc


def corners(world, ctx) -> dict[str, np.ndarray]:
    """{corner: (3,) vertex position in the cloth's frame} from the simulator."""
    p = ctx.params
    T = np.linalg.inv(world.object_pose(ctx.target))
    out = {}
    for c in CORNERS:
        x = world.body_pose(f"{ctx.target}/v{p.index(*p.corner(c))}")[:3, 3]
        out[c] = T[:3, :3] @ x + T[:3, 3]
    return out


def _released(world, ctx) -> bool:
    return not world.gripper_contacts(ctx.target)


def folded_ok(world, ctx) -> bool:
    k, p = corners(world, ctx), ctx.params
    return bool(_released(world, ctx) and np.linalg.norm(k["a"] - k["c"]) <= TOL
                and all(np.linalg.norm(k[c] - p.corner_rest(c)) <= TOL for c in "bd"))


def unfolded_ok(world, ctx) -> bool:
    k, p = corners(world, ctx), ctx.params
    flat = {c: p.corner_rest(c) for c in CORNERS}
    pairs = all(abs(np.linalg.norm(k[u] - k[v]) - np.linalg.norm(flat[u] - flat[v])) <= TOL
                for u, v in itertools.combinations(CORNERS, 2))
    return bool(_released(world, ctx) and pairs and all(k[c][2] <= LOW for c in CORNERS))


def folded(p, _skill=None) -> dict[str, float]:
    """Initial slide-joint displacements of the folded cloth: vertices (i, j) with i + j < n are
    mirrored over the anti-diagonal i + j = n onto (n - j, n - i), the flap lifted by 2 radii."""
    out: dict[str, float] = {}
    for i in range(p.n):
        for j in range(p.n):
            if i + j >= p.n:
                continue
            k = p.index(i, j)
            d = p.rest(p.n - j, p.n - i) - p.rest(i, j)
            d[2] = 2 * p.radius
            for a in range(3):
                out[f"v{k}_{'xyz'[a]}"] = float(d[a])
    return out


def _pinch(xy: np.ndarray, z: float) -> np.ndarray:
    """Top-down pinch at xy, fingers closing across the a-c diagonal."""
    return topdown((xy[0], xy[1], z), -np.pi / 4)


def carry_arc(p, start: np.ndarray, goal: np.ndarray) -> list[Keyframe]:
    """Pinch the cloth FLAP_INSET in from the corner at `start` (xy), carry that point over an arc
    to where it lies when the corner is at `goal` (the fold mirrors it: FLAP_INSET beyond the goal
    corner the other way), lay it down and let go (gripper keyframes, cloth frame)."""
    u = np.array([1.0, 1.0]) / np.sqrt(2)
    off = FLAP_INSET * u * np.sign(-(start @ u))     # toward the cloth's centre
    s, g = start + off, goal - off
    z0 = TIP_BEYOND_TCP + TIP_GAP
    keys = [Keyframe(_pinch(s, z0 + 0.06), OPEN), Keyframe(_pinch(s, z0), OPEN, SLOW),
            Keyframe(_pinch(s, z0), CLOSED, SLOW, GRIP_WAIT)]
    half = float(np.linalg.norm(g - s)) / 2       # the fold line lies half way
    for t in np.linspace(0.0, 1.0, ARC + 2)[1:-1]:
        x = half * (2 * t - 1)                      # signed distance from the fold line
        h = np.sqrt(max((LIFT * half) ** 2 - x * x, 0.0))
        keys.append(Keyframe(_pinch(s + t * (g - s), z0 + max(h, 0.01)), CLOSED, CARRY))
    low = z0 + 2 * p.radius + 0.004
    keys += [Keyframe(_pinch(g, low), CLOSED, SLOW), Keyframe(_pinch(g, low), OPEN, SLOW, GRIP_WAIT),
             Keyframe(_pinch(g + 0.02 * np.sign(g @ u) * u, low + 0.005), OPEN, SLOW),   # slide off outward
             Keyframe(_pinch(g + 0.02 * np.sign(g @ u) * u, z0 + 0.06), OPEN, SLOW)]
    return keys


def fold_demo(p, _sec=None, _skill=None):
    return carry_arc(p, p.corner_rest("a")[:2], p.corner_rest("c")[:2])


def unfold_demo(p, _sec=None, _skill=None):
    flap = p.rest(p.n, p.n)[:2]           # where corner a lies when folded
    return carry_arc(p, flap, p.corner_rest("a")[:2])


FAMILIES = (
    Family("fold", "fold", fold_demo, folded_ok,
           ("fold the {target}", "fold the {target} corner to corner", "fold the {target} in half diagonally",
            "fold the {target} into a triangle"), targets=frozenset()),
    Family("unfold", "unfold", unfold_demo, unfolded_ok,
           ("unfold the {target}", "spread the {target} out flat", "open the folded {target}",
            "lay the {target} out flat"), initial_joints=folded),
)
