"""Planning against what the head camera sees (`SimRobot(planning_scene="observed")`)."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError, PlanningFailed
from mt3.robot.planning import segment_is_valid
from mt3.sim.observed_scene import ObservedSceneConfig, voxel_centres
from mt3.sim.robot import SimRobot
from mt3.sim.scene import TABLE_HEIGHT, SceneObject
from mt3.sim.world import build_world
from sim_scenes import at, box, top_down

VOXEL = 0.02


def inside(points, centre, half, pad=0.0):
    """(N,) bool: points within the axis-aligned box centre +- (half + pad)."""
    return np.all(np.abs(np.asarray(points) - centre) <= np.asarray(half) + pad, axis=1)


def cells(voxels):
    return {tuple(v) for v in np.round(np.asarray(voxels) / VOXEL - 0.5).astype(int)}


@pytest.fixture(scope="module")
def wall_world():
    """A 20 cm tall box in front of the camera; two poses on either side of it."""
    world = build_world([SceneObject("wall", box([0.05, 0.05, 0.10]), at(0.60, -0.05), free=False)])
    yield world, SimRobot(world, planning_scene="observed"), SimRobot(world)
    world.close()


def test_a_box_the_camera_sees_blocks_a_straight_motion_and_a_goal_inside_it(wall_world):
    world, robot, _ = wall_world
    world.reset()
    is_valid = robot.validity_checker()
    voxels = robot.last_scene.voxels_world
    assert inside(voxels, [0.60, -0.05, TABLE_HEIGHT + 0.10], [0.05, 0.05, 0.10], pad=VOXEL).all()
    assert len(voxels) > 20                                   # its top and front faces, voxelised
    q_a = robot.solve_ik(top_down(0.60, 0.12, TABLE_HEIGHT + 0.12))[0]
    q_b = robot.solve_ik(top_down(0.60, -0.22, TABLE_HEIGHT + 0.12))[0]
    assert is_valid(q_a) and is_valid(q_b)
    assert not segment_is_valid(q_a, q_b, is_valid, 0.01)     # the straight line goes through it
    q0 = world.arm_qpos()
    with pytest.raises(PlanningFailed, match="collision"):
        robot.plan_to(top_down(0.60, -0.05, TABLE_HEIGHT + 0.15))   # TCP inside the box
    np.testing.assert_array_equal(world.arm_qpos(), q0)


def test_the_robot_itself_is_not_an_obstacle(wall_world):
    world, robot, _ = wall_world
    world.reset()
    robot.validity_checker()
    at_home = cells(robot.last_scene.voxels_world)
    robot.plan_to(top_down(0.60, 0.14, TABLE_HEIGHT + 0.15))  # the gripper in full view, by the box
    is_valid = robot.validity_checker()
    assert cells(robot.last_scene.voxels_world) <= at_home   # the arm hides voxels, adds none
    q = world.arm_qpos()
    for k, dq in enumerate([0.08, -0.08, 0.08, -0.08]):      # moving it a few cm stays valid
        step = np.zeros(7)
        step[k + 1] = dq
        assert is_valid(q + step)
    report = robot.plan_to(top_down(0.62, 0.16, TABLE_HEIGHT + 0.20))
    assert np.linalg.norm(report.T_world_ee_reached[:3, 3] - [0.62, 0.16, TABLE_HEIGHT + 0.20]) < 0.01


def test_a_box_hidden_behind_a_wall_is_free_space_unlike_the_truth():
    hidden_half = [0.02, 0.07, 0.015]   # wider than the open fingers
    world = build_world([SceneObject("wall", box([0.01, 0.15, 0.09]), at(0.51, 0.0), free=False),
                         SceneObject("hidden", box(hidden_half), at(0.60, 0.0), free=False)])
    try:
        assert world.capture().masks["hidden"].sum() == 0    # the camera cannot see it
        observed, truth = SimRobot(world, planning_scene="observed"), SimRobot(world)
        q = observed.solve_ik(top_down(0.60, 0.0, TABLE_HEIGHT + 0.025))[0]   # fingertips in the box
        assert not truth.validity_checker()(q)
        assert observed.validity_checker()(q)                 # unknown space counts as free
        centre = [0.60, 0.0, TABLE_HEIGHT + hidden_half[2]]
        assert not inside(observed.last_scene.voxels_world, centre, hidden_half).any()
        assert inside(observed.last_scene.voxels_world, [0.51, 0.0, TABLE_HEIGHT + 0.09],
                      [0.01, 0.15, 0.09], pad=VOXEL).all()
    finally:
        world.close()


def test_a_held_object_is_no_obstacle_and_its_observed_points_move_with_the_gripper():
    bar_half = [0.02, 0.02, 0.10]
    world = build_world([SceneObject("bar", box(bar_half, mass=0.05), at(0.60, 0.10))])
    try:
        robot = SimRobot(world, planning_scene="observed")
        x, y, z = 0.60, 0.10, TABLE_HEIGHT + 0.17             # pinch 3 cm below the bar's top
        robot.plan_to(top_down(x, y, z + 0.10))
        for k in range(30):
            robot.servo(top_down(x, y, z + 0.10 * (1 - (k + 1) / 30)))
        robot.gripper("close")
        for k in range(30):
            robot.servo(top_down(x, y, z + 0.05 * (k + 1) / 30))
        assert world.grasped("bar")
        is_valid = robot.validity_checker()
        scene = robot.last_scene
        assert scene.held_seen == ("bar",) and scene.held_unseen == ()
        bar_centre = world.object_pose("bar")[:3, 3] + [0, 0, bar_half[2]]
        assert not inside(scene.voxels_world, bar_centre, bar_half, pad=VOXEL).any()
        assert len(scene.held_voxels_ee) > 10
        assert is_valid(world.arm_qpos())
        # The gripper alone would clear the table here, the hanging bar (its seen faces) would not.
        q0 = world.arm_qpos()
        with pytest.raises(PlanningFailed, match="collision"):
            robot.plan_to(top_down(x, y - 0.2, TABLE_HEIGHT + 0.12))
        np.testing.assert_array_equal(world.arm_qpos(), q0)
        robot.plan_to(top_down(x, y - 0.2, z + 0.05))
        assert world.grasped("bar")
        assert world.object_pose("bar")[1, 3] == pytest.approx(y - 0.2, abs=0.02)
    finally:
        world.close()


def test_voxel_centres_keep_the_densest_cells_when_the_pool_is_full():
    points = np.array([[0.001, 0.001, 0.001]] * 3 + [[0.031, 0.001, 0.001]] * 2 + [[0.051, 0.0, 0.0]])
    centres, dropped = voxel_centres(points, VOXEL, np.zeros(3), min_points=2)
    np.testing.assert_allclose(centres, [[0.01, 0.01, 0.01], [0.03, 0.01, 0.01]])
    assert dropped == 0
    centres, dropped = voxel_centres(points, VOXEL, np.zeros(3), max_voxels=1)
    np.testing.assert_allclose(centres, [[0.01, 0.01, 0.01]])
    assert dropped == 2
    assert voxel_centres(np.zeros((0, 3)), VOXEL, np.zeros(3))[0].shape == (0, 3)


def test_bad_planning_scene_settings_raise_config_error():
    with pytest.raises(ConfigError, match="planning_scene"):
        SimRobot(build_world([], render=False), planning_scene="octomap")
    with pytest.raises(ConfigError, match="render=True"):
        SimRobot(build_world([], render=False), planning_scene="observed")
    with pytest.raises(ConfigError, match="voxel_size"):
        ObservedSceneConfig(voxel_size=0.0)


def test_bench_config_validates_planning_scene():
    from mt3.eval.runner import BenchConfig

    assert BenchConfig().planning_scene == "observed"
    assert BenchConfig(planning_scene="truth").to_dict()["planning_scene"] == "truth"
    with pytest.raises(ConfigError, match="planning_scene"):
        BenchConfig(planning_scene="bogus")


def test_the_report_header_says_which_planning_scene_ran():
    from mt3.eval.report import render_markdown

    record = {"method": "mt3", "task": "open drawer/drawer-00", "skill": "open drawer", "macro": "open",
              "split": "seen", "success": True, "failure": None,
              "timings": {"decision_s": 0.02, "planning_s": 0.1, "motion_s": 1.0, "episode_s": 2.0}}
    header = lambda scene: render_markdown([record], {"planning_scene": scene}).split("\n")[2]  # noqa: E731
    truth, observed = header("truth"), header("observed")
    assert "collision geometry of every object" in truth.split("Privileged inputs")[1]
    assert "collision geometry" not in observed
    assert "planning scene (observed)" in observed.split("Privileged inputs")[0]
    assert "true shape of a held object the camera does not see" in observed.split("Privileged inputs")[1]
