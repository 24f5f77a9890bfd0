"""The safety monitor: each kind of violation is refused before the robot moves; a safe motion passes."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError, SafetyViolation
from mt3.eval.rollout import run_policy
from mt3.geometry import se3, so3
from mt3.policies.base import Action, OpenLoopMotion, Plan
from mt3.robot.ik import DifferentialIK
from mt3.robot.protocol import MotionReport, Observation
from mt3.robot.safety import Reachability, SafetyLimits, SafetyMonitor
from mt3.robot.workspace import Workspace
from mt3.sim import assets
from mt3.sim.robot import TCP_SITE, _ik_model

HZ = 30.0
TABLE_Z = -0.10
WORKSPACE = Workspace((0.2, -0.5, -0.25), (1.0, 0.5, 0.4))


class RecordingRobot:
    """A kinematic stand-in for a robot (the arm's real IK): records every command it is given."""

    control_hz = HZ

    def __init__(self):
        self.ik = DifferentialIK(_ik_model(), TCP_SITE, assets.ARM_JOINTS, posture=assets.READY_QPOS)
        self.q = assets.READY_QPOS.copy()
        self.commands: list[str] = []

    def ee_pose(self):
        return self.ik.fk(self.q)

    def joint_positions(self):
        return self.q.copy()

    def reachability(self):
        return Reachability(self.ik, [assets.READY_QPOS])

    def servo(self, T):
        self.commands.append("servo")
        self.q = self.ik.solve(T, self.q)

    def plan_to(self, T):
        self.commands.append("plan")
        self.q = self.ik.solve(T, self.q)
        return MotionReport(0.0, 0.0, 10, self.ee_pose())

    def gripper(self, command):
        self.commands.append(command)

    def capture(self):
        img = np.zeros((4, 4, 3), np.uint8)
        return Observation(rgb=img, depth=np.ones((4, 4), np.float32), K=np.diag([4.0, 4.0, 1.0]),
                           T_world_cam=np.eye(4), T_world_ee=self.ee_pose())


@pytest.fixture
def robot():
    return RecordingRobot()


def monitor(robot, **limits):
    return SafetyMonitor(robot, WORKSPACE, SafetyLimits(table_z=TABLE_Z, **limits))


def shifted(T, dx=0.0, dy=0.0, dz=0.0):
    out = T.copy()
    out[:3, 3] += [dx, dy, dz]
    return out


def line(T0, step_m, n):
    """n poses from T0 along x, step_m apart."""
    return np.stack([shifted(T0, dx=step_m * i) for i in range(n)])


def test_a_slow_safe_motion_passes_and_reaches_the_robot(robot):
    m = monitor(robot)
    T0 = robot.ee_pose()
    for T in line(T0, 0.01, 6)[1:]:   # 0.3 m/s, well under the limits
        m.servo(T)
    m.gripper("close")
    assert robot.commands == ["servo"] * 5 + ["close"]
    assert m.moved and not m.violations


@pytest.mark.parametrize("limit, target", [
    ("workspace_margin", lambda T: shifted(T, dy=0.8)),       # 0.8 m sideways: outside the box + 5 cm
    ("table_clearance", lambda T: shifted(T, dz=TABLE_Z - 0.02 - T[2, 3])),   # 2 cm into the table
    ("max_speed", lambda T: shifted(T, dx=0.05)),             # 5 cm in one period: 1.5 m/s
    ("max_angular_speed", lambda T: T @ se3.make(so3.rot_z(0.2), np.zeros(3))),   # 6 rad/s
    ("pose", lambda T: np.full((4, 4), np.nan)),
])
def test_each_limit_refuses_the_command_before_the_robot_makes_it(robot, limit, target):
    m = monitor(robot)
    with pytest.raises(SafetyViolation) as info:
        m.servo(target(robot.ee_pose()))
    assert info.value.limit == limit and "not sent to the robot" in str(info.value)
    assert robot.commands == [] and not m.moved and m.violations == [info.value]


def test_just_under_the_speed_limit_passes_and_just_over_fails(robot):
    m = monitor(robot, max_speed=0.6)
    T0 = robot.ee_pose()
    m.servo(shifted(T0, dx=0.0195))                          # 0.585 m/s
    with pytest.raises(SafetyViolation, match="max_speed"):
        m.servo(shifted(T0, dx=0.0195 + 0.0205))              # 0.615 m/s
    assert robot.commands == ["servo"]


def test_a_sudden_velocity_change_breaks_the_acceleration_limit(robot):
    m = monitor(robot, max_acceleration=5.0)
    T0 = robot.ee_pose()
    m.servo(shifted(T0, dx=0.01))          # 0.3 m/s
    m.servo(shifted(T0, dx=0.02))          # 0.3 m/s: no acceleration
    with pytest.raises(SafetyViolation) as info:
        m.servo(shifted(T0, dx=0.02))      # stop dead: 9 m/s^2 > 5
    assert info.value.limit == "max_acceleration" and info.value.value == pytest.approx(9.0, rel=0.02)


def test_an_unreachable_target_inside_the_workspace_is_refused(robot):
    far = Workspace((-2.0, -2.0, -0.5), (2.0, 2.0, 2.0))
    m = SafetyMonitor(robot, far, SafetyLimits(max_speed=100.0, max_acceleration=1e6))
    with pytest.raises(SafetyViolation) as info:
        m.plan_to(shifted(robot.ee_pose(), dx=1.2))
    assert info.value.limit == "check_reach" and "out of reach" in str(info.value)
    assert robot.commands == []


def test_gripper_changes_outside_the_workspace_or_in_quick_succession_are_refused(robot):
    m = monitor(robot)
    m.gripper("close")
    with pytest.raises(SafetyViolation, match="min_gripper_interval_s"):
        m.gripper("open")
    assert robot.commands == ["close"]
    low = SafetyMonitor(RecordingRobot(), Workspace((0.2, -0.5, -0.25), (1.0, 0.5, 0.0)))   # EE 7.6 cm above it
    with pytest.raises(SafetyViolation, match="outside the workspace"):
        low.gripper("close")
    assert low.robot.commands == []


def test_a_trajectory_with_one_pose_in_the_table_is_refused_whole_before_any_motion(robot):
    m = monitor(robot)
    T = line(robot.ee_pose(), 0.005, 40)
    T[25] = shifted(T[25], dz=TABLE_Z - 0.05 - T[25, 2, 3])   # one pose into the table
    with pytest.raises(SafetyViolation) as info:
        m.check_trajectory(T, np.zeros(40), rate_hz=HZ)
    assert info.value.step == 25 and info.value.limit == "table_clearance"
    np.testing.assert_allclose(info.value.pose, T[25])
    m.check_trajectory(line(robot.ee_pose(), 0.005, 40), np.zeros(40), rate_hz=HZ)   # the same, intact, passes
    assert robot.commands == []


def test_servo_does_not_solve_again_the_poses_the_trajectory_check_found_reachable(robot):
    m = monitor(robot)
    solves = []
    solve = m.reachability.solve
    m.reachability.solve = lambda *args, **kw: solves.append(1) or solve(*args, **kw)
    T = line(robot.ee_pose(), 0.005, 10)
    m.check_trajectory(T, np.zeros(10), rate_hz=HZ)
    assert len(solves) == 10
    for pose in T[1:]:
        m.servo(pose)
    assert len(solves) == 10 and robot.commands == ["servo"] * 9
    m.servo(shifted(T[-1], dx=0.005))   # a pose the check did not see is solved at its step
    assert len(solves) == 11


class OpenLoopPolicy:
    """A policy that commits to `motion` at reset, then servos along it."""

    name, closed_loop = "open-loop", False

    def __init__(self, motion: np.ndarray):
        self.motion, self.i = motion, 0

    def reset(self, observation, command):
        self.i = 0
        return Plan(method=self.name, command=command,
                    motion=OpenLoopMotion(self.motion, np.zeros(len(self.motion)), HZ))

    def act(self, observation):
        self.i += 1
        return Action(self.motion[self.i], 0.0, "servo", done=self.i == len(self.motion) - 1)


def test_run_policy_refuses_an_open_loop_plan_with_an_unreachable_pose_before_it_moves(robot):
    T = line(robot.ee_pose(), 0.005, 30)
    T[20] = shifted(T[20], dx=0.9)   # inside the generous box below, beyond the arm's reach
    m = SafetyMonitor(robot, Workspace((-2, -2, -0.5), (2, 2, 2)), SafetyLimits(max_speed=1e3, max_acceleration=1e6))
    rollout = run_policy(OpenLoopPolicy(T), m, "move")
    assert rollout.error_stage == "safety" and "step 20" in rollout.error and "out of reach" in rollout.error
    assert robot.commands == [] and not m.moved and rollout.n_steps == 0

    safe = line(robot.ee_pose(), 0.005, 30)
    rollout = run_policy(OpenLoopPolicy(safe), monitor(robot), "move")
    assert rollout.completed and robot.commands == ["servo"] * 29


def test_a_robot_without_ik_needs_reachability_or_an_explicit_opt_out():
    class NoIK:
        control_hz = HZ

    with pytest.raises(ConfigError, match="reachability"):
        SafetyMonitor(NoIK(), WORKSPACE)
    assert SafetyMonitor(NoIK(), WORKSPACE, SafetyLimits(check_reach=False)).reachability is None
    with pytest.raises(ConfigError, match="max_speed"):
        SafetyLimits(max_speed=float("nan"))


def test_a_lagging_arm_is_not_mistaken_for_a_fast_command_after_a_gripper_change(robot):
    m = monitor(robot)
    T0 = robot.ee_pose()
    robot.servo = lambda T: robot.commands.append("servo")   # the arm is stuck (in contact): it lags its targets
    for i in range(1, 8):
        m.servo(shifted(T0, dx=0.01 * i))                     # 0.3 m/s commanded; 7 cm behind by now
    m.gripper("close")
    m.servo(shifted(T0, dx=0.08))
    assert robot.commands == ["servo"] * 7 + ["close", "servo"] and not m.violations


def test_a_planned_motion_is_refused_for_gripper_chatter_but_not_for_a_grasp(robot):
    m = monitor(robot)
    T = line(robot.ee_pose(), 0.005, 40)
    grasp = np.zeros(40)
    grasp[10:] = 1.0
    m.check_trajectory(T, grasp, rate_hz=HZ)              # one close, then hold
    chatter = grasp.copy()
    chatter[14:] = 0.0                                    # open again 4 periods (0.13 s) later
    with pytest.raises(SafetyViolation) as info:
        m.check_trajectory(T, chatter, rate_hz=HZ)
    assert info.value.limit == "min_gripper_interval_s" and info.value.step == 14
    m.check_trajectory(T, chatter, rate_hz=10.0)          # the same samples at 10 Hz are 0.4 s apart
    assert robot.commands == []


def test_the_benchs_safety_workspace_joins_the_demos_with_the_scenes_task_space():
    from types import SimpleNamespace

    from mt3.eval.evaluation import safety_workspace
    from mt3.geometry import se3
    from mt3.robot.workspace import Workspace

    demos = Workspace((0.5, -0.1, -0.2), (0.7, 0.1, 0.2))          # one demo's object and its margin
    world = SimpleNamespace(task_space=(np.array([0.4, -0.4, -0.1]), np.array([0.85, 0.4, 0.3])))
    ws = safety_workspace(demos, world, np.eye(4))
    assert np.allclose(ws.lo, (0.4, -0.4, -0.2)) and np.allclose(ws.hi, (0.85, 0.4, 0.3))
    G = se3.make(np.eye(3), [1.0, 2.0, 0.0])                        # the policy's frame moved by 1, 2 m
    shifted = safety_workspace(Workspace.from_points([se3.apply(G, np.array([demos.lo, demos.hi]))], margin=0.0),
                               world, G)
    assert np.allclose(shifted.lo, (1.4, 1.6, -0.2)) and np.allclose(shifted.hi, (1.85, 2.4, 0.3))
