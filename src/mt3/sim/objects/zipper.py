"""Zipper pouch: a welded flat pouch with a zipper track along its top and a slider with a pull tab.

Object frame: origin on the table under the pouch centre, z up; the track runs along y on the top
(x = 0), so with the front (+x) toward the robot the zip is pulled sideways. Joint
`{prefix}slider` (slide, metres): 0 = zipped shut (slider at the `closed_side` end), `travel` = fully
open; positive moves the slider along `slide_axis` = (0, -closed_side, 0). Friction holds the slider
wherever it is released. The pull tab is a thin upright plate on the slider (thin along x), grasped
by a top-down pinch with the fingers closing along x.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.sim.objects.articulated_common import (HANDLE_RGBA, GeomSpec, JointSpec, SweptFootprint, build_jointed,
                                                move_point, topdown_pose)
from mt3.sim.objects.base import BOX, SLIDE, sample_rgba

TAPE = 0.0015   # half thickness (z) of the zipper tapes (m)
SLIDER_HZ = 0.004
TAB_T = 0.003   # half thickness (x) of the pull tab


@dataclass(frozen=True)
class ZipperParams(SweptFootprint):
    """Pouch with a zipper (object frame, metres).

    depth (x) / length (y) / pouch_height (z): the pouch body, z in [0, pouch_height].
    track_inset: track ends' distance from the pouch's y ends. closed_side: +1 the slider starts
    (zipped) at the +y end, -1 at the -y end. slider_length (y). tab_width (y) / tab_height (z): the
    pull tab, 6 mm thick along x, standing on the slider. frictionloss (N), damping (N s/m): slider
    dynamics. rgba: pouch colour; tape_rgba: zipper tapes; tab_rgba: slider and tab.

    Derived: slide_axis (3,) unit opening direction; travel (m, joint upper limit); track_top (z);
    tab_pos (3,) the tab's grasp point (centre, 8 mm below its top edge) zipped shut; tab_pos_at(q);
    track_start / track_end (3,) that grasp point at q = 0 / q = travel; tab_top (z); height;
    tab_grasp_pose(q) (4, 4) T_obj_tcp top-down pinch of the tab, fingers closing along x; the common
    grasp interface grasp_pose_at(q) = tab_grasp_pose(q) and grasp_width.
    """

    depth: float
    length: float
    pouch_height: float
    track_inset: float
    closed_side: int
    slider_length: float
    tab_width: float
    tab_height: float
    frictionloss: float
    damping: float
    rgba: tuple[float, float, float, float]
    tape_rgba: tuple[float, float, float, float]
    tab_rgba: tuple[float, float, float, float]

    part_name = "zip_slider"

    @property
    def slide_axis(self) -> np.ndarray:
        return np.array([0.0, -float(self.closed_side), 0.0])

    @property
    def travel(self) -> float:
        return self.length - 2 * self.track_inset - self.slider_length

    @property
    def track_top(self) -> float:
        return self.pouch_height + 2 * TAPE

    @property
    def _slider_center(self) -> np.ndarray:
        y = self.closed_side * (self.length / 2 - self.track_inset - self.slider_length / 2)
        return np.array([0.0, y, self.track_top + 0.001 + SLIDER_HZ])

    @property
    def tab_top(self) -> float:
        return self._slider_center[2] + SLIDER_HZ + 0.003 + self.tab_height

    @property
    def tab_pos(self) -> np.ndarray:
        c = self._slider_center
        return np.array([0.0, c[1], self.tab_top - 0.008])

    def tab_pos_at(self, q: float) -> np.ndarray:
        return move_point(self.tab_pos, self.joint, q)

    @property
    def track_start(self) -> np.ndarray:
        return self.tab_pos_at(0.0)

    @property
    def track_end(self) -> np.ndarray:
        return self.tab_pos_at(self.travel)

    def tab_grasp_pose(self, q: float = 0.0) -> np.ndarray:
        return topdown_pose(self.tab_pos_at(q), 0.0)

    def grasp_pose_at(self, q: float = 0.0) -> np.ndarray:
        """Common grasp interface: `tab_grasp_pose(q)`."""
        return self.tab_grasp_pose(q)

    @property
    def grasp_width(self) -> float:
        return 2 * TAB_T

    @property
    def joint(self) -> JointSpec:
        return JointSpec("slider", SLIDE, tuple(self._slider_center), tuple(self.slide_axis), (0.0, self.travel),
                         damping=self.damping, frictionloss=self.frictionloss, armature=0.02)

    def base_geoms(self) -> tuple[GeomSpec, ...]:
        hx, hy, h = self.depth / 2, self.length / 2, self.pouch_height
        out = [GeomSpec("pouch", BOX, (hx, hy, h / 2), (0, 0, h / 2), self.rgba),
               GeomSpec("teeth", BOX, (0.0025, hy - self.track_inset, 0.0005), (0, 0, self.track_top + 0.0005),
                        (0.75, 0.75, 0.72, 1.0), visual=True)]
        for k, sx in enumerate((-1, 1)):
            out.append(GeomSpec(f"tape{k}", BOX, (0.006, hy - self.track_inset + 0.005, TAPE),
                                (sx * 0.0065, 0, h + TAPE), self.tape_rgba))
        # Stops at both track ends.
        for k, sy in enumerate((-1, 1)):
            out.append(GeomSpec(f"stop{k}", BOX, (0.004, 0.002, 0.002),
                                (0, sy * (hy - self.track_inset + 0.0025), self.track_top + 0.002), HANDLE_RGBA))
        return tuple(out)

    def part_geoms(self) -> tuple[GeomSpec, ...]:
        c = self._slider_center
        z_ring = c[2] + SLIDER_HZ + 0.0015
        return (GeomSpec("zip_body", BOX, (0.009, self.slider_length / 2, SLIDER_HZ), tuple(c), self.tab_rgba,
                         mass=0.012),
                GeomSpec("zip_ring", BOX, (0.002, 0.003, 0.0015), (0, c[1], z_ring), self.tab_rgba, mass=0.001),
                GeomSpec("zip_tab", BOX, (TAB_T, self.tab_width / 2, self.tab_height / 2),
                         (0, c[1], self.tab_top - self.tab_height / 2), self.tab_rgba, mass=0.004, grip=True))


def sample_zipper(rng: np.random.Generator) -> ZipperParams:
    return ZipperParams(
        depth=float(rng.uniform(0.10, 0.15)), length=float(rng.uniform(0.18, 0.28)),
        pouch_height=float(rng.uniform(0.04, 0.07)), track_inset=float(rng.uniform(0.015, 0.025)),
        closed_side=int(rng.choice((-1, 1))), slider_length=float(rng.uniform(0.02, 0.026)),
        tab_width=float(rng.uniform(0.012, 0.018)), tab_height=float(rng.uniform(0.032, 0.038)),
        frictionloss=float(rng.uniform(0.6, 1.2)), damping=float(rng.uniform(3.0, 6.0)),
        rgba=sample_rgba(rng), tape_rgba=sample_rgba(rng), tab_rgba=sample_rgba(rng, lo=0.3, hi=0.6),
    )


build = build_jointed
