"""Differential inverse kinematics with mink: a FrameTask on the end-effector site, a posture
task and joint (position, velocity) limits, solved as a QP each step -> joint position targets.

Generic over any MuJoCo model: pass the EE site name and the controlled joint names. Other
joints of the model (e.g. gripper fingers) are held still by a damping task.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import mink
import mujoco
import numpy as np

from mt3.errors import ConfigError, IKFailed


@dataclass
class IKConfig:
    """Costs and limits. Costs are relative weights; max_joint_speed in rad/s."""

    position_cost: float = 1.0
    orientation_cost: float = 0.5
    posture_cost: float = 1e-3
    lm_damping: float = 1e-3
    damping: float = 1e-4
    max_joint_speed: float = 2.5
    solver: str = "daqp"

    def __post_init__(self) -> None:
        for name in ("position_cost", "orientation_cost", "posture_cost", "max_joint_speed"):
            if getattr(self, name) < 0 or not np.isfinite(getattr(self, name)):
                raise ConfigError(f"IKConfig.{name} must be finite and >= 0")
        if self.max_joint_speed == 0:
            raise ConfigError("IKConfig.max_joint_speed must be > 0")


def _pose_error(T_a: np.ndarray, T_b: np.ndarray) -> tuple[float, float]:
    dp = float(np.linalg.norm(T_a[:3, 3] - T_b[:3, 3]))
    cos = (np.trace(T_a[:3, :3].T @ T_b[:3, :3]) - 1.0) / 2.0
    return dp, float(np.arccos(np.clip(cos, -1.0, 1.0)))


class DifferentialIK:
    """mink differential IK for the joints `joint_names` of `model`, EE frame = site `site`.

    q arguments and results are (n,) arrays over `joint_names`, in order.
    """

    def __init__(self, model: mujoco.MjModel, site: str, joint_names: Sequence[str],
                 posture: np.ndarray | None = None, config: IKConfig | None = None):
        self.model = model
        self.config = config or IKConfig()
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) < 0:
            raise ConfigError(f"IK site {site!r} is not in the model")
        self.site = site
        self.joint_names = tuple(joint_names)
        self.qpos_adr = np.array([model.joint(n).qposadr[0] for n in self.joint_names])
        dof_adr = np.array([model.joint(n).dofadr[0] for n in self.joint_names])
        self.lower = np.array([model.joint(n).range[0] for n in self.joint_names])
        self.upper = np.array([model.joint(n).range[1] for n in self.joint_names])
        self.configuration = mink.Configuration(model)
        self._q_full = model.qpos0.copy()
        c = self.config
        self.frame_task = mink.FrameTask(site, "site", position_cost=c.position_cost,
                                         orientation_cost=c.orientation_cost,
                                         lm_damping=c.lm_damping)
        self.posture_task = mink.PostureTask(model, cost=c.posture_cost)
        q_post = model.qpos0.copy()
        if posture is not None:
            q_post[self.qpos_adr] = posture
        self.posture_task.set_target(q_post)
        other = np.setdiff1d(np.arange(model.nv), dof_adr)
        self._tasks: list[mink.Task] = [self.frame_task, self.posture_task]
        if other.size:
            cost = np.zeros(model.nv)
            cost[other] = 1e3
            self._tasks.append(mink.DampingTask(model, cost=cost))
        self._limits = [mink.ConfigurationLimit(model, min_distance_from_limits=1e-3),
                        mink.VelocityLimit(model, {n: c.max_joint_speed for n in self.joint_names})]

    def _set(self, q: np.ndarray) -> None:
        q = np.clip(np.asarray(q, np.float64), self.lower, self.upper)
        self._q_full[self.qpos_adr] = q
        self.configuration.update(self._q_full)

    def fk(self, q: np.ndarray) -> np.ndarray:
        """(4, 4) T_world_ee of joint angles q (n,)."""
        self._set(q)
        return self.configuration.get_transform_frame_to_world(self.site, "site").as_matrix()

    def step(self, q: np.ndarray, T_world_ee: np.ndarray, dt: float, iters: int = 1) -> np.ndarray:
        """Joint angles (n,) after `iters` differential steps of length dt toward the target."""
        self._set(q)
        self.frame_task.set_target(mink.SE3.from_matrix(np.asarray(T_world_ee, np.float64)))
        for _ in range(iters):
            vel = mink.solve_ik(self.configuration, self._tasks, dt, self.config.solver,
                                damping=self.config.damping, limits=self._limits)
            self.configuration.integrate_inplace(vel, dt)
        return self.configuration.q[self.qpos_adr].copy()

    def solve(self, T_world_ee: np.ndarray, q_init: np.ndarray, *, max_iters: int = 200,
              pos_tol: float = 1e-3, rot_tol: float = 1e-2, dt: float = 0.05) -> np.ndarray:
        """Joint angles reaching T_world_ee from q_init, or IKFailed with the residual error."""
        T = np.asarray(T_world_ee, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise IKFailed("IK target must be a finite (4, 4) pose")
        q = np.asarray(q_init, np.float64)
        dp = dr = best = np.inf
        stalled = 0
        for _ in range(max_iters):
            q = self.step(q, T, dt)
            dp, dr = _pose_error(self.fk(q), T)
            if dp < pos_tol and dr < rot_tol:
                return q
            err = dp + 0.1 * dr
            stalled = stalled + 1 if err > 0.98 * best else 0
            best = min(best, err)
            if stalled >= 15:  # stuck at a joint limit or out of reach
                break
        raise IKFailed(f"IK did not converge: position error {dp * 1000:.1f} mm, rotation error "
                       f"{np.rad2deg(dr):.1f} deg; the pose may be "
                       f"out of reach")
