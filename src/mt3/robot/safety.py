"""The safety monitor between every policy and every robot: `SafetyMonitor(robot, workspace)` is a Robot.

Each command is checked before it is passed on; a command that breaks a limit raises
`mt3.errors.SafetyViolation` (naming the step, the pose and the limit) and the robot does not make it:
- the EE target inside the `Workspace` inflated by `SafetyLimits.workspace_margin`, and above the
  table (`table_z` + `table_clearance`) when the table height is known;
- reachable within the joint limits (`Reachability`: mink IK, chained from the current joints; a
  pose that `check_plan` already found reachable is not solved again at its step);
- EE speed, angular speed and acceleration between consecutive servo targets under the limits;
- a gripper change only inside the workspace, and not sooner than `min_gripper_interval_s` after the last.

An open-loop policy commits to its whole motion at `reset` (`Plan.motion`); `check_plan` vets every
pose of it before the first step (`mt3.eval.rollout.run_policy` calls it), so MT3 refuses before moving.
Frames: every pose is T_world_ee in the frame of the wrapped robot.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Sequence

import numpy as np

from mt3.config import plain_fields
from mt3.errors import ConfigError, IKFailed, InvalidTransform, SafetyViolation
from mt3.geometry import se3
from mt3.robot.protocol import GripperCommand, MotionReport, Observation
from mt3.robot.workspace import Workspace


@dataclass(frozen=True)
class SafetyLimits:
    """Limits in metres, radians and seconds (world frame, z up).

    max_speed / max_angular_speed / max_acceleration: between consecutive servo targets at the
    robot's control rate. The defaults are Franka Panda's Cartesian limits (1.7 m/s, 2.5 rad/s,
    13 m/s^2) with the translation speed lowered to 1 m/s; the scripted demos peak at 0.39 m/s.
    table_z: the support surface's height in the robot's frame (None: no table check).
    reach_position_tol / reach_rotation_tol: how close IK must get for a pose to count as reachable.
    """

    workspace_margin: float = 0.05
    table_z: float | None = None
    table_clearance: float = 0.005
    max_speed: float = 1.0
    max_angular_speed: float = 2.5
    max_acceleration: float = 13.0
    min_gripper_interval_s: float = 0.3
    check_reach: bool = True
    reach_position_tol: float = 5e-3
    reach_rotation_tol: float = 0.05

    def __post_init__(self) -> None:
        plain_fields(self)
        for name in ("workspace_margin", "table_clearance", "max_speed", "max_angular_speed", "max_acceleration",
                     "min_gripper_interval_s", "reach_position_tol", "reach_rotation_tol"):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and np.isfinite(value) and value >= 0):
                raise ConfigError(f"SafetyLimits.{name} must be a finite number >= 0, got {value!r}")
        if self.table_z is not None and not np.isfinite(self.table_z):
            raise ConfigError(f"SafetyLimits.table_z must be finite or None, got {self.table_z!r}")


class Reachability:
    """Whether poses are reachable within the joint limits: mink IK (`mt3.robot.ik.DifferentialIK`).

    seeds: joint configurations (n,) tried when the chained solve from the previous pose fails.
    T_robot_frame: (4, 4) maps the caller's frame to the IK model's base frame (identity by default).
    """

    def __init__(self, ik: Any, seeds: Sequence[np.ndarray], T_robot_frame: np.ndarray | None = None):
        self.ik = ik
        self.seeds = [np.asarray(q, np.float64) for q in seeds]
        self.T_robot_frame = np.eye(4) if T_robot_frame is None else np.asarray(T_robot_frame, np.float64)

    def in_frame(self, T_frame_new: np.ndarray) -> "Reachability":
        """The same check for poses given in the frame `new`, where `T_frame_new` maps new to this caller's frame."""
        return Reachability(self.ik, self.seeds, self.T_robot_frame @ np.asarray(T_frame_new, np.float64))

    def solve(self, T_world_ee: np.ndarray, q_start: np.ndarray, pos_tol: float, rot_tol: float,
              chained: bool = True) -> np.ndarray:
        """Joint angles (n,) reaching the pose, from q_start (briefly, when `chained`) then from each seed.
        Raises IKFailed with the last residual."""
        T = self.T_robot_frame @ T_world_ee
        starts = [(np.asarray(q_start, np.float64), 30 if chained else 200)] + [(q, 200) for q in self.seeds]
        last: IKFailed | None = None
        for q0, iters in starts:
            try:
                return self.ik.solve(T, q0, max_iters=iters, pos_tol=pos_tol, rot_tol=rot_tol)
            except IKFailed as exc:
                last = exc
        raise IKFailed(str(last))


def _where(T: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in T[:3, 3]) + ") m"


class SafetyMonitor:
    """A Robot that checks every command of a policy before `robot` makes it (see the module docstring).

    reachability: a `Reachability`, or None to take `robot.reachability()`; joint positions come from
    `robot.joint_positions()`. Without either, `limits.check_reach` must be False.
    violations: every SafetyViolation raised, in order. moved: whether any motion was passed on.
    """

    def __init__(self, robot: Any, workspace: Workspace, limits: SafetyLimits | None = None, *,
                 reachability: Reachability | None = None):
        self.robot, self.workspace, self.limits = robot, workspace, limits or SafetyLimits()
        self.control_hz = float(robot.control_hz)
        if reachability is None and self.limits.check_reach:
            if not (hasattr(robot, "reachability") and hasattr(robot, "joint_positions")):
                raise ConfigError(f"{type(robot).__name__} gives no IK (reachability(), joint_positions()); pass "
                                  "SafetyMonitor(..., reachability=Reachability(ik, seeds)) or SafetyLimits(check_reach=False)")
            reachability = robot.reachability()
        self.reachability = reachability
        self.violations: list[SafetyViolation] = []
        self.moved = False
        self._targets: list[np.ndarray] = []   # the last servo targets (at most 2), for speed and acceleration
        self._reachable: set[bytes] = set()     # the poses (float64 bytes) check_trajectory found reachable
        self._step = 0                          # control periods commanded
        self._last_gripper_step: int | None = None

    # ------------------------------------------------------------------ checks
    def _violation(self, message: str, **fields: Any) -> SafetyViolation:
        exc = SafetyViolation(message + "; the command was not sent to the robot", **fields)
        self.violations.append(exc)
        return exc

    def check_pose(self, T_world_ee: np.ndarray, step: int | None = None) -> np.ndarray:
        """The pose (4, 4) as float64 if it is rigid, inside the workspace and above the table."""
        at = "" if step is None else f"step {step}: "
        try:
            T = se3.compose(np.asarray(T_world_ee, np.float64))
        except (InvalidTransform, TypeError, ValueError) as exc:
            raise self._violation(f"{at}the EE target is not a finite rigid (4, 4) pose ({exc})", limit="pose",
                                  step=step) from exc
        if T.shape != (4, 4):
            raise self._violation(f"{at}the EE target has shape {T.shape}, not (4, 4)", limit="pose", step=step)
        lim, p = self.limits, T[:3, 3]
        if not self.workspace.contains(p, lim.workspace_margin)[0]:
            out = float(np.max(np.maximum(np.asarray(self.workspace.lo) - p, p - np.asarray(self.workspace.hi))))
            raise self._violation(f"{at}the EE target {_where(T)} is {out:.3f} m outside the workspace "
                                  f"{self.workspace.lo}..{self.workspace.hi} (margin {lim.workspace_margin} m)",
                                  limit="workspace_margin", step=step, pose=T.tolist(), value=out,
                                  bound=lim.workspace_margin)
        if lim.table_z is not None and p[2] < lim.table_z + lim.table_clearance:
            raise self._violation(f"{at}the EE target {_where(T)} is below the table (z {p[2]:.3f} m < "
                                  f"{lim.table_z:.3f} + {lim.table_clearance} m)", limit="table_clearance", step=step,
                                  pose=T.tolist(), value=float(p[2] - lim.table_z), bound=lim.table_clearance)
        return T

    def _check_reach(self, T: np.ndarray, q_start: np.ndarray, step: int | None, chained: bool) -> np.ndarray:
        lim = self.limits
        try:
            return self.reachability.solve(T, q_start, lim.reach_position_tol, lim.reach_rotation_tol, chained)
        except IKFailed as exc:
            at = "" if step is None else f"step {step}: "
            raise self._violation(f"{at}the EE target {_where(T)} is out of reach within the joint limits ({exc})",
                                  limit="check_reach", step=step, pose=T.tolist()) from exc

    def _check_motion(self, targets: list[np.ndarray], T: np.ndarray, step: int | None, hz: float) -> None:
        """Speed and acceleration of the target T after `targets` (the previous ones, oldest first), `hz` apart."""
        if not targets:
            return
        lim, dt, at = self.limits, 1.0 / hz, "" if step is None else f"step {step}: "
        v = (T[:3, 3] - targets[-1][:3, 3]) / dt
        checks = [("max_speed", float(np.linalg.norm(v)), lim.max_speed, "m/s", "speed"),
                  ("max_angular_speed", float(se3.rotation_distance(targets[-1], T)) / dt, lim.max_angular_speed,
                   "rad/s", "angular speed")]
        if len(targets) > 1:
            v_prev = (targets[-1][:3, 3] - targets[-2][:3, 3]) / dt
            checks.append(("max_acceleration", float(np.linalg.norm(v - v_prev)) / dt, lim.max_acceleration,
                           "m/s^2", "acceleration"))
        for limit, value, bound, unit, what in checks:
            if value > bound:
                raise self._violation(f"{at}the EE target {_where(T)} needs an EE {what} of {value:.3g} {unit} "
                                      f"> {limit} {bound:g} {unit}", limit=limit, step=step, pose=T.tolist(),
                                      value=value, bound=bound)

    def check_trajectory(self, T_world_ee: np.ndarray, gripper: np.ndarray | None = None,
                         rate_hz: float | None = None) -> None:
        """Vet a whole open-loop motion (N, 4, 4) at `rate_hz` (None: the robot's control rate), with its
        gripper states (N,) in [0, 1], before its first step: every pose, speed and gripper change."""
        T_all = np.asarray(T_world_ee, np.float64)
        if T_all.ndim != 3 or T_all.shape[1:] != (4, 4) or len(T_all) == 0:
            raise self._violation(f"the planned motion must have shape (N, 4, 4), got {T_all.shape}", limit="pose")
        hz = float(rate_hz or self.control_hz)
        q = self.robot.joint_positions() if self.reachability is not None else None
        previous: list[np.ndarray] = []
        for i, T in enumerate(T_all):
            T = self.check_pose(T, step=i)
            self._check_motion(previous, T, i, hz)
            if q is not None:
                q = self._check_reach(T, q, step=i, chained=i > 0)
                self._reachable.add(T.tobytes())
            previous = (previous + [T])[-2:]
        if gripper is not None:
            closed = np.asarray(gripper, np.float64) >= 0.5
            changes = np.flatnonzero(closed[1:] != closed[:-1]) + 1
            for j, i in enumerate(changes):
                self._check_gripper_at(T_all[i], int(i), None if j == 0 else int(i - changes[j - 1]), hz)

    def _check_gripper_at(self, T: np.ndarray, step: int, since: int | None, hz: float) -> None:
        """A gripper change at pose T, `since` periods of `hz` after the last change (None: the first)."""
        lim = self.limits
        gap = lim.min_gripper_interval_s * hz
        if not self.workspace.contains(T[:3, 3], lim.workspace_margin)[0]:
            raise self._violation(f"step {step}: a gripper change at {_where(T)}, outside the workspace, where no "
                                  "object can be", limit="workspace_margin", step=step, pose=T.tolist())
        if since is not None and since < gap:
            raise self._violation(f"step {step}: a gripper change {since / hz:.2f} s after the last "
                                  f"(min_gripper_interval_s {lim.min_gripper_interval_s} s)",
                                  limit="min_gripper_interval_s", step=step, pose=T.tolist(),
                                  value=since / hz, bound=lim.min_gripper_interval_s)

    def check_plan(self, plan: Any) -> None:
        """Vet the motion an open-loop policy committed to at reset (`Plan.motion`); nothing for others."""
        motion = getattr(plan, "motion", None)
        if motion is not None:
            self.check_trajectory(motion.T_world_ee, motion.gripper, motion.rate_hz)

    # ------------------------------------------------------------------ Robot protocol
    def ee_pose(self) -> np.ndarray:
        return self.robot.ee_pose()

    def capture(self) -> Observation:
        return self.robot.capture()

    def joint_positions(self) -> np.ndarray:
        return self.robot.joint_positions()

    def servo(self, T_world_ee: np.ndarray) -> None:
        """Check the target (pose, speed and acceleration against the previous targets, reach), then servo."""
        T = self.check_pose(T_world_ee, step=self._step)
        previous = self._targets or [self.robot.ee_pose()]
        self._check_motion(previous, T, self._step, self.control_hz)
        if self.reachability is not None and T.tobytes() not in self._reachable:
            self._check_reach(T, self.robot.joint_positions(), self._step, chained=True)
        self.moved = True
        self.robot.servo(T)
        self._targets = (previous + [T])[-2:]
        self._step += 1

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        """Check the goal (pose, reach from any seed), then plan and move; the next servo starts from rest."""
        T = self.check_pose(T_world_ee, step=self._step)
        if self.reachability is not None:
            self._check_reach(T, self.robot.joint_positions(), self._step, chained=False)
        report = self.robot.plan_to(T)
        self.moved = True
        self._targets = []
        self._step += max(report.n_waypoints - 1, 1)
        return report

    def gripper(self, command: GripperCommand) -> None:
        """Open or close, only inside the workspace and not sooner than min_gripper_interval_s after the last change."""
        if command not in ("open", "close"):
            raise self._violation(f"unknown gripper command {command!r}; use 'open' or 'close'", limit="gripper")
        since = None if self._last_gripper_step is None else self._step - self._last_gripper_step
        self._check_gripper_at(self.robot.ee_pose(), self._step, since, self.control_hz)
        self.moved = True
        self.robot.gripper(command)
        self._last_gripper_step = self._step
        self._targets = self._targets[-1:]   # the arm held its last target meanwhile: at rest there
