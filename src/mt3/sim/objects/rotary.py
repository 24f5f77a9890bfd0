"""Rotary parts on welded bases: jar twist cap, stove knob, faucet lever, toggle switch.

Each category is a params class (geometry as data: `base_geoms`, `part_geoms`, `joint`) and a
sampler; all share `articulated_common.build_jointed`. Object frame: origin on the table under the
object, z up, the front faces +x. Moving parts keep a small gap to the welded base at every joint
angle (they rotate about an axis of their own symmetry where they sit near the base), so contacts
between base and part never brake the joint; the joint's friction does that.

Joint conventions (q in rad):
  jar `{prefix}cap`:      axis +z, 0 = screwed shut, positive = counter-clockwise seen from above
                          (unscrewing) up to `turn`; friction holds the cap wherever it is turned.
  knob `{prefix}knob`:    axis +z, 0 = off (pointer along +x), positive = counter-clockwise up to `turn`.
  faucet `{prefix}lever`: axis -y through the lever pivot, 0 = lever down (off), positive lifts the tip.
  toggle `{prefix}rocker`: axis -y, range [-throw, +throw]; starts at -throw (tip down, "off");
                          an over-centre spring (MuJoCo 4 polynomial stiffness, negative linear term)
                          snaps it to whichever end stop it was pushed past the centre toward.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.sim.objects.articulated_common import (HANDLE_RGBA, GeomSpec, JointSpec, SweptFootprint, build_jointed,
                                                move_point, move_pose, move_vector, quat_axis, topdown_pose)
from mt3.sim.objects.base import BOX, CAPSULE, CYLINDER, HINGE, SPHERE, sample_rgba

G = 9.81
GAP = 0.0008            # m between a moving part and the welded base
Q_Y = tuple(quat_axis((1.0, 0.0, 0.0), -np.pi / 2))   # cylinder/capsule axis z -> +y
Q_X = tuple(quat_axis((0.0, 1.0, 0.0), np.pi / 2))    # cylinder/capsule axis z -> +x


# ====================================================================== jar
@dataclass(frozen=True)
class JarParams(SweptFootprint):
    """Jar with a twist cap (object frame, metres, radians).

    body_radius / body_height: the jar body cylinder (diameter 6-8 cm), base at z = 0.
    neck_radius / neck_height: the neck on the body's top. cap_radius / cap_height: the cap (diameter
    3-4 cm) above the neck, on joint `cap` about +z through the jar axis.
    turn: joint range upper limit (rad), 0 = shut. cap_mass (kg); frictionloss (N m) is the torque
    needed to turn the cap; damping (N m s/rad). rgba: jar colour; cap_rgba.

    Derived: cap_center (3,) centre of the cap's top face; cap_top (z); cap_axis (3,);
    cap_grasp_pose(phi) (4, 4) T_obj_tcp top-down pinch across the cap, fingers closing along angle
    phi (rotate phi to twist); grasp_pose_at(q) = cap_grasp_pose(q), grasp_width; mark_dir_at(q) (3,)
    direction of the white mark on the cap top.
    """

    body_radius: float
    body_height: float
    neck_radius: float
    neck_height: float
    cap_radius: float
    cap_height: float
    turn: float
    cap_mass: float
    frictionloss: float
    damping: float
    rgba: tuple[float, float, float, float]
    cap_rgba: tuple[float, float, float, float]

    part_name = "cap"

    @property
    def _neck_top(self) -> float:
        return self.body_height + 0.006 + self.neck_height

    @property
    def cap_top(self) -> float:
        return self._neck_top + GAP + self.cap_height

    @property
    def cap_center(self) -> np.ndarray:
        return np.array([0.0, 0.0, self.cap_top])

    @property
    def cap_axis(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0])

    @property
    def joint(self) -> JointSpec:
        return JointSpec("cap", HINGE, (0.0, 0.0, self._neck_top), (0.0, 0.0, 1.0), (0.0, self.turn),
                         damping=self.damping, frictionloss=self.frictionloss, armature=2e-4)

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        r_sh = (self.body_radius + self.neck_radius) / 2
        return (GeomSpec("body", CYLINDER, (self.body_radius, self.body_height / 2), (0, 0, self.body_height / 2),
                         self.rgba),
                GeomSpec("shoulder", CYLINDER, (r_sh, 0.003), (0, 0, self.body_height + 0.003), self.rgba),
                GeomSpec("neck", CYLINDER, (self.neck_radius, self.neck_height / 2),
                         (0, 0, self.body_height + 0.006 + self.neck_height / 2), self.rgba))

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        zc = self.cap_top - self.cap_height / 2
        return (GeomSpec("cap", CYLINDER, (self.cap_radius, self.cap_height / 2), (0, 0, zc), self.cap_rgba,
                         mass=self.cap_mass, grip=True),
                GeomSpec("cap_mark", BOX, (self.cap_radius * 0.4, 0.002, 0.0005),
                         (self.cap_radius * 0.5, 0, self.cap_top), (0.95, 0.95, 0.95, 1.0), visual=True))

    def cap_grasp_pose(self, phi: float = 0.0) -> np.ndarray:
        """Pad centre 8 mm (at most half the cap height) below the cap top, fingers along angle phi;
        the fingertips stay above the jar shoulder."""
        return topdown_pose((0.0, 0.0, self.cap_top - min(0.008, self.cap_height / 2)), phi)

    def mark_dir_at(self, q: float) -> np.ndarray:
        return move_vector((1.0, 0.0, 0.0), self.joint, q)

    def grasp_pose_at(self, q: float = 0.0) -> np.ndarray:
        """Common grasp interface: the cap pinch turned with the cap (fingers along angle q)."""
        return self.cap_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        return 2 * self.cap_radius


def sample_jar(rng: np.random.Generator) -> JarParams:
    cap_r = float(rng.uniform(0.015, 0.02))
    return JarParams(
        body_radius=float(rng.uniform(0.03, 0.04)), body_height=float(rng.uniform(0.07, 0.11)),
        neck_radius=cap_r - 0.002, neck_height=float(rng.uniform(0.018, 0.024)), cap_radius=cap_r,
        cap_height=float(rng.uniform(0.016, 0.022)), turn=float(2 * np.pi * rng.uniform(0.75, 1.0)),
        cap_mass=float(rng.uniform(0.015, 0.03)), frictionloss=float(rng.uniform(0.04, 0.08)),
        damping=float(rng.uniform(0.005, 0.01)), rgba=sample_rgba(rng), cap_rgba=sample_rgba(rng),
    )


# ====================================================================== knob
@dataclass(frozen=True)
class KnobParams(SweptFootprint):
    """Rotary knob on top of a welded stove/control panel block (object frame, metres, radians).

    panel_half_x / panel_half_y / panel_height: the block (x in +-half_x, y in +-half_y, z in
    [0, panel_height]). knob_x: x of the knob axis (y = 0). stem_height: the stem between the panel and
    the knob (part of the knob, radius 0.6 knob_radius). knob_radius / knob_height: the knob cylinder
    (diameter 3-5 cm). fin_height: the pointer fin across the knob top (along the pointer).
    turn: joint range upper limit (rad), 0 = off with the pointer along +x. frictionloss (N m),
    damping (N m s/rad). rgba: panel colour; knob_rgba.

    Derived: knob_center (3,) centre of the knob cylinder's top face; knob_top (z of the fin top);
    knob_axis (3,); pointer_at(q) (3,) unit pointer direction; knob_grasp_pose(q) (4, 4) T_obj_tcp
    top-down pinch of the knob cylinder, fingers closing across the fin (along angle q + pi/2);
    grasp_pose_at(q) = knob_grasp_pose(q), grasp_width.
    """

    panel_half_x: float
    panel_half_y: float
    panel_height: float
    knob_x: float
    stem_height: float
    knob_radius: float
    knob_height: float
    fin_height: float
    turn: float
    frictionloss: float
    damping: float
    rgba: tuple[float, float, float, float]
    knob_rgba: tuple[float, float, float, float]

    part_name = "knob"

    @property
    def _knob_base(self) -> float:
        return self.panel_height + GAP + self.stem_height

    @property
    def knob_center(self) -> np.ndarray:
        return np.array([self.knob_x, 0.0, self._knob_base + self.knob_height])

    @property
    def knob_top(self) -> float:
        return self._knob_base + self.knob_height + self.fin_height

    @property
    def knob_axis(self) -> np.ndarray:
        return np.array([0.0, 0.0, 1.0])

    @property
    def joint(self) -> JointSpec:
        return JointSpec("knob", HINGE, (self.knob_x, 0.0, self.panel_height), (0.0, 0.0, 1.0), (0.0, self.turn),
                         damping=self.damping, frictionloss=self.frictionloss, armature=2e-4)

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        hx, hy, h = self.panel_half_x, self.panel_half_y, self.panel_height
        out = [GeomSpec("panel", BOX, (hx, hy, h / 2), (0, 0, h / 2), self.rgba)]
        # Scale marks around the knob: off (+x) and the end of the range.
        for k, a in enumerate((0.0, self.turn)):
            r = self.knob_radius + 0.008
            out.append(GeomSpec(f"mark{k}", BOX, (0.004, 0.0015, 0.0005),
                                (self.knob_x + r * np.cos(a), r * np.sin(a), h + 0.0005), (0.95, 0.95, 0.95, 1.0),
                                quat=tuple(quat_axis((0, 0, 1), a)), visual=True))
        return tuple(out)

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        z0 = self.panel_height + GAP
        x = self.knob_x
        kb = self._knob_base
        return (GeomSpec("stem", CYLINDER, (0.6 * self.knob_radius, self.stem_height / 2),
                         (x, 0, z0 + self.stem_height / 2), HANDLE_RGBA, mass=0.005),
                GeomSpec("knob", CYLINDER, (self.knob_radius, self.knob_height / 2), (x, 0, kb + self.knob_height / 2),
                         self.knob_rgba, mass=0.02, grip=True),
                GeomSpec("fin", BOX, (0.85 * self.knob_radius, 0.0045, self.fin_height / 2),
                         (x, 0, kb + self.knob_height + self.fin_height / 2), self.knob_rgba, mass=0.004, grip=True),
                GeomSpec("pointer", BOX, (0.004, 0.0015, 0.0006),
                         (x + 0.8 * self.knob_radius, 0, self.knob_top + 0.0006), (0.95, 0.95, 0.95, 1.0),
                         visual=True))

    def pointer_at(self, q: float) -> np.ndarray:
        return move_vector((1.0, 0.0, 0.0), self.joint, q)

    def knob_grasp_pose(self, q: float = 0.0) -> np.ndarray:
        """Pad centre 6 mm below the knob cylinder's top, fingers closing along angle q + pi/2."""
        return topdown_pose(self.knob_center - np.array([0.0, 0.0, 0.006]), q + np.pi / 2)

    def grasp_pose_at(self, q: float = 0.0) -> np.ndarray:
        """Common grasp interface: `knob_grasp_pose(q)`."""
        return self.knob_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        return 2 * self.knob_radius


def sample_knob(rng: np.random.Generator) -> KnobParams:
    hx = float(rng.uniform(0.05, 0.07))
    return KnobParams(
        panel_half_x=hx, panel_half_y=float(rng.uniform(0.06, 0.09)), panel_height=float(rng.uniform(0.03, 0.05)),
        knob_x=float(0.3 * hx), stem_height=float(rng.uniform(0.011, 0.014)),
        knob_radius=float(rng.uniform(0.015, 0.025)), knob_height=float(rng.uniform(0.018, 0.024)),
        fin_height=float(rng.uniform(0.008, 0.012)), turn=float(rng.uniform(np.pi, 1.5 * np.pi)),
        frictionloss=float(rng.uniform(0.02, 0.04)), damping=float(rng.uniform(0.002, 0.004)),
        rgba=sample_rgba(rng), knob_rgba=sample_rgba(rng),
    )


# ====================================================================== faucet
@dataclass(frozen=True)
class FaucetParams(SweptFootprint):
    """Single-lever faucet: base plate, column, spout toward +x, lever on top (object frame, metres, rad).

    base_radius: plate radius (1 cm thick). column_radius / column_height: the column from z = 0.01.
    spout_length / spout_drop: the spout runs +x from the column, its centre `spout_drop` below the
    column top; a nozzle points down at its end. lever_length: pivot to lever tip. lever_width (y).
    lift: joint upper limit (rad), 0 = lever horizontal (off). lever_mass (kg). frictionloss (N m,
    above the lever's gravity torque so it stays where set), damping (N m s/rad). rgba: chrome-ish body
    colour; lever_rgba.

    Derived: pivot_pos (3,) on the lever axis; lever_axis (3,) = -y (positive lifts); tip_pos (3,)
    centre of the lever tip grip, lever down; tip_pos_at(q); lever_dir_at(q) (3,) pivot-to-tip unit;
    tip_grasp_pose(q) (4, 4) T_obj_tcp pinching the tip grip across y (top-down at q = 0, carried
    around the pivot for q > 0), also grasp_pose_at(q), grasp_width; spout_tip (3,) nozzle outlet.
    """

    base_radius: float
    column_radius: float
    column_height: float
    spout_length: float
    spout_drop: float
    lever_length: float
    lever_width: float
    lift: float
    lever_mass: float
    frictionloss: float
    damping: float
    rgba: tuple[float, float, float, float]
    lever_rgba: tuple[float, float, float, float]

    part_name = "lever"

    @property
    def _col_top(self) -> float:
        return 0.01 + self.column_height

    @property
    def _hub_r(self) -> float:
        return 0.008

    @property
    def pivot_pos(self) -> np.ndarray:
        return np.array([0.0, 0.0, self._col_top + 0.015 + GAP + self._hub_r])

    @property
    def lever_axis(self) -> np.ndarray:
        return np.array([0.0, -1.0, 0.0])

    @property
    def joint(self) -> JointSpec:
        return JointSpec("lever", HINGE, tuple(self.pivot_pos), tuple(self.lever_axis), (0.0, self.lift),
                         damping=self.damping, frictionloss=self.frictionloss, armature=0.005)

    @property
    def tip_pos(self) -> np.ndarray:
        return self.pivot_pos + np.array([self.lever_length - 0.008, 0.0, 0.0])

    def tip_pos_at(self, q: float) -> np.ndarray:
        return move_point(self.tip_pos, self.joint, q)

    def lever_dir_at(self, q: float) -> np.ndarray:
        return move_vector((1.0, 0.0, 0.0), self.joint, q)

    def tip_grasp_pose(self, q: float = 0.0) -> np.ndarray:
        return move_pose(topdown_pose(self.tip_pos + np.array([0.0, 0.0, 0.003]), np.pi / 2), self.joint, q)

    def grasp_pose_at(self, q: float = 0.0) -> np.ndarray:
        """Common grasp interface: `tip_grasp_pose(q)`."""
        return self.tip_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        return self.lever_width + 0.004

    @property
    def spout_tip(self) -> np.ndarray:
        zs = self._col_top - self.spout_drop
        return np.array([self.column_radius + self.spout_length - 0.008, 0.0, zs - 0.025])

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        c, rc, top = self.rgba, self.column_radius, self._col_top
        zs = top - self.spout_drop
        xs = rc + self.spout_length / 2
        return (GeomSpec("base", CYLINDER, (self.base_radius, 0.005), (0, 0, 0.005), c),
                GeomSpec("column", CYLINDER, (rc, self.column_height / 2), (0, 0, 0.01 + self.column_height / 2), c),
                GeomSpec("head", CYLINDER, (rc + 0.003, 0.0075), (0, 0, top + 0.0075), c),
                GeomSpec("spout", BOX, (self.spout_length / 2 + rc / 2, 0.009, 0.008), (xs - rc / 2, 0, zs), c),
                GeomSpec("nozzle", CYLINDER, (0.008, 0.01), (rc + self.spout_length - 0.008, 0, zs - 0.015), c))

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        px, _, pz = self.pivot_pos
        L, hw, m = self.lever_length, self.lever_width / 2, self.lever_mass
        return (GeomSpec("hub", CYLINDER, (self._hub_r, self.column_radius), (px, 0, pz), self.lever_rgba,
                         quat=Q_Y, mass=0.35 * m),
                GeomSpec("lever", BOX, (L / 2, hw, 0.004), (px + L / 2, 0, pz), self.lever_rgba, mass=0.45 * m),
                GeomSpec("lever_tip", BOX, (0.008, hw + 0.002, 0.006), tuple(self.tip_pos), self.lever_rgba,
                         mass=0.2 * m, grip=True))


def sample_faucet(rng: np.random.Generator) -> FaucetParams:
    L = float(rng.uniform(0.07, 0.10))
    m = float(rng.uniform(0.04, 0.07))
    moment = m * (0.45 * L / 2 + 0.2 * (L - 0.008))   # kg m about the pivot (the hub sits on the axis)
    return FaucetParams(
        base_radius=float(rng.uniform(0.03, 0.04)), column_radius=float(rng.uniform(0.016, 0.022)),
        column_height=float(rng.uniform(0.12, 0.18)), spout_length=float(rng.uniform(0.10, 0.14)),
        spout_drop=float(rng.uniform(0.05, 0.07)), lever_length=L, lever_width=float(rng.uniform(0.012, 0.016)),
        lift=float(rng.uniform(0.45, 0.65)), lever_mass=m,
        frictionloss=float(2.5 * G * moment + rng.uniform(0.01, 0.02)), damping=float(rng.uniform(0.01, 0.02)),
        rgba=sample_rgba(rng, lo=0.7), lever_rgba=sample_rgba(rng),
    )


# ====================================================================== toggle switch
@dataclass(frozen=True)
class ToggleParams(SweptFootprint):
    """Toggle switch: a bat lever on a wall plate fixed to the +x face of a welded block (object frame).

    block_half_x / block_half_y / block_height: the block (x in +-half_x, y in +-half_y, z in
    [0, block_height]). plate_half_y / plate_half_z: the wall plate (3 mm thick) on the block's +x
    face, centred at z = plate_z. lever_length: pivot to tip-ball centre (2-3 cm); lever_radius; tip
    radius. throw: the joint range is [-throw, +throw] rad; -throw = tip down ("off", the start),
    +throw = tip up ("on"). spring: over-centre spring scale (N m/rad): stiffness
    (-spring, 0, spring / (1.35 throw)^2) about q = 0 makes both end stops stable; the torque needed
    to flip is about 0.5 spring * throw. rgba: block colour; plate_rgba; lever_rgba.

    Derived: pivot_pos (3,); rocker_axis (3,) = -y; tip_pos_at(q) (3,) tip-ball centre; lever_dir_at(q);
    tip_grasp_pose(q) (4, 4) T_obj_tcp pinching the tip ball (also grasp_pose_at, grasp_width);
    push_up_point / push_down_point (3,): where a fingertip pushes to flip it on / off (just below /
    above the tip ball in the current end state); plate_center (3,).
    """

    block_half_x: float
    block_half_y: float
    block_height: float
    plate_half_y: float
    plate_half_z: float
    plate_z: float
    lever_length: float
    lever_radius: float
    tip_radius: float
    throw: float
    spring: float
    rgba: tuple[float, float, float, float]
    plate_rgba: tuple[float, float, float, float]
    lever_rgba: tuple[float, float, float, float]

    part_name = "rocker"

    @property
    def plate_center(self) -> np.ndarray:
        return np.array([self.block_half_x + 0.0015, 0.0, self.plate_z])

    @property
    def _bushing_front(self) -> float:
        return self.block_half_x + 0.003 + 0.006

    @property
    def pivot_pos(self) -> np.ndarray:
        return np.array([self._bushing_front + self.tip_radius + 0.001, 0.0, self.plate_z])

    @property
    def rocker_axis(self) -> np.ndarray:
        return np.array([0.0, -1.0, 0.0])

    @property
    def joint(self) -> JointSpec:
        x_m = 1.35 * self.throw
        return JointSpec("rocker", HINGE, tuple(self.pivot_pos), tuple(self.rocker_axis), (-self.throw, self.throw),
                         damping=0.015, frictionloss=0.001, armature=3e-4, ref=-self.throw,
                         stiffness=(-self.spring, 0.0, self.spring / x_m ** 2), springref=0.0,
                         solref_limit=(0.004, 1.0))

    def tip_pos_at(self, q: float) -> np.ndarray:
        return move_point(self.pivot_pos + np.array([self.lever_length, 0.0, 0.0]), self.joint, q)

    def lever_dir_at(self, q: float) -> np.ndarray:
        return move_vector((1.0, 0.0, 0.0), self.joint, q)

    def tip_grasp_pose(self, q: float | None = None) -> np.ndarray:
        """(4, 4) T_obj_tcp pinching the tip ball across y, pad centre at the ball centre: top-down at
        the off stop (q = -throw, the default), carried around the pivot for other q."""
        q0 = -self.throw
        T0 = topdown_pose(self.tip_pos_at(q0), np.pi / 2)
        return move_pose(T0, self.joint, (q0 if q is None else q) - q0)

    def grasp_pose_at(self, q: float | None = None) -> np.ndarray:
        """Common grasp interface: `tip_grasp_pose(q)`."""
        return self.tip_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        return 2 * self.tip_radius

    @property
    def push_up_point(self) -> np.ndarray:
        """A point just under the tip ball with the switch off: push up (+z) here to turn it on."""
        return self.tip_pos_at(-self.throw) - np.array([0.0, 0.0, self.tip_radius + 0.003])

    @property
    def push_down_point(self) -> np.ndarray:
        """A point just above the tip ball with the switch on: push down (-z) here to turn it off."""
        return self.tip_pos_at(self.throw) + np.array([0.0, 0.0, self.tip_radius + 0.003])

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        hx, hy, h = self.block_half_x, self.block_half_y, self.block_height
        return (GeomSpec("block", BOX, (hx, hy, h / 2), (0, 0, h / 2), self.rgba),
                GeomSpec("plate", BOX, (0.0015, self.plate_half_y, self.plate_half_z), tuple(self.plate_center),
                         self.plate_rgba),
                GeomSpec("bushing", CYLINDER, (0.007, 0.003), (hx + 0.006, 0, self.plate_z), HANDLE_RGBA, quat=Q_X))

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        px, _, pz = self.pivot_pos
        L, c = self.lever_length, self.lever_rgba
        return (GeomSpec("pivot_ball", SPHERE, (self.tip_radius,), (px, 0, pz), c, mass=0.001),
                GeomSpec("lever", CAPSULE, (self.lever_radius, L / 2), (px + L / 2, 0, pz), c, quat=Q_X, mass=0.003),
                GeomSpec("lever_tip", SPHERE, (self.tip_radius,), (px + L, 0, pz), c, mass=0.001, grip=True))


def sample_toggle(rng: np.random.Generator) -> ToggleParams:
    h = float(rng.uniform(0.14, 0.17))
    pz = float(rng.uniform(0.055, 0.06))
    return ToggleParams(
        block_half_x=float(rng.uniform(0.02, 0.03)), block_half_y=float(rng.uniform(0.045, 0.06)), block_height=h,
        plate_half_y=float(rng.uniform(0.035, 0.04)), plate_half_z=pz, plate_z=h - pz - 0.008,
        lever_length=float(rng.uniform(0.02, 0.028)), lever_radius=float(rng.uniform(0.0035, 0.0045)),
        tip_radius=float(rng.uniform(0.005, 0.006)), throw=float(rng.uniform(0.3, 0.42)),
        spring=float(rng.uniform(0.25, 0.4)), rgba=sample_rgba(rng), plate_rgba=sample_rgba(rng, lo=0.8),
        lever_rgba=sample_rgba(rng),
    )


build = build_jointed
