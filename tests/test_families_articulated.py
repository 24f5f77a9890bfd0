"""Articulated macro families (open / close hinged panels and jars, twist, turn on / off, zip / unzip):
success predicates read the joint and reject scripted near misses; scripted demos succeed."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import DemoRejected
from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES, make_instance
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from mt3.tasks.demonstrator import record_demo
from mt3.tasks.family import SkillContext, MicroSkill
from mt3.tasks.families import FAMILIES
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite

OURS = [n for n, s in SKILLS.items() if s.family.name in {
    "open_hinged", "close_hinged", "close_lid", "open_jar", "close_jar", "twist_cap", "turn_on", "turn_off",
    "toggle_on", "toggle_off", "unzip", "zip"}]
SPOTS = {"cabinet_door": (0.55, -0.45), "box_lid": (0.95, -0.35), "jar": (0.45, 0.05), "faucet": (0.75, 0.05),
         "knob": (1.0, 0.1), "toggle_switch": (0.5, 0.45), "zipper_pouch": (0.85, 0.45)}


@pytest.fixture(scope="module")
def world():
    """One world with one instance of every articulated category used here, spread over the table."""
    insts = {c: make_instance(c, 1) for c in SPOTS}
    objs = [SceneObject(c, insts[c].builder(), se3.make_4dof(x, y, TABLE_HEIGHT, 0.0), free=False, category=c)
            for c, (x, y) in SPOTS.items()]
    w = build_world(objs, render=False)
    w.step(50)
    w.insts = insts
    return w


#: The lid-closing family has no registered micro skill (its scripted push lurches past 10 cm/s
#: when the lid drops shut, which the demo checks refuse); its predicate is still tested.
UNREGISTERED = {"close box lid": MicroSkill("close box lid", FAMILIES["close_lid"], "box_lid")}


def _skill(name: str) -> MicroSkill:
    return SKILLS[name] if name in SKILLS else UNREGISTERED[name]


def _check(world, skill: str, value: float, vel: float = 0.0) -> bool:
    """Set the skill's target joint to `value` (rad or m) at speed `vel` and read the predicate."""
    s = _skill(skill)
    p = world.insts[s.category].params
    j = world.data.joint(f"{s.category}/{p.joint.suffix}")
    j.qpos[0], j.qvel[0] = value, vel
    world.forward()
    return s.success(world, SkillContext(target=s.category, params=p, skill_params=s.params))


def _range(world, category):
    p = world.insts[category].params
    return p, float(p.joint.range[0]), float(p.joint.range[1])


def test_the_registry_has_the_issue_s_skill_counts():
    macros = [SKILLS[n].macro for n in OURS]
    opens = [n for n, s in SKILLS.items() if s.macro == "open"]
    closes = [n for n, s in SKILLS.items() if s.macro == "close"]
    assert len(opens) >= 5 and len(closes) >= 5
    assert macros.count("turn on") >= 3 and macros.count("turn off") >= 2
    assert {"twist", "zip", "unzip"} <= set(macros)


def test_doors_open_past_70_degrees_and_close_to_a_tenth(world):
    _, lo, hi = _range(world, "cabinet_door")
    for q, opened, closed in ((0.0, False, True), (0.05 * hi, False, True), (0.15 * hi, False, False),
                              (0.25 * hi, False, False), (np.deg2rad(65), False, False),
                              (np.deg2rad(72), True, False), (0.95 * hi, True, False)):
        assert _check(world, "open cabinet door", q) is opened, q
        assert _check(world, "close cabinet door", q) is closed, q


def test_lids_close_to_a_tenth(world):
    _, lo, hi = _range(world, "box_lid")
    for f, closed in ((0.0, True), (0.08, True), (0.12, False), (0.25, False), (0.55, False), (1.0, False)):
        assert _check(world, "close box lid", lo + f * (hi - lo)) is closed, f


def test_jar_twist_open_and_close_read_the_cap(world):
    _, lo, hi = _range(world, "jar")
    for deg, twisted in ((0, False), (60, False), (88, False), (92, True), (200, True)):
        assert _check(world, "twist jar", np.deg2rad(deg)) is twisted, deg
    for f, opened, closed in ((0.0, False, True), (0.08, False, True), (0.3, False, False), (0.85, False, False),
                              (0.92, True, False)):
        assert _check(world, "open jar", lo + f * (hi - lo)) is opened, f
        assert _check(world, "close jar", lo + f * (hi - lo)) is closed, f


def test_faucet_lever_on_above_60_percent_off_below_15(world):
    _, lo, hi = _range(world, "faucet")
    for f, on, off in ((0.0, False, True), (0.12, False, True), (0.2, False, False), (0.4, False, False),
                       (0.55, False, False), (0.65, True, False), (1.0, True, False)):
        assert _check(world, "turn on faucet", lo + f * (hi - lo)) is on, f
        assert _check(world, "turn off faucet", lo + f * (hi - lo)) is off, f


def test_knob_on_past_90_degrees_off_within_15(world):
    for deg, on, off in ((0, False, True), (12, False, True), (20, False, False), (60, False, False),
                         (85, False, False), (95, True, False), (150, True, False)):
        assert _check(world, "turn on knob", np.deg2rad(deg)) is on, deg
        assert _check(world, "turn off knob", np.deg2rad(deg)) is off, deg


def _settle(world, seconds: float = 1.0) -> None:
    world.step(int(round(seconds * 30)) * world.substeps)


@pytest.mark.parametrize("skill,sense", [("turn on toggle switch", 1.0), ("turn off toggle switch", -1.0)])
def test_toggle_must_pass_the_centre_and_rest_at_the_far_stop(world, skill, sense):
    p, _, _ = _range(world, "toggle_switch")
    joint = world.data.joint("toggle_switch/rocker")
    other = "turn off toggle switch" if sense > 0 else "turn on toggle switch"
    # Pushed from the near stop but not past the centre: fails, and springs back to where it came from.
    assert not _check(world, skill, -sense * 0.3 * p.throw)
    _settle(world)
    assert abs(joint.qpos[0] + sense * p.throw) < 0.1 * p.throw
    assert not SKILLS[skill].success(world, SkillContext("toggle_switch", p, skill_params=SKILLS[skill].params))
    assert SKILLS[other].success(world, SkillContext("toggle_switch", p, skill_params=SKILLS[other].params))
    # Just past the centre and moving: not yet; released, the spring snaps it to the far stop: success.
    assert not _check(world, skill, sense * 0.1 * p.throw, vel=sense * 2.0)
    _settle(world)
    assert SKILLS[skill].success(world, SkillContext("toggle_switch", p, skill_params=SKILLS[skill].params))
    # At the far stop but still swinging fast: not at rest.
    assert not _check(world, skill, sense * 0.97 * p.throw, vel=-sense * 3.0)


def test_zipper_needs_90_percent_of_the_travel(world):
    p, _, _ = _range(world, "zipper_pouch")
    for f, unzipped, zipped in ((0.0, False, True), (0.08, False, True), (0.15, False, False),
                                (0.5, False, False), (0.85, False, False), (0.93, True, False), (1.0, True, False)):
        assert _check(world, "unzip zipper pouch", f * p.travel) is unzipped, f
        assert _check(world, "zip zipper pouch", f * p.travel) is zipped, f


def test_close_and_zip_skills_start_from_the_other_end():
    for name, category, frac in (("close cabinet door", "cabinet_door", 0.8), ("close box lid", "box_lid", 0.8),
                                 ("turn off faucet", "faucet", 0.85), ("zip zipper pouch", "zipper_pouch", 1.0),
                                 ("close jar", "jar", 0.5)):
        p = make_instance(category, 0).params
        lo, hi = p.joint.range
        (suffix, q), = _skill(name).initial_joints(p).items()
        assert suffix in CATEGORIES[category].joints and np.isclose(q, lo + frac * (hi - lo))
    p = make_instance("knob", 0).params
    assert np.isclose(SKILLS["turn off knob"].initial_joints(p)["knob"], np.deg2rad(120))
    p = make_instance("toggle_switch", 0).params
    assert SKILLS["turn off toggle switch"].initial_joints(p) == {"rocker": p.throw}


def _record(names, seeds) -> list[str]:
    suite = TaskSuite(SuiteConfig(seed=0, n_instances=2, skills=tuple(names)))
    failed = []
    for task in suite:
        for k in seeds:
            try:
                record_demo(task, np.random.default_rng(1000 + k))
            except DemoRejected as exc:
                failed.append(f"{task.id} seed {k}: {exc}")
    return failed


def test_scripted_demos_succeed():
    assert _record(["twist jar", "turn on faucet", "unzip zipper pouch"], [0]) == []


@pytest.mark.slow
def test_scripted_demos_of_every_articulated_skill_succeed():
    assert _record(OURS, [0, 1]) == []
