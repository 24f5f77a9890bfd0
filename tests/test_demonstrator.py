"""Scripted demonstrations: valid Demo, recorded like MT3's human demos, honest success checks."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.data.demo import Demo
from mt3.errors import DemoRejected
from mt3.geometry import se3
from mt3.tasks.demonstrator import record_demo, record_suite, world_keyframes
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite

SUITE = TaskSuite(SuiteConfig(seed=0, n_instances=5))
#: The default run records one micro skill of each family; the slow run every micro skill.
SAMPLE = sorted({s.family.name: name for name, s in reversed(list(SKILLS.items()))}.values())
REST = sorted(set(SKILLS) - set(SAMPLE))


def _task(skill: str, index: int = 0):
    return [t for t in SUITE if t.skill.name == skill][index]


_DEMOS: dict[str, Demo] = {}


def _demo(skill: str) -> Demo:
    """One demo per skill (instance 1, rng 11), recorded once per test session."""
    if skill not in _DEMOS:
        _DEMOS[skill] = record_demo(_task(skill, 1), np.random.default_rng(11))
    return _DEMOS[skill]


@pytest.mark.parametrize("skill", SAMPLE + [pytest.param(s, marks=pytest.mark.slow) for s in REST])
def test_scripted_demo_succeeds_and_is_a_valid_mt3_demo(skill):
    task = _task(skill, 1)
    demo = _demo(skill)
    assert isinstance(demo, Demo)
    demo.validate()
    assert demo.skill == skill and demo.object_name == task.target and demo.description == task.description
    assert demo.metadata["source"] == "scripted" and demo.metadata["task"] == task.id
    assert demo.metadata["instance"] == task.instance.id and demo.metadata["robot"] == "sawyer+robotiq85"
    assert demo.rgb.shape == (480, 640, 3) and demo.mask.sum() > 50 and demo.sim_state is not None
    assert demo.rate_hz == 30.0 and demo.n > 30
    steps = se3.translation_distance(demo.T_world_ee[1:], demo.T_world_ee[:-1])
    assert steps.max() < 0.5 / 30                        # never faster than 0.5 m/s (a shake is fast)
    # The mask really covers the target: its points surround the object's ground-truth origin.
    pts = demo.points_world(voxel_size=0.01)
    p_obj = np.asarray(demo.metadata["T_world_obj"])[:3, 3]
    assert np.linalg.norm(np.median(pts, axis=0)[:2] - p_obj[:2]) < 0.25
    # The first pose is the scripted start (alignment) pose of this scene.
    held = demo.metadata["T_tcp_held"]  # held objects: the keyframes follow the grasp actually held
    traj = world_keyframes(task, np.asarray(demo.metadata["T_world_obj"]),
                           None if held is None else np.asarray(held))
    assert se3.translation_distance(demo.T_world_ee[0], traj.T_world_ee[0]) < 0.005


def test_same_seed_gives_the_same_demo():
    task = _task("press button", 0)
    a = record_demo(task, np.random.default_rng(5))
    b = record_demo(task, np.random.default_rng(5))
    np.testing.assert_allclose(a.T_world_ee, b.T_world_ee, atol=1e-9)
    np.testing.assert_array_equal(a.rgb, b.rgb)


def test_grasp_events_are_recorded():
    demo = _demo("open drawer")
    assert demo.gripper[0] == 0.0 and demo.gripper.max() == 1.0 and demo.gripper[-1] == 0.0
    place = _demo("place mug in bowl")
    assert place.gripper[0] == 1.0 and place.gripper[-1] == 0.0   # starts holding the mug, releases it


def test_a_failing_rollout_is_rejected():
    import dataclasses

    task = _task("press button", 0)
    family = task.skill.family

    def hover(p, sp, q):  # sabotaged script: stays at the start pose, never presses
        return family.demonstrator(p, sp, q)[:1] * 2

    broken_skill = dataclasses.replace(task.skill, family=dataclasses.replace(family, demonstrator=hover))
    broken = dataclasses.replace(task, skill=broken_skill)
    with pytest.raises(DemoRejected, match="success check"):
        record_demo(broken, np.random.default_rng(0))


def test_record_suite_yields_one_demo_per_task():
    suite = TaskSuite(SuiteConfig(seed=0, n_instances=2, skills=("press button",), distractors=(5, 5)))
    out = list(record_suite(suite, demos_per_task=1))
    assert [t.id for t, _ in out] == suite.ids()
    assert all(isinstance(d, Demo) and d.metadata["task"] == t.id for t, d in out)


@pytest.mark.slow
@pytest.mark.parametrize("skill", sorted(SKILLS))
def test_scripted_success_rate_over_20_seeded_scenes(skill):
    tasks = [t for t in SUITE if t.skill.name == skill]
    ok = 0
    for k in range(20):
        try:
            record_demo(tasks[k % len(tasks)], np.random.default_rng(1000 + k))
            ok += 1
        except DemoRejected:
            pass
    assert ok >= 19, f"{skill}: {ok}/20"


@pytest.mark.parametrize("skill", SAMPLE + [pytest.param(s, marks=pytest.mark.slow) for s in REST])
def test_micro_skills_record_on_two_more_seeds(skill):
    """The scripted bar is >= 95% (benchmarks/scripted_demos.py), so 2 of 3 seeds must succeed."""
    ok = 0
    for seed in (21, 22, 23):
        try:
            ok += record_demo(_task(skill, 0), np.random.default_rng(seed)).n > 10
        except DemoRejected:
            pass
    assert ok >= 2
