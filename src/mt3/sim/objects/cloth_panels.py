"""A folding cloth stand-in: two stiff fabric panels joined by a hinge along the fold line (a cloth
napkin, a pair of shorts folded leg onto leg), with a pinchable loop at the flap's free edge.

Why not flex: MuJoCo 4.0.1 refuses flex elasticity (bending stiffness) with the scene's
`implicitfast` integrator, and a flex cloth without it buckles at the crease when folded
(`mt3.sim.objects.cloth`); it also costs ~18x the step time. The panels keep a fold's geometry
(corner onto corner, the fold line where it was) at rigid-body cost.

Object frame: origin on the table under the middle of the fold line, z up, the fold line along y.
The base panel (the object's root body, free) spans x in [-L, 0], the flap (body `{prefix}flap`)
x in [0, L] when flat; both y in +-W/2, thickness t (L = `fold_length`, W = `width`).
Joint `{prefix}fold` (rad, axis -y through (0, 0, t), the base's top face): 0 flat, pi folded (the
flap lies on the base, its free edge over the base's). Dry friction a little above the flap's own
gravity torque holds the flap at the angle it is laid at (stiff fabric keeps its crease); the
folded flap rests on the joint's upper limit (panels of one body tree do not collide). The base
weighs BASE_WEIGHT x the flap, so that friction cannot lift it while the flap turns (a real cloth's
lower layer is held down by its drape, which a rigid panel lacks).
Loop: a fin (body `{prefix}tab`, thin along y) beyond the flap's free edge, on joint `{prefix}tab`
(axis -y through the free edge's mid-plane, range [-pi, 0]): a pinch closing along y holds the fin
upright while the flap turns under it, as a hand holds a towel's hanging loop.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.sim.objects.articulated_common import HANDLE_RGBA, GeomSpec, JointSpec, add_part, rotmat, topdown_pose
from mt3.sim.objects.base import BOX, HINGE, Category, add_geom, sample_rgba

TAB = (0.03, 0.008, 0.03)    # m: the loop's fin along x, across (y, the pinch width), tall
TAB_GAP = 0.004              # m from the flap's free edge to the fin
TAB_LIFT = 0.001             # m from the flat cloth's table to the fin's bottom
TAB_MASS = 0.002             # kg
TIP_CLEAR = 0.002            # m from the fingertips down to the flap's top face (folded) / the table + t (flat)
TIP_BEYOND_TCP = 0.019       # m (`mt3.tasks.family.TIP_BEYOND_TCP`; objects do not import tasks)
HOLD = 1.2                   # hinge friction / the flap's largest gravity torque
BASE_WEIGHT = 4.0            # base panel mass / flap mass: the crease's friction cannot lift the base
G = 9.81
AXIS = (0.0, -1.0, 0.0)      # fold and loop axis, object frame; positive folds the flap up over the base


@dataclass(frozen=True)
class FoldParams:
    """A two-panel cloth (object frame, metres, kg; see the module doc).

    fold_length L: fold line to free edge (each panel); width W: along the fold line; thickness t;
    flap_mass (the base weighs BASE_WEIGHT x as much); damping (N m s/rad) of the fold; rgba: the
    cloth, trim_rgba: a hem / waistband stripe along the base's far edge (visual only).

    Script-facing (object frame unless named otherwise): `fold_joint`, `tab_joint` (JointSpecs);
    `corners_local()` {name: (3,) point in its panel's body frame} at mid-thickness: "a-", "a+" the
    base's far corners, "e-", "e+" the crease ends, "f-", "f+" the flap's free corners (-/+ : y < 0 / > 0);
    `corners_at(q)` their object-frame positions with the fold at q; `grasp_at(q)` (4, 4) T_obj_tcp
    pinching the loop with the fold at q and the fin upright (top-down, fingers closing along y).
    """

    kind: str
    fold_length: float
    width: float
    thickness: float
    flap_mass: float
    damping: float
    rgba: tuple[float, float, float, float]
    trim_rgba: tuple[float, float, float, float]

    # ------------------------------------------------------------ joints
    @property
    def fold_joint(self) -> JointSpec:
        L, m = self.fold_length, self.flap_mass
        torque = G * (m * L / 2 + TAB_MASS * (L + TAB_GAP + TAB[0] / 2))
        return JointSpec("fold", HINGE, (0.0, 0.0, self.thickness), AXIS, (0.0, np.pi), damping=self.damping,
                         frictionloss=HOLD * torque, armature=0.002)

    @property
    def tab_joint(self) -> JointSpec:
        return JointSpec("tab", HINGE, (self.fold_length, 0.0, self.thickness / 2), AXIS, (-np.pi, 0.0),
                         damping=0.0005, frictionloss=0.0, armature=0.0002, solref_friction=None,
                         solimp_friction=None)

    # ------------------------------------------------------------ corners and grasp
    def corners_local(self) -> dict[str, np.ndarray]:
        L, hw, t = self.fold_length, self.width / 2, self.thickness
        pivot = np.asarray(self.fold_joint.pivot)
        out = {}
        for s, y in (("-", -hw), ("+", hw)):
            out["a" + s] = np.array([-L, y, t / 2])
            out["e" + s] = np.array([0.0, y, t / 2])
            out["f" + s] = np.array([L, y, t / 2]) - pivot    # flap body frame (origin at the pivot)
        return out

    def corners_at(self, q: float) -> dict[str, np.ndarray]:
        """{corner: (3,) object-frame position} with the fold at q (rad)."""
        pivot, R = np.asarray(self.fold_joint.pivot), rotmat(AXIS, q)
        return {k: (pivot + R @ v if k[0] == "f" else v) for k, v in self.corners_local().items()}

    def grasp_at(self, q: float) -> np.ndarray:
        """(4, 4) T_obj_tcp pinching the loop's fin with the fold at q, the fin upright (as it stands
        flat): its bottom TAB_LIFT over the flat table, the fingertips TIP_CLEAR + t above its bottom."""
        A, H0 = np.asarray(self.fold_joint.pivot), np.asarray(self.tab_joint.pivot)
        H = A + rotmat(AXIS, q) @ (H0 - A)
        g0 = np.array([self.fold_length + TAB_GAP + TAB[0] / 2, 0.0,
                       TAB_LIFT + self.thickness + TIP_CLEAR + TIP_BEYOND_TCP])
        return topdown_pose(H + g0 - H0, np.pi / 2)

    @property
    def grasp_width(self) -> float:
        return TAB[1]

    # ------------------------------------------------------------ library interface
    @property
    def footprint_center(self) -> tuple[float, float]:
        return ((TAB_GAP + TAB[0]) / 2, 0.0)

    @property
    def footprint_radius(self) -> float:
        half = self.fold_length + (TAB_GAP + TAB[0]) / 2
        return float(np.hypot(half, self.width / 2) + 0.01)

    @property
    def height(self) -> float:
        return TAB_LIFT + TAB[2]

    # ------------------------------------------------------------ geometry
    def flap_geoms(self) -> tuple[GeomSpec, ...]:
        L, hw, t = self.fold_length, self.width / 2, self.thickness
        return (GeomSpec("flap", BOX, (L / 2, hw, t / 2), (L / 2, 0.0, t / 2), self.rgba, mass=self.flap_mass),)

    def tab_geoms(self) -> tuple[GeomSpec, ...]:
        L, t = self.fold_length, self.thickness
        x0 = L + TAB_GAP + TAB[0] / 2
        return (GeomSpec("tab", BOX, tuple(v / 2 for v in TAB), (x0, 0.0, TAB_LIFT + TAB[2] / 2), HANDLE_RGBA,
                         mass=TAB_MASS, grip=True),
                GeomSpec("tab_stitch", BOX, (TAB_GAP / 2 + 0.001, TAB[1] / 2, t / 4), (L + TAB_GAP / 2, 0.0, t / 2),
                         HANDLE_RGBA, visual=True))


def _sampler(kind: str, length: tuple[float, float], width: tuple[float, float], density: tuple[float, float]):
    """A sampler of `kind` cloths: fold_length / width / areal density (kg/m^2) uniform in the ranges."""
    def sample(rng: np.random.Generator) -> FoldParams:
        L, W = float(rng.uniform(*length)), float(rng.uniform(*width))
        rgba = sample_rgba(rng)
        if kind == "shorts":   # denim blues
            rgba = (float(rng.uniform(0.1, 0.3)), float(rng.uniform(0.2, 0.4)), float(rng.uniform(0.5, 0.8)), 1.0)
        return FoldParams(kind=kind, fold_length=L, width=W, thickness=float(rng.uniform(0.002, 0.004)),
                          flap_mass=float(rng.uniform(*density) * L * W), damping=float(rng.uniform(0.002, 0.005)),
                          rgba=rgba, trim_rgba=sample_rgba(rng))
    return sample


#: Cloth napkins 20-34 cm x 20-34 cm folded in half; shorts 12-16 cm legs by 26-36 cm, leg onto leg.
sample_cloth = _sampler("cloth", (0.10, 0.17), (0.20, 0.34), (0.4, 0.6))
sample_shorts = _sampler("shorts", (0.12, 0.16), (0.26, 0.36), (0.4, 0.6))


def build(body, prefix: str, p: FoldParams) -> None:
    """The base panel into `body`, the flap and its loop as nested child bodies (see the module doc)."""
    L, hw, t = p.fold_length, p.width / 2, p.thickness
    add_geom(body, f"{prefix}base", BOX, (L / 2, hw, t / 2), (-L / 2, 0.0, t / 2), p.rgba,
             mass=BASE_WEIGHT * p.flap_mass)
    add_geom(body, f"{prefix}trim", BOX, (0.006, hw, 0.0005), (-L + 0.008, 0.0, t + 0.0005), p.trim_rgba,
             mass=0.0, contype=0, conaffinity=0)
    flap = add_part(body, prefix, "flap", p.fold_joint, p.flap_geoms())
    add_part(flap, prefix, "tab", p.tab_joint, p.tab_geoms(), origin=p.fold_joint.pivot)


_FOLDABLE = dict(free=True, tags=frozenset({"articulated"}), joints=("fold", "tab"))
CATEGORIES: dict[str, Category] = {c.name: c for c in (
    Category("cloth", sample_cloth, build, **_FOLDABLE),
    Category("denim_shorts", sample_shorts, build, **_FOLDABLE),
)}
