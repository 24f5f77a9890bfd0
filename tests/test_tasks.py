"""TaskSuite / Task: determinism, splits, scene randomisation, config validation, episodes."""
from __future__ import annotations

import json

import numpy as np
import pytest

from mt3.errors import ConfigError, UnknownTask
from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES
from mt3.sim.scene import TABLE_HEIGHT, TASK_SPACE_XY_HI, TASK_SPACE_XY_LO
from mt3.tasks.registry import SKILLS
from mt3.tasks.episode import make_episode
from mt3.tasks.suite import SuiteConfig, TaskSuite


def _scene_summary(objects):
    return [(o.name, np.round(o.T_world_obj, 9).tobytes()) for o in objects]


def test_suite_enumerates_skill_x_instance_and_is_deterministic():
    a, b = TaskSuite(SuiteConfig(seed=3, n_instances=5)), TaskSuite(SuiteConfig(seed=3, n_instances=5))
    assert len(a) == len(SKILLS) * 5 and a.ids() == b.ids()
    assert "open drawer/drawer-03" in a.ids()
    t = a["open drawer/drawer-03"]
    assert t.instance.params == b["open drawer/drawer-03"].instance.params
    s1 = _scene_summary(t.make_scene(a.scene_rng(t, 0)))
    s2 = _scene_summary(b["open drawer/drawer-03"].make_scene(b.scene_rng(t, 0)))
    assert s1 == s2
    assert s1 != _scene_summary(t.make_scene(a.scene_rng(t, 1)))
    other = TaskSuite(SuiteConfig(seed=4))["open drawer/drawer-03"]
    assert other.instance.params != t.instance.params


def test_seen_and_unseen_splits_partition_the_tasks():
    seen = TaskSuite(SuiteConfig(n_instances=10, split="seen"))
    unseen = TaskSuite(SuiteConfig(n_instances=10, split="unseen"))
    everything = TaskSuite(SuiteConfig(n_instances=10))
    assert set(seen.ids()) | set(unseen.ids()) == set(everything.ids())
    assert not set(seen.ids()) & set(unseen.ids())
    assert all(t.instance.index % 5 == 4 and t.split == "unseen" for t in unseen)


def test_skill_filter_and_unknown_task():
    suite = TaskSuite(SuiteConfig(skills=("press button",), n_instances=3))
    assert suite.skills() == ["press button"] and len(suite) == 3
    with pytest.raises(UnknownTask, match="press button"):
        SuiteConfig(skills=("press buton",))
    with pytest.raises(UnknownTask):
        suite["open drawer/drawer-00"]


@pytest.mark.parametrize("bad", [dict(n_instances=0), dict(yaw_range_deg=200), dict(distractors=(5, 2)),
                                 dict(split="test")])
def test_config_validation(bad):
    with pytest.raises(ConfigError):
        SuiteConfig(**bad)


def test_config_json_round_trip():
    c = SuiteConfig(seed=5, n_instances=7, skills=("open drawer", "press button"), yaw_range_deg=180,
                    distractors=(6, 9), split="unseen")
    assert SuiteConfig.from_dict(json.loads(json.dumps(c.to_dict()))) == c


@pytest.mark.parametrize("yaw_range", [45.0, 180.0])
def test_scenes_randomise_target_and_place_non_overlapping_distractors(yaw_range):
    suite = TaskSuite(SuiteConfig(seed=1, yaw_range_deg=yaw_range))
    lo, hi = np.array(TASK_SPACE_XY_LO), np.array(TASK_SPACE_XY_HI)
    positions = []
    for t in suite:
        for e in range(3):
            objs = t.make_scene(suite.scene_rng(t, e))
            target = objs[0]
            assert target.name == t.target == t.instance.category
            p = target.T_world_obj[:3, 3]
            assert np.all(p[:2] >= lo) and np.all(p[:2] <= hi) and p[2] == TABLE_HEIGHT
            positions.append(p[:2])
            yaw = float(se3.yaw_of(target.T_world_obj))
            if CATEGORIES[t.instance.category].faces_robot:
                yaw -= np.arctan2(-p[1], -p[0])
            yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
            assert abs(np.rad2deg(yaw)) <= yaw_range + 1e-6
            distractors = [o for o in objs if o.name.startswith("distractor_")]
            assert 5 <= len(distractors) <= 20
            assert [o.name for o in distractors] == [f"distractor_{k}" for k in range(len(distractors))]
            labels = [o.name for o in objs]
            assert len(set(labels)) == len(labels)
            if t.secondary is not None:
                assert t.secondary.category in labels
    positions = np.array(positions)
    assert np.ptp(positions[:, 0]) > 0.25 and np.ptp(positions[:, 1]) > 0.5  # spread over the task space


def test_distractors_do_not_overlap_each_other_or_the_target():
    suite = TaskSuite(SuiteConfig(seed=2, distractors=(20, 20)))
    t = suite["open drawer/drawer-00"]
    rng = suite.scene_rng(t, 0)
    objs = t.make_scene(rng)
    xy = np.array([o.T_world_obj[:2, 3] for o in objs if o.name.startswith("distractor_")])
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1) + np.eye(len(xy))
    assert len(xy) == 20 and d.min() > 0.02
    center = (objs[0].T_world_obj @ np.array([*t.instance.footprint_center, 0, 1]))[:2]
    assert np.linalg.norm(xy - center, axis=1).min() > t.instance.footprint_radius


def test_episode_sets_initial_joints_and_reports_ground_truth():
    suite = TaskSuite(SuiteConfig(seed=0, skills=("close drawer",), distractors=(5, 5)))
    t = suite[0]
    ep = make_episode(t, np.random.default_rng(0), render=False)
    travel = t.instance.params.travel
    assert ep.world.joint_qpos("drawer/slide") == pytest.approx(0.8 * travel, abs=0.01)
    assert not ep.success()                       # still open
    gt = t.ground_truth(ep.world)
    assert gt["instance"] == "drawer-00" and gt["task"] == "close drawer/drawer-00"
    np.testing.assert_allclose(gt["T_world_obj"], ep.world.object_pose("drawer"), atol=1e-9)
    ep.world.data.joint("drawer/slide").qpos[0] = 0.0
    ep.world.forward()
    assert ep.success()


def test_scene_streams_do_not_depend_on_the_skill_filter():
    full = TaskSuite(SuiteConfig(seed=4))
    only = TaskSuite(SuiteConfig(seed=4, skills=("press button",)))
    t = only[2]
    assert _scene_summary(t.make_scene(only.scene_rng(t, 3))) == \
        _scene_summary(full[t.id].make_scene(full.scene_rng(full[t.id], 3)))


def test_thousand_suite_has_the_papers_counts():
    """`--suite thousand`: 1,000 seen + 100 unseen tasks over all 31 macro skills, per macro skill as many
    as the paper's tables, on >= 150 micro skills and >= 400 object instances, no task twice."""
    from collections import Counter

    from mt3.tasks.registry import MACROS, paper_tasks
    from mt3.tasks.suite import suite_config

    suite = TaskSuite(suite_config("thousand"))
    counts = suite.counts()
    assert counts["split"] == {"seen": 1000, "unseen": 100} and len(set(suite.ids())) == 1100
    assert set(counts["macro"]) == set(MACROS) and len(counts["micro"]) >= 150 and counts["instances"] >= 400
    for split in ("seen", "unseen"):
        want: Counter = Counter()
        for macro, _, n in paper_tasks(split):
            want[macro] += n
        assert Counter(t.skill.macro for t in suite if t.split == split) == want


def test_paper_allocation_is_filtered_not_redrawn_by_skills_and_split():
    from mt3.tasks.suite import suite_config

    full = TaskSuite(suite_config("thousand"))
    some = ("pick up mug", "open drawer")
    part = TaskSuite(suite_config("thousand", skills=some, split="unseen"))
    assert part.ids() == [t.id for t in full if t.skill.name in some and t.split == "unseen"] and len(part) > 0
    with pytest.raises(ConfigError, match="allocation"):
        SuiteConfig(allocation="uniform")
