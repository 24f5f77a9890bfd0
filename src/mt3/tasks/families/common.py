"""Helpers shared by the rigid macro families (not a family module itself).

Poses are (4, 4) homogeneous transforms, world frame unless named T_a_b (b in a's frame); lengths
in metres, angles in radians, times in seconds.
"""
from __future__ import annotations

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.family import CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Keyframe, up


def item(label: str) -> str:
    """Body name of the movable item of a `special_library.Rider` labelled `label`."""
    return f"{label}/item"


def rel(world, frame: str, T_world: np.ndarray) -> np.ndarray:
    """A world pose expressed in the frame of object `frame`."""
    return np.linalg.inv(world.object_pose(frame)) @ T_world


def point(T: np.ndarray, p) -> np.ndarray:
    """(3,) point p (in T's frame) mapped by T."""
    return (T @ np.append(np.asarray(p, float), 1.0))[:3]


def upright(T: np.ndarray, deg: float = 15.0, axis: np.ndarray | None = None) -> bool:
    """The pose's `axis` (its z by default, given in its own frame) within `deg` of world/up z."""
    a = T[:3, 2] if axis is None else T[:3, :3] @ np.asarray(axis, float)
    return bool(a[2] >= np.cos(np.deg2rad(deg)))


def _mask(world, body: str) -> np.ndarray:
    return world.subtree_bodies(body)


def contacts(world, body: str):
    """[(geom id of `body`'s subtree, geom id of the other side)] of the current contacts."""
    mask, m, n = _mask(world, body), world.model, world.data.ncon
    out = []
    for g1, g2 in world.data.contact.geom[:n]:
        a, b = mask[m.geom_bodyid[g1]], mask[m.geom_bodyid[g2]]
        if a != b:
            out.append((g1, g2) if a else (g2, g1))
    return out


def touched_geoms(world, body: str) -> set[str]:
    """Names of the geoms outside `body`'s subtree that touch it (unnamed: "#id")."""
    m = world.model
    return {m.geom(g).name or f"#{g}" for _, g in contacts(world, body)}


def held(world, body: str) -> bool:
    """Both fingers touch body `body` (any body name; `P.in_gripper` for whole objects)."""
    mask, m = _mask(world, body), world.model
    sides = [False, False]
    for _, g in contacts(world, body):
        b = m.geom_bodyid[g]
        sides[0] |= bool(world.left_finger_bodies[b])
        sides[1] |= bool(world.right_finger_bodies[b])
    return bool(mask.any() and all(sides))


def still(world, body: str) -> bool:
    return P.object_speed(world, body) < P.LOW_SPEED


def pick_and_lift(grasp: np.ndarray, lift: float, speed: float = SLOW, wait: float = 0.3) -> list[Keyframe]:
    """Above the grasp, down, close, lift by `lift` (object-frame keyframes)."""
    return [Keyframe(up(grasp, 0.10), OPEN), Keyframe(grasp, CLOSED, SLOW, GRIP_WAIT),
            Keyframe(up(grasp, lift), CLOSED, speed, wait)]


def carry(T_obj_held: list[np.ndarray], held_grasp: np.ndarray, speeds, waits=None,
          release: int | None = None) -> list[Keyframe]:
    """Keyframes that move a held object through poses T_target_held (its frame in the target's),
    holding it at its nominal grasp `held_grasp` (T_held_tcp); the gripper opens at pose index
    `release` and stays open after it."""
    waits = waits or [0.0] * len(T_obj_held)
    out = []
    for k, (T, v, w) in enumerate(zip(T_obj_held, speeds, waits)):
        g = OPEN if release is not None and k >= release else CLOSED
        out.append(Keyframe(T @ held_grasp, g, v, GRIP_WAIT + w if k == release else w))
    return out


class Monitor:
    """Base for episode monitors: called with the world after every control period; `self.t` is
    the episode time seen so far (s)."""

    def __init__(self, ctx, dt: float = 1.0 / 30.0):
        self.ctx, self.dt, self.t = ctx, dt, 0.0

    def __call__(self, world) -> None:
        self.t += self.dt
        self.update(world)

    def update(self, world) -> None:
        raise NotImplementedError


class TurnSpan:
    """The largest angle span (rad) turned through within one continuous stay: `add(angle)` per sample
    (unwrapped across +-pi), `add(None)` when outside, which ends the stay."""

    def __init__(self):
        self.best = 0.0
        self.angle = self.lo = self.hi = None

    def add(self, angle: float | None) -> None:
        if angle is None:
            self.angle = None
        elif self.angle is None:
            self.angle = self.lo = self.hi = float(angle)
        else:
            self.angle += (float(angle) - self.angle + np.pi) % (2 * np.pi) - np.pi
            self.lo, self.hi = min(self.lo, self.angle), max(self.hi, self.angle)
            self.best = max(self.best, self.hi - self.lo)


class TurnMonitor(Monitor):
    """The largest angle (rad, `best`) something turned within one continuous stay; a subclass gives
    `angle(world)`: the angle now, or None while it is outside."""

    def __init__(self, ctx, dt: float = 1.0 / 30.0):
        super().__init__(ctx, dt)
        self.span = TurnSpan()

    @property
    def best(self) -> float:
        return self.span.best

    def update(self, world) -> None:
        self.span.add(self.angle(world))

    def angle(self, world) -> float | None:
        raise NotImplementedError


def monitor_reached(attr: str, threshold: float):
    """A success predicate: the episode's monitor's `attr` (cycles, best dwell, passes, ...) reached `threshold`."""
    def success(world, ctx) -> bool:
        return bool(ctx.monitor is not None and getattr(ctx.monitor, attr) >= threshold)
    return success


__all__ = ["item", "rel", "point", "upright", "grain_positions", "contacts", "touched_geoms", "held", "still", "pick_and_lift",
           "carry", "Monitor", "monitor_reached", "FAST", "SLOW"]


def grain_positions(world, label: str, suffixes, frame: str | None = None) -> np.ndarray:
    """(n, 3) world positions of the bodies f"{label}/{suffix}" (grains, drops), or in object
    `frame`'s frame."""
    ids = [world.model.body(f"{label}/{s}").id for s in suffixes]
    pts = world.data.xpos[ids].copy()
    if frame is None:
        return pts
    T = np.linalg.inv(world.object_pose(frame))
    return pts @ T[:3, :3].T + T[:3, 3]


# --------------------------------------------------------------------------- sinks (fill, wash)
SPOUT_CLEAR = 0.04    # m between the held object's top and the spout, and its bottom and the basin


def held_extent(held) -> float:
    """How far the held object reaches from its origin toward -x (its footprint circle)."""
    c = np.asarray(getattr(held, "footprint_center", (0.0, 0.0)), float)
    return float(held.footprint_radius + np.linalg.norm(c))


def fit_sink(sink, held, _skill=None):
    """A sink made to fit the held object: the spout SPOUT_CLEAR over it when it is held
    SPOUT_CLEAR over the basin, the faucet's column beyond its reach, the basin around both."""
    import dataclasses

    reach = max(sink.reach, held_extent(held) + 0.04)
    return dataclasses.replace(sink, reach=reach, sx=max(sink.sx, 2 * reach + 0.06),
                               spout_z=sink.floor + 2 * SPOUT_CLEAR + float(held.height))


def under_spout(sink, held, point=(0.0, 0.0)) -> np.ndarray:
    """T_sink_held with the held object's `point` (xy, its frame) under the spout, its grasp turned
    toward +x (away from the faucet's column), its top SPOUT_CLEAR below the spout."""
    from mt3.geometry import se3, so3

    g = held.grasp_pose[:2, 3] - np.asarray(point, float)
    R = so3.exp(np.array([0.0, 0.0, -np.arctan2(g[1], g[0])]))
    t = -R @ np.array([*point, 0.0])
    t[2] = sink.spout_z - SPOUT_CLEAR - float(held.height)
    return se3.make(R, t)


class Running(Monitor):
    """A monitor that runs the sink's tap (`mt3.sim.stream.Stream`) from the episode's start; the
    families' own bookkeeping goes in `watch`."""

    def __init__(self, ctx):
        super().__init__(ctx)
        self.stream = None

    def update(self, world) -> None:
        if self.stream is None:
            from mt3.sim.stream import Stream

            p = self.ctx.params
            self.stream = Stream(world, self.ctx.target).configure(p.spout, p.drain_z)
        self.stream(world)
        self.watch(world)

    def watch(self, world) -> None:
        pass
