"""Pour the held source's grains into the target container, then turn the source upright again.

Target frame: the receptacle (`inner_radius`, `floor_height`, rim at `height`). The held source is
a `particle_library.Filled` container of n grains. The demonstration holds the source upright with
its bottom CLEAR over the rim and its lip (on the side its mouth tips to when turned about the
fingers' closing axis, away from the grasp) toward LIP_TOWARD, LIP_PAST short of the receptacle's
centre (its mouth then tips over the centre), turns it about that lip through POUR_DEG, waits,
turns it back and lifts it. Success (state only): >= SHARE of
the grains lie inside the receptacle and not inside the source (`inside`: centre within the
interior radius at its height, between the floor and the rim) and the source is within UPRIGHT_DEG of upright.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import carry, grain_positions, upright
from mt3.tasks.family import FAST, SLOW, Family, shift, up

SHARE = 0.6
UPRIGHT_DEG = 20.0
CLEAR, LIP_PAST = 0.015, 0.01         # m of the source's bottom over the rim / of its lip short of the centre
POUR_DEG = (60.0, 100.0, 135.0)
LIP_TOWARD = 0.0                       # rad: the lip's direction in the target frame (+x: away from the robot)
POUR_WAIT = 1.2                        # s held at the last angle


def lip_axis(source) -> tuple[np.ndarray, np.ndarray]:
    """(tilt axis, lip direction) in the source frame: the turn is about the fingers' closing axis
    (the grasp's EE y, levelled), so the mouth tips toward u = axis x z, between the fingers and
    clear of the palm; u is signed away from the grasp point (a handle's mouth tips to its spout)."""
    a = np.asarray(source.grasp_pose[:3, 1], float)
    a = a - a[2] * np.array([0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    u = np.cross(a, [0.0, 0.0, 1.0])
    if u[:2] @ source.grasp_pose[:2, 3] > 0:
        a, u = -a, -u
    return a, u


def poses(p, source, degs=POUR_DEG) -> list[np.ndarray]:
    """T_target_source: upright with the lip over the receptacle, then turned by each of `degs`."""
    a, u = lip_axis(source)
    yaw = LIP_TOWARD - np.arctan2(u[1], u[0])     # the lip toward LIP_TOWARD in the target's frame
    R0 = so3.exp(np.array([0.0, 0.0, yaw]))
    lip_s = u * source.inner_radius + np.array([0.0, 0.0, source.height])
    lip_t = np.array([-LIP_PAST * np.cos(LIP_TOWARD), -LIP_PAST * np.sin(LIP_TOWARD), p.height + CLEAR + source.height])
    T0 = se3.make(R0, lip_t - R0 @ lip_s)
    axis = R0 @ a
    turn = [se3.make(np.eye(3), lip_t) @ se3.make(so3.exp(axis * np.deg2rad(d)), np.zeros(3))
            @ se3.make(np.eye(3), -lip_t) @ T0 for d in degs]
    return [T0, *turn]


def demo(p, source, _skill=None, offset=(0.0, 0.0, 0.0), turn_back: bool = True):
    """offset (target frame, m) moves the whole pour; turn_back=False leaves the source tilted
    (the near misses)."""
    T0, *turned = (shift(T, offset) for T in poses(p, source))
    lift = up(T0, 0.06)
    seq = [lift, T0, *turned] + ([T0, lift] if turn_back else [])
    speeds = [FAST, FAST] + [FAST] * (len(turned) - 1) + [SLOW, FAST, FAST]
    waits = [0.0, 0.2] + [0.0] * (len(turned) - 1) + [POUR_WAIT, 0.2, 0.0]
    return carry(seq, source.grasp_pose, speeds[:len(seq)], waits[:len(seq)])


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


def _held(source):
    return source.grasp_pose


FAMILIES = (
    Family("pour", "pour", demo, success,
           ("pour from the {secondary} into the {target}", "pour the {secondary} into the {target}",
            "empty the {secondary} into the {target}", "tip the {secondary} out into the {target}"),
           secondary_grasp=_held, targets=frozenset({"container"}), secondary_tags=frozenset({"graspable"})),
)
