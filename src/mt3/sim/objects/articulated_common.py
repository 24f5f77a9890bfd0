"""Shared machinery of the articulated library: one generic builder for "a welded base plus one
moving part on one joint", driven entirely by data on the params object.

A params class of the library provides
  * `base_geoms()`  -> tuple of `GeomSpec` (object frame), welded to the object body;
  * `part_geoms()`  -> tuple of `GeomSpec` in the object frame *at joint position 0*;
  * `joint`         -> a `JointSpec` (type, pivot, axis, range, ref, dynamics);
  * `part_name`     -> the child body's name suffix.
`build_jointed(body, prefix, params)` turns these into MjSpec elements: the moving part is a child
body whose origin is the joint pivot, named f"{prefix}{part_name}", with joint f"{prefix}{suffix}".
Geometry helpers (rotations about an axis, the footprint circle of a swept part, a top-down grasp
pose) live here too so every params class computes its script-facing attributes the same way.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, Iterable

import mujoco
import numpy as np

from mt3.sim.objects.base import HINGE, add_geom

#: Colour of handles, tabs and other grasp features (dark grey).
HANDLE_RGBA = (0.15, 0.15, 0.15, 1.0)
#: Friction of grasp features (sliding, torsional, rolling) and their contact dimension.
GRIP_FRICTION = (1.5, 0.02, 0.001)
GRIP_CONDIM = 4


@dataclass(frozen=True)
class GeomSpec:
    """One primitive: `size` as MuJoCo (box half-sizes, cylinder (r, half-h)); `pos`/`quat` (wxyz)
    in the object frame (part geoms: at joint position 0). `mass` None: the default density (used
    for welded base geoms, whose mass does not matter)."""

    name: str
    gtype: Any
    size: tuple
    pos: tuple
    rgba: tuple
    quat: tuple | None = None
    mass: float | None = None
    grip: bool = False          # a grasp feature: high friction, condim 4
    visual: bool = False        # no collisions (decoration: a window, a display, an indicator)


@dataclass(frozen=True)
class JointSpec:
    """The part's joint. pivot/axis: object frame (axis a unit vector; for hinges the positive sense
    is the "opening" sense). range: (lo, hi) rad or m. ref: the joint value the part is built at and
    starts in (qpos0). stiffness: MuJoCo 4 polynomial (a, b, c), force -(a x + b x^2 + c x^3) with
    x = q - springref."""

    suffix: str
    jtype: Any
    pivot: tuple
    axis: tuple
    range: tuple
    damping: float
    frictionloss: float
    armature: float
    ref: float = 0.0
    stiffness: tuple = (0.0, 0.0, 0.0)
    springref: float = 0.0
    solref_limit: tuple | None = (0.005, 1.0)   # end stops stiffer than MuJoCo's default (0.02, 1)
    #: Dry friction closer to Coulomb than MuJoCo's default (which lets a loaded joint creep).
    solref_friction: tuple | None = (0.005, 1.0)
    solimp_friction: tuple | None = (0.99, 0.999, 0.001, 0.5, 2.0)


def unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def rotmat(axis, angle: float) -> np.ndarray:
    """(3, 3) rotation by `angle` about unit `axis` (Rodrigues)."""
    k = unit(axis)
    K = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + np.sin(angle) * K + (1.0 - np.cos(angle)) * (K @ K)


def quat_axis(axis, angle: float) -> np.ndarray:
    """wxyz quaternion of a rotation by `angle` about `axis`."""
    k = unit(axis)
    return np.array([np.cos(angle / 2), *(np.sin(angle / 2) * k)])


def quat_of(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.asarray(R, dtype=float).reshape(9))
    return q


def move_point(point, joint: JointSpec, q: float) -> np.ndarray:
    """Object-frame position of a part point (given at joint position 0) with the joint at q."""
    p = np.asarray(point, dtype=float)
    piv = np.asarray(joint.pivot, dtype=float)
    if joint.jtype == HINGE:
        return piv + rotmat(joint.axis, q) @ (p - piv)
    return p + q * unit(joint.axis)


def move_vector(vec, joint: JointSpec, q: float) -> np.ndarray:
    """A part direction (given at joint position 0) with the joint at q."""
    v = np.asarray(vec, dtype=float)
    return rotmat(joint.axis, q) @ v if joint.jtype == HINGE else v


def move_pose(T0: np.ndarray, joint: JointSpec, q: float) -> np.ndarray:
    """A part-attached (4, 4) pose (given at joint position 0) with the joint at q."""
    T = np.array(T0, dtype=float)
    T[:3, 3] = move_point(T0[:3, 3], joint, q)
    if joint.jtype == HINGE:
        T[:3, :3] = rotmat(joint.axis, q) @ T0[:3, :3]
    return T


def topdown_pose(p, phi: float = 0.0) -> np.ndarray:
    """(4, 4) T_obj_tcp at p, EE z pointing down, fingers closing along angle phi about z
    (the same convention as `mt3.tasks.family.topdown`)."""
    c, s = np.cos(phi), np.sin(phi)
    T = np.eye(4)
    T[:3, :3] = np.array([[-s, c, 0.0], [c, s, 0.0], [0.0, 0.0, -1.0]])
    T[:3, 3] = np.asarray(p, dtype=float)
    return T


def box_corners(half, pos, quat=None) -> np.ndarray:
    """(8, 3) corners of a box geom (half sizes, centre, optional wxyz quat)."""
    h = np.asarray(half, dtype=float)[:3]
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], dtype=float)
    pts = signs * h
    if quat is not None:
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, np.asarray(quat, dtype=float))
        pts = pts @ R.reshape(3, 3).T
    return pts + np.asarray(pos, dtype=float)


def geom_points(g: GeomSpec) -> np.ndarray:
    """Conservative hull points of a geom (its bounding box corners, or a sphere's box)."""
    s = list(g.size) + [0.0] * 3
    if g.gtype == mujoco.mjtGeom.mjGEOM_BOX:
        half = s[:3]
    elif g.gtype == mujoco.mjtGeom.mjGEOM_SPHERE:
        half = [s[0]] * 3
    elif g.gtype == mujoco.mjtGeom.mjGEOM_CAPSULE:
        half = [s[0], s[0], s[1] + s[0]]
    else:  # cylinder
        half = [s[0], s[0], s[1]]
    return box_corners(half, g.pos, g.quat)


def swept_points(base: Iterable[GeomSpec], part: Iterable[GeomSpec], joint: JointSpec, n: int = 25) -> np.ndarray:
    """Hull points of the base plus the part swept through the whole joint range."""
    pts = [geom_points(g) for g in base]
    part_pts = np.concatenate([geom_points(g) for g in part])
    for q in np.linspace(joint.range[0], joint.range[1], n):
        pts.append(np.array([move_point(p, joint, q) for p in part_pts]))
    return np.concatenate(pts)


def footprint_circle(points: np.ndarray, margin: float = 0.01) -> tuple[tuple[float, float], float]:
    """((cx, cy), r): a table circle around the xy of `points` (bbox centre, max distance + margin)."""
    xy = np.asarray(points)[:, :2]
    c = (xy.min(axis=0) + xy.max(axis=0)) / 2
    r = float(np.max(np.linalg.norm(xy - c, axis=1))) + margin
    return (float(c[0]), float(c[1])), r


class SweptFootprint:
    """Mixin for params classes that define `base_geoms`, `part_geoms` and `joint`: the footprint
    circle (base plus the part swept over its whole range), `height` (top z at the starting joint
    position `joint.ref`) and `open_height` (top z anywhere over the range)."""

    @cached_property
    def _swept(self) -> np.ndarray:
        return swept_points(self.base_geoms(), self.part_geoms(), self.joint)

    @property
    def footprint_center(self) -> tuple[float, float]:
        """Object-frame xy centre (m) of the table circle holding the object and its swept part."""
        return footprint_circle(self._swept)[0]

    @property
    def footprint_radius(self) -> float:
        """Radius (m) of that circle."""
        return footprint_circle(self._swept)[1]

    @property
    def height(self) -> float:
        """Top z (m) with the joint at its starting position."""
        js = self.joint
        part = np.concatenate([geom_points(g) for g in self.part_geoms()])
        part = np.array([move_point(p, js, js.ref) for p in part])
        base = np.concatenate([geom_points(g) for g in self.base_geoms()])
        return float(max(base[:, 2].max(), part[:, 2].max()))

    @property
    def open_height(self) -> float:
        """Top z (m) reached anywhere over the joint range."""
        return float(self._swept[:, 2].max())


def _add(body: mujoco.MjsBody, prefix: str, g: GeomSpec, offset: np.ndarray) -> None:
    kw = {"friction": GRIP_FRICTION, "condim": GRIP_CONDIM} if g.grip else {}
    if g.visual:
        kw.update(contype=0, conaffinity=0)
        if g.mass is None:
            kw["mass"] = 0.0
    mass = kw.pop("mass", g.mass)
    add_geom(body, f"{prefix}{g.name}", g.gtype, g.size, np.asarray(g.pos, dtype=float) - offset, g.rgba,
             quat=g.quat, mass=mass, **kw)


def build_jointed(body: mujoco.MjsBody, prefix: str, p: Any) -> None:
    """Welded base geoms into `body`; the moving part as a child body on `p.joint` (see module doc)."""
    zero = np.zeros(3)
    for g in p.base_geoms():
        _add(body, prefix, g, zero)
    add_part(body, prefix, p.part_name, p.joint, p.part_geoms())


def add_part(parent: mujoco.MjsBody, prefix: str, name: str, js: JointSpec, geoms: Iterable[GeomSpec],
             origin=(0.0, 0.0, 0.0)) -> mujoco.MjsBody:
    """A child body f"{prefix}{name}" of `parent` on joint `js`, holding `geoms`. Pivot and geoms are
    in the object frame at joint position 0; `origin`: the object-frame position of `parent`'s origin
    (a part on a part). The child's origin is the pivot; returns the child."""
    part = parent.add_body()
    part.name = f"{prefix}{name}"
    pivot = np.asarray(js.pivot, dtype=float)
    part.pos = pivot - np.asarray(origin, dtype=float)
    if js.ref and js.jtype == HINGE:
        part.quat = quat_axis(js.axis, js.ref)        # built (and starting) at q = ref
    elif js.ref:
        part.pos = part.pos + js.ref * unit(js.axis)
    for g in geoms:
        _add(part, prefix, g, pivot)
    j = part.add_joint()
    j.name = f"{prefix}{js.suffix}"
    j.type = js.jtype
    j.axis = unit(js.axis)
    # Hinge angles follow the spec's compiler setting (a bare MjSpec reads them in degrees).
    k = np.degrees(1.0) if (js.jtype == HINGE and parent.compiler.degree) else 1.0
    j.range = np.asarray(js.range, dtype=float) * k
    j.limited = 1
    j.ref = float(js.ref) * k
    j.damping = [float(js.damping), 0.0, 0.0]
    j.frictionloss = float(js.frictionloss)
    j.armature = float(js.armature)
    j.stiffness = [float(v) for v in js.stiffness]
    j.springref = float(js.springref) * k
    if js.solref_limit is not None:
        j.solref_limit = np.asarray(js.solref_limit, dtype=float)
    if js.solref_friction is not None:
        j.solref_friction = np.asarray(js.solref_friction, dtype=float)
    if js.solimp_friction is not None:
        j.solimp_friction = np.asarray(js.solimp_friction, dtype=float)
    return part

__all__ = ["GeomSpec", "JointSpec", "SweptFootprint", "add_part", "build_jointed", "footprint_circle", "move_point", "move_pose",
           "move_vector", "rotmat", "swept_points", "topdown_pose", "unit"]
