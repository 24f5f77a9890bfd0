"""Pour the held source's grains into the target container, then turn the source upright again.

Target frame: the receptacle (`inner_radius`, `floor_height`, rim at `height`). The held source is
a `particle_library.Filled` plain container (a cup, a carton) of n grains, held from the side
(`side_grasp`). The demonstration holds it upright with its lip (its -x side, away from the palm)
toward LIP_TOWARD, LIP_PAST short of the receptacle's centre and its bottom CLEAR over the rim,
turns it about the lip through POUR_DEG (lowering the lip as the heel rises, so the grains fall
from just over the rim), waits, turns it back through the same angles and lifts it. Success
(state only): >= SHARE of the grains lie inside the receptacle and not inside the source
(`inside`: centre within the interior radius at its height, between the floor and the rim) and
the source is within UPRIGHT_DEG of upright.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import carry, grain_positions, upright
from mt3.tasks.family import FAST, SLOW, Family, shift, up

SHARE = 0.6
UPRIGHT_DEG = 20.0
CLEAR = 0.015                          # m of the source's lowest point over the receptacle's rim
LIP_PAST = 0.01                        # m of the lip short of the receptacle's centre
POUR_DEG = (30.0, 60.0, 90.0, 110.0, 125.0)   # keyframes close enough that the heel follows its arc
LIP_TOWARD = 0.0                       # rad: the lip's direction in the target frame (+x: away from the robot)
POUR_WAIT = 0.6                        # s held at the last angle
GRASP_Z = 0.5                          # the side grasp's height, as a fraction of the source's
SIDE_DEPTH = 0.02                      # m from a square source's near face to the TCP (knuckles clear of corners)


def side_grasp(source) -> np.ndarray:
    """T_source_tcp: the source held from its +x side at GRASP_Z of its height, the TCP on its
    axis (a square one's: SIDE_DEPTH inside its near face), the approach (EE z) along -x, the
    fingers closing along y and EE x down (of the two wrist rolls, the one that leaves the turn
    within the arm's joint range). The mouth then tips away from the palm, toward -x, by a turn of
    the wrist about the fingers' closing axis: the arm stays high and clear of the receptacle.
    (A jug held so across its handle's bar pivots out of the fingers: its weight hangs a
    handle's reach off the bar.)"""
    R = np.array([[0.0, 0.0, -1.0], [0.0, -1.0, 0.0], [-1.0, 0.0, 0.0]]).T   # columns: EE x = -z, y = -y, z = -x
    x = 0.0 if getattr(source, "round", True) else source.sx / 2 - SIDE_DEPTH
    return se3.make(R, np.array([x, 0.0, GRASP_Z * source.height]))


def lip_axis(source) -> tuple[np.ndarray, np.ndarray]:
    """(tilt axis, lip direction) in the source frame: the mouth tips toward u = -x (away from the
    palm, between the fingers), turning about a = z x u."""
    u = np.array([-1.0, 0.0, 0.0])
    return np.cross([0.0, 0.0, 1.0], u), u


def poses(p, source, degs=POUR_DEG) -> list[np.ndarray]:
    """T_target_source: upright with the lip LIP_PAST short of the receptacle's centre, then turned about the lip
    by each of `degs`, the lip lowered as it turns so the source's heel stays CLEAR over the rim
    (lip height = rim + CLEAR + source height x cos(turn), never below rim + CLEAR): the grains
    fall from just over the rim, not from a source's height above it."""
    a, u = lip_axis(source)
    yaw = LIP_TOWARD - np.arctan2(u[1], u[0])     # the lip toward LIP_TOWARD in the target's frame
    R0 = so3.exp(np.array([0.0, 0.0, yaw]))
    lip_s = u * source.inner_radius + np.array([0.0, 0.0, source.height])
    toward = np.array([np.cos(LIP_TOWARD), np.sin(LIP_TOWARD), 0.0])
    out = []
    for d in (0.0, *degs):
        lip_t = -LIP_PAST * toward + [0.0, 0.0, p.height + CLEAR + source.height * max(np.cos(np.deg2rad(d)), 0.0)]
        R = so3.exp(R0 @ a * np.deg2rad(d)) @ R0
        out.append(se3.make(R, lip_t - R @ lip_s))
    return out


def demo(p, source, _skill=None, offset=(0.0, 0.0, 0.0), turn_back: bool = True):
    """offset (target frame, m) moves the whole pour; turn_back=False leaves the source tilted
    (the near misses)."""
    T0, *turned = (shift(T, offset) for T in poses(p, source))
    lift = up(T0, 0.06)
    back = [*turned[-2::-1], T0, lift] if turn_back else []
    seq = [lift, T0, *turned, *back]
    speeds = [FAST, FAST] + [FAST] * (len(turned) - 1) + [SLOW] + [FAST] * len(back)
    waits = [0.0, 0.2] + [0.0] * (len(turned) - 1) + [POUR_WAIT] + [0.0] * len(back)
    return carry(seq, side_grasp(source), speeds, waits)


def inside(p, pts: np.ndarray) -> np.ndarray:
    """(n,) which points (container frame) lie in the container: within its interior radius at
    their height (`inner_radius` at the floor, widened by a bowl's `flare`), between its floor and
    its rim (1 cm of slack each way for a grain's size)."""
    r = np.hypot(pts[:, 0], pts[:, 1])
    rise = np.clip(pts[:, 2] - p.floor_height, 0.0, None)
    r_in = p.inner_radius + rise * np.tan(getattr(p, "flare", 0.0))
    return (r <= r_in) & (pts[:, 2] >= p.floor_height - 0.01) & (pts[:, 2] <= p.height + 0.01)


def poured(world, ctx) -> int:
    """How many of the source's grains lie in the receptacle, outside the source."""
    grains = ctx.secondary_params.grains
    in_target = inside(ctx.params, grain_positions(world, ctx.secondary, grains, frame=ctx.target))
    in_source = inside(ctx.secondary_params, grain_positions(world, ctx.secondary, grains, frame=ctx.secondary))
    return int((in_target & ~in_source).sum())


def success(world, ctx) -> bool:
    n = len(ctx.secondary_params.grains)
    return bool(poured(world, ctx) >= SHARE * n and upright(world.object_pose(ctx.secondary), UPRIGHT_DEG))


FAMILIES = (
    Family("pour", "pour", demo, success,
           ("pour from the {secondary} into the {target}", "pour the {secondary} into the {target}",
            "empty the {secondary} into the {target}", "tip the {secondary} out into the {target}"),
           secondary_grasp=side_grasp, targets=frozenset({"container"}), secondary_tags=frozenset({"graspable"})),
)
