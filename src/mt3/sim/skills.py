"""Micro skills: name, object category, object-frame scripted demonstrator, success predicate.

A `MicroSkill` is one registry entry of `SKILLS`; a task is a micro skill on one object
instance (`mt3.sim.tasks`). Demonstrators return `Keyframe`s whose `T_obj_ee` live in the
TARGET object's frame, so the same script works for any pose of the instance; the first
keyframe is the start (alignment) pose from which a demo is recorded.

Two-object skills ("place mug in bowl", "insert peg into hole"): the episode starts with the
`secondary` object (mug, peg) already held in the gripper (`secondary_grasp`), and the
target object (mask, alignment, `T_delta`) is the receptacle the interaction is relative to,
consistent with MT3's single `T_delta` per task.

EE frame (tool centre point of the Robotiq 2F-85): z is the approach direction, the fingers
close along y. `topdown(p, phi)` points z down with the fingers closing along `phi`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from mt3.geometry import se3
from mt3.sim import success as S
from mt3.sim.objects.base import lookup

OPEN, CLOSED = 0.0, 1.0
APPROACH = 0.10          # m above the interaction point for the start pose
SLOW, FAST = 0.03, 0.08  # m/s
GRIP_WAIT = 0.3          # s to hold still after the fingers settled
#: The fingertips reach this far beyond the TCP (the pad centre) along the approach axis (m).
TIP_BEYOND_TCP = 0.019


@dataclass(frozen=True)
class Keyframe:
    """Object-frame EE waypoint: reach `T_obj_ee` at `speed` m/s, then command `gripper`, then wait `wait` s."""

    T_obj_ee: np.ndarray
    gripper: float
    speed: float = FAST
    wait: float = 0.0


@dataclass(frozen=True)
class SkillContext:
    """What a success predicate needs: labels, instance params and the target's rest height (world z)."""

    target: str
    params: Any
    secondary: str | None = None
    secondary_params: Any = None
    rest_z: float = 0.0


@dataclass(frozen=True)
class MicroSkill:
    """One micro skill. demonstrator(params, secondary_params) -> [Keyframe] in the target frame;
    success(world, ctx) -> bool; descriptions: language templates ("open the drawer")."""

    macro: str
    name: str
    category: str
    demonstrator: Callable[[Any, Any], list[Keyframe]]
    success: Callable[[Any, SkillContext], bool]
    descriptions: tuple[str, ...]
    secondary: str | None = None
    secondary_grasp: Callable[[Any], np.ndarray] | None = None   # params -> T_obj_ee of the held grasp
    initial_joints: Callable[[Any], dict[str, float]] = field(default=lambda p: {})  # suffix -> qpos

    @property
    def description(self) -> str:
        return self.descriptions[0]


def topdown(p: np.ndarray | tuple, phi: float = 0.0) -> np.ndarray:
    """(4,4) EE pose at point p with z pointing down and the fingers closing along angle phi (about z)."""
    c, s = np.cos(phi), np.sin(phi)
    R = np.array([[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, -1.0]])
    return se3.make(R, np.asarray(p, dtype=np.float64))


def _up(T: np.ndarray, dz: float) -> np.ndarray:
    out = T.copy()
    out[2, 3] += dz
    return out


def _shift(T: np.ndarray, d: tuple[float, float, float]) -> np.ndarray:
    out = T.copy()
    out[:3, 3] += np.asarray(d)
    return out


# ------------------------------------------------------------------ pick up mug
def _mug_grasp(p) -> np.ndarray:
    """Top-down rim grasp, fingers closing across the body, perpendicular to the handle."""
    return topdown((0.0, 0.0, p.grasp_height), p.handle_yaw + np.pi / 2)


def demo_pick_mug(p, _=None) -> list[Keyframe]:
    g = _mug_grasp(p)
    return [Keyframe(_up(g, APPROACH), OPEN), Keyframe(g, CLOSED, SLOW, GRIP_WAIT),
            Keyframe(_up(g, 0.15), CLOSED, SLOW, 0.3)]


def success_pick(world, ctx: SkillContext) -> bool:
    return S.lifted(world, ctx.target, ctx.rest_z) and S.in_gripper(world, ctx.target)


# ------------------------------------------------------------------ place mug in bowl
def demo_place_in_bowl(p, mug) -> list[Keyframe]:
    """Mug held by `_mug_grasp`: move over the bowl centre, lower, release, retreat."""
    z_low = p.floor_height + 0.012 + mug.grasp_height        # mug bottom 1.2 cm above the floor
    above = topdown((0.0, 0.0, p.floor_height + p.wall_height + mug.grasp_height + 0.06), np.pi / 2)
    low = topdown((0.0, 0.0, z_low), np.pi / 2)
    return [Keyframe(above, CLOSED), Keyframe(low, OPEN, SLOW, GRIP_WAIT), Keyframe(_up(low, 0.12), OPEN, FAST, 0.5)]


def success_place_in(world, ctx: SkillContext) -> bool:
    bowl = ctx.params
    return (S.resting_in(world, ctx.secondary, ctx.target, bowl.inner_radius, -0.005,
                         bowl.floor_height + 0.03)
            and S.released(world, ctx.secondary))


# ------------------------------------------------------------------ drawer
def _handle_grasp(p, q: float) -> np.ndarray:
    """Fingers close along the object x axis around the bar; pad centre just above the bar centre."""
    return topdown(p.handle_pos + np.array([q, 0.0, 0.004]), 0.0)


def demo_open_drawer(p, _=None) -> list[Keyframe]:
    g = _handle_grasp(p, 0.0)
    pulled = _handle_grasp(p, 0.85 * p.travel)
    return [Keyframe(_up(g, APPROACH), OPEN), Keyframe(g, CLOSED, SLOW, GRIP_WAIT),
            Keyframe(pulled, OPEN, 0.05, GRIP_WAIT), Keyframe(_up(pulled, 0.08), OPEN, FAST, 0.3)]


def success_open(world, ctx: SkillContext) -> bool:
    return S.joint_fraction(world, f"{ctx.target}/slide") >= 0.6


DRAWER_START_OPEN = 0.8   # fraction of travel the drawer starts at for "close drawer"


def demo_close_drawer(p, _=None) -> list[Keyframe]:
    """Closed fingers lowered in front of the handle bar push it back in along -x, then lift."""
    q0 = DRAWER_START_OPEN * p.travel
    front = _shift(_handle_grasp(p, q0), (0.05, 0.0, 0.0))
    shut = _shift(_handle_grasp(p, -0.005), (0.02, 0.0, 0.0))
    return [Keyframe(_up(front, APPROACH), CLOSED), Keyframe(front, CLOSED, FAST),
            Keyframe(shut, CLOSED, 0.05, 0.2), Keyframe(_shift(shut, (0.01, 0.0, 0.0)), CLOSED, SLOW),
            Keyframe(_up(_shift(shut, (0.01, 0.0, 0.0)), 0.08), CLOSED, FAST, 0.3)]


def success_close(world, ctx: SkillContext) -> bool:
    return S.joint_fraction(world, f"{ctx.target}/slide") <= 0.15


# ------------------------------------------------------------------ insert peg
def _peg_grasp(p) -> np.ndarray:
    return topdown((0.0, 0.0, p.grasp_height), 0.0)


def demo_insert_peg(p, peg) -> list[Keyframe]:
    """Peg held by `_peg_grasp`: over the hole, lower to the rim, insert slowly, release, retreat."""
    def tcp(bottom_z: float) -> np.ndarray:
        return topdown((0.0, 0.0, bottom_z + peg.grasp_height), 0.0)

    return [Keyframe(tcp(p.height + 0.06), CLOSED), Keyframe(tcp(p.height + 0.01), CLOSED, FAST),
            Keyframe(tcp(p.floor + 0.004), OPEN, 0.02, GRIP_WAIT), Keyframe(tcp(p.height + 0.12), OPEN, FAST, 0.3)]


def success_insert(world, ctx: SkillContext) -> bool:
    hole = ctx.params
    p = S.point_in_object(world, ctx.target, world.object_pose(ctx.secondary)[:3, 3])  # peg bottom centre
    inside = max(abs(p[0]), abs(p[1])) <= hole.hole_half
    return inside and p[2] <= hole.height - 0.6 * hole.depth


# ------------------------------------------------------------------ press button
def demo_press_button(p, _=None) -> list[Keyframe]:
    """Closed fingertips pushed onto the cap past its travel, then lifted."""
    top = topdown((0.0, 0.0, p.cap_top + TIP_BEYOND_TCP), np.pi / 2)   # fingertips touching the cap
    return [Keyframe(_up(top, APPROACH), CLOSED, wait=GRIP_WAIT), Keyframe(_up(top, 0.015), CLOSED, FAST),
            Keyframe(_up(top, -p.travel - 0.004), CLOSED, 0.02, 0.3), Keyframe(_up(top, APPROACH), CLOSED, FAST, 0.3)]


def success_press(world, ctx: SkillContext) -> bool:
    lo, _ = world.model.joint(f"{ctx.target}/latch").range
    return S.joint_value(world, f"{ctx.target}/latch") <= 0.5 * (lo + 0.003)  # latched past half the travel


SKILLS: dict[str, MicroSkill] = {s.name: s for s in (
    MicroSkill("pick up", "pick up mug", "mug", demo_pick_mug, success_pick,
               ("pick up the mug", "lift the mug", "grab the mug")),
    MicroSkill("place", "place mug in bowl", "bowl", demo_place_in_bowl, success_place_in,
               ("place the mug in the bowl", "put the mug into the bowl"), secondary="mug",
               secondary_grasp=_mug_grasp),
    MicroSkill("open", "open drawer", "drawer", demo_open_drawer, success_open,
               ("open the drawer", "pull the drawer open")),
    MicroSkill("close", "close drawer", "drawer", demo_close_drawer, success_close,
               ("close the drawer", "push the drawer shut"),
               initial_joints=lambda p: {"slide": DRAWER_START_OPEN * p.travel}),
    MicroSkill("insert", "insert peg into hole", "hole", demo_insert_peg, success_insert,
               ("insert the peg into the hole", "put the peg in the hole"), secondary="peg",
               secondary_grasp=_peg_grasp),
    MicroSkill("press", "press button", "button", demo_press_button, success_press,
               ("press the button", "push the button")),
)}


def get_skill(name: str) -> MicroSkill:
    """SKILLS[name], or UnknownTask naming the closest skills."""
    return lookup(SKILLS, name, "micro skill")
