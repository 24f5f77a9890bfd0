"""Fold / unfold on the two-panel cloth stand-in (`mt3.sim.objects.cloth_panels`): each predicate
passes its scripted demonstration and fails the near misses -- released half way, laid 5 cm short,
never let go, the cloth dragged. Rollouts run without rendering (one rendered scene checks the masks)."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.sim.objects import CATEGORIES, cloth_panels, make_instance
from mt3.tasks.episode import make_episode
from mt3.tasks.families import fold
from mt3.tasks.family import TIP_BEYOND_TCP
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite
from test_families_rigid import moved, never_open, rollout


def test_registry_has_fold_and_unfold_on_the_panel_cloths():
    for macro in ("fold", "unfold"):
        skills = [s for s in SKILLS.values() if s.macro == macro]
        assert len(skills) >= 2 and {s.category for s in skills} <= set(cloth_panels.CATEGORIES), skills
    for name, cat in cloth_panels.CATEGORIES.items():
        assert CATEGORIES[name] is cat and cat.free and cat.n_instances >= 7 and set(cat.joints) == {"fold", "tab"}
        sizes = {round(2 * make_instance(name, i).params.fold_length, 3) for i in range(cat.n_instances)}
        assert len(sizes) == cat.n_instances and 0.2 <= min(sizes) and max(sizes) <= 0.4, sizes


@pytest.mark.parametrize("name", sorted(cloth_panels.CATEGORIES))
def test_folded_geometry_stacks_the_corners_one_thickness_apart(name):
    p = make_instance(name, 0).params
    flat, done = p.corners_at(0.0), p.corners_at(np.pi)
    for s in "-+":
        assert np.isclose(np.linalg.norm(flat["f" + s] - flat["a" + s]), 2 * p.fold_length)
        assert np.isclose(np.linalg.norm(done["f" + s] - done["a" + s]), p.thickness)
    assert fold.TOL > 5 * p.thickness    # the tolerance is not eaten by the stacking
    assert cloth_panels.TIP_BEYOND_TCP == TIP_BEYOND_TCP


def test_the_cloth_shows_in_the_head_camera_masks():
    task = TaskSuite(SuiteConfig(seed=0, n_instances=1, skills=("unfold cloth",), distractors=(0, 0)))[0]
    ep = make_episode(task, np.random.default_rng(0), render=True, phrasing=0)
    try:
        assert ep.world.capture().masks[task.target].sum() > 2000
    finally:
        ep.world.close()


def _carry_to(q1: float, q0: float = 0.0):
    """A demo edit: the same pinch and arc, let go at fold angle q1 (rad)."""
    return lambda keys, p, s: fold.carry(p, q0, q1)


def test_fold_needs_the_flap_laid_on_the_base_and_released():
    ep, ok = rollout("fold cloth")
    assert ok
    assert not rollout("fold cloth", never_open)[1]
    assert not rollout("fold cloth", _carry_to(np.pi / 2))[1]                       # let go half way, at 90 deg
    L = make_instance("cloth", 0).params.fold_length
    assert not rollout("fold cloth", _carry_to(np.pi - 0.05 / L))[1]               # laid 5 cm short


def test_fold_must_not_drag_the_cloth():
    ep, ok = rollout("fold cloth", lambda k, p, s: moved(k, 2, (0.05, 0.0, 0.0)))  # pulled 5 cm off, then folded
    k = fold.corners(ep.world, ep.task.context(ep.world))
    assert not ok and all(np.linalg.norm(k["f" + s] - k["a" + s]) <= fold.TOL for s in "-+")   # folded, but dragged


def test_fold_shorts_passes():
    assert rollout("fold shorts")[1]


def test_unfold_needs_the_cloth_spread_flat():
    assert rollout("unfold cloth")[1]
    assert rollout("unfold shorts")[1]
    assert not rollout("unfold cloth", _carry_to(np.pi / 2, np.pi))[1]             # left standing at 90 deg
    assert not rollout("unfold cloth", _carry_to(0.3, np.pi))[1]                   # 17 deg up: distances pass, not flat
    assert not rollout("unfold cloth", never_open)[1]
