"""Special-purpose categories for the rigid macro families (hang, push/pull, reorient, remove,
sharpen, light, swipe): registry `CATEGORIES`.

Object frame as everywhere: origin on the table under the object, z up; welded fixtures that an
interaction approaches from one side face +x (turned toward the robot). Sizes in metres, masses
in kg. Kinds:

* `Rider`: a welded base (a goal mat, a holder with a slot/hole/bin, or nothing but a marking)
  carrying a movable `item` child body on 3 slide + 1 ball joints (a free body that MuJoCo allows
  below a welded one): the pushed box, the pulled tray, the toast in its toaster. The item's frame
  starts on the base's origin lifted by `item_z` (its bottom face centre); its body is
  f"{label}/item". `footprint_*` cover the base and the item's whole path (`path`, signed along x).
* `Ring` (a loop in the object y-z plane with a grip tab on top), `HookRack` (a post with a
  horizontal peg along +x): hang.
* `Lying` (a can/bottle lying along x, its top toward -x): reorient.
* `Pencil` + `Sharpener` (a block with a vertical round hole), `Lighter` (handle along x, nozzle
  tip at `tip`) + `Candle` (wick at `wick`), `Card` + `CardReader` (a slot along y): the tools.
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import (BOX, CAPSULE, CYLINDER, SLIDE, Category, add_geom, quat_y,
                                  sample_rgba, topdown)
from mt3.sim.objects.shapes import pinch_z, ring

RGBA = tuple[float, float, float, float]
_ALONG_X, _ALONG_Y = quat_y(np.pi / 2), np.array([np.cos(np.pi / 4), np.sin(np.pi / 4), 0.0, 0.0])
GRIP = dict(friction=(1.2, 0.01, 0.001), condim=4)
BALL = mujoco.mjtJoint.mjJNT_BALL
HANDLE_OUT = 0.028   # m from an item's +x side to its handle bar's axis (room for a finger)


#: Turns a held tool's working frame (its axis or plane upright) to lie on the table: w_x -> z,
#: w_y -> -y, w_z -> x.
_LAY = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])


def _pose(R, t) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = R, t
    return T


def _work_body(body, prefix: str, T_obj_work: np.ndarray):
    """A child body fixed at T_obj_work: a held tool's geometry is built in its working frame
    (upright: what the families script) while the object frame is how it rests on the table."""
    b = body.add_body()
    b.name = f"{prefix}work"
    b.pos = T_obj_work[:3, 3].copy()
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, T_obj_work[:3, :3].flatten())
    b.quat = q
    return b


class Held:
    """Mixin of held tools: `work` (4, 4) T_obj_work, the working frame in the resting object
    frame; `work_grasp` T_work_tcp, how the tool is held; `hold_pose` = work @ work_grasp."""

    @property
    def hold_pose(self) -> np.ndarray:
        return self.work @ self.work_grasp


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


def _shell(body, prefix: str, name: str, sx: float, sy: float, depth: float, ox: float, oy: float,
           round_: bool, rgba) -> None:
    """A welded block sx x sy x depth with a blind opening ox x oy (or round, diameter ox) from the
    top down to 5 mm above the table: floor + walls."""
    add_geom(body, f"{prefix}{name}_floor", BOX, (sx / 2, sy / 2, 0.0025), (0, 0, 0.0025), rgba)
    h, z = (depth - 0.005) / 2, 0.005 + (depth - 0.005) / 2
    if round_:
        add_geom(body, f"{prefix}{name}_outer", BOX, (sx / 2, sy / 2, 0.001), (0, 0, depth - 0.001), rgba,
                 contype=0, conaffinity=0)
        for k, q in enumerate(ring(f"{name}_wall", ox / 2 + 0.006, 0.006, 0.005, depth - 0.005, n=12)):
            add_geom(body, f"{prefix}{q.name}", BOX, q.size, q.pos, rgba, quat=q.quat)
        return
    wx, wy = (sx - ox) / 2, (sy - oy) / 2
    for k, s in enumerate((1, -1)):
        add_geom(body, f"{prefix}{name}_x{k}", BOX, (wx / 2, sy / 2, h), (s * (ox / 2 + wx / 2), 0, z), rgba)
        add_geom(body, f"{prefix}{name}_y{k}", BOX, (ox / 2, wy / 2, h), (0, s * (oy / 2 + wy / 2), z), rgba)


# --------------------------------------------------------------------------- riders
@dataclass(frozen=True)
class Rider:
    """A movable item on/in a welded base (see module doc).

    base: "mat" (a 1 mm goal mat with the goal zone drawn at x = `path`), "slot"/"bin" (a block
    with a rectangular opening ox x oy, `depth` tall) or "hole" (round opening, diameter ox).
    item: "box" (ix x iy x iz) or "rod" (radius ix, length iz), `handle` (> 0: a bar of that
    radius on the item's +x side, HANDLE_OUT out, at `handle_z`) -- the item frame: origin at its
    bottom face centre.
    """

    base: str
    sx: float
    sy: float
    depth: float
    ox: float
    oy: float
    item: str
    ix: float
    iy: float
    iz: float
    item_mass: float
    item_friction: float
    rgba: RGBA
    item_rgba: RGBA
    path: float = 0.0
    handle: float = 0.0

    @property
    def item_z(self) -> float:
        return 0.005 if self.base in ("slot", "bin", "hole") else 0.0

    @property
    def height(self) -> float:
        return max(self.depth, self.item_z + self.iz)

    @property
    def rim(self) -> float:
        """z of the base's top (the container's rim; 0 for a mat)."""
        return self.depth

    @property
    def footprint_center(self) -> tuple:
        return (self.path / 2, 0.0)

    @property
    def footprint_radius(self) -> float:
        item = float(np.hypot(self.ix, self.iy)) / (1 if self.item == "rod" else 2)
        item += (HANDLE_OUT + 0.01) * bool(self.handle)
        return max(float(np.hypot(self.sx, self.sy)) / 2, item + abs(self.path) / 2) + 0.01

    @property
    def handle_z(self) -> float:
        """z of the handle bar's axis (item frame): 2 cm over the item's top, so that the open inner
        finger clears the item on the way down (and the fingertips the table)."""
        return max(self.iz + 0.02, 0.032)

    @property
    def grasp_pose(self) -> np.ndarray:
        """(4, 4) T_obj_tcp (base frame, item at its start) of a top-down pinch: the handle bar
        (fingers across x) if any, else the part of the item above the rim, across its narrow side."""
        if self.handle:
            return topdown((self.ix / 2 + HANDLE_OUT, 0.0, self.item_z + self.handle_z + 0.004), 0.0)
        top = self.item_z + self.iz
        z = pinch_z(max(self.rim, self.item_z), top) if self.base != "bin" else pinch_z(self.item_z, top)
        z = max(z, self.rim + 0.024) if self.base != "bin" else top - 0.015   # fingertips clear rim / floor
        narrow_y = self.item == "box" and self.iy < self.ix
        return topdown((0.0, 0.0, z), np.pi / 2 if narrow_y else 0.0)

    @property
    def grasp_width(self) -> float:
        return 2 * self.handle if self.handle else (2 * self.ix if self.item == "rod" else min(self.ix, self.iy))


def build_rider(body: mujoco.MjsBody, prefix: str, p: Rider) -> None:
    if p.base == "mat":
        add_geom(body, f"{prefix}mat", BOX, (p.sx / 2, p.sy / 2, 0.0005), (p.path / 2, 0, 0.0005),
                 (0.85, 0.85, 0.8, 1), contype=0, conaffinity=0)
        if p.path < 0:   # push: the goal zone, drawn on the mat
            add_geom(body, f"{prefix}goal", BOX, (0.025, 0.03, 0.0006), (p.path, 0, 0.0006), p.rgba,
                     contype=0, conaffinity=0)
    else:
        _shell(body, prefix, "base", p.sx, p.sy, p.depth, p.ox, p.oy, p.base == "hole", p.rgba)
    item = body.add_body()
    item.name = f"{prefix}item"
    item.pos = np.array([0.0, 0.0, p.item_z + 0.0005])
    for k, axis in enumerate(np.eye(3)):
        j = item.add_joint()
        j.name, j.type, j.axis = f"{prefix}item_{'xyz'[k]}", SLIDE, axis
    j = item.add_joint()
    j.name, j.type = f"{prefix}item_rot", BALL
    kw = dict(mass=p.item_mass, friction=(p.item_friction, 0.01, 0.001), condim=4)
    if p.item == "rod":
        add_geom(item, f"{prefix}item_body", CYLINDER, (p.ix, p.iz / 2), (0, 0, p.iz / 2), p.item_rgba, **kw)
    else:
        add_geom(item, f"{prefix}item_body", BOX, (p.ix / 2, p.iy / 2, p.iz / 2), (0, 0, p.iz / 2), p.item_rgba, **kw)
    if p.handle:
        hz, hx, hy = p.handle_z, p.ix / 2 + HANDLE_OUT, min(0.035, p.iy / 3)
        add_geom(item, f"{prefix}handle", CAPSULE, (p.handle, hy), (hx, 0, hz), p.item_rgba,
                 quat=_ALONG_Y, mass=0.02, **GRIP)
        lo = min(hz, 0.5 * p.iz)   # the arms: posts from the item's side up to the bar
        for k, s in enumerate((1, -1)):
            add_geom(item, f"{prefix}handle_arm{k}", BOX, (HANDLE_OUT / 2, p.handle, (hz - lo) / 2 + p.handle),
                     (p.ix / 2 + HANDLE_OUT / 2, s * (hy + p.handle), (hz + lo) / 2), p.item_rgba, mass=0.01)


def _rider(base, item, sizes: dict, density, friction, **fixed):
    """A Rider sampler: `sizes` maps field -> (lo, hi) or a callable(drawn) -> value."""
    def sample(rng):
        v = {}
        for key, spec in sizes.items():
            v[key] = spec(v) if callable(spec) else _u(rng, *spec) if isinstance(spec, tuple) else spec
        vol = (np.pi * v["ix"] ** 2 if item == "rod" else v["ix"] * v["iy"]) * v["iz"]
        return Rider(base=base, item=item, item_mass=float(density * vol), item_friction=friction,
                     rgba=sample_rgba(rng), item_rgba=sample_rgba(rng), **fixed, **v)
    return sample


def _holder(base, item, outer, item_sizes, density, friction=0.7):
    """A remove fixture: opening = item + clearance, walls around it, the item sticking out."""
    (c, wall, depth) = outer

    def sizes():
        s = dict(item_sizes)
        s["depth"] = depth
        s["ox"] = lambda v: (2 * v["ix"] if item == "rod" else v["ix"]) + c
        s["oy"] = lambda v: (2 * v["ix"] if item == "rod" else v["iy"]) + c
        s["sx"] = lambda v: v["ox"] + 2 * wall
        s["sy"] = lambda v: v["oy"] + 2 * wall
        return s
    return _rider(base, item, sizes(), density, friction)


# --------------------------------------------------------------------------- hang
@dataclass(frozen=True)
class Ring(Held):
    """Working frame: a loop of centre radius R and tube radius r in the y-z plane (normal x), its
    bottom at the origin, with a grip tab (tw wide along y, 2r thick along x, th tall) on top.
    At rest it lies flat, the loop centred over the object origin, the tab toward +x."""

    R: float
    r: float
    tw: float
    th: float
    rgba: RGBA
    mass: float = 0.03

    @property
    def centre_z(self) -> float:
        return self.R + self.r

    @property
    def tab_top(self) -> float:
        return 2 * (self.R + self.r) + self.th

    @property
    def height(self) -> float:
        return 2 * self.r

    @property
    def footprint_radius(self) -> float:
        return self.R + self.r + self.th + 0.005

    @property
    def work(self) -> np.ndarray:
        return _pose(_LAY, (0.0, 0.0, self.r)) @ _pose(np.eye(3), (0.0, 0.0, -self.centre_z))

    @property
    def work_grasp(self) -> np.ndarray:
        """Pads on the tab's upper part, fingers closing along x (across its thickness)."""
        return topdown((0.0, 0.0, self.tab_top - 0.011), 0.0)


def build_ring(body, prefix: str, p: Ring) -> None:
    body = _work_body(body, prefix, p.work)
    n = 12
    seg = p.R * np.tan(np.pi / n) + p.r * 0.3
    for k in range(n):
        a = 2 * np.pi * k / n
        pos = (0.0, p.R * np.cos(a), p.centre_z + p.R * np.sin(a))
        quat = (np.cos((a) / 2), np.sin(a / 2), 0.0, 0.0)   # capsule (z) tangent to the loop in y-z
        add_geom(body, f"{prefix}loop{k}", CAPSULE, (p.r, seg), pos, p.rgba, quat=quat, mass=p.mass / (n + 2),
                 friction=(1.0, 0.02, 0.01), condim=6)   # rolling friction: a hung ring stops swinging
    top = 2 * p.centre_z
    add_geom(body, f"{prefix}tab", BOX, (p.r, p.tw / 2, p.th / 2 + p.r / 2), (0, 0, top + p.th / 2 - p.r / 2),
             p.rgba, mass=2 * p.mass / (n + 2), **GRIP)


@dataclass(frozen=True)
class HookRack:
    """Base plate, a post at the origin and a horizontal peg along +x at height `peg_z` ending in a
    knob; the hook geoms are f"{label}/peg" and f"{label}/knob"."""

    base_half: float
    post_h: float
    peg_z: float
    peg_len: float
    peg_r: float
    rgba: RGBA

    @property
    def height(self) -> float:
        return self.post_h

    @property
    def footprint_radius(self) -> float:
        return max(self.base_half * 1.42, self.peg_len + 0.02) + 0.01

    @property
    def hook_geoms(self) -> tuple[str, ...]:
        return ("peg", "knob")


def sample_rack(rng) -> HookRack:
    peg_z = _u(rng, 0.16, 0.2)
    return HookRack(base_half=_u(rng, 0.05, 0.07), post_h=peg_z + _u(rng, 0.03, 0.06), peg_z=peg_z,
                    peg_len=_u(rng, 0.08, 0.1), peg_r=_u(rng, 0.004, 0.006), rgba=sample_rgba(rng))


def build_rack(body, prefix: str, p: HookRack) -> None:
    add_geom(body, f"{prefix}base", BOX, (p.base_half, p.base_half, 0.006), (0, 0, 0.006), p.rgba)
    add_geom(body, f"{prefix}post", CYLINDER, (0.012, p.post_h / 2), (0, 0, p.post_h / 2), p.rgba)
    add_geom(body, f"{prefix}peg", CAPSULE, (p.peg_r, p.peg_len / 2), (p.peg_len / 2 + 0.012, 0, p.peg_z), p.rgba,
             quat=_ALONG_X, friction=(0.8, 0.01, 0.001))
    add_geom(body, f"{prefix}knob", CAPSULE, (p.peg_r, 0.006), (p.peg_len + 0.012, 0, p.peg_z + 0.006), p.rgba)


# --------------------------------------------------------------------------- reorient
@dataclass(frozen=True)
class Lying:
    """A cylinder (radius, length; a neck of `neck` length at 0.45 radius) lying along x with its
    axis at z = radius, its bottom face at x = +length/2 and its top toward -x."""

    radius: float
    length: float
    neck: float
    mass: float
    rgba: RGBA

    @property
    def height(self) -> float:
        return 2 * self.radius

    @property
    def footprint_radius(self) -> float:
        return self.length / 2 + self.neck + 0.01

    @property
    def grasp_pose(self) -> np.ndarray:
        """Across the body near its top end, fingers closing along y."""
        return topdown((self.grasp_x, 0.0, self.radius), np.pi / 2)

    @property
    def grasp_x(self) -> float:
        """x of the grasp: 3.5 cm in from the top end (toward -x)."""
        return -self.length / 2 + 0.035

    @property
    def grasp_width(self) -> float:
        return 2 * self.radius


def _lying(radius, length, neck, density):
    def sample(rng) -> Lying:
        r, L, n = _u(rng, *radius), _u(rng, *length), _u(rng, *neck) if neck else 0.0
        return Lying(r, L, n, float(density * np.pi * r * r * L), sample_rgba(rng))
    return sample


def build_lying(body, prefix: str, p: Lying) -> None:
    kw = dict(GRIP, friction=(0.9, 0.01, 0.002), condim=6)
    add_geom(body, f"{prefix}body", CYLINDER, (p.radius, p.length / 2), (0, 0, p.radius), p.rgba, quat=_ALONG_X,
             mass=p.mass, **kw)
    if p.neck:
        add_geom(body, f"{prefix}neck", CYLINDER, (0.45 * p.radius, p.neck / 2),
                 (-p.length / 2 - p.neck / 2, 0, p.radius), p.rgba, quat=_ALONG_X, mass=0.02, **kw)


# --------------------------------------------------------------------------- tools
@dataclass(frozen=True)
class Pencil(Held):
    """Working frame: a rod (radius, length) along z, its tip at the origin (a tapered capsule),
    held 3 cm from its end. At rest it lies along x, centred over the origin, tip toward -x."""

    radius: float
    length: float
    rgba: RGBA
    mass: float = 0.006

    @property
    def height(self) -> float:
        return 2 * self.radius

    @property
    def footprint_radius(self) -> float:
        return self.length / 2 + 0.005

    @property
    def work(self) -> np.ndarray:
        return _pose(_LAY, (-self.length / 2, 0.0, self.radius))

    @property
    def work_grasp(self) -> np.ndarray:
        return topdown((0.0, 0.0, self.length - 0.03), 0.0)

    @property
    def grasp_pose(self) -> np.ndarray:
        """A top-down pinch across the lying pencil's middle, the pads' centre 1 cm up."""
        return topdown((0.0, 0.0, 0.01), np.pi / 2)

    @property
    def grasp_width(self) -> float:
        return 2 * self.radius


def build_pencil(body, prefix: str, p: Pencil) -> None:
    body = _work_body(body, prefix, p.work)
    half = (p.length - 0.012) / 2
    add_geom(body, f"{prefix}shaft", CYLINDER, (p.radius, half), (0, 0, 0.012 + half),
             p.rgba, mass=p.mass, friction=(1.2, 0.01, 0.002), condim=6)
    add_geom(body, f"{prefix}tip", CAPSULE, (p.radius * 0.5, 0.004), (0, 0, p.radius * 0.5 + 0.004),
             (0.85, 0.7, 0.5, 1), mass=0.0005)


@dataclass(frozen=True)
class Sharpener:
    """A block (half sizes hx, hy, height) with a vertical round hole of `hole_r` at the origin
    from the top down to `floor`."""

    hx: float
    hy: float
    height: float
    hole_r: float
    floor: float
    rgba: RGBA

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.hx, self.hy)) + 0.01

    @property
    def depth(self) -> float:
        return self.height - self.floor


def build_sharpener(body, prefix: str, p: Sharpener) -> None:
    add_geom(body, f"{prefix}floor", BOX, (p.hx, p.hy, p.floor / 2), (0, 0, p.floor / 2), p.rgba)
    h = p.height - p.floor
    for q in ring("wall", p.hole_r + 0.004, 0.004, p.floor, h, n=12):
        add_geom(body, f"{prefix}{q.name}", BOX, q.size, q.pos, p.rgba, quat=q.quat)
    o = p.hole_r + 0.008
    for k, s in enumerate((1, -1)):   # the block around the ring
        z = p.floor + h / 2
        add_geom(body, f"{prefix}side_x{k}", BOX, ((p.hx - o) / 2, p.hy, h / 2), (s * (o + p.hx) / 2, 0, z), p.rgba)
        add_geom(body, f"{prefix}side_y{k}", BOX, (o, (p.hy - o) / 2, h / 2), (0, s * (o + p.hy) / 2, z), p.rgba)


@dataclass(frozen=True)
class Lighter:
    """A utility lighter along +x: a handle box (0..hl long, hw wide, ht tall) and a nozzle rod of
    length nl and radius 4 mm from its front; `tip` is the nozzle's end (object frame)."""

    hl: float
    hw: float
    ht: float
    nl: float
    rgba: RGBA
    mass: float = 0.06

    @property
    def tip(self) -> np.ndarray:
        return np.array([self.hl + self.nl, 0.0, 0.7 * self.ht])

    @property
    def height(self) -> float:
        return self.ht

    @property
    def footprint_radius(self) -> float:
        return (self.hl + self.nl) / 2 + 0.01

    @property
    def grasp_pose(self) -> np.ndarray:
        return topdown((0.4 * self.hl, 0.0, pinch_z(0.0, self.ht)), np.pi / 2)

    @property
    def grasp_width(self) -> float:
        return self.hw


def build_lighter(body, prefix: str, p: Lighter) -> None:
    add_geom(body, f"{prefix}handle", BOX, (p.hl / 2, p.hw / 2, p.ht / 2), (p.hl / 2, 0, p.ht / 2), p.rgba,
             mass=p.mass * 0.8, **GRIP)
    add_geom(body, f"{prefix}nozzle", CYLINDER, (0.004, p.nl / 2), (p.hl + p.nl / 2, 0, 0.7 * p.ht), (0.6, 0.6, 0.6, 1),
             quat=_ALONG_X, mass=p.mass * 0.2)


@dataclass(frozen=True)
class Candle:
    """A candle (radius, body height) in an optional glass jar (drawn only); wick at `wick`."""

    radius: float
    body_h: float
    cup: bool
    rgba: RGBA
    mass: float = 0.1

    @property
    def wick(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.body_h + 0.008])

    @property
    def height(self) -> float:
        return self.body_h + 0.012

    @property
    def footprint_radius(self) -> float:
        return self.radius + 0.008


def build_candle(body, prefix: str, p: Candle) -> None:
    add_geom(body, f"{prefix}wax", CYLINDER, (p.radius, p.body_h / 2), (0, 0, p.body_h / 2), p.rgba, mass=p.mass)
    if p.cup:
        add_geom(body, f"{prefix}jar", CYLINDER, (p.radius + 0.003, p.body_h / 2 - 0.001), (0, 0, p.body_h / 2 - 0.001),
                 (0.75, 0.8, 0.85, 0.5), contype=0, conaffinity=0, mass=0.0)
    add_geom(body, f"{prefix}wick", CYLINDER, (0.0012, 0.006), (0, 0, p.body_h + 0.006), (0.1, 0.1, 0.1, 1),
             contype=0, conaffinity=0, mass=0.0)


@dataclass(frozen=True)
class Card(Held):
    """Working frame: the card standing on its long edge, the edge's centre at the origin, lx along
    x, t thick (y), lz tall, held by its top edge. At rest it lies flat, centred over the origin."""

    lx: float
    t: float
    lz: float
    rgba: RGBA
    mass: float = 0.006

    @property
    def height(self) -> float:
        return self.t

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.lx, self.lz)) / 2 + 0.005

    @property
    def work(self) -> np.ndarray:
        return _pose(np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]]), (0.0, self.lz / 2, self.t / 2))

    @property
    def work_grasp(self) -> np.ndarray:
        return topdown((0.0, 0.0, self.lz - 0.008), np.pi / 2)


def build_card(body, prefix: str, p: Card) -> None:
    body = _work_body(body, prefix, p.work)
    add_geom(body, f"{prefix}card", BOX, (p.lx / 2, p.t / 2, p.lz / 2), (0, 0, p.lz / 2), p.rgba, mass=p.mass, **GRIP)


@dataclass(frozen=True)
class CardReader:
    """A block (length ly along y, width 2 hx, height) with a slot of half width `slot_half`
    along y through it, from the top down to `slot_floor`."""

    ly: float
    hx: float
    height: float
    slot_half: float
    slot_floor: float
    rgba: RGBA

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.ly / 2, self.hx)) + 0.01


def build_reader(body, prefix: str, p: CardReader) -> None:
    add_geom(body, f"{prefix}floor", BOX, (p.hx, p.ly / 2, p.slot_floor / 2), (0, 0, p.slot_floor / 2), p.rgba)
    h = p.height - p.slot_floor
    w = (p.hx - p.slot_half) / 2
    for k, s in enumerate((1, -1)):
        add_geom(body, f"{prefix}side{k}", BOX, (w, p.ly / 2, h / 2), (s * (p.slot_half + w), 0, p.slot_floor + h / 2),
                 p.rgba)


def _mk(cls, **ranges):
    def sample(rng):
        v = {k: (_u(rng, *r) if isinstance(r, tuple) else r) for k, r in ranges.items()}
        return cls(rgba=sample_rgba(rng), **v)
    return sample


_REMOVE = {   # remove fixtures: (base, item, (clearance, wall, depth), item ranges, item density)
    "toaster": ("slot", "box", (0.006, 0.03, 0.085), dict(ix=(0.09, 0.11), iy=(0.012, 0.016), iz=(0.115, 0.125)), 250),
    "knife_block": ("slot", "box", (0.004, 0.03, 0.13), dict(ix=(0.02, 0.028), iy=(0.012, 0.016),
                                                                   iz=(0.17, 0.19)), 900),
    "card_holder": ("slot", "box", (0.003, 0.02, 0.04), dict(ix=(0.08, 0.09), iy=(0.004, 0.006),
                                                                   iz=(0.075, 0.08)), 1200),
    "pen_stand": ("hole", "rod", (0.005, 0.02, 0.07), dict(ix=(0.005, 0.0075), iy=(0.0, 0.0), iz=(0.11, 0.13)), 1100),
    "test_tube_rack": ("hole", "rod", (0.004, 0.02, 0.06), dict(ix=(0.007, 0.012), iy=(0.0, 0.0), iz=(0.1, 0.12)), 1200),
    "battery_charger": ("slot", "rod", (0.003, 0.02, 0.03), dict(ix=(0.0065, 0.0095), iy=0.0,
                                                                       iz=(0.065, 0.07)), 2500),
    "bud_vase": ("hole", "rod", (0.01, 0.025, 0.1), dict(ix=(0.008, 0.012), iy=(0.0, 0.0), iz=(0.15, 0.17)), 700),
    "toy_bin": ("bin", "box", (0.12, 0.01, 0.08), dict(ix=(0.04, 0.05), iy=(0.04, 0.05), iz=(0.04, 0.05)), 600),
}
_REMOVE_ITEM = {"toaster": "toast", "knife_block": "knife", "card_holder": "card", "pen_stand": "pen",
                "test_tube_rack": "test tube", "battery_charger": "battery", "bud_vase": "flower",
                "toy_bin": "block"}


def _push(item, path, sizes, density, friction, handle=0.0):
    s = dict(sizes, depth=0.0, ox=0.0, oy=0.0)
    s["sx"] = lambda v: abs(path) + v["ix"] + 0.06
    s["sy"] = lambda v: v["iy"] + 0.06 if item == "box" else 2 * v["ix"] + 0.06
    return _rider("mat", item, s, density, friction, path=path, handle=handle)


_FIX, _W = dict(free=False, faces_robot=True), dict(free=False)
CATEGORIES: dict[str, Category] = {c.name: c for c in (
    Category("hook_rack", sample_rack, build_rack, **_FIX),
    Category("ring", _mk(Ring, R=(0.025, 0.032), r=(0.003, 0.0045), tw=(0.02, 0.03), th=(0.035, 0.04)), build_ring),
    Category("key_ring", _mk(Ring, R=(0.022, 0.026), r=(0.0025, 0.003), tw=(0.025, 0.035), th=(0.035, 0.04),
                             mass=0.015), build_ring),
    Category("lying_bottle", _lying((0.03, 0.036), (0.15, 0.19), (0.03, 0.05), 150), build_lying,
             faces_robot=True, tags=frozenset({"graspable"})),
    Category("lying_can", _lying((0.026, 0.034), (0.1, 0.125), None, 300), build_lying, faces_robot=True,
             tags=frozenset({"graspable"})),
    Category("pencil", _mk(Pencil, radius=(0.0035, 0.0042), length=(0.15, 0.19)), build_pencil,
             tags=frozenset({"graspable"})),
    Category("sharpener", _mk(Sharpener, hx=(0.025, 0.035), hy=(0.02, 0.03), height=(0.045, 0.06), hole_r=0.006,
                              floor=(0.01, 0.015)), build_sharpener, **_W),
    Category("lighter", _mk(Lighter, hl=(0.09, 0.12), hw=(0.018, 0.024), ht=(0.03, 0.04), nl=(0.1, 0.13)),
             build_lighter, tags=frozenset({"graspable"})),
    Category("pillar_candle", _mk(Candle, radius=(0.025, 0.04), body_h=(0.06, 0.12), cup=False), build_candle),
    Category("jar_candle", _mk(Candle, radius=(0.035, 0.045), body_h=(0.07, 0.1), cup=True), build_candle),
    Category("card", _mk(Card, lx=(0.075, 0.095), t=(0.0015, 0.002), lz=(0.05, 0.056)), build_card),
    Category("card_reader", _mk(CardReader, ly=(0.09, 0.12), hx=(0.03, 0.04), height=(0.05, 0.06),
                                slot_half=(0.0045, 0.0055), slot_floor=(0.015, 0.02)), build_reader, **_FIX),
    Category("box", _push("box", -0.125, dict(ix=(0.05, 0.07), iy=(0.05, 0.07), iz=(0.05, 0.08)), 300, 0.5),
             build_rider, **_FIX),
    Category("shoebox", _push("box", -0.125, dict(ix=(0.09, 0.12), iy=(0.16, 0.2), iz=(0.08, 0.1)), 150, 0.5),
             build_rider, **_FIX),
    Category("serving_tray", _push("box", 0.14, dict(ix=(0.14, 0.18), iy=(0.2, 0.26), iz=(0.02, 0.03)), 350, 0.5,
                                   handle=0.005), build_rider, **_FIX),
    Category("crate", _push("box", 0.14, dict(ix=(0.1, 0.14), iy=(0.14, 0.18), iz=(0.04, 0.06)), 200, 0.4,
                            handle=0.006), build_rider, **_FIX),
    *(Category(name, _holder(b, i, outer, sizes, dens), build_rider, **_FIX)
      for name, (b, i, outer, sizes, dens) in _REMOVE.items()),
)}
