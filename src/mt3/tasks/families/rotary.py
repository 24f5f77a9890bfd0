"""Rotary parts: twist / open / close a jar cap, turn a faucet lever or a stove knob on and off, flip a
toggle switch on and off.

Caps, levers and knobs are pinched and carried along their own path (`articulated.drive_family`;
levels are fractions of the joint range, or degrees with `_deg` in a micro skill's params):
  jar `cap` (rad, 0 shut, + unscrews): twist: 0 -> 120 deg, success >= 90 deg; open: to 0.97 of the
      range, success >= 0.9; close: from 0.5 to 0, success <= 0.1. The wrist turns at most
      PER_GRASP per pinch; the cap is re-grasped at the same wrist angle (it is round).
  turn on / off (faucet `lever`, rad, 0 down = off): on: 0 -> 0.85, success >= 0.6; off: starts at
      0.85, -> 0, success <= 0.15. The knob rows (`knob`, rad, 0 off) give degrees instead: on:
      0 -> 115 deg, success >= 90 deg; off: starts at 120 deg, -> 0, success <= 15 deg.
The toggle switch `rocker` (rad, range +-throw, bistable, starts at -throw = off): on: pinch the tip
ball, lift it along its arc to +FLIP * throw (past the centre) and let go, the spring snaps it up; off (starts on):
closed fingertips press the tip ball down until it is FLIP * throw below the centre and lift. Success:
past the centre, within STOP_TOL * throw of the far end stop and at rest (|qdot| <= REST_SPEED).
"""
from __future__ import annotations

import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.articulated import drive, drive_family, joint_of, q_now
from mt3.tasks.family import (APPROACH, CLOSED, FAST, SLOW, TIP_BEYOND_TCP, Family, Keyframe, SkillContext,
                              topdown, up)

PER_GRASP = 100.0   # deg the wrist turns a cap per pinch
FLIP = 0.5          # fraction of the throw past the centre the demos move a toggle to
STOP_TOL = 0.15     # fraction of the throw: "at the end stop"
REST_SPEED = 0.2    # rad/s: "at rest"


def toggle_on(p, _secondary=None, _skill=None) -> list[Keyframe]:
    """Pinch the tip ball across y and carry the pinch up the lever's arc past the centre. The pinch is
    pre-tilted about its closing axis by half the swing, so the gripper leans at most that far toward
    the wall plate (a pinch top-down at the start hits it near the centre)."""
    tilt = se3.make(so3.exp(np.array([0.0, (1.0 + FLIP) * p.throw / 2, 0.0])), np.zeros(3))
    return drive(lambda q: p.tip_grasp_pose(q) @ tilt, -p.throw, FLIP * p.throw, upward=True)


def toggle_off(p, _secondary=None, _skill=None) -> list[Keyframe]:
    """Closed fingertips (closing across y) lowered onto the up tip ball press it past the centre."""
    def press(q: float) -> np.ndarray:      # fingertips on top of the ball with the rocker at q
        x, _, z = p.tip_pos_at(q)
        return topdown((x, 0.0, z + p.tip_radius + TIP_BEYOND_TCP), np.pi / 2)
    top = press(p.throw)
    return [Keyframe(up(top, APPROACH), CLOSED), Keyframe(up(top, 0.01), CLOSED, FAST),
            Keyframe(press(-FLIP * p.throw), CLOSED, SLOW, 0.3), Keyframe(up(top, APPROACH), CLOSED, FAST, 0.3)]


def _flipped(sense: float):
    def success(world, ctx: SkillContext) -> bool:
        throw = ctx.params.throw
        q = sense * q_now(world, ctx)
        speed = abs(float(world.data.joint(joint_of(ctx)).qvel[0]))
        return bool(q > 0.0 and q >= (1.0 - STOP_TOL) * throw and speed <= REST_SPEED)
    return success


FAMILIES = (
    drive_family("twist_cap", "twist", ("twist the {target}'s cap", "twist the cap on the {target}",
                                        "twist the {target} lid a quarter turn"),
                 per_grasp_deg=PER_GRASP, start=0.0, goal_deg=120.0, done_deg=90.0),
    drive_family("open_jar", "open", ("open the {target}", "unscrew the {target}'s cap", "twist the {target} open"),
                 per_grasp_deg=PER_GRASP, start=0.0, goal=0.97, done=0.9),
    drive_family("close_jar", "close", ("close the {target}", "screw the {target}'s cap shut",
                                        "twist the {target} closed"),
                 per_grasp_deg=PER_GRASP, start=0.5, goal=0.0, done=0.1),
    drive_family("turn_on", "turn on", ("turn on the {target}", "turn the {target} on", "switch the {target} on"),
                 start=0.0, goal=0.85, done=0.6),
    drive_family("turn_off", "turn off", ("turn off the {target}", "turn the {target} off", "switch the {target} off"),
                 start=0.85, goal=0.0, done=0.15),
    Family("toggle_on", "turn on", toggle_on, _flipped(1.0),
           ("turn on the {target}", "flip the {target} up", "switch the {target} on"),
           targets=frozenset({"articulated"})),
    Family("toggle_off", "turn off", toggle_off, _flipped(-1.0),
           ("turn off the {target}", "flip the {target} down", "switch the {target} off"),
           initial_joints=lambda p, q: {"rocker": p.throw}, targets=frozenset({"articulated"})),
)
