"""Scene builder and SimWorld: determinism, state round trips, poses, joints, contacts, errors."""
from __future__ import annotations

import mujoco
import numpy as np
import pytest

from mt3.errors import SimError
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world


def box(half=(0.02, 0.02, 0.02)):
    def build(body: mujoco.MjsBody, prefix: str) -> None:
        body.add_geom(name=f"{prefix}box", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                      pos=[0, 0, half[2]], rgba=[0.7, 0.3, 0.2, 1], mass=0.1)
    return build


def drawer(body: mujoco.MjsBody, prefix: str) -> None:
    """A cabinet with a sliding drawer (joint "<prefix>slide")."""
    body.add_geom(name=f"{prefix}case", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.1, 0.1, 0.01],
                  pos=[0, 0, 0.01])
    d = body.add_body(name=f"{prefix}tray", pos=[0, 0, 0.05])
    d.add_joint(name=f"{prefix}slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[1, 0, 0],
                range=[0, 0.15])
    d.add_geom(name=f"{prefix}tray", type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.08, 0.08, 0.02],
               mass=0.3)


def at(x, y, z=TABLE_HEIGHT):
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def scene():
    return [SceneObject("cube", box(), at(0.6, 0.0)),
            SceneObject("drawer", drawer, at(0.6, 0.3), free=False, category="drawer"),
            SceneObject("distractor_0", box((0.03, 0.03, 0.03)), at(0.5, -0.3))]


@pytest.fixture(scope="module")
def world():
    return build_world(scene(), seed=0, render=False)


def test_objects_and_frames(world):
    np.testing.assert_allclose(world.object_pose("cube"), at(0.6, 0.0), atol=1e-9)
    assert world.joint_qpos("drawer/slide") == 0.0
    assert world.model.geom("drawer/tray").id >= 0
    lo, hi = world.task_space
    assert np.allclose(hi[:2] - lo[:2], [0.45, 0.80])
    assert world.table_height == TABLE_HEIGHT
    np.testing.assert_allclose(world.arm_qpos(), world.home_qpos, atol=1e-9)
    T = world.T_world_ee
    np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-9)


def test_objects_rest_on_the_table(world):
    world.reset()
    world.step(300)
    assert world.object_pose("cube")[2, 3] == pytest.approx(TABLE_HEIGHT, abs=2e-3)
    assert world.contacts_between("cube", "table")
    assert not world.contacts_between("cube", "distractor_0")
    assert not world.gripper_contacts("cube")


def test_resting_objects_sleep_and_contact_queries_wake_them(world):
    """MuJoCo's island sleeping: at rest the objects' trees sleep and keep no contacts, the robot's never
    does; a contact query wakes the world, so it still sees the cube on the table."""
    world.reset()
    world.step(300)
    m, d = world.model, world.data
    assert m.opt.enableflags & int(mujoco.mjtEnableBit.mjENBL_SLEEP)
    cube, robot = m.body_treeid[m.body("cube").id], m.dof_treeid[world.arm_dof_adr[0]]
    assert d.tree_asleep[cube] >= 0 and d.tree_asleep[robot] < 0
    cube_geoms = np.flatnonzero(m.geom_bodyid == m.body("cube").id)
    assert not np.isin(d.contact.geom[:d.ncon], cube_geoms).any()
    assert world.contacts_between("cube", "table")
    assert d.tree_asleep[cube] < 0


def test_same_seed_same_model_and_state():
    a, b = build_world(scene(), seed=3, render=False), build_world(scene(), seed=3, render=False)
    for field in ("qpos0", "body_pos", "body_quat", "geom_size", "actuator_gainprm"):
        np.testing.assert_array_equal(getattr(a.model, field), getattr(b.model, field))
    for w in (a, b):
        w.set_gripper(1.0)
        w.step(100)
    np.testing.assert_array_equal(a.get_state(), b.get_state())


def test_state_round_trip_replays_exactly(world):
    world.reset()
    world.set_object_pose("cube", at(0.65, 0.05, TABLE_HEIGHT + 0.05))  # drop it
    state = world.get_state()
    world.step(50)
    after = world.get_state()
    world.set_state(state)
    np.testing.assert_array_equal(world.get_state(), state)
    world.step(50)
    np.testing.assert_array_equal(world.get_state(), after)
    with pytest.raises(SimError, match="sim state"):
        world.set_state(state[:-1])


def test_set_object_pose_free_and_welded(world):
    world.reset()
    T = at(0.7, -0.1)
    T[:3, :3] = [[0, -1, 0], [1, 0, 0], [0, 0, 1]]
    world.set_object_pose("cube", T)
    np.testing.assert_allclose(world.object_pose("cube"), T, atol=1e-9)
    world.set_object_pose("drawer", at(0.6, 0.35))
    np.testing.assert_allclose(world.object_pose("drawer")[:3, 3], [0.6, 0.35, TABLE_HEIGHT])
    world.set_object_pose("drawer", at(0.6, 0.3))


def test_bad_inputs_raise_sim_errors():
    with pytest.raises(SimError, match="unique"):
        build_world([SceneObject("cube", box(), at(0.6, 0)), SceneObject("cube", box(), at(0.5, 0))],
                    render=False)
    with pytest.raises(SimError, match="reserved"):
        SceneObject("table", box(), at(0.6, 0))
    with pytest.raises(SimError, match="lowercase"):
        SceneObject("Mug/1", box(), at(0.6, 0))
    with pytest.raises(SimError, match="rotation"):
        SceneObject("cube", box(), np.diag([1.0, 1.0, -1.0, 1.0]))
    with pytest.raises(SimError, match="no geoms"):
        build_world([SceneObject("ghost", lambda body, prefix: None, at(0.6, 0))], render=False)

    def broken(body, prefix):
        raise RuntimeError("oops")

    with pytest.raises(SimError, match="building object 'cube'"):
        build_world([SceneObject("cube", broken, at(0.6, 0))], render=False)


def test_world_queries_fail_loudly(world):
    with pytest.raises(SimError, match="no object"):
        world.object_pose("mug")
    with pytest.raises(SimError, match="no joint"):
        world.joint_qpos("slide")
    with pytest.raises(SimError, match="render=False"):
        world.capture()
    with pytest.raises(SimError, match="joint limits"):
        world.set_arm_qpos(np.full(7, 9.0))
