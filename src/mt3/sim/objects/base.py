"""Shared machinery for procedural object categories.

Every category is a `Category` entry: a parameter sampler (seed + instance index ->
frozen params dataclass) and a builder that adds geoms/joints into an MjSpec body.
Object frame: origin on the table surface under the object, z up; articulated
objects face +x (their front: drawer front, button panel) so a task can turn the
front toward the robot.
"""
from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field
from typing import Any, Callable

import mujoco
import numpy as np

from mt3.errors import UnknownTask

UNSEEN_EVERY = 5  # instance index i is "unseen" when i % UNSEEN_EVERY == UNSEEN_EVERY - 1

BOX = mujoco.mjtGeom.mjGEOM_BOX
CYLINDER = mujoco.mjtGeom.mjGEOM_CYLINDER
CAPSULE = mujoco.mjtGeom.mjGEOM_CAPSULE
SPHERE = mujoco.mjtGeom.mjGEOM_SPHERE
SLIDE = mujoco.mjtJoint.mjJNT_SLIDE
HINGE = mujoco.mjtJoint.mjJNT_HINGE


#: First seed of the perception training stream: learned models train and validate on instances drawn at
#: seeds >= TRAINING_SEED; benchmark suites must use seeds below it, so no instance is shared.
TRAINING_SEED = 10_000


def instance_seed(category: str, index: int, seed: int = 0) -> list[int]:
    """The seed sequence of one instance: [seed, crc32(category), index]."""
    return [int(seed), zlib.crc32(category.encode()), int(index)]


def instance_rng(category: str, index: int, seed: int = 0) -> np.random.Generator:
    """Deterministic generator for one instance: depends only on (seed, category, index)."""
    return np.random.default_rng(instance_seed(category, index, seed))


def split_of(index: int) -> str:
    """'seen' or 'unseen' for an instance index (every fifth instance is unseen)."""
    return "unseen" if index % UNSEEN_EVERY == UNSEEN_EVERY - 1 else "seen"


def sample_rgba(rng: np.random.Generator, lo: float = 0.15, hi: float = 0.95) -> tuple[float, float, float, float]:
    """A saturated random colour (HSV with high saturation), alpha 1."""
    import colorsys

    h = float(rng.uniform(0.0, 1.0))
    s = float(rng.uniform(0.55, 0.95))
    v = float(rng.uniform(max(lo, 0.45), hi))
    r, g, b = colorsys.hsv_to_rgb(h, s, v)
    return (r, g, b, 1.0)


def add_geom(body: mujoco.MjsBody, name: str | None, gtype: Any, size, pos=(0, 0, 0), rgba=(0.6, 0.6, 0.6, 1),
             quat=None, mass: float | None = None, **kw) -> mujoco.MjsGeom:
    """Add one primitive geom; `size` follows MuJoCo (box half-sizes, cylinder (r, half-h))."""
    g = body.add_geom()
    if name:
        g.name = name
    g.type = gtype
    sz = list(size) + [0.0] * (3 - len(size))
    g.size = np.asarray(sz, dtype=float)
    g.pos = np.asarray(pos, dtype=float)
    g.rgba = np.asarray(rgba, dtype=float)
    if quat is not None:
        g.quat = np.asarray(quat, dtype=float)
    if mass is not None:
        g.mass = float(mass)
    for key, value in kw.items():
        setattr(g, key, np.asarray(value, dtype=float) if isinstance(value, (tuple, list)) else value)
    return g


def topdown(p: np.ndarray | tuple, phi: float = 0.0) -> np.ndarray:
    """(4, 4) TCP pose at point p (object frame) pointing down (EE z = -z) with the fingers closing
    along angle phi about z (EE y = (cos phi, sin phi, 0)): a top-down pinch."""
    c, s = np.cos(phi), np.sin(phi)
    T = np.eye(4)
    T[:3, :3] = [[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, -1.0]]
    T[:3, 3] = np.asarray(p, dtype=np.float64)
    return T


def quat_z(angle: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `angle` about z."""
    return np.array([np.cos(angle / 2), 0.0, 0.0, np.sin(angle / 2)])


def quat_y(angle: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `angle` about y."""
    return np.array([np.cos(angle / 2), 0.0, np.sin(angle / 2), 0.0])


#: Affordance tags a category may carry; the benchmark's macro families pick their objects by them.
#: Each tag promises attributes on the category's params (object frame, metres):
#:   graspable:  `grasp_pose` (4, 4) T_obj_tcp of a top-down pinch (EE z down, fingers closing along
#:               EE y, TCP at the pad centre) and `grasp_width`, the span closed across (<= 0.085);
#:   container:  `inner_radius` (a free disc inside) and `floor_height` (z of the inner floor);
#:   surface:    `top_height` (z of a flat top things can rest on) and `top_radius` (its free radius);
#:   articulated: joints named f"{label}/<suffix>" (listed in `Category.joints`).
#: Every params class has `footprint_radius`, `height` (z of its top) and `rgba`.
TAGS = frozenset({"graspable", "container", "surface", "articulated", "mesh"})


@dataclass(frozen=True)
class Category:
    """A registered object category.

    sample(rng) -> params (frozen dataclass with a `footprint_radius` property, metres);
    build(body, prefix, params) fills an MjSpec body (body frame == object frame).
    free: movable (freejoint) or welded to the table. faces_robot: the +x front must be
    turned toward the robot base when placing. tags: affordances (see `TAGS`). joints: the
    joint name suffixes it creates.
    """

    name: str
    sample: Callable[[np.random.Generator], Any]
    build: Callable[[mujoco.MjsBody, str, Any], None]
    free: bool = True
    faces_robot: bool = False
    n_instances: int = 7
    tags: frozenset = frozenset()
    joints: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        unknown = set(self.tags) - TAGS
        if unknown:
            raise ValueError(f"category {self.name!r}: unknown tags {sorted(unknown)}; known: {sorted(TAGS)}")


@dataclass(frozen=True)
class ObjectInstance:
    """One procedural instance: category + index + sampled params (object frame)."""

    category: str
    index: int
    seed: int
    params: Any
    split: str = field(default="seen")

    @property
    def id(self) -> str:
        return f"{self.category}-{self.index:02d}"

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of a table circle that contains the object (and its open joints)."""
        return float(self.params.footprint_radius)

    @property
    def footprint_center(self) -> np.ndarray:
        """(2,) object-frame xy centre of that circle (the origin unless params say otherwise)."""
        return np.asarray(getattr(self.params, "footprint_center", (0.0, 0.0)), dtype=float)

    def builder(self) -> Callable[[mujoco.MjsBody, str], None]:
        """A `SceneObject.build` callable for this instance."""
        from mt3.sim.objects import builder_for

        build = builder_for(self.category)
        params = self.params
        return lambda body, prefix: build(body, prefix, params)

    def to_dict(self) -> dict:
        return {"category": self.category, "index": self.index, "seed": self.seed, "split": self.split,
                "id": self.id, "params": asdict(self.params)}


def lookup(registry: dict, name: str, what: str):
    """registry[name] or UnknownTask listing the close names."""
    if name in registry:
        return registry[name]
    import difflib

    close = difflib.get_close_matches(name, list(registry), n=3, cutoff=0.3)
    hint = f" Did you mean: {', '.join(close)}?" if close else f" Known: {', '.join(sorted(registry))}."
    raise UnknownTask(f"unknown {what} {name!r}.{hint}")
