"""Articulated object categories (doors, lids, caps, levers, knobs, switches, sliders): registry `CATEGORIES`.

Every entry is welded to the table (`free=False`), tagged "articulated" and lists its joint suffix;
the joint is named f"{label}/{suffix}". Params classes (their docstrings list the script-facing
geometry, object frame): `hinged.HingedParams` (cabinet_door, microwave, box_lid),
`rotary.JarParams`, `rotary.KnobParams`, `rotary.FaucetParams`, `rotary.ToggleParams`,
`zipper.ZipperParams`.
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
