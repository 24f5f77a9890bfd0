"""Categories for the particle families (pour, scoop, fill, wash, stir): registry `CATEGORIES`.

Object frame as everywhere: origin on the table under the object, z up; metres, kg.

* Particles ("grains": the stand-in for cereal, sugar and water) are small rigid spheres, each a
  child body of the object on three slide joints (MuJoCo allows free joints only on top-level
  bodies; three slides give a free point mass -- the grains slide and collide but do not spin).
  Grain k of an object labelled L is the body and geom f"{L}/grain{k}".
* `Filled`: a container of another category (`inner`, every other attribute delegated to it)
  holding `n` grains, stacked at build time in a lattice over its inner floor (or heaped off
  centre): the pour sources (a cup or a carton of cereal, a jug of water) and the scoop's sugar
  bowl (wide and low, its heap toward +x). Grains slide with friction 0.3 on anything (their
  geoms have contact priority).
* `Sink`: a welded basin with a faucet whose spout (at `spout`, object frame) pours a stream of
  `n_drops` grains; they start parked below the table (weightless, colliding with nothing) and
  `mt3.sim.stream.Stream` releases and recycles them. `spout_z` and `reach` are sized to the held
  object by the families' `fit`.
* `Teaspoon` (a pencil-like rod with a small bowl at its tip, held upright: stir) and `Scoop`
  (an open-fronted flat scoop with a raised handle: scoop).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import mujoco
import numpy as np

from mt3.sim.objects import bowl, rigid_library
from mt3.sim.objects.base import BOX, CAPSULE, CYLINDER, SLIDE, SPHERE, Category, add_geom, sample_rgba, topdown
from mt3.sim.objects.special_library import Held, Pencil, _u, _work_body

RGBA = tuple[float, float, float, float]
#: Grains slide at 0.3 (cereal, sugar, drops on glazed ware) whatever they touch: their geoms have
#: priority, so their friction and contact parameters win over the other geom's (MuJoCo otherwise
#: takes the larger friction: a 0.7 cup wall would hold grains until it tilts 35 deg past vertical).
GRAIN_FRICTION, GRAIN_PRIORITY = (0.3, 0.005, 0.0001), 1
GRAIN_GAP = 0.001        # m between lattice neighbours at build time
#: Stiff grain contacts (time constant 4 ms = 2 physics steps, weighted 10:1 over the other geom's
#: solref): with the default 20 ms a grain falling at 2 m/s sinks ~4 cm into what it lands on --
#: through a 1 cm bowl floor.
GRAIN_SOLREF, GRAIN_SOLMIX = (0.004, 1.0), 10.0
PARK_Z = -0.12           # m: parked drops wait this far below the sink's origin (under the table top)


def grain_body(body: mujoco.MjsBody, name: str, pos, radius: float, mass: float, rgba, parked: bool = False):
    """A grain child body `name` at `pos` (parent frame) on three slides; a parked one is weightless
    and collides with nothing until `mt3.sim.stream.Stream` releases it."""
    b = body.add_body()
    b.name, b.pos = name, np.asarray(pos, float)
    for k, axis in enumerate(np.eye(3)):
        j = b.add_joint()
        j.name, j.type, j.axis = f"{name}_{'xyz'[k]}", SLIDE, axis
    g = add_geom(b, name, SPHERE, (radius,), rgba=rgba, mass=mass, friction=GRAIN_FRICTION, condim=3)
    g.solref, g.solmix, g.priority = GRAIN_SOLREF, GRAIN_SOLMIX, GRAIN_PRIORITY
    if parked:
        b.gravcomp = 1.0
        g.contype = g.conaffinity = 0
    return b


def lattice(n: int, radius: float, r_free: float, z0: float) -> np.ndarray:
    """(n, 3) grain centres: square-lattice layers in the disc of radius `r_free` (less one grain),
    from z0 (the inner floor) up; odd layers are shifted by half a step (they nest in the hollows
    of the layer below) and keep only their points inside the disc."""
    step = 2 * radius + GRAIN_GAP
    lim = r_free - radius - GRAIN_GAP
    m = int(lim / step) + 1
    pts: list[tuple[float, float, float]] = []
    for j in range(n):            # at most n layers (a disc too small for two grains: one each)
        o = (j % 2) * step / 2
        k = np.arange(-m, m + 1) * step + o
        xy = [(x, y) for x in k for y in k if np.hypot(x, y) <= lim] or [(0.0, 0.0)]
        pts += [(x, y, z0 + radius + GRAIN_GAP + j * step) for x, y in xy]
        if len(pts) >= n:
            break
    return np.array(pts[:n])


# --------------------------------------------------------------------------- filled containers
@dataclass(frozen=True)
class Filled:
    """A container (`inner`: params of `base`, a category with the container tag) holding `n`
    grains of `grain_r` (mass `grain_mass` each) heaped within `heap` x its inner radius of a
    centre `heap_x` x its inner radius toward +x."""

    inner: Any
    base: str
    n: int
    grain_r: float
    grain_mass: float
    grain_rgba: RGBA
    heap: float = 1.0
    heap_x: float = 0.0

    def __getattr__(self, name: str):
        if name in ("inner", "base") or name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.inner, name)

    @property
    def grains(self) -> tuple[str, ...]:
        """Body-name suffixes of the grains (f"{label}/{suffix}")."""
        return tuple(f"grain{k}" for k in range(self.n))

    @property
    def grain_positions(self) -> np.ndarray:
        """(n, 3) where the grains start (object frame)."""
        r = self.inner.inner_radius
        return lattice(self.n, self.grain_r, self.heap * r, self.inner.floor_height) + [self.heap_x * r, 0.0, 0.0]


def filled(base: str, n: int, grain_r: tuple[float, float], density: float, hue: tuple[float, float],
           heap: float = 1.0, heap_x: float = 0.0, sample_base=None):
    """A `Filled` sampler: an instance of `base` (drawn by `sample_base`, by default the base
    category's own sampler) with n grains of radius in `grain_r`."""
    import colorsys

    sample_base = sample_base or (bowl.sample if base == "bowl" else rigid_library.sampler(base))

    def sample(rng):
        inner = sample_base(rng)
        r = _u(rng, *grain_r)
        rgb = colorsys.hsv_to_rgb(_u(rng, *hue) % 1.0, _u(rng, 0.1, 0.5), _u(rng, 0.8, 0.98))
        return Filled(inner, base, n, r, float(density * 4 / 3 * np.pi * r ** 3), (*rgb, 1.0), heap, heap_x)
    return sample


def wide_bowl(rng) -> bowl.BowlParams:
    """A wide, low, nearly straight-walled bowl (the sugar bowl: room for a scoop beside its heap)."""
    import dataclasses

    return dataclasses.replace(bowl.sample(rng), inner_radius=_u(rng, 0.095, 0.105), wall_height=_u(rng, 0.035, 0.045),
                               flare=_u(rng, 0.0, 0.15))


def grain_holder(body, prefix: str):
    """A child body for grains: MuJoCo drops contacts between a body and its parent's weld group,
    so grains hung directly below a free container would fall through it. The holder has its own
    (locked: a slide limited to +-0.1 mm) joint, which makes it a weld group of its own."""
    h = body.add_body()
    h.name = f"{prefix}grains"
    j = h.add_joint()
    j.name, j.type, j.axis, j.limited, j.range = f"{prefix}grains_lock", SLIDE, (0, 0, 1), True, (-1e-4, 1e-4)
    j.armature = 0.01
    add_geom(h, f"{prefix}grains_holder", SPHERE, (0.002,), mass=0.002, contype=0, conaffinity=0, rgba=(0, 0, 0, 0))
    return h


def build_filled(body, prefix: str, p: Filled) -> None:
    (bowl.build if p.base == "bowl" else rigid_library.build)(body, prefix, p.inner)
    holder = grain_holder(body, prefix)
    for k, pos in enumerate(p.grain_positions):
        grain_body(holder, f"{prefix}grain{k}", pos, p.grain_r, p.grain_mass, p.grain_rgba)


# --------------------------------------------------------------------------- sink with a running tap
@dataclass(frozen=True)
class Sink:
    """A basin (sx x sy, walls `wall_h` tall, floor `floor` thick) centred on the origin, and a
    faucet: a column at x = -reach rising to `spout_z`, an arm along +x to the spout over the
    origin. The stream falls from `spout` (object frame): `n_drops` grains of `drop_r`."""

    sx: float
    sy: float
    wall_h: float
    reach: float
    spout_z: float
    drop_r: float
    rgba: RGBA
    n_drops: int = 24
    floor: float = 0.01
    faucet_rgba: RGBA = (0.75, 0.77, 0.8, 1.0)

    @property
    def height(self) -> float:
        return self.spout_z + 0.02

    @property
    def footprint_radius(self) -> float:
        return float(np.hypot(self.sx, self.sy)) / 2 + 0.01

    @property
    def spout(self) -> np.ndarray:
        """(3,) where drops leave the spout (object frame): just below its mouth."""
        return np.array([0.0, 0.0, self.spout_z - 0.012 - self.drop_r])

    @property
    def drain_z(self) -> float:
        """z below which a drop has reached the basin (or the table): it drains."""
        return self.floor + 1.5 * self.drop_r

    @property
    def drops(self) -> tuple[str, ...]:
        return tuple(f"drop{k}" for k in range(self.n_drops))

    @property
    def park(self) -> np.ndarray:
        return np.array([0.0, 0.0, PARK_Z])


def sample_sink(rng) -> Sink:
    reach = _u(rng, 0.12, 0.15)
    return Sink(sx=2 * reach + _u(rng, 0.06, 0.1), sy=_u(rng, 0.3, 0.38), wall_h=_u(rng, 0.03, 0.05), reach=reach,
                spout_z=_u(rng, 0.25, 0.3), drop_r=_u(rng, 0.0045, 0.0055), rgba=sample_rgba(rng, 0.6, 0.95))


def build_sink(body, prefix: str, p: Sink) -> None:
    t = 0.01
    add_geom(body, f"{prefix}basin_floor", BOX, (p.sx / 2, p.sy / 2, p.floor / 2), (0, 0, p.floor / 2), p.rgba)
    h, z = p.wall_h / 2, p.floor + p.wall_h / 2
    for k, s in enumerate((1, -1)):
        add_geom(body, f"{prefix}basin_x{k}", BOX, (t / 2, p.sy / 2, h), (s * (p.sx / 2 - t / 2), 0, z), p.rgba)
        add_geom(body, f"{prefix}basin_y{k}", BOX, (p.sx / 2, t / 2, h), (0, s * (p.sy / 2 - t / 2), z), p.rgba)
    c = p.faucet_rgba
    add_geom(body, f"{prefix}column", CAPSULE, (0.014, p.spout_z / 2), (-p.reach, 0, p.spout_z / 2), c)
    add_geom(body, f"{prefix}spout_arm", CAPSULE, (0.011, p.reach / 2), (-p.reach / 2, 0, p.spout_z), c,
             quat=(np.cos(np.pi / 4), 0.0, np.sin(np.pi / 4), 0.0))
    add_geom(body, f"{prefix}spout_mouth", CAPSULE, (0.011, 0.004), (0, 0, p.spout_z - 0.006), c)
    for name in p.drops:
        grain_body(body, f"{prefix}{name}", p.park, p.drop_r, 2e-4 * (p.drop_r / 0.005) ** 3,
                   (0.55, 0.75, 0.95, 1.0), parked=True)


# --------------------------------------------------------------------------- tools
@dataclass(frozen=True)
class Teaspoon(Pencil):
    """A pencil-like rod (working frame: tip at the origin, z along it; held 3 cm from its end)
    with a small flat bowl (half sizes bowl_w x bowl_l, 2 mm thick) at its tip."""

    bowl_w: float = 0.011
    bowl_l: float = 0.018


def build_teaspoon(body, prefix: str, p: Teaspoon) -> None:
    work = _work_body(body, prefix, p.work)
    half = (p.length - 0.012) / 2
    add_geom(work, f"{prefix}shaft", CYLINDER, (p.radius, half), (0, 0, 0.012 + half), p.rgba, mass=p.mass,
             friction=(1.2, 0.01, 0.002), condim=6)
    add_geom(work, f"{prefix}bowl", BOX, (p.bowl_w / 2, 0.0015, p.bowl_l / 2), (0, 0, p.bowl_l / 2), p.rgba,
             mass=0.002)


@dataclass(frozen=True)
class Scoop(Held):
    """An open-fronted flat scoop resting on its floor: the floor (bl long toward -x from the back
    wall at x = 0, bw wide, 2 mm thick) with side walls and a back wall `wall_h` tall, and a
    handle rising from the back wall top to `handle_z` and running on along +x. Working frame =
    object frame; held across the handle's far part, a foot under its end."""

    bl: float
    bw: float
    wall_h: float
    handle_z: float
    handle_l: float
    rgba: RGBA
    mass: float = 0.03
    t: float = 0.002

    @property
    def height(self) -> float:
        return self.handle_z + 0.004

    @property
    def footprint_center(self) -> tuple:
        return ((self.handle_l + 0.04 - self.bl) / 2, 0.0)

    @property
    def footprint_radius(self) -> float:
        return (self.handle_l + 0.04 + self.bl) / 2 + 0.01

    @property
    def work(self) -> np.ndarray:
        return np.eye(4)

    @property
    def work_grasp(self) -> np.ndarray:
        return topdown((0.04 + 0.7 * self.handle_l, 0.0, self.handle_z), np.pi / 2)

    grasp_pose = property(lambda self: self.work_grasp)
    grasp_width = property(lambda self: 0.016)

    def inside(self, p_scoop: np.ndarray, radius: float) -> bool:
        """A grain centre (scoop frame) in the scoop's bowl: over its floor, between its walls."""
        x, y, z = p_scoop
        return bool(-self.bl <= x <= 0.0 and abs(y) <= self.bw / 2 and self.t <= z <= self.wall_h + radius)


def build_scoop(body, prefix: str, p: Scoop) -> None:
    m, t, hw = p.mass, p.t, p.wall_h
    kw = dict(friction=(0.5, 0.005, 0.0001), condim=3)
    add_geom(body, f"{prefix}floor", BOX, (p.bl / 2, p.bw / 2, t / 2), (-p.bl / 2, 0, t / 2), p.rgba, mass=0.3 * m, **kw)
    for k, s in enumerate((1, -1)):
        add_geom(body, f"{prefix}side{k}", BOX, (p.bl / 2, t / 2, hw / 2), (-p.bl / 2, s * (p.bw / 2 - t / 2), hw / 2),
                 p.rgba, mass=0.1 * m, **kw)
    add_geom(body, f"{prefix}back", BOX, (t / 2, p.bw / 2, hw / 2), (-t / 2, 0, hw / 2), p.rgba, mass=0.1 * m, **kw)
    rise = np.hypot(0.04, p.handle_z - hw)
    a = np.arctan2(p.handle_z - hw, 0.04)
    add_geom(body, f"{prefix}neck", BOX, (rise / 2, 0.006, 0.003), (0.02, 0, (hw + p.handle_z) / 2), p.rgba,
             quat=(np.cos(-a / 2), 0.0, np.sin(-a / 2), 0.0), mass=0.1 * m)
    add_geom(body, f"{prefix}handle", BOX, (p.handle_l / 2, 0.008, 0.004), (0.04 + p.handle_l / 2, 0, p.handle_z),
             p.rgba, mass=0.3 * m, friction=(1.2, 0.01, 0.002), condim=6)
    add_geom(body, f"{prefix}rest", BOX, (0.003, 0.006, p.handle_z / 2), (0.04 + p.handle_l - 0.003, 0, p.handle_z / 2),
             p.rgba, mass=0.05 * m)   # a foot under the handle's end: it stands level on the table


def _mk(cls, **ranges):
    def sample(rng):
        v = {k: (_u(rng, *r) if isinstance(r, tuple) else r) for k, r in ranges.items()}
        return cls(rgba=sample_rgba(rng), **v)
    return sample


_G, _GC = frozenset({"graspable"}), frozenset({"graspable", "container"})
def _carton(rng: np.random.Generator):
    """An open square carton: the pencil holder's shape (1,200 kg/m^3) with sides of 6-8 cm each."""
    import dataclasses

    shape = dataclasses.replace(rigid_library.sampler("pencil_holder")(rng), sx=_u(rng, 0.06, 0.08),
                                sy=_u(rng, 0.06, 0.08))
    return dataclasses.replace(shape, mass=1200.0 * shape.volume)


CATEGORIES: dict[str, Category] = {c.name: c for c in (
    # pour sources (held): 30 grains of cereal / water in a cup, an open square carton (the
    # pencil holder's shape) or a jug
    Category("cereal_cup", filled("cup", 30, (0.0055, 0.006), 600, (0.08, 0.14)), build_filled, tags=_GC),
    Category("cereal_carton", filled("pencil_holder", 30, (0.0055, 0.006), 600, (0.1, 0.16), sample_base=_carton),
             build_filled, tags=_GC),
    Category("water_jug", filled("jug", 30, (0.0055, 0.006), 1000, (0.55, 0.62)), build_filled, tags=_GC),
    # scoop: a welded wide bowl with a heap of sugar on its +x side
    Category("sugar_bowl", filled("bowl", 30, (0.0055, 0.006), 1500, (0.0, 1.0), heap=0.35, heap_x=0.3,
                                  sample_base=wide_bowl), build_filled,
             free=False, tags=frozenset({"container"})),
    Category("sink", sample_sink, build_sink, free=False, faces_robot=True),
    Category("teaspoon", _mk(Teaspoon, radius=(0.0035, 0.0045), length=(0.19, 0.22), mass=0.015), build_teaspoon,
             tags=_G),
    Category("scoop", _mk(Scoop, bl=(0.045, 0.055), bw=(0.045, 0.055), wall_h=(0.012, 0.016), handle_z=(0.075, 0.085),
                          handle_l=(0.08, 0.1)), build_scoop, tags=_G),
)}
