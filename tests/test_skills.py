"""Micro skills: registry, object-frame demonstrators, honest success predicates on sim states."""
from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from mt3.errors import UnknownTask
from mt3.geometry import se3, so3
from mt3.sim.objects import CATEGORIES, make_instance
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from mt3.tasks.family import TIP_BEYOND_TCP, SkillContext, topdown
from mt3.tasks.registry import SKILLS, get_skill


def test_registry_covers_the_required_macro_skills():
    assert len(SKILLS) >= 6
    assert {"pick up", "place", "open", "close", "insert", "press"} <= {s.macro for s in SKILLS.values()}
    for name, s in SKILLS.items():
        assert name == name.lower() and name.startswith(s.macro) and s.category in CATEGORIES
        assert s.description.startswith(s.macro.split()[0])
        assert (s.secondary is None) == (s.secondary_grasp is None)
    with pytest.raises(UnknownTask, match="open drawer"):
        get_skill("open drawr")


def test_topdown_points_down_and_closes_fingers_along_phi():
    T = topdown((0.1, 0.2, 0.3), 0.7)
    assert so3.is_rotation(T[:3, :3])
    np.testing.assert_allclose(T[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(T[:3, 1], [np.cos(0.7), np.sin(0.7), 0], atol=1e-12)


@pytest.mark.parametrize("name", sorted(SKILLS))
def test_demonstrators_give_valid_object_frame_keyframes(name):
    s = SKILLS[name]
    for i in range(5):
        p = make_instance(s.category, i).params
        sp = make_instance(s.secondary, i).params if s.secondary else None
        keys = s.demonstrator(p, sp)
        assert len(keys) >= 3
        for k in keys:
            assert k.T_obj_ee.shape == (4, 4) and so3.is_rotation(k.T_obj_ee[:3, :3])
            assert k.gripper in (0.0, 1.0) and k.speed > 0 and k.wait >= 0
        P = np.array([k.T_obj_ee[:3, 3] for k in keys])
        # clear of the interaction: above it, or (a held vessel carried in under a tap) beside it
        beside = float(np.max(np.linalg.norm(P[1:, :2] - P[0, :2], axis=1)))
        assert P[0, 2] > P[:, 2].min() + 0.03 or (s.family.name in ("fill", "wash") and beside > 0.05), \
            "the start pose should be clear of the interaction"


def test_demonstrators_follow_instance_geometry():
    for i in range(5):
        d = make_instance("drawer", i).params
        grasp = SKILLS["open drawer"].demonstrator(d, None)[1]
        assert np.linalg.norm(grasp.T_obj_ee[:3, 3] - d.handle_pos) < 0.01 and grasp.gripper == 1.0
        m = make_instance("mug", i).params
        g = SKILLS["pick up mug"].demonstrator(m, None)[1].T_obj_ee
        handle_dir = np.array([np.cos(m.handle_yaw), np.sin(m.handle_yaw), 0])
        assert abs(g[:3, 1] @ handle_dir) < 1e-9  # fingers close across the handle direction
        b = make_instance("button", i).params
        press = SKILLS["press button"].demonstrator(b, None)
        assert min(k.T_obj_ee[2, 3] for k in press) - TIP_BEYOND_TCP < b.cap_top - b.travel  # fingertips


@pytest.fixture(scope="module")
def world():
    """One world with every category, spread over the table (no distractors)."""
    spots = {"mug": (0.45, -0.3), "bowl": (0.75, -0.3), "drawer": (0.7, 0.15), "peg": (0.45, 0.35),
             "hole": (0.5, 0.0), "button": (0.8, 0.45)}
    insts = {c: make_instance(c, 1) for c in spots}
    fit = SKILLS["insert peg into hole"].family.fit   # the hole made to fit its peg, as in a suite
    insts["hole"] = dataclasses.replace(insts["hole"], params=fit(insts["hole"].params, insts["peg"].params,
                                                                  SKILLS["insert peg into hole"].params))
    objs = [SceneObject(c, insts[c].builder(), se3.make_4dof(x, y, TABLE_HEIGHT, 0.3), free=CATEGORIES[c].free)
            for c, (x, y) in spots.items()]
    w = build_world(objs, render=False)
    w.step(200)
    w.insts = insts
    return w


def _ctx(world, target, secondary=None):
    return SkillContext(target=target, params=world.insts[target].params, secondary=secondary,
                        secondary_params=world.insts[secondary].params if secondary else None,
                        rest_z=world.table_height)


def test_open_and_close_read_the_drawer_joint(world):
    travel = world.insts["drawer"].params.travel
    ctx = _ctx(world, "drawer")
    for frac, opened, closed in ((0.0, False, True), (0.25, False, False), (0.55, False, False),
                                 (0.65, True, False), (0.9, True, False)):
        world.data.joint("drawer/slide").qpos[0] = frac * travel
        world.forward()
        assert SKILLS["open drawer"].success(world, ctx) is opened
        assert SKILLS["close drawer"].success(world, ctx) is closed


def test_press_reads_the_latch(world):
    ctx = _ctx(world, "button")
    travel = world.insts["button"].params.travel
    world.data.joint("button/latch").qpos[0] = 0.0
    world.forward()
    assert not SKILLS["press button"].success(world, ctx)
    world.data.joint("button/latch").qpos[0] = -travel
    world.forward()
    assert SKILLS["press button"].success(world, ctx)


def test_insert_needs_depth_alignment_and_a_tight_fit(world):
    ctx = _ctx(world, "hole", "peg")
    hole = world.insts["hole"].params
    T_hole = world.object_pose("hole")
    skill = SKILLS["insert peg into hole"]

    def peg_at(x=0.0, y=0.0, z=hole.floor + 0.001, yaw=0.0):
        world.set_object_pose("peg", T_hole @ se3.make_4dof(x, y, z, yaw))
        return skill.success(world, ctx)

    assert peg_at()
    assert peg_at(x=0.001) and peg_at(yaw=np.pi / 2)            # within the clearance; 4-fold symmetric
    assert not peg_at(x=0.003)                                  # 3 mm off: through the wall
    assert not peg_at(yaw=np.deg2rad(12))                       # turned: no 1.5 mm hole admits it
    assert not peg_at(z=hole.height - 0.5 * hole.depth)         # only half way down
    assert not peg_at(z=hole.height + 0.01)                     # above the rim
    assert not peg_at(x=hole.outer_half + 0.05, z=0.0)          # beside the block
    world.set_object_pose("peg", se3.make_4dof(0.45, 0.35, TABLE_HEIGHT, 0.0))


def test_place_needs_the_mug_resting_inside_the_bowl(world):
    ctx = _ctx(world, "bowl", "mug")
    skill = SKILLS["place mug in bowl"]
    bowl = world.insts["bowl"].params
    T_bowl = world.object_pose("bowl")
    world.set_object_pose("mug", T_bowl @ se3.make_4dof(0, 0, bowl.floor_height + 0.002, 0.0))
    world.step(300)
    assert skill.success(world, ctx)
    world.set_object_pose("mug", T_bowl @ se3.make_4dof(0.25, 0, 0.0, 0.0))  # on the table, next to it
    world.step(200)
    assert not skill.success(world, ctx)
    world.set_object_pose("mug", T_bowl @ se3.make_4dof(0, 0, 0.2, 0.0))     # falling through the air
    world.step(20)
    assert not skill.success(world, ctx)


def test_pick_up_requires_lift_and_grasp(world):
    ctx = _ctx(world, "mug")
    skill = SKILLS["pick up mug"]
    world.set_object_pose("mug", se3.make_4dof(0.45, -0.3, TABLE_HEIGHT, 0.0))
    world.step(50)
    assert not skill.success(world, ctx)
    world.set_object_pose("mug", se3.make_4dof(0.45, -0.3, TABLE_HEIGHT + 0.1, 0.0))
    assert not skill.success(world, ctx)    # lifted but not in the gripper: teleported, not picked
