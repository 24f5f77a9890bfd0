"""Iron a garment laid flat with the held iron.

Target frame: a `surface_library.Surface` of kind "garment" (a flat cloth layer, welded: a rigid
stand-in for a garment already smoothed out), its region (lo, hi) the cloth's body less a margin.
Tool frame: a `surface_library.PadTool` (the iron), its sole's face centred at the origin. The
demonstration sets the sole on the cloth and sweeps it in overlapping strokes pressed PRESS m into
the cloth (`coverage.raster`). A `coverage.Coverage` monitor marks the cells under the sole's
contact patch only while it presses on the cloth with >= PRESS_FORCE N in total.
Success: >= 70% of the region's cells pressed (`coverage.COVERED`).
"""
from __future__ import annotations

from mt3.tasks.families.common import monitor_reached
from mt3.tasks.families.coverage import COVERED, Coverage, raster
from mt3.tasks.family import Family

PRESS = 0.006         # m the demonstration's sole goes below the cloth's top
PRESS_FORCE = 4.0     # N of total normal force that counts as pressing
STROKE = 0.06         # m/s


class Pressing(Coverage):
    min_force = PRESS_FORCE


def demo(p, iron, _skill=None):
    return raster(p, iron, PRESS, STROKE, iron.work_grasp)


FAMILIES = (
    Family("iron", "iron", demo, monitor_reached("fraction", COVERED),
           ("iron the {target}", "iron the {target} with the {secondary}", "press the creases out of the {target}",
            "run the {secondary} over the {target}"),
           secondary_grasp=lambda iron: iron.work_grasp, monitor=Pressing, targets=frozenset({"surface"}),
           secondary_tags=frozenset({"graspable"})),
)
