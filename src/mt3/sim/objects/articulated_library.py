"""Articulated object categories (doors, lids, caps, levers, knobs, switches, sliders): registry `CATEGORIES`.

Every entry is welded to the table (`free=False`), tagged "articulated" and lists its joint suffix;
the joint is named f"{label}/{suffix}". Params classes (their docstrings list the script-facing
geometry, object frame): `hinged.HingedParams` (cabinet_door, microwave, box_lid),
`rotary.JarParams`, `rotary.KnobParams`, `rotary.FaucetParams`, `rotary.ToggleParams`,
`zipper.ZipperParams`.

Common interface of every params class (object frame, metres / radians): `joint` (a
`articulated_common.JointSpec`: pivot, axis, range, ref = the starting value), `grasp_pose_at(q)`
((4, 4) T_obj_tcp pinching the part's grasp feature with the joint at q; top-down at the starting
value; EE z = approach, fingers closing along EE y, TCP at the pad centre), `grasp_width` (span the
fingers close across, m), `footprint_center` / `footprint_radius` (including the swept part),
`height` (top z at the start), `open_height` (top z over the range), `rgba`.
"""
from __future__ import annotations

from mt3.sim.objects import hinged, rotary, zipper
from mt3.sim.objects.base import Category

_ART = frozenset({"articulated"})


def _cat(name, sample, build, joint: str, faces_robot: bool = True) -> Category:
    return Category(name, sample, build, free=False, faces_robot=faces_robot, tags=_ART, joints=(joint,))


CATEGORIES: dict[str, Category] = {c.name: c for c in (
    _cat("cabinet_door", hinged.sample_cabinet_door, hinged.build, "hinge"),
    _cat("microwave", hinged.sample_microwave, hinged.build, "hinge"),
    _cat("box_lid", hinged.sample_box_lid, hinged.build, "hinge"),
    _cat("jar", rotary.sample_jar, rotary.build, "cap", faces_robot=False),
    _cat("faucet", rotary.sample_faucet, rotary.build, "lever"),
    _cat("knob", rotary.sample_knob, rotary.build, "knob"),
    _cat("toggle_switch", rotary.sample_toggle, rotary.build, "rocker"),
    _cat("zipper_pouch", zipper.sample_zipper, zipper.build, "slider"),
)}
