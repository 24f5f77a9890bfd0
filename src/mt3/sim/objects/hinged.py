"""Hinged panels on welded boxes: cabinet door, microwave door, box lid (one params class, one builder).

Object frame: origin on the table under the box centre, z up, the box front faces +x.
`kind="front"`: the panel is a door over the +x face, hinged about a vertical axis at one of its y
edges (`hinge_side` +1: the +y edge); a microwave adds a fixed control strip on the door's free side.
`kind="top"`: the panel is a lid over the open top, hinged along the back (-x) top edge.
Joint `{prefix}hinge`: 0 closed, `open_angle` fully open; positive opens (a door's free edge swings
toward +x, a lid's front edge rises). Doors hang on a vertical axis (no gravity torque), lids are held
open by hinge friction larger than their gravity torque, so every panel stays where it is released.

Panel coordinates (used to place the handle): u runs from the hinge line to the free edge, v along
the hinge line, n is the panel's outward normal; the hinge line lies on the panel's outer face. The
handle is a bar on two posts, `handle_standoff` out along n; a door's bar runs along u (horizontal),
a lid's along v (y). Either way a top-down pinch with the fingers closing along object x grasps the
closed panel's bar (`handle_grasp_pose(0)`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.sim.objects.articulated_common import (HANDLE_RGBA, GeomSpec, JointSpec, SweptFootprint, build_jointed,
                                                move_point, move_pose, move_vector, topdown_pose)
from mt3.sim.objects.base import BOX, HINGE, sample_rgba

GAP = 0.003        # m between the panel and the box (and between a door and the control strip)
FLOOR_GAP = 0.004  # m between a door's lower edge and the table
BAR = 0.006        # handle bar half cross-section (m)
POST = 0.005       # handle post half cross-section (m)
G = 9.81


@dataclass(frozen=True)
class HingedParams(SweptFootprint):
    """A box with one hinged panel. All lengths in metres, angles in radians, object frame.

    kind: "front" (door on the +x face, vertical hinge) or "top" (lid, hinge along the back top edge).
    depth / width / box_height: box extents along x / y / z (the box spans x, y in +-extent/2, z in
    [0, box_height]); wall: shell wall thickness.
    strip: y width of a fixed control strip on the door's free side (microwave), 0 for none.
    hinge_side: "front": +1 hinge at the door's +y edge, -1 at its -y edge ("top": always +1, unused).
    thickness: panel thickness. open_angle: joint upper limit (rad), the fully open angle.
    handle_length: bar length. handle_standoff: bar centre distance out from the panel's outer face.
    handle_inset: bar centre distance from the panel's free edge (along u). handle_drop: "front": bar
    centre below the door's top edge ("top": 0, the bar is centred along y).
    panel_mass (kg, without the handle), damping (N m s/rad), frictionloss (N m): hinge dynamics.
    rgba: box colour; panel_rgba: door/lid colour.

    Script-facing derived attributes (all at joint position 0 unless they take `q`):
    hinge_pos (3,) a point on the hinge axis; hinge_axis (3,) unit, positive = opening;
    panel_width: hinge line to free edge (door width / lid depth); panel_height: extent along the
    hinge line; handle_pos (3,) bar centre; handle_axis (3,) unit bar direction; handle_normal (3,)
    panel outward normal; handle_radius: hinge axis to bar centre distance; handle_pos_at(q),
    handle_axis_at(q), handle_normal_at(q); handle_grasp_pose(q) (4, 4) T_obj_tcp of the pinch;
    cavity_lo / cavity_hi (3,) the box's inner free space corners; floor_height (z of the inner floor);
    inner_radius (a free disc on that floor); grasp_pose_at(q) / grasp_width (the library's common
    grasp interface, here the handle); height (top z, closed); open_height (top z over the
    swing); footprint_center / footprint_radius (table circle including the swept panel).
    """

    kind: str
    depth: float
    width: float
    box_height: float
    wall: float
    strip: float
    hinge_side: int
    thickness: float
    open_angle: float
    handle_length: float
    handle_standoff: float
    handle_inset: float
    handle_drop: float
    panel_mass: float
    damping: float
    frictionloss: float
    rgba: tuple[float, float, float, float]
    panel_rgba: tuple[float, float, float, float]

    # ------------------------------------------------------------ panel frame
    @property
    def part_name(self) -> str:
        return "door" if self.kind == "front" else "lid"

    @property
    def _axes(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(e_u, e_v, e_n) object-frame unit vectors of the closed panel."""
        if self.kind == "front":
            return np.array([0.0, -self.hinge_side, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0])
        return np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0]), np.array([0.0, 0.0, 1.0])

    @property
    def panel_width(self) -> float:
        """Hinge line to free edge (m): a door's width, a lid's depth."""
        if self.kind == "front":
            return self.width - (self.strip + GAP if self.strip > 0 else 0.0)
        return self.depth

    @property
    def panel_height(self) -> float:
        """Panel extent along the hinge line (m): a door's height, a lid's width."""
        return self.box_height - FLOOR_GAP if self.kind == "front" else self.width

    @property
    def hinge_pos(self) -> np.ndarray:
        """(3,) the hinge axis point at the panel's mid-height (on its outer face), object frame."""
        if self.kind == "front":
            return np.array([self.depth / 2 + GAP + self.thickness, self.hinge_side * self.width / 2,
                             (self.box_height + FLOOR_GAP) / 2])
        return np.array([-self.depth / 2, 0.0, self.box_height + GAP + self.thickness])

    @property
    def hinge_axis(self) -> np.ndarray:
        """(3,) unit hinge axis; rotating about it by a positive angle opens the panel."""
        e_u, _, e_n = self._axes
        return np.cross(e_u, e_n)

    @property
    def joint(self) -> JointSpec:
        return JointSpec("hinge", HINGE, tuple(self.hinge_pos), tuple(self.hinge_axis), (0.0, self.open_angle),
                         damping=self.damping, frictionloss=self.frictionloss, armature=0.01)

    def _pt(self, u: float, v: float, n: float) -> np.ndarray:
        e_u, e_v, e_n = self._axes
        return self.hinge_pos + u * e_u + v * e_v + n * e_n

    def _half(self, hu: float, hv: float, hn: float) -> tuple[float, float, float]:
        e_u, e_v, e_n = self._axes
        return tuple(float(x) for x in np.abs(e_u) * hu + np.abs(e_v) * hv + np.abs(e_n) * hn)

    # ------------------------------------------------------------ handle
    @property
    def _bar_along_u(self) -> bool:
        return self.kind == "front"

    @property
    def _handle_uvn(self) -> tuple[float, float, float]:
        v = self.panel_height / 2 - self.handle_drop if self.kind == "front" else 0.0
        return self.panel_width - self.handle_inset, v, self.handle_standoff

    @property
    def handle_pos(self) -> np.ndarray:
        """(3,) handle bar centre, panel closed, object frame."""
        return self._pt(*self._handle_uvn)

    @property
    def handle_axis(self) -> np.ndarray:
        """(3,) unit direction of the bar, panel closed."""
        e_u, e_v, _ = self._axes
        return e_u.copy() if self._bar_along_u else e_v.copy()

    @property
    def handle_normal(self) -> np.ndarray:
        """(3,) the closed panel's outward normal (posts run along it)."""
        return self._axes[2].copy()

    @property
    def handle_radius(self) -> float:
        """Distance (m) from the hinge axis to the bar centre."""
        d = self.handle_pos - self.hinge_pos
        return float(np.linalg.norm(d - np.dot(d, self.hinge_axis) * self.hinge_axis))

    def handle_pos_at(self, q: float) -> np.ndarray:
        return move_point(self.handle_pos, self.joint, q)

    def handle_axis_at(self, q: float) -> np.ndarray:
        return move_vector(self.handle_axis, self.joint, q)

    def handle_normal_at(self, q: float) -> np.ndarray:
        return move_vector(self.handle_normal, self.joint, q)

    def handle_grasp_pose(self, q: float = 0.0) -> np.ndarray:
        """(4, 4) T_obj_tcp pinching the bar with the panel at angle q: at q = 0 a top-down pinch
        (EE z down), fingers closing along object x, pad centre 4 mm above the bar centre; for q > 0
        the same pose carried around the hinge."""
        T0 = topdown_pose(self.handle_pos + np.array([0.0, 0.0, 0.004]), 0.0)
        return move_pose(T0, self.joint, q)

    def grasp_pose_at(self, q: float = 0.0) -> np.ndarray:
        """The library's common grasp interface: `handle_grasp_pose(q)`."""
        return self.handle_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        """Span (m) the fingers close across: the bar's cross-section."""
        return 2 * BAR

    # ------------------------------------------------------------ geometry
    @property
    def cavity_lo(self) -> np.ndarray:
        lo, _ = self._cavity
        return lo

    @property
    def cavity_hi(self) -> np.ndarray:
        _, hi = self._cavity
        return hi

    @property
    def _cavity(self) -> tuple[np.ndarray, np.ndarray]:
        hx, hy, w = self.depth / 2, self.width / 2, self.wall
        if self.kind == "front":
            ylo, yhi = -hy + w, hy - w
            if self.strip > 0:   # the strip block is on the free side (-hinge_side)
                if self.hinge_side > 0:
                    ylo = -hy + self.strip
                else:
                    yhi = hy - self.strip
            return np.array([-hx + w, ylo, w]), np.array([hx, yhi, self.box_height - w])
        return np.array([-hx + w, -hy + w, w]), np.array([hx - w, hy - w, self.box_height])

    @property
    def floor_height(self) -> float:
        """z of the box's inner floor (m)."""
        return self.wall

    @property
    def inner_radius(self) -> float:
        """Radius (m) of a free disc on the inner floor, centred in the cavity."""
        lo, hi = self._cavity
        return float(min(hi[0] - lo[0], hi[1] - lo[1]) / 2 - 0.005)

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        hx, hy, h, w, c = self.depth / 2, self.width / 2, self.box_height, self.wall, self.rgba
        out = [GeomSpec("bottom", BOX, (hx, hy, w / 2), (0, 0, w / 2), c),
               GeomSpec("back", BOX, (w / 2, hy, h / 2), (-hx + w / 2, 0, h / 2), c)]
        if self.kind == "top":
            out.append(GeomSpec("front", BOX, (w / 2, hy, h / 2), (hx - w / 2, 0, h / 2), c))
            for k, sy in enumerate((-1, 1)):
                out.append(GeomSpec(f"side{k}", BOX, (hx, w / 2, h / 2), (0, sy * (hy - w / 2), h / 2), c))
            return tuple(out)
        out.append(GeomSpec("top", BOX, (hx, hy, w / 2), (0, 0, h - w / 2), c))
        s = self.hinge_side
        out.append(GeomSpec("side_hinge", BOX, (hx, w / 2, h / 2), (0, s * (hy - w / 2), h / 2), c))
        if self.strip <= 0:
            out.append(GeomSpec("side_free", BOX, (hx, w / 2, h / 2), (0, -s * (hy - w / 2), h / 2), c))
            return tuple(out)
        # Control strip: a solid block on the free side, flush with the closed door's outer face.
        x1 = hx + GAP + self.thickness
        yc = -s * (hy - self.strip / 2)
        out.append(GeomSpec("control", BOX, ((x1 + hx) / 2, self.strip / 2, h / 2), ((x1 - hx) / 2, yc, h / 2), c))
        dark = (0.05, 0.05, 0.06, 1.0)
        out.append(GeomSpec("display", BOX, (0.001, self.strip * 0.35, 0.012), (x1 + 0.001, yc, h * 0.8),
                            (0.1, 0.5, 0.3, 1.0), visual=True))
        for k in range(3):
            out.append(GeomSpec(f"key{k}", BOX, (0.002, self.strip * 0.3, 0.008),
                                (x1 + 0.002, yc, h * (0.6 - 0.12 * k)), dark, visual=True))
        return tuple(out)

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        Lu, Lv, t = self.panel_width, self.panel_height, self.thickness
        m_handle = 0.04
        out = [GeomSpec("panel", BOX, self._half(Lu / 2, Lv / 2, t / 2), tuple(self._pt(Lu / 2, 0.0, -t / 2)),
                        self.panel_rgba, mass=self.panel_mass)]
        if self.strip > 0:   # microwave window
            out.append(GeomSpec("window", BOX, self._half(Lu * 0.32, Lv * 0.32, 0.001),
                                tuple(self._pt(Lu * 0.45, 0.0, 0.001)), (0.05, 0.05, 0.08, 1.0), visual=True))
        u, v, n = self._handle_uvn
        L = self.handle_length
        bar_half = self._half(L / 2, BAR, BAR) if self._bar_along_u else self._half(BAR, L / 2, BAR)
        out.append(GeomSpec("handle", BOX, bar_half, tuple(self._pt(u, v, n)), HANDLE_RGBA, mass=m_handle * 0.6,
                            grip=True))
        for k, sgn in enumerate((-1, 1)):
            d = sgn * (L / 2 - POST)
            uu, vv = (u + d, v) if self._bar_along_u else (u, v + d)
            out.append(GeomSpec(f"handle_post{k}", BOX, self._half(POST, POST, n / 2), tuple(self._pt(uu, vv, n / 2)),
                                HANDLE_RGBA, mass=m_handle * 0.2))
        return tuple(out)


def _lid_moment(panel_width: float, inset: float, panel_mass: float) -> float:
    """Gravity moment sum m*r (kg m) of a lid about its hinge (panel + 40 g handle)."""
    return panel_mass * panel_width / 2 + 0.04 * (panel_width - inset)


def sample_cabinet_door(rng: np.random.Generator) -> HingedParams:
    """Cabinet 18-30 cm wide, 20-35 cm tall; door on a random side, opening 95-115 degrees."""
    L = float(rng.uniform(0.07, 0.11))
    return HingedParams(
        kind="front", depth=float(rng.uniform(0.18, 0.26)), width=float(rng.uniform(0.18, 0.30)),
        box_height=float(rng.uniform(0.20, 0.35)), wall=0.012, strip=0.0,
        hinge_side=int(rng.choice((-1, 1))), thickness=float(rng.uniform(0.014, 0.02)),
        open_angle=float(np.deg2rad(rng.uniform(95, 115))), handle_length=L,
        handle_standoff=float(rng.uniform(0.065, 0.075)), handle_inset=L / 2 + float(rng.uniform(0.015, 0.03)),
        handle_drop=float(rng.uniform(0.035, 0.05)), panel_mass=float(rng.uniform(0.3, 0.6)),
        damping=float(rng.uniform(0.3, 0.6)), frictionloss=float(rng.uniform(0.05, 0.12)),
        rgba=sample_rgba(rng), panel_rgba=sample_rgba(rng),
    )


def sample_microwave(rng: np.random.Generator) -> HingedParams:
    """Compact microwave 38-45 cm wide, 22-27 cm tall; door hinged on the left (-y) seen from the front,
    control strip on the right, cavity about 28-34 cm wide."""
    L = float(rng.uniform(0.08, 0.12))
    return HingedParams(
        kind="front", depth=float(rng.uniform(0.30, 0.36)), width=float(rng.uniform(0.38, 0.45)),
        box_height=float(rng.uniform(0.22, 0.27)), wall=0.012, strip=float(rng.uniform(0.07, 0.09)),
        hinge_side=-1, thickness=float(rng.uniform(0.02, 0.028)),
        open_angle=float(np.deg2rad(rng.uniform(95, 110))), handle_length=L,
        handle_standoff=float(rng.uniform(0.065, 0.075)), handle_inset=L / 2 + float(rng.uniform(0.012, 0.02)),
        handle_drop=float(rng.uniform(0.035, 0.05)), panel_mass=float(rng.uniform(0.5, 0.8)),
        damping=float(rng.uniform(0.4, 0.8)), frictionloss=float(rng.uniform(0.08, 0.15)),
        rgba=sample_rgba(rng, lo=0.6), panel_rgba=sample_rgba(rng),
    )


def sample_box_lid(rng: np.random.Generator) -> HingedParams:
    """Box 12-22 cm deep, 16-28 cm wide, 8-14 cm tall; lid opening 100-112 degrees, friction above its
    gravity torque so it stays at any angle."""
    depth = float(rng.uniform(0.12, 0.22))
    L = float(rng.uniform(0.06, 0.09))
    inset = float(rng.uniform(0.025, 0.04))
    mass = float(rng.uniform(0.08, 0.2))
    moment = _lid_moment(depth, inset, mass)
    return HingedParams(
        kind="top", depth=depth, width=float(rng.uniform(0.16, 0.28)), box_height=float(rng.uniform(0.08, 0.14)),
        wall=0.008, strip=0.0, hinge_side=1, thickness=float(rng.uniform(0.01, 0.015)),
        open_angle=float(np.deg2rad(rng.uniform(100, 112))), handle_length=L,
        handle_standoff=float(rng.uniform(0.03, 0.035)), handle_inset=inset, handle_drop=0.0,
        panel_mass=mass, damping=float(rng.uniform(0.1, 0.2)),
        frictionloss=float(1.5 * G * moment + rng.uniform(0.02, 0.04)),
        rgba=sample_rgba(rng), panel_rgba=sample_rgba(rng),
    )


def build(body, prefix: str, p: HingedParams) -> None:
    build_jointed(body, prefix, p)
