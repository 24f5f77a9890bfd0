"""The coverage families (wipe, dust, iron): the coverage grid marks what a contact patch covers,
and each predicate passes its scripted demonstration and fails a scripted near miss -- the tool
hovering 1 cm over the region, strokes that stop half way, an iron that rests on the cloth without
pressing. Rollouts run without rendering, one scene each (`test_families_rigid.rollout`)."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mt3.sim.objects import make_instance, surface_library
from mt3.tasks.families.coverage import COVERED, Grid, hull
from mt3.tasks.registry import SKILLS
from test_families_rigid import rollout

MACROS = {"wipe": 3, "dust": 3, "iron": 3}
FIRST = {"wipe": "wipe plate with sponge", "dust": "dust shelf with duster", "iron": "iron shirt"}


def test_registry_has_the_coverage_micro_skills():
    count = {m: sum(s.macro == m for s in SKILLS.values()) for m in MACROS}
    assert all(count[m] >= n for m, n in MACROS.items()), count
    for macro, name in FIRST.items():   # the quick suite's pick is the most robust one
        assert next(s for s in SKILLS.values() if s.macro == macro).name == name
    for s in SKILLS.values():
        if s.macro in MACROS:
            assert s.secondary in surface_library.CATEGORIES and s.category in surface_library.CATEGORIES


def test_surface_and_tool_categories_vary_and_fit_the_gripper():
    for name, cat in surface_library.CATEGORIES.items():
        assert cat.n_instances >= 7
        a, b = make_instance(name, 0).params, make_instance(name, 4).params
        assert a != b and a.rgba != b.rgba
        if "surface" in cat.tags:
            assert not cat.free and 0.03 < a.rx < a.sx / 2 and 0.03 < a.ry <= a.sy / 2
        else:   # a held tool: fingertips stay >= 5 mm over the pad for a 1 cm grasp shift
            assert 0.015 < a.grasp_width <= 0.06
            assert a.work_grasp[2, 3] - 0.019 - 0.01 >= a.pt + 0.005


# ------------------------------------------------------------------ the grid
def test_grid_marks_the_cells_under_a_patch_a_line_and_a_point():
    g = Grid((-0.1, -0.05), (0.1, 0.05), cell=0.02)      # 10 x 5 cells
    assert g.shape == (10, 5) and g.fraction == 0.0
    g.mark(np.array([[-0.1, -0.05], [0.0, -0.05], [0.0, 0.05], [-0.1, 0.05], [-0.05, 0.0]]))  # the left half
    assert g.fraction == pytest.approx(0.5)
    assert len(hull(np.array([[0, 0], [1, 0], [1, 1], [0, 1], [0.5, 0.5]]))) == 4
    g2 = Grid((-0.1, -0.05), (0.1, 0.05), cell=0.02)
    g2.mark(np.array([[0.05, -0.05], [0.05, 0.05]]))      # a line contact across the region: one column
    assert g2.fraction == pytest.approx(0.1)
    g2.mark(np.array([[0.5, 0.5]]))                        # a point outside the region marks nothing
    assert g2.fraction == pytest.approx(0.1)


# ------------------------------------------------------------------ near misses
def hover(keys, p, tool):
    """Every keyframe 1 cm over the tool's face touching the top: it never touches the region."""
    return lifted(0.01)(keys, p, tool)


def half_strokes(keys, p, tool):
    """Strokes that stop where the pad's leading edge reaches the region's middle (x <= -ly/2)."""
    stop = (p.region[0][0] + p.region[1][0]) / 2 - tool.ly / 2
    out = []
    for k in keys:
        T = k.T_obj_ee.copy()
        T[0, 3] = min(T[0, 3], stop)
        out.append(dataclasses.replace(k, T_obj_ee=T))
    return out


@pytest.mark.parametrize("name", ["wipe plate with sponge", "dust shelf with duster", "iron shirt"])
def test_coverage_needs_contact_over_the_whole_region(name):
    ep, ok = rollout(name)
    assert ok and ep.task.context(ep.world).monitor.fraction >= COVERED
    ep, ok = rollout(name, hover)
    assert not ok and ep.task.context(ep.world).monitor.fraction == 0.0
    ep, ok = rollout(name, half_strokes)
    assert not ok and 0.3 < ep.task.context(ep.world).monitor.fraction < COVERED


def lifted(dz: float):
    """Every keyframe at least `dz` over the tool's face touching the top."""
    def edit(keys, p, tool):
        out = []
        for k in keys:
            T = k.T_obj_ee.copy()
            T[2, 3] = max(T[2, 3], p.top_height + tool.work_grasp[2, 3] + dz)
            out.append(dataclasses.replace(k, T_obj_ee=T))
        return out
    return edit


def test_iron_lifted_3_mm_irons_nothing():
    ep, ok = rollout("iron shirt", lifted(0.003))
    assert not ok and ep.task.context(ep.world).monitor.fraction < 0.1


def test_iron_counts_only_while_pressing(monkeypatch):
    from mt3.tasks.families import iron

    monkeypatch.setattr(iron.Pressing, "min_force", 1e4)   # no press is this hard: nothing counts
    ep, ok = rollout("iron shirt")
    m = ep.task.context(ep.world).monitor
    assert not ok and m.fraction == 0.0 and m.peak_force >= iron.PRESS_FORCE
