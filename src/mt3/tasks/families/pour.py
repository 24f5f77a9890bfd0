"""Pour the held source's grains into the target container, then turn the source upright again.

Target frame: the receptacle (`inner_radius`, `floor_height`, rim at `height`). The held source is
a `particle_library.Filled` container of n grains. The demonstration holds the source upright with
its lip (on the side its mouth tips to when turned about the fingers' closing axis) LIP_UP above
the rim just past the receptacle's centre, turns it about that lip by POUR_DEG, waits, turns it back
and lifts it. Success (state only): >= SHARE of the grains lie inside the receptacle (centre within
its inner radius, between its floor and its rim) and the source is within UPRIGHT_DEG of upright.
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import carry, grain_positions, rel, upright
from mt3.tasks.family import FAST, SLOW, Family

SHARE = 0.6
UPRIGHT_DEG = 20.0
LIP_UP, LIP_PAST = 0.035, 0.01        # m over the rim / past the centre toward +x
POUR_DEG = (45.0, 90.0, 120.0, 140.0)
POUR_WAIT = 1.2                        # s held at the last angle


def lip_axis(source) -> tuple[np.ndarray, np.ndarray]:
    """(tilt axis, lip direction) in the source frame: turning about the grasp's EE x (square to
    the fingers' closing axis, so the pads' normal forces hold the turn instead of friction alone)
    tips the mouth toward u = axis x z."""
    a = np.asarray(source.grasp_pose[:3, 0], float)
    a = a - a[2] * np.array([0.0, 0.0, 1.0])
    a /= np.linalg.norm(a)
    return a, np.cross(a, [0.0, 0.0, 1.0])


def poses(p, source, degs=POUR_DEG) -> list[np.ndarray]:
    """T_target_source: upright with the lip over the receptacle, then turned by each of `degs`."""
    a, u = lip_axis(source)
    yaw = np.pi - np.arctan2(u[1], u[0])          # the lip toward the target's -x (the robot)
    R0 = so3.exp(np.array([0.0, 0.0, yaw]))
    lip_s = u * source.inner_radius + np.array([0.0, 0.0, source.height])
    lip_t = np.array([LIP_PAST, 0.0, p.height + LIP_UP])
    T0 = se3.make(R0, lip_t - R0 @ lip_s)
    axis = R0 @ a
    turn = [se3.make(np.eye(3), lip_t) @ se3.make(so3.exp(axis * np.deg2rad(d)), np.zeros(3))
            @ se3.make(np.eye(3), -lip_t) @ T0 for d in degs]
    return [T0, *turn]


def demo(p, source, _skill=None):
    T0, *turned = poses(p, source)
    lift = T0.copy()
    lift[2, 3] += 0.06
    seq = [lift, T0, *turned, T0, lift]
    speeds = [FAST, SLOW] + [SLOW] * len(turned) + [SLOW, FAST]
    waits = [0.0, 0.2] + [0.0] * (len(turned) - 1) + [POUR_WAIT, 0.3, 0.2]
    return carry(seq, source.grasp_pose, speeds, waits)


def inside(p, pts: np.ndarray) -> np.ndarray:
    """(n,) which points (target frame) lie in the container: within its inner radius, between its
    floor and its rim."""
    r = np.hypot(pts[:, 0], pts[:, 1])
    return (r <= p.inner_radius) & (pts[:, 2] >= p.floor_height - 0.01) & (pts[:, 2] <= p.height + 0.01)


def success(world, ctx) -> bool:
    pts = grain_positions(world, ctx.secondary, ctx.secondary_params.grains, frame=ctx.target)
    n_in = int(inside(ctx.params, pts).sum())
    return bool(n_in >= SHARE * len(pts) and upright(world.object_pose(ctx.secondary), UPRIGHT_DEG))


def _held(source):
    return source.grasp_pose


FAMILIES = (
    Family("pour", "pour", demo, success,
           ("pour from the {secondary} into the {target}", "pour the {secondary} into the {target}",
            "empty the {secondary} into the {target}", "tip the {secondary} out into the {target}"),
           secondary_grasp=_held, targets=frozenset({"container"}), secondary_tags=frozenset({"graspable"})),
)
