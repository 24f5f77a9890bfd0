"""Generic parametric shape kinds for the rigid object library (`rigid_library.TABLE`).

Each kind is a frozen params dataclass (object frame: origin on the table under the object, z up)
whose `parts()` lists its primitive geoms; `emit` adds them to a body, sharing the instance mass
over the colliding parts by volume. Categories are table rows that only choose a kind and its
parameter ranges, so e.g. can/bottle/jar/candle are all `Cylinder`s with different numbers.
Every kind provides `footprint_radius`, `height`, `rgba` and the affordance attributes
(`grasp_pose`/`grasp_width`, `inner_radius`/`floor_height`, `top_height`/`top_radius`) that the
tags in `base.TAGS` promise; the table decides which tags a category carries.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, NamedTuple

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, CAPSULE, CYLINDER, SPHERE, add_geom, quat_y, quat_z, topdown

ELLIPSOID = mujoco.mjtGeom.mjGEOM_ELLIPSOID
PAD_HALF = 0.010      # half height of a Robotiq 2F-85 finger pad (TCP sits at the pad centre)
PAD_CLEAR = 0.015     # object left above and below the pads where the object is tall enough
TIP_CLEAR = 0.001     # gap between the fingertips and the surface under a flat object
RGBA = tuple[float, float, float, float]
_ALONG_X = quat_y(np.pi / 2)   # turns a z-axis primitive (cylinder/capsule) to lie along x


def pinch_z(lo: float, hi: float) -> float:
    """Pad-centre z for a pinch of a feature spanning z in [lo, hi] (lo: the surface below it).

    Tall features: PAD_CLEAR + PAD_HALF below the top (like the mug's rim grasp); short ones: the
    middle, but never so low that the fingertips touch the surface below (`TIP_CLEAR`): a flat
    object (a phone, a key) is then pinched by the lower part of the pads, as a real gripper does.
    """
    margin = PAD_CLEAR + PAD_HALF
    if hi - lo >= 2 * margin:
        return hi - margin
    return float(max((lo + hi) / 2, lo + PAD_HALF + TIP_CLEAR))


class Part(NamedTuple):
    """One primitive of a shape: MuJoCo type and size, pose, colour (None = the instance colour)."""

    name: str
    type: Any
    size: tuple
    pos: tuple = (0.0, 0.0, 0.0)
    quat: Any = None
    rgba: Any = None
    collide: bool = True
    vol: float | None = None   # m^3 it carries, where the primitives overlap (None: its own volume)
    group: int = 0             # 3: a collision-only stand-in, hidden in renders


def _volume(p: Part) -> float:
    s = p.size
    if p.vol is not None:
        return p.vol
    if p.type == BOX:
        return 8 * s[0] * s[1] * s[2]
    if p.type == CYLINDER:
        return np.pi * s[0] ** 2 * 2 * s[1]
    if p.type == CAPSULE:
        return np.pi * s[0] ** 2 * (2 * s[1] + 4 / 3 * s[0])
    if p.type == SPHERE:
        return 4 / 3 * np.pi * s[0] ** 3
    return 4 / 3 * np.pi * s[0] * s[1] * s[2]   # ellipsoid


def emit(body: mujoco.MjsBody, prefix: str, p: "Shape") -> None:
    """Add the parts of shape `p` to `body`; mass shared by volume, friction/condim on colliders."""
    parts = p.parts()
    vols = [_volume(q) if q.collide else 0.0 for q in parts]
    total = sum(vols)
    contact = {"friction": (p.friction, 0.01, p.rolling), "condim": 6 if p.rolling else 4}
    for q, v in zip(parts, vols):
        kw = contact if q.collide else {"contype": 0, "conaffinity": 0}
        add_geom(body, prefix + q.name, q.type, q.size, q.pos, q.rgba or p.rgba, quat=q.quat,
                 mass=p.mass * v / total, group=q.group, **kw)


def disc(name: str, r: float, z0: float, t: float, rgba=None) -> list[Part]:
    """A flat round slab (z0..z0+t): a visual cylinder and an octagon of crossed boxes to collide."""
    half = r * np.cos(np.pi / 8)
    side = half * np.tan(np.pi / 8)
    out = [Part(f"{name}_visual", CYLINDER, (r, t / 2), (0, 0, z0 + t / 2), rgba=rgba, collide=False)]
    out += [Part(f"{name}{k}", BOX, (half, side, t / 2), (0, 0, z0 + t / 2), quat_z(k * np.pi / 4), rgba,
                 vol=np.pi * r * r * t / 4, group=3) for k in range(4)]
    return out


def ring(name: str, r_out: float, wall: float, z0: float, h: float, n: int = 16, rgba=None) -> list[Part]:
    """A round wall (outer radius r_out, thickness wall, z0..z0+h) of n tangent boxes."""
    rc = r_out - wall / 2
    half = r_out * np.tan(np.pi / n) + 0.001
    return [Part(f"{name}{k}", BOX, (wall / 2, half, h / 2),
                 (rc * np.cos(a), rc * np.sin(a), z0 + h / 2), quat_z(a), rgba)
            for k, a in enumerate(2 * np.pi * np.arange(n) / n)]


def box_walls(name: str, sx: float, sy: float, wall: float, z0: float, h: float, rgba=None) -> list[Part]:
    """Four walls of a rectangular open box (outer sx x sy)."""
    hx, hy, hz, z = sx / 2, sy / 2, h / 2, z0 + h / 2
    return [Part(f"{name}0", BOX, (wall / 2, hy, hz), (hx - wall / 2, 0, z), rgba=rgba),
            Part(f"{name}1", BOX, (wall / 2, hy, hz), (-hx + wall / 2, 0, z), rgba=rgba),
            Part(f"{name}2", BOX, (hx - wall, wall / 2, hz), (0, hy - wall / 2, z), rgba=rgba),
            Part(f"{name}3", BOX, (hx - wall, wall / 2, hz), (0, -hy + wall / 2, z), rgba=rgba)]


@dataclass(frozen=True)
class Shape:
    """Fields every kind shares; subclasses add their dimensions (metres) and `parts()`."""

    rgba: RGBA
    accent_rgba: RGBA   # second colour (cap, lid, head, sole, ...)
    mass: float         # kg
    friction: float     # sliding friction coefficient

    rolling = 0.0       # rolling friction (m); > 0 for shapes that would roll away (condim 6)

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp of the top-down pinch at `grasp_point`, fingers closing along `grasp_phi`."""
        return topdown(self.grasp_point, self.grasp_phi)

    @property
    def grasp_phi(self) -> float:
        return 0.0

    @property
    def volume(self) -> float:
        """m^3 of the colliding parts (mass = density * volume for solid materials)."""
        return float(sum(_volume(q) for q in self.parts() if q.collide))

    def parts(self) -> list[Part]:
        raise NotImplementedError

    def build(self, body: mujoco.MjsBody, prefix: str) -> None:
        """Fill `body` (object frame) with this shape; geom names start with `prefix`."""
        emit(body, prefix, self)


@dataclass(frozen=True)
class Cylinder(Shape):
    """Upright solid cylinder with an optional neck and a cap: can, bottle, jar, candle, shaker."""

    radius: float
    body_height: float
    neck_radius: float = 0.0    # 0: no neck (the cap sits on the body)
    neck_height: float = 0.0
    cap_height: float = 0.0

    @property
    def height(self) -> float:
        return self.body_height + self.neck_height + self.cap_height

    @property
    def footprint_radius(self) -> float:
        return self.radius + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (0.0, 0.0, pinch_z(0.0, self.body_height))

    @property
    def grasp_width(self) -> float:
        return 2 * self.radius

    @property
    def top_height(self) -> float:
        return self.height

    @property
    def top_radius(self) -> float:
        return self.neck_radius or self.radius

    def parts(self) -> list[Part]:
        h, out = self.body_height, [Part("body", CYLINDER, (self.radius, self.body_height / 2),
                                         (0, 0, self.body_height / 2))]
        if self.neck_height:
            out.append(Part("neck", CYLINDER, (self.neck_radius, self.neck_height / 2),
                            (0, 0, h + self.neck_height / 2)))
            h += self.neck_height
        if self.cap_height:
            r = (self.neck_radius or self.radius) * (1.05 if self.neck_height else 0.97)
            out.append(Part("cap", CYLINDER, (r, self.cap_height / 2), (0, 0, h + self.cap_height / 2),
                            rgba=self.accent_rgba))
        return out


@dataclass(frozen=True)
class Box(Shape):
    """A cuboid sx x sy x sz, optionally with its top `accent_frac` in the accent colour
    (sponge scrub layer, book cover...): cereal box, book, block, soap, phone, remote, sponge."""

    sx: float
    sy: float
    sz: float
    accent_frac: float = 0.0

    @property
    def height(self) -> float:
        return self.sz

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.sx, self.sy)) / 2 + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (0.0, 0.0, pinch_z(0.0, self.sz))

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2 if self.sy <= self.sx else 0.0   # close across the narrower side

    @property
    def grasp_width(self) -> float:
        return min(self.sx, self.sy)

    @property
    def top_height(self) -> float:
        return self.sz

    @property
    def top_radius(self) -> float:
        return min(self.sx, self.sy) / 2

    def parts(self) -> list[Part]:
        za = self.sz * (1 - self.accent_frac)
        out = [Part("body", BOX, (self.sx / 2, self.sy / 2, za / 2), (0, 0, za / 2))]
        if self.accent_frac:
            ta = self.sz - za
            out.append(Part("top", BOX, (self.sx / 2, self.sy / 2, ta / 2), (0, 0, za + ta / 2), rgba=self.accent_rgba))
        return out


@dataclass(frozen=True)
class Container(Shape):
    """Open container, round (diameter sx) or rectangular (sx x sy): cup, glass, basket, bin, tray.

    Graspable across the body where it fits the gripper, otherwise by pinching the +x rim wall.
    """

    sx: float
    sy: float
    depth: float         # total height
    wall: float
    floor: float         # floor thickness
    round: bool = True

    @property
    def height(self) -> float:
        return self.depth

    @property
    def footprint_radius(self) -> float:
        return (self.sx / 2 if self.round else float(np.hypot(self.sx, self.sy)) / 2) + 0.005

    @property
    def inner_radius(self) -> float:
        return min(self.sx, self.sy) / 2 - self.wall

    @property
    def floor_height(self) -> float:
        return self.floor

    top_height, top_radius = floor_height, inner_radius   # a tray's floor is its resting surface

    @property
    def _narrow(self) -> bool:
        return min(self.sx, self.sy) <= 0.08

    @property
    def grasp_point(self) -> tuple:
        if self._narrow:
            return (0.0, 0.0, pinch_z(0.0, self.depth))
        return (self.sx / 2 - self.wall / 2, 0.0, pinch_z(self.floor, self.depth))

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2 if self._narrow and self.sy < self.sx else 0.0

    @property
    def grasp_width(self) -> float:
        return min(self.sx, self.sy) if self._narrow else self.wall

    def parts(self) -> list[Part]:
        h = self.depth - self.floor
        if self.round:
            return disc("floor", self.sx / 2, 0.0, self.floor) + ring("wall", self.sx / 2, self.wall, self.floor, h)
        return ([Part("floor", BOX, (self.sx / 2, self.sy / 2, self.floor / 2), (0, 0, self.floor / 2))]
                + box_walls("wall", self.sx, self.sy, self.wall, self.floor, h))


@dataclass(frozen=True)
class Handled(Shape):
    """A round vessel with a handle and an optional spout: kettle, jug, teapot, pan, saucepan, pot.

    handle: "side" (a loop on +x, grasped at its upright bar), "long" (a stick along +x, grasped
    across its middle), "top" (an arch over the lid along x, grasped at its bar) or "lugs" (two
    tabs on +-x; grasped by pinching the rim wall on +y). The spout points along -x. Open vessels
    (open=True) are containers; closed ones have a lid with a knob.
    """

    radius: float
    body_height: float
    wall: float
    floor: float
    handle: str
    handle_reach: float     # how far the handle sticks out (side/long/lugs) or rises (top)
    handle_r: float         # handle bar radius
    spout: float = 0.0      # spout length (0: none)
    open: bool = True

    @property
    def height(self) -> float:
        return self.body_height + (self.handle_reach + self.handle_r if self.handle == "top" else 0.0)

    @property
    def footprint_center(self) -> tuple:
        return ((self.handle_reach / 2, 0.0) if self.handle == "long" else (0.0, 0.0))

    @property
    def footprint_radius(self) -> float:
        side = {"side": self.handle_reach, "lugs": self.handle_reach, "long": self.handle_reach / 2}.get(self.handle, 0)
        return self.radius + max(side, 0.7 * self.spout) + 0.01

    @property
    def inner_radius(self) -> float:
        return self.radius - self.wall

    @property
    def floor_height(self) -> float:
        return self.floor

    @property
    def _handle_z(self) -> float:
        return self.body_height * (0.55 if self.handle == "side" else 0.85)

    @property
    def grasp_point(self) -> tuple:
        if self.handle == "side":
            return (self.radius + self.handle_reach, 0.0, self._handle_z)
        if self.handle == "long":
            return (self.radius + 0.6 * self.handle_reach, 0.0, self._handle_z)
        if self.handle == "top":
            return (0.0, 0.0, self.body_height + self.handle_reach)
        return (0.0, self.radius - self.wall / 2, pinch_z(self.floor, self.body_height))

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2   # across the handle bar / the +y rim wall

    @property
    def grasp_width(self) -> float:
        return self.wall if self.handle == "lugs" else 2 * self.handle_r

    def parts(self) -> list[Part]:
        r, h, hr, reach = self.radius, self.body_height, self.handle_r, self.handle_reach
        if self.open:
            out = disc("floor", r, 0.0, self.floor) + ring("wall", r, self.wall, self.floor, h - self.floor)
        else:
            out = [Part("body", CYLINDER, (r, h / 2), (0, 0, h / 2)),
                   Part("lid", CYLINDER, (0.6 * r, 0.004), (0, 0, h + 0.002), rgba=self.accent_rgba, collide=False),
                   Part("knob", SPHERE, (0.012,), (0, 0, h + 0.004), rgba=self.accent_rgba)]
        z = self._handle_z
        if self.handle == "side":
            span = min(0.06, 0.5 * h)
            out.append(Part("handle", CAPSULE, (hr, span / 2), (r + reach, 0, z)))
            out += [Part(f"handle_arm{k}", BOX, (reach / 2 + hr / 2, hr, hr), (r + reach / 2, 0, z + dz))
                    for k, dz in enumerate((-span / 2, span / 2))]
        elif self.handle == "long":
            out.append(Part("handle", CAPSULE, (hr, reach / 2), (r + reach / 2 - self.wall, 0, z), _ALONG_X))
        elif self.handle == "top":
            post = 0.6 * r
            out.append(Part("handle", CAPSULE, (hr, post), (0, 0, h + reach), _ALONG_X, self.accent_rgba))
            out += [Part(f"handle_post{k}", CAPSULE, (hr, reach / 2), (s * post, 0, h + reach / 2),
                         rgba=self.accent_rgba)
                    for k, s in enumerate((-1, 1))]
        else:
            out += [Part(f"handle{k}", BOX, (reach / 2, 0.022, 0.005), (s * (r + reach / 2 - 0.002), 0, h - 0.012))
                    for k, s in enumerate((1, -1))]
        if self.spout:
            a = np.pi / 4   # spout rises at 45 deg along -x from the lower body
            half = self.spout / 2
            base = np.array([-(r - 0.01), 0.0, 0.45 * h])
            c = base + half * np.array([-np.cos(a), 0.0, np.sin(a)])
            out.append(Part("spout", CAPSULE, (0.009, half), tuple(c), quat_y(-a)))
        return out


@dataclass(frozen=True)
class Ellipsoid(Shape):
    """A round solid (semi-axes rx, ry, rz) on a small hidden flat base: fruit, egg, ball.

    flat: radius fraction of that base (0: none, the ball uses rolling friction instead);
    stem: length of a stem on top (0: none).
    """

    rx: float
    ry: float
    rz: float
    flat: float = 0.35
    stem: float = 0.0

    @property
    def rolling(self) -> float:
        return 0.0 if self.flat else 0.003

    @property
    def height(self) -> float:
        return 2 * self.rz + self.stem

    @property
    def footprint_radius(self) -> float:
        return max(self.rx, self.ry) + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (0.0, 0.0, self.rz)

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2 if self.ry <= self.rx else 0.0

    @property
    def grasp_width(self) -> float:
        return 2 * min(self.rx, self.ry)

    def parts(self) -> list[Part]:
        lift = 0.0005 if self.flat else 0.0
        out = [Part("body", ELLIPSOID, (self.rx, self.ry, self.rz), (0, 0, self.rz + lift))]
        if self.flat:
            out.append(Part("base", CYLINDER, (self.flat * min(self.rx, self.ry), 0.002), (0, 0, 0.002), group=3))
        if self.stem:
            out.append(Part("stem", CYLINDER, (0.002, self.stem / 2 + 0.002),
                            (0, 0, 2 * self.rz + self.stem / 2 - 0.002),
                            rgba=self.accent_rgba, collide=False))
        return out


@dataclass(frozen=True)
class Tool(Shape):
    """An elongated tool lying along x: a handle (-x) and a head (+x) of the accent colour.

    head: "bowl" (spoon), "blade" (knife, spatula), "bristles" (brush), "tines" (fork) or "cap"
    (pen, marker: the head continues the handle's cross-section). Grasped across the handle.
    """

    handle_length: float
    handle_w: float
    handle_t: float
    head: str
    head_length: float
    head_w: float
    head_t: float
    round_handle: bool = False

    @property
    def rolling(self) -> float:
        return 0.002 if self.round_handle else 0.0

    @property
    def _x0(self) -> float:
        return -(self.handle_length + self.head_length) / 2

    @property
    def height(self) -> float:
        return max(self.handle_t, self.head_t)

    @property
    def footprint_radius(self) -> float:
        half = (self.handle_length + self.head_length) / 2
        return float(np.hypot(half, max(self.handle_w, self.head_w) / 2)) + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (self._x0 + 0.55 * self.handle_length, 0.0, pinch_z(0.0, self.handle_t))

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2

    @property
    def grasp_width(self) -> float:
        return self.handle_w

    def parts(self) -> list[Part]:
        x0, hl, ht = self._x0, self.handle_length, self.handle_t
        xc = x0 + hl / 2
        if self.round_handle:
            r = ht / 2
            out = [Part("handle", CAPSULE, (r, hl / 2 - r), (xc, 0, r), _ALONG_X)]
        else:
            out = [Part("handle", BOX, (hl / 2, self.handle_w / 2, ht / 2), (xc, 0, ht / 2))]
        L, w, t, acc = self.head_length, self.head_w, self.head_t, self.accent_rgba
        x1 = x0 + hl + L / 2
        if self.head == "bowl":
            out.append(Part("head", ELLIPSOID, (L / 2, w / 2, t / 2), (x1, 0, t / 2), rgba=acc))
        elif self.head == "blade":
            out.append(Part("head", BOX, (L / 2, w / 2, t / 2), (x1, 0, t / 2), rgba=acc))
        elif self.head == "bristles":
            out += [Part("head", BOX, (L / 2, w / 2, t / 4), (x1, 0, 0.75 * t)),
                    Part("bristles", BOX, (0.45 * L, 0.42 * w, t / 4), (x1, 0, t / 4), rgba=acc)]
        elif self.head == "tines":
            neck = 0.4 * L
            out.append(Part("head", BOX, (neck / 2, w / 2, t / 2), (x0 + hl + neck / 2, 0, t / 2), rgba=acc))
            tl = L - neck
            out += [Part(f"tine{k}", BOX, (tl / 2, w / 14, t / 2), (x0 + hl + neck + tl / 2, y, t / 2), rgba=acc)
                    for k, y in enumerate(np.linspace(-w / 2 + w / 14, w / 2 - w / 14, 4))]
        else:   # cap
            r = ht / 2
            out.append(Part("head", CAPSULE, (r * 1.05, L / 2 - r), (x1, 0, r), _ALONG_X, acc))
        return out


@dataclass(frozen=True)
class Disc(Shape):
    """A flat disc with an optional raised rim and centre knob: plate, saucer, coaster, pot lid."""

    radius: float
    thickness: float
    rim_height: float = 0.0
    rim_width: float = 0.0
    knob_r: float = 0.0
    knob_h: float = 0.0

    @property
    def height(self) -> float:
        return self.thickness + max(self.rim_height, self.knob_h)

    @property
    def footprint_radius(self) -> float:
        return self.radius + 0.005

    @property
    def top_height(self) -> float:
        return self.thickness

    @property
    def top_radius(self) -> float:
        return self.radius - self.rim_width

    @property
    def grasp_point(self) -> tuple:
        return (0.0, 0.0, pinch_z(self.thickness, self.thickness + self.knob_h))

    @property
    def grasp_width(self) -> float:
        return 2 * self.knob_r

    def parts(self) -> list[Part]:
        out = disc("base", self.radius, 0.0, self.thickness)
        if self.rim_height:
            out += ring("rim", self.radius, self.rim_width, self.thickness, self.rim_height, n=24)
        if self.knob_h:
            out.append(Part("knob", CYLINDER, (self.knob_r, self.knob_h / 2), (0, 0, self.thickness + self.knob_h / 2),
                            rgba=self.accent_rgba))
        return out


@dataclass(frozen=True)
class Key(Shape):
    """A key lying flat: a square plastic bow (-x, side 2 bow_r) and a metal blade (+x) with teeth
    on its +y edge. Grasped across the bow."""

    bow_r: float
    bow_t: float
    blade_length: float
    blade_w: float
    blade_t: float
    teeth: tuple[float, ...]   # depth of each tooth (m), tip to bow

    @property
    def height(self) -> float:
        return self.bow_t

    @property
    def _x_bow(self) -> float:
        return -(2 * self.bow_r + self.blade_length) / 2 + self.bow_r

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.bow_r + self.blade_length / 2, self.bow_r)) + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (self._x_bow, 0.0, pinch_z(0.0, self.bow_t))

    @property
    def grasp_phi(self) -> float:
        return np.pi / 2

    @property
    def grasp_width(self) -> float:
        return 2 * self.bow_r

    def parts(self) -> list[Part]:
        xb, L, w, t = self._x_bow, self.blade_length, self.blade_w, self.blade_t
        x0 = xb + self.bow_r * 0.8
        out = [Part("bow", BOX, (self.bow_r, self.bow_r, self.bow_t / 2), (xb, 0, self.bow_t / 2)),
               Part("blade", BOX, (L / 2, w / 2, t / 2), (x0 + L / 2, 0, t / 2), rgba=self.accent_rgba)]
        pitch = 0.8 * L / len(self.teeth)
        out += [Part(f"tooth{k}", BOX, (pitch * 0.35, d / 2, t / 2), (x0 + L - (k + 0.7) * pitch, w / 2 + d / 2, t / 2),
                     rgba=self.accent_rgba) for k, d in enumerate(self.teeth)]
        return out


@dataclass(frozen=True)
class Shoe(Shape):
    """A shoe along x (toe at +x): sole, toe box and an open heel collar of three walls.

    Graspable by pinching the back wall of the collar (one finger inside the shoe)."""

    length: float
    width: float
    sole_t: float
    toe_h: float       # z of the toe box top
    collar_h: float    # z of the collar top
    wall: float

    @property
    def height(self) -> float:
        return self.collar_h

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.length, self.width)) / 2 + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (-self.length / 2 + self.wall / 2, 0.0, pinch_z(self.sole_t, self.collar_h))

    @property
    def grasp_width(self) -> float:
        return self.wall

    def parts(self) -> list[Part]:
        L, W, s, w = self.length, self.width, self.sole_t, self.wall
        toe_l, back_l = 0.6 * L, 0.4 * L
        th, ch = self.toe_h - s, self.collar_h - s
        xb = -L / 2 + back_l / 2
        return [Part("sole", BOX, (L / 2, W / 2, s / 2), (0, 0, s / 2), rgba=self.accent_rgba),
                Part("toe", BOX, (toe_l / 2, W / 2 - 0.003, th / 2), (L / 2 - toe_l / 2, 0, s + th / 2)),
                Part("heel", BOX, (w / 2, W / 2 - 0.003, ch / 2), (-L / 2 + w / 2, 0, s + ch / 2)),
                *(Part(f"side{k}", BOX, (back_l / 2, w / 2, ch / 2), (xb, sy * (W / 2 - 0.003 - w / 2), s + ch / 2))
                  for k, sy in enumerate((1, -1)))]
