"""Wipe and dust a marked region of a surface with a held pad tool (sponge, towel, eraser; duster,
brush).

Target frame: a `surface_library.Surface`, its region (lo, hi) on the top at `top_height`. Tool
frame: a `surface_library.PadTool`, its pad's face centred at the origin. The demonstration
lowers the pad onto the region and sweeps it in overlapping strokes (`coverage.raster`), pressed
PRESS m (wipe) or BRUSH m (dust) into the top. A `coverage.Coverage` monitor marks the cells under
the tool's contact patch while the tool pushes on the top with >= min_force N in total.
Success: >= 70% of the region's cells covered (`coverage.COVERED`).
"""
from __future__ import annotations

from mt3.tasks.families.common import monitor_reached
from mt3.tasks.families.coverage import COVERED, Coverage, raster
from mt3.tasks.family import Family

PRESS, BRUSH = 0.005, 0.004     # m the demonstration's pad face goes below the top
STROKE = 0.07                    # m/s along a stroke


class WipeCoverage(Coverage):
    min_force = 0.5   # N


class DustCoverage(Coverage):
    min_force = 0.2   # N: a duster barely pushes


def wipe_demo(p, tool, _skill=None):
    return raster(p, tool, PRESS, STROKE, tool.work_grasp)


def dust_demo(p, tool, _skill=None):
    return raster(p, tool, BRUSH, STROKE, tool.work_grasp)


_TOOL = dict(secondary_grasp=lambda tool: tool.work_grasp, targets=frozenset({"surface"}),
             secondary_tags=frozenset({"graspable"}))
FAMILIES = (
    Family("wipe", "wipe", wipe_demo, monitor_reached("fraction", COVERED),
           ("wipe the {target} with the {secondary}", "clean the {target} with the {secondary}",
            "use the {secondary} to wipe the {target}", "wipe the dirty patch off the {target} with the {secondary}"),
           monitor=WipeCoverage, **_TOOL),
    Family("dust", "dust", dust_demo, monitor_reached("fraction", COVERED),
           ("dust the {target} with the {secondary}", "use the {secondary} to dust the {target}",
            "brush the dust off the {target} with the {secondary}",
            "clean the dust from the {target} with the {secondary}"),
           monitor=DustCoverage, **_TOOL),
)
