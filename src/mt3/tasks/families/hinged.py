"""Open / close a hinged panel (cabinet door, microwave door, box lid).

Open, and close a door: pinch the handle bar and carry the pinch around the hinge arc
(`articulated.drive_family`), then let go. Close a lid: a lid opened near upright puts its handle
where the arm cannot pinch it, so closed fingertips (pointing down) push its outer face forward and
down along the arc (`push_along`) and press it onto the box.

Joint `{label}/hinge` (rad): 0 closed, range[1] fully open. Levels are fractions of the range unless
a micro skill's params give degrees (`done_deg=70` for doors; see `articulated.level`):
open: start 0, the demo carries the handle to 0.9, success at >= 0.6 (a lid's row stops at 55 deg and
succeeds at 45 deg: past ~55 deg the pinch faces the robot from behind the box and the arm cannot
follow); close: the panel starts at 0.8,
the demo carries it to 0.02, success at <= 0.1. Success reads the hinge only.

Panel frame (object frame, closed panel, `mt3.sim.objects.hinged`): e_n = `handle_normal` (outward),
e_u = e_n x `hinge_axis` (hinge line to free edge), the hinge line on the outer face through `hinge_pos`.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from mt3.sim.objects.articulated_common import move_point
from mt3.tasks.families.articulated import at, drive_family, level
from mt3.tasks.family import APPROACH, CLOSED, FAST, SLOW, TIP_BEYOND_TCP, Keyframe, topdown, up

PUSH_U = 0.7        # fraction of the panel width (from the hinge) the fingertips push at
PUSH_SIDE = 0.025   # m beyond the handle's end, along the hinge line, so the fingers miss the handle
FINGER_HALF = 0.012  # m: half the closed fingers' width along the push (object x)
PRESS = 0.003       # m the fingertips press below the closed panel's outer face at the end


def push_along(p, q0: float, q1: float, u: float, v: float) -> list[Keyframe]:
    """Closed top-down fingertips (closing along object y) held FINGER_HALF off the panel's outer face
    at panel coordinates (u, v) (m from the hinge line; along `hinge_axis` from the handle's centre) while the
    hinge turns from q0 to q1, then pressed PRESS into the closed panel and lifted."""
    e_n, e_v = np.asarray(p.handle_normal, float), np.asarray(p.hinge_axis, float)
    base = p.hinge_pos + u * np.cross(e_n, e_v) + (np.dot(p.handle_pos - p.hinge_pos, e_v) + v) * e_v

    def tips(q: float, off: float) -> np.ndarray:
        return topdown(move_point(base + off * e_n, p.joint, q) + np.array([0.0, 0.0, TIP_BEYOND_TCP]), np.pi / 2)

    qs = np.linspace(q0, q1, max(2, int(np.ceil(abs(q1 - q0) / 0.1))) + 1)
    start = tips(q0, FINGER_HALF)
    return [Keyframe(up(start, APPROACH), CLOSED), Keyframe(start, CLOSED, FAST),
            *[Keyframe(tips(q, FINGER_HALF), CLOSED, SLOW) for q in qs[1:]],
            Keyframe(tips(0.0, -PRESS), CLOSED, SLOW, 0.2), Keyframe(up(tips(0.0, 0.0), APPROACH), CLOSED, FAST, 0.3)]


def push_shut(p, _secondary=None, skill=None) -> list[Keyframe]:
    side = p.handle_length / 2 + PUSH_SIDE
    return push_along(p, level(p, skill or {}, "start", 0.8), at(p, 0.0), PUSH_U * p.panel_width, side)


_open = drive_family("open_hinged", "open", ("open the {target}", "pull the {target} open",
                                             "swing the {target} open"), start=0.0, goal=0.9, done=0.6)
_close = drive_family("close_hinged", "close", ("close the {target}", "push the {target} shut",
                                                "swing the {target} closed"), start=0.8, goal=0.02, done=0.1)
FAMILIES = (_open, _close, dataclasses.replace(_close, name="close_lid", demonstrator=push_shut))
