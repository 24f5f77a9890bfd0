"""Pick-up and place micro skills: scripted demos succeed, and `place_on` rejects near misses.

The demos use the scenes of `benchmarks/scripted_demos.py` (suite seed 0, instance k on scene
rng 1000 + k), so a failure here is also a failure of that table's first scenes.
"""
from __future__ import annotations

import numpy as np
import pytest

from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES, make_instance
from mt3.sim.robot import SimRobot
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from mt3.tasks.demonstrator import record_demo
from mt3.tasks.episode import teleport_arm
from mt3.tasks.family import SkillContext, up
from mt3.tasks.registry import SKILLS
from mt3.tasks.suite import SuiteConfig, TaskSuite

PICK = sorted(n for n, s in SKILLS.items() if s.family.name == "pick_up")
PLACE = sorted(n for n, s in SKILLS.items() if s.family.name in ("place_in", "place_on"))
#: A sample for the default run: objects of different shape kinds, both place families.
FAST_PICK = ("pick up can", "pick up apple", "pick up spoon")
FAST_PLACE = ("place apple in bowl", "place soda can in trash bin", "place cup on saucer")
SEEDS = (0, 1)   # scene k = instance k on rng 1000 + k


def _record(skills: tuple[str, ...]) -> None:
    suite = TaskSuite(SuiteConfig(seed=0, n_instances=len(SEEDS), skills=skills))
    for name in skills:
        tasks = [t for t in suite if t.skill.name == name]
        for k in SEEDS:
            task = tasks[k % len(tasks)]
            demo = record_demo(task, np.random.default_rng(1000 + k))   # raises DemoRejected
            assert demo.skill == name and len(demo.T_world_ee) == len(demo.gripper) > 10
            if SKILLS[name].secondary is None:
                assert demo.gripper[0] == 0.0 and demo.gripper[-1] == 1.0    # open, then holding
            else:
                assert demo.gripper[0] == 1.0 and demo.gripper[-1] == 0.0    # holding, then released


def test_the_registry_has_pick_up_and_place_rows():
    assert len(PICK) >= 15 and len(PLACE) >= 25
    assert len({SKILLS[n].category for n in PICK}) == len(PICK)          # one category per pick-up row
    assert len({(SKILLS[n].category, SKILLS[n].secondary) for n in PLACE}) == len(PLACE)
    for name in PLACE:   # the held object fits: inside the container's free disc, not far over the surface
        s = SKILLS[name]
        for i in range(5):   # a task pairs instance i of the target with instance i of the held object
            p, held = make_instance(s.category, i).params, make_instance(s.secondary, i).params
            if s.family.name == "place_in":
                assert held.footprint_radius - 0.005 < p.inner_radius, (name, i)
            else:
                assert held.footprint_radius < p.footprint_radius + 0.02, (name, i)
    assert set(FAST_PICK) <= set(PICK) and set(FAST_PLACE) <= set(PLACE)


def test_scripted_demos_succeed_for_a_sample():
    _record(FAST_PICK + FAST_PLACE)


@pytest.mark.slow
@pytest.mark.parametrize("name", PICK + PLACE)
def test_scripted_demos_succeed_for_every_row(name):
    _record((name,))


# --------------------------------------------------------------------------- place_on near misses
@pytest.fixture(scope="module")
def table():
    """A coaster and a cup on the table (no distractors), and the robot."""
    insts = {"coaster": make_instance("coaster", 1), "cup": make_instance("cup", 1)}
    spots = {"coaster": (0.6, 0.0), "cup": (0.6, 0.25)}
    objs = [SceneObject(c, insts[c].builder(), se3.make_4dof(x, y, TABLE_HEIGHT, 0.2), free=CATEGORIES[c].free)
            for c, (x, y) in spots.items()]
    w = build_world(objs, render=False)
    w.step(100)
    w.insts = insts
    return w, SimRobot(w)


def _on(world):
    ctx = SkillContext(target="coaster", params=world.insts["coaster"].params, secondary="cup",
                       secondary_params=world.insts["cup"].params, rest_z=world.table_height)
    return SKILLS["place cup on coaster"].success(world, ctx)


def test_place_on_needs_the_object_resting_on_the_surface_and_released(table):
    world, robot = table
    coaster, cup = world.insts["coaster"].params, world.insts["cup"].params
    T_c = world.object_pose("coaster")
    on_top = T_c @ se3.make_4dof(0.0, 0.0, coaster.top_height + 0.001, 0.0)

    world.set_object_pose("cup", T_c @ se3.make_4dof(0.0, coaster.footprint_radius + cup.footprint_radius
                                                       + 0.02, 0.0, 0.0))
    world.step(200)
    assert not _on(world)                      # resting next to the coaster, on the table

    world.set_object_pose("cup", up(on_top, 0.03))
    assert not _on(world)                      # hovering 3 cm above it (still, not resting)

    world.set_object_pose("cup", on_top)
    world.step(300)
    assert _on(world)                          # resting on the coaster, released, still: placed

    T_grasp = world.object_pose("cup") @ cup.grasp_pose
    teleport_arm(world, robot, up(T_grasp, 0.002))
    robot.gripper("close")
    robot.hold(15)
    assert world.grasped("cup")
    assert not _on(world)                      # resting on it but still held
