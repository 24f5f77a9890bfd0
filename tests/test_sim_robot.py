"""SimRobot: Robot protocol, IK servo tracking, gripper, box lift, collision-free plan_to."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import IKFailed, PlanningFailed
from mt3.robot.protocol import Robot
from mt3.sim.assets import READY_QPOS
from mt3.sim.robot import SimRobot
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from sim_scenes import at, box, top_down

BOX_HALF = 0.02


@pytest.fixture(scope="module")
def setup():
    objects = [SceneObject("cube", box([BOX_HALF] * 3), at(0.60, 0.0)),
               SceneObject("distractor_0", box([0.05, 0.05, 0.15], (0.3, 0.3, 0.8, 1)),
                           at(0.60, -0.30), free=False)]
    world = build_world(objects, seed=0, render=False)
    return world, SimRobot(world)


def test_implements_robot_protocol(setup):
    _, robot = setup
    assert isinstance(robot, Robot)
    assert robot.control_hz == 30.0


def test_servo_tracks_a_10cm_circle_within_5mm(setup):
    world, robot = setup
    world.reset()
    centre = np.array([0.55, 0.05, 0.10])

    def target(k: int) -> np.ndarray:
        a = 2 * np.pi * k / 120  # one lap in 4 s at 30 Hz
        return top_down(*(centre + 0.05 * np.array([np.cos(a), np.sin(a), 0.0])))

    robot.plan_to(target(0))
    errors = []
    for k in range(121):
        robot.servo(target(k))
        T = robot.ee_pose()
        errors.append(np.linalg.norm(T[:3, 3] - target(k)[:3, 3]))
        np.testing.assert_allclose(T[:3, :3], target(k)[:3, :3], atol=0.02)
    assert max(errors) < 0.005
    assert world.data.time == pytest.approx(len(errors) / 30.0, abs=0.5 + world.data.time)


def test_plan_to_reaches_goal_without_touching_obstacles(setup):
    world, robot = setup
    world.reset()
    goal = top_down(0.60, -0.15, 0.05)  # next to the tall blue distractor
    report = robot.plan_to(goal)
    assert np.linalg.norm(report.T_world_ee_reached[:3, 3] - goal[:3, 3]) < 0.005
    assert report.n_waypoints >= 2
    assert report.planning_time_s < 3.0
    assert not world.contacts_between("distractor_0", "base")
    assert not world.contacts_between("cube", "base")


def test_plan_to_refuses_a_goal_inside_the_table(setup):
    world, robot = setup
    world.reset()
    q0 = world.arm_qpos()
    with pytest.raises(PlanningFailed, match="collision"):
        robot.plan_to(top_down(0.70, 0.2, TABLE_HEIGHT - 0.05))
    np.testing.assert_array_equal(world.arm_qpos(), q0)
    assert world.data.time == 0.0


def test_plan_to_refuses_an_unreachable_goal(setup):
    world, robot = setup
    world.reset()
    q0 = world.arm_qpos()
    with pytest.raises(IKFailed):
        robot.plan_to(top_down(2.5, 0.0, 0.2))
    np.testing.assert_array_equal(world.arm_qpos(), q0)


def test_top_down_grasp_lifts_a_box(setup):
    world, robot = setup
    world.reset()
    x, y, z = 0.60, 0.0, TABLE_HEIGHT + 0.03  # open fingertips reach ~2.2 cm below the TCP
    robot.plan_to(top_down(x, y, z + 0.12))
    for k in range(30):  # descend 12 cm in 1 s
        robot.servo(top_down(x, y, z + 0.12 * (1 - (k + 1) / 30)))
    robot.gripper("close")
    assert world.grasped("cube")
    assert 0.1 < world.gripper_state < 0.9  # stopped by the 4 cm box
    for k in range(45):  # lift 15 cm in 1.5 s
        robot.servo(top_down(x, y, z + 0.15 * (k + 1) / 45))
    robot.hold(15)
    assert world.object_pose("cube")[2, 3] > TABLE_HEIGHT + 0.12
    assert world.grasped("cube")
    robot.gripper("open")
    robot.hold(30)
    assert not world.gripper_contacts("cube")
    assert world.gripper_state < 0.1


def test_servo_rejects_bad_targets(setup):
    _, robot = setup
    with pytest.raises(PlanningFailed):
        robot.servo(np.full((4, 4), np.nan))
    with pytest.raises(ValueError):
        robot.gripper("half")


def test_plan_to_carries_a_held_object_and_checks_it_for_collisions():
    bar_half = [0.02, 0.02, 0.10]
    world = build_world([SceneObject("bar", box(bar_half, mass=0.05), at(0.60, 0.10))],
                        render=False)
    robot = SimRobot(world)
    x, y, z = 0.60, 0.10, TABLE_HEIGHT + 0.17  # pinch 3 cm below the bar's top
    robot.plan_to(top_down(x, y, z + 0.10))
    for k in range(30):
        robot.servo(top_down(x, y, z + 0.10 * (1 - (k + 1) / 30)))
    robot.gripper("close")
    for k in range(30):
        robot.servo(top_down(x, y, z + 0.05 * (k + 1) / 30))
    assert world.grasped("bar")
    # The gripper alone would clear the table here, the hanging bar would not.
    q0 = world.arm_qpos()
    with pytest.raises(PlanningFailed, match="collision"):
        robot.plan_to(top_down(x, y - 0.2, TABLE_HEIGHT + 0.12))
    np.testing.assert_array_equal(world.arm_qpos(), q0)
    report = robot.plan_to(top_down(x, y - 0.2, z + 0.05))
    assert np.linalg.norm(report.T_world_ee_reached[:3, 3] - [x, y - 0.2, z + 0.05]) < 0.01
    assert world.grasped("bar")
    assert world.object_pose("bar")[1, 3] == pytest.approx(y - 0.2, abs=0.02)


@pytest.mark.slow
def test_scripted_lift_succeeds_across_seeded_poses():
    rng = np.random.default_rng(7)
    ok = 0
    for _ in range(12):
        x, y = rng.uniform([0.45, -0.35], [0.82, 0.35])
        yaw = rng.uniform(-np.pi / 4, np.pi / 4)
        T = at(x, y)
        T[:3, :3] = [[np.cos(yaw), -np.sin(yaw), 0], [np.sin(yaw), np.cos(yaw), 0], [0, 0, 1]]
        world = build_world([SceneObject("cube", box([BOX_HALF] * 3), T)], render=False)
        robot = SimRobot(world)

        def grasp(z: float) -> np.ndarray:
            G = top_down(x, y, z)
            G[:3, :3] = T[:3, :3] @ G[:3, :3]
            return G

        z = TABLE_HEIGHT + 0.03
        robot.plan_to(grasp(z + 0.12))
        for k in range(30):
            robot.servo(grasp(z + 0.12 * (1 - (k + 1) / 30)))
        robot.gripper("close")
        for k in range(45):
            robot.servo(grasp(z + 0.15 * (k + 1) / 45))
        robot.hold(15)
        ok += world.grasped("cube") and world.object_pose("cube")[2, 3] > TABLE_HEIGHT + 0.12
    assert ok >= 11


def test_ik_solve_round_trips_through_forward_kinematics(setup):
    _, robot = setup
    rng = np.random.default_rng(0)
    for _ in range(3):
        x, y, z = rng.uniform([0.45, -0.3, -0.02], [0.8, 0.3, 0.2])
        yaw = rng.uniform(-np.pi, np.pi)
        T = top_down(x, y, z)
        c, s = np.cos(yaw), np.sin(yaw)
        T[:3, :3] = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]]) @ T[:3, :3]
        q = robot.ik.solve(T, READY_QPOS)
        assert np.all(q >= robot.ik.lower) and np.all(q <= robot.ik.upper)
        T_fk = robot.ik.fk(q)
        assert np.linalg.norm(T_fk[:3, 3] - T[:3, 3]) < 1e-3
        assert np.arccos(np.clip((np.trace(T_fk[:3, :3].T @ T[:3, :3]) - 1) / 2, -1, 1)) < 1e-2
        # Multi-seed goal IK from the (far) home posture finds it too, best solution first.
        robot.world.reset()
        sols = robot.solve_ik(T)
        assert np.linalg.norm(robot.ik.fk(sols[0])[:3, 3] - T[:3, 3]) < 1e-3
    with pytest.raises(IKFailed, match="out of reach"):
        robot.ik.solve(top_down(1.8, 0.0, 0.0), robot.world.home_qpos)


def test_a_contact_at_the_start_does_not_license_going_through_it(setup):
    world, robot = setup
    world.reset()
    x, y = 0.70, 0.20
    robot.plan_to(top_down(x, y, TABLE_HEIGHT + 0.05))
    for k in range(20):  # press the open fingertips onto the table
        robot.servo(top_down(x, y, TABLE_HEIGHT + 0.05 - 0.05 * (k + 1) / 20))
    assert world.gripper_contacts("table")
    q0 = world.arm_qpos()
    with pytest.raises(PlanningFailed, match="collision"):
        robot.plan_to(top_down(x - 0.1, y, TABLE_HEIGHT + 0.002))  # fingertips 1 cm deep
    np.testing.assert_array_equal(world.arm_qpos(), q0)
    robot.plan_to(top_down(x - 0.1, y, TABLE_HEIGHT + 0.10))  # lifting off is fine
