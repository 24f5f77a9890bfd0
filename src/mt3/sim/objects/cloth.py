"""Cloth lying flat: a MuJoCo flex (a 2-D grid of vertex bodies on slide joints, triangles between
them, edge lengths held by a flex equality): `CATEGORIES`, NOT registered in `mt3.sim.objects`.

It is the cloth model for fold / unfold, which the benchmark does not ship yet: a corner carried
over by the 2F-85 (by corner a's loop) lands on the opposite corner within 1 cm, but the flap
buckles into a 3-4 cm ridge at the crease and drags the two crease corners 5-7 cm, so a "the
others stay put" predicate fails every scripted fold (see the fam-coverage report). Corner a
carries a loop (a towel's hanging loop, `TAB`) standing beyond the corner: fingers closing on the
cloth itself gather it and it snags in the fingers on release.

Object frame: origin on the table under the cloth's centre, z up; the cloth's vertex (i, j)
(i along x, j along y, `n` x `n` of them, `spacing` m apart) rests at `rest(i, j)`. Vertex k =
i * n + j is the body f"{label}/v{k}" with slide joints f"{label}/v{k}_x", "_y", "_z" (qpos: its
displacement from rest, object frame, m). The flex is f"{label}/cloth"; the object body also holds
a hidden marker geom f"{label}/marker" that the head camera's masks map the flex's pixels to.

A flex needs spec-level elements (the flex, its equality), so `build` returns a callable that adds
them to the scene's spec (`mt3.sim.scene.SceneObject`). No elasticity plugin or bending stiffness:
MuJoCo 4 integrates flex elasticity only with the Euler or discrete integrators and the scene uses
implicitfast, so the cloth is inextensible edges with free bending (close to a thin towel).
"""
from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.sim.objects.base import BOX, SLIDE, SPHERE, Category, add_geom, sample_rgba

RGBA = tuple[float, float, float, float]
#: The corners by name (`Cloth.corner`): (0, 0), (n-1, 0), (n-1, n-1), (0, n-1), counter-clockwise from -x -y.
CORNERS = ("a", "b", "c", "d")
TAB = (0.035, 0.02, 0.016)   # m: corner a's loop (along the diagonal, across, tall)
TAB_REACH = TAB[0] / 2       # m from corner a's vertex out to the loop's middle (along -diagonal, xy)
RADIUS = 0.002               # m, a vertex sphere: half the cloth's thickness
LOOP_BOTTOM = RADIUS         # m from the loop's bottom up to corner a's vertex
#: Collision bits: the cloth and its loop touch the table, the gripper and other objects but not
#: each other (the loop, fixed to corner a, would prop up the folded flap's own cloth).
FLEX_BITS = dict(contype=2, conaffinity=1)
LOOP_BITS = dict(contype=4, conaffinity=1)
EDGE_DAMPING = 0.01   # of the flex's edges (MuJoCo allows no joint damping on flex vertex bodies)


def _u(rng, lo, hi) -> float:
    return float(rng.uniform(lo, hi))


@dataclass(frozen=True)
class Cloth:
    """A square cloth of n x n vertices `spacing` apart, vertex sphere radius `radius` (half its
    thickness), total `mass` (kg)."""

    n: int
    spacing: float
    radius: float
    mass: float
    rgba: RGBA

    @property
    def side(self) -> float:
        return (self.n - 1) * self.spacing

    @property
    def height(self) -> float:
        return 2 * self.radius

    @property
    def footprint_radius(self) -> float:
        return self.side / np.sqrt(2) + 1.5 * self.spacing + 0.01   # the folded flap sticks out

    def rest(self, i: int, j: int) -> np.ndarray:
        """(3,) rest position of vertex (i, j) (object frame)."""
        h = self.side / 2
        return np.array([-h + i * self.spacing, -h + j * self.spacing, self.radius])

    def index(self, i: int, j: int) -> int:
        return i * self.n + j

    def corner(self, name: str) -> tuple[int, int]:
        m = self.n - 1
        return {"a": (0, 0), "b": (m, 0), "c": (m, m), "d": (0, m)}[name]

    def corner_rest(self, name: str) -> np.ndarray:
        return self.rest(*self.corner(name))

    def vertex_bodies(self, label: str) -> list[str]:
        return [f"{label}/v{k}" for k in range(self.n * self.n)]


def build_cloth(body, prefix: str, p: Cloth):
    add_geom(body, f"{prefix}marker", SPHERE, (0.002,), (0, 0, p.radius), p.rgba, contype=0, conaffinity=0,
             group=3, mass=0.0)
    names = []
    for i in range(p.n):
        for j in range(p.n):
            k = p.index(i, j)
            v = body.add_body()
            v.name = f"{prefix}v{k}"
            v.pos = p.rest(i, j)
            v.mass = p.mass / p.n ** 2
            v.inertia = np.full(3, 1e-7)
            v.explicitinertial = True
            for a, axis in enumerate(np.eye(3)):
                jt = v.add_joint()
                jt.name, jt.type, jt.axis = f"{prefix}v{k}_{'xyz'[a]}", SLIDE, axis
            if (i, j) == (0, 0):   # corner a's loop: standing on the table beyond the corner
                add_geom(v, f"{prefix}tab", BOX, (TAB[0] / 2, TAB[1] / 2, TAB[2] / 2),
                         (-TAB_REACH / np.sqrt(2), -TAB_REACH / np.sqrt(2), TAB[2] / 2 - LOOP_BOTTOM), p.rgba,
                         quat=(np.cos(np.pi / 8), 0.0, 0.0, np.sin(np.pi / 8)), mass=0.002,
                         friction=(1.2, 0.01, 0.001), condim=4, **LOOP_BITS)
            names.append(v.name)
    elem = []
    for i in range(p.n - 1):
        for j in range(p.n - 1):
            a, b, c, d = p.index(i, j), p.index(i + 1, j), p.index(i + 1, j + 1), p.index(i, j + 1)
            elem += [a, b, c, a, c, d]

    def add_flex(spec: mujoco.MjSpec) -> None:
        f = spec.add_flex()
        f.name, f.dim, f.radius = f"{prefix}cloth", 2, p.radius
        f.vertbody = names
        f.vert = np.zeros(3 * len(names))       # vertices at their bodies' origins
        f.elem = elem
        f.rgba = np.asarray(p.rgba, float)
        f.friction = np.array([1.5, 0.005, 0.0001])
        f.condim, f.selfcollide = 3, mujoco.mjtFlexSelf.mjFLEXSELF_NONE
        f.contype, f.conaffinity = FLEX_BITS["contype"], FLEX_BITS["conaffinity"]
        f.edgedamping = EDGE_DAMPING
        eq = spec.add_equality()
        eq.type, eq.name1 = mujoco.mjtEq.mjEQ_FLEX, f.name
    return add_flex


def _cloth(n, spacing, radius, density):
    """density: kg/m^2 of cloth."""
    def sample(rng) -> Cloth:
        s = _u(rng, *spacing)
        return Cloth(n=n, spacing=s, radius=_u(rng, *radius), mass=float(density * ((n - 1) * s) ** 2),
                     rgba=sample_rgba(rng))
    return sample


CATEGORIES: dict[str, Category] = {c.name: c for c in (
    Category("cloth", _cloth(7, (0.027, 0.03), (RADIUS, RADIUS), 0.6), build_cloth, free=False),
    Category("napkin", _cloth(7, (0.03, 0.034), (RADIUS, RADIUS), 0.5), build_cloth, free=False),
)}
