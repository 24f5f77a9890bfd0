"""`SimRobot`: the `mt3.robot.Robot` protocol on a `SimWorld` (30 Hz servo by mink IK into joint
position actuators, Robotiq open/close, head-camera capture, OMPL planning with MuJoCo collisions
against the simulator's geometry or against what the head camera sees, `mt3.sim.observed_scene`).
"""
from __future__ import annotations

import copy
import functools
import time

import mujoco
import numpy as np

from mt3.errors import ConfigError, IKFailed, PlanningFailed, SimError
from mt3.robot.ik import DifferentialIK, IKConfig
from mt3.robot.planning import PlannerConfig, ValidityFn, plan
from mt3.robot.protocol import GripperCommand, MotionReport, Observation
from mt3.robot.safety import Reachability
from mt3.sim import assets
from mt3.sim.observed_scene import (ObservedScene, ObservedSceneConfig, VoxelPools, add_voxel_pools,
                                    check_planning_scene, observe)
from mt3.sim.world import SimWorld

TCP_SITE = f"{assets.GRIPPER_PREFIX}tcp"
#: Contacts shallower than this (m) do not count as collisions when planning.
PENETRATION_TOL = 1e-4
#: A contact present at the start of a plan may deepen by at most this much (m) along the path.
ALLOWED_EXTRA_DEPTH = 0.003


@functools.lru_cache(maxsize=1)
def _ik_model() -> mujoco.MjModel:
    """Arm + gripper only (same kinematics as every scene), compiled once per process."""
    return assets.arm_spec().compile()


def _planning_model(world: SimWorld, observed: ObservedSceneConfig | None = None) -> mujoco.MjModel:
    """A copy of the world model whose collision bits only generate robot contacts: arm-arm,
    arm-gripper, arm-scene and gripper-scene (no gripper-internal, no scene-scene pairs).

    With `observed`, the copy is compiled from the world's spec with the voxel pools of
    `mt3.sim.observed_scene` appended, and of the scene only the known table and floor keep their
    collision geometry: every object's own geoms collide with nothing."""
    if observed is None:
        model = copy.copy(world.model)
    else:
        if world.spec is None:
            raise ConfigError("observed planning compiles a copy of the world's MjSpec; build the world "
                              "with mt3.sim.world.build_world (or pass spec= to SimWorld)")
        spec = world.spec.copy()
        add_voxel_pools(spec, observed)
        model = spec.compile()
        if (model.nq != world.model.nq + 7
                or not np.array_equal(model.geom_bodyid[:world.model.ngeom], world.model.geom_bodyid)):
            raise SimError("the world's spec no longer compiles to the world's model; rebuild the world")
    n = world.model.ngeom   # the world's own geoms come first; pool geoms keep their compiled bits
    body = model.geom_bodyid[:n]
    contype, conaffinity = model.geom_contype[:n], model.geom_conaffinity[:n]
    colliding = (contype != 0) | (conaffinity != 0)
    arm = colliding & world.robot_bodies[body] & ~world.gripper_bodies[body]
    grip = colliding & world.gripper_bodies[body]
    scene = colliding & ~world.robot_bodies[body]
    contype[arm], conaffinity[arm] = 1, 1 | 2 | 4
    contype[grip], conaffinity[grip] = 2, 4
    contype[scene], conaffinity[scene] = 4, 0
    if observed is not None:
        known = (body == 0) | (body == world.model.body("table").id)   # floor and table
        contype[scene & ~known], conaffinity[scene & ~known] = 0, 0
    # MuJoCo first filters by body bits (the OR of a body's compiled geom bits): let every body with
    # a colliding geom pass that prefilter with any role, so the geom bits above alone decide.
    has = np.zeros(world.model.nbody, bool)
    has[body[colliding]] = True
    model.body_contype[:world.model.nbody][has] = 1 | 2 | 4
    model.body_conaffinity[:world.model.nbody][has] = 1 | 2 | 4
    return model


class SimRobot:
    """Robot protocol over a SimWorld. Poses are T_world_ee of the tool centre point site.

    planning_scene: what `plan_to` collides with. "truth": the simulator's geometry of every object,
    occluded ones included (privileged). "observed": a fresh head-camera depth frame at each plan,
    voxelised (`mt3.sim.observed_scene`, settings `observed`), plus the known table and floor; a held
    object the camera does not see enough of keeps its true shape, attached to the gripper.
    """

    control_hz: float = 30.0

    def __init__(self, world: SimWorld, *, ik_config: IKConfig | None = None,
                 planner_config: PlannerConfig | None = None, seed: int = 0,
                 planning_scene: str = "truth", observed: ObservedSceneConfig | None = None):
        self.world = world
        self.ik = DifferentialIK(_ik_model(), TCP_SITE, assets.ARM_JOINTS,
                                 posture=assets.READY_QPOS, config=ik_config)
        self.planner_config = planner_config or PlannerConfig(rate_hz=self.control_hz)
        self.rng = np.random.default_rng(seed)
        self._seed = int(seed)
        self.planning_scene = check_planning_scene(planning_scene)
        self.observed = None
        if self.planning_scene == "observed":
            if world._renderer is None:
                raise ConfigError("planning_scene='observed' needs the head camera; build the world with render=True")
            self.observed = observed or ObservedSceneConfig()
        self._plan_model = _planning_model(world, self.observed)
        self._scratch = mujoco.MjData(self._plan_model)
        self._pools = None if self.observed is None else VoxelPools(self._plan_model, self.observed)
        self._scene_rng = np.random.default_rng([seed, 1])   # depth noise of the planner's frames
        #: The obstacles of the last observed-mode plan (None in truth mode).
        self.last_scene: ObservedScene | None = None
        robot = np.zeros(self._plan_model.nbody, bool)
        grip = robot.copy()
        robot[:world.model.nbody], grip[:world.model.nbody] = world.robot_bodies, world.gripper_bodies
        if self._pools is not None:   # held boxes play the gripper's role, like a held object
            robot[self._pools.held_bodies] = grip[self._pools.held_bodies] = True
        bodies = self._plan_model.geom_bodyid
        self._robot_geom0, self._gripper_geom0 = robot[bodies], grip[bodies]
        self._robot_geom, self._gripper_geom = self._robot_geom0, self._gripper_geom0
        n = world.model.ngeom
        self._bits = (self._plan_model.geom_contype[:n].copy(), self._plan_model.geom_conaffinity[:n].copy())
        self._colliding = (world.model.geom_contype != 0) | (world.model.geom_conaffinity != 0)
        self._held: list[tuple[int, np.ndarray]] = []
        self._n_plans = 0

    # ------------------------------------------------------------------ Robot protocol
    def ee_pose(self) -> np.ndarray:
        return self.world.T_world_ee

    def servo(self, T_world_ee: np.ndarray) -> None:
        """One 1/30 s control period: IK toward the target, then physics substeps."""
        T = np.asarray(T_world_ee, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PlanningFailed("servo target must be a finite (4, 4) pose T_world_ee")
        q_target = self.ik.step(self.world.arm_qpos(), T, 1.0 / self.control_hz, iters=2)
        self.world.set_arm_ctrl(q_target)
        self.world.step(self.world.substeps)

    def hold(self, periods: int = 1) -> None:
        """Keep the current joint targets for `periods` control periods."""
        self.world.step(self.world.substeps * int(periods))

    def gripper(self, command: GripperCommand, timeout_s: float = 1.0) -> None:
        """Open or close; steps until the fingers settle (or timeout_s)."""
        if command not in ("open", "close"):
            raise ValueError(f"gripper command must be 'open' or 'close', got {command!r}")
        self.world.set_gripper(1.0 if command == "close" else 0.0)
        adr = self.world.gripper_qpos_adr
        prev = self.world.data.qpos[adr]
        for k in range(int(np.ceil(timeout_s * self.control_hz))):
            self.hold(1)
            now = self.world.data.qpos[adr]
            if k >= 3 and abs(now - prev) < 2e-3:
                break
            prev = now

    def capture(self) -> Observation:
        return self.world.capture()

    def gripper_state(self) -> float:
        """The gripper as commanded, 0 open .. 1 closed (what `mt3.data.recorder` records)."""
        return float(self.world.gripper_command)

    # ------------------------------------------------------------------ for the safety monitor
    def joint_positions(self) -> np.ndarray:
        """The arm's joint angles (7,), in `assets.ARM_JOINTS` order."""
        return self.world.arm_qpos()

    def reachability(self) -> Reachability:
        """Its own IK over the arm (mink), seeded like `solve_ik`: the ready posture, then home."""
        ik = DifferentialIK(_ik_model(), TCP_SITE, assets.ARM_JOINTS, posture=assets.READY_QPOS,
                            config=self.ik.config)
        return Reachability(ik, [assets.READY_QPOS, self.world.home_qpos])

    # ------------------------------------------------------------------ planning
    def _contact_pairs(self, data: mujoco.MjData) -> dict[tuple[int, int], float]:
        """{(geom_a, geom_b): deepest penetration distance (< 0)} over penetrating pairs that
        involve the robot (gripper-internal pairs ignored)."""
        n = data.ncon
        if n == 0:
            return {}
        geom = data.contact.geom[:n]
        dist = data.contact.dist[:n]
        robot, grip = self._robot_geom[geom], self._gripper_geom[geom]
        keep = (dist < -PENETRATION_TOL) & robot.any(axis=1) & ~grip.all(axis=1)
        if not keep.any():
            return {}
        pairs: dict[tuple[int, int], float] = {}
        for (a, b), d in zip(np.sort(geom[keep], axis=1).tolist(), dist[keep].tolist()):
            pairs[(a, b)] = min(d, pairs.get((a, b), 0.0))
        return pairs

    def _collisions_at(self, q: np.ndarray) -> dict[tuple[int, int], float]:
        m, d = self._plan_model, self._scratch
        d.qpos[self.world.arm_qpos_adr] = q
        mujoco.mj_kinematics(m, d)
        carry = self._pools is not None and self._pools.n_held > 0
        if self._held or carry:
            tcp = self.world.tcp_site
            T_world_ee = np.eye(4)
            T_world_ee[:3, :3] = d.site_xmat[tcp].reshape(3, 3)
            T_world_ee[:3, 3] = d.site_xpos[tcp]
            for adr, T_ee_obj in self._held:
                T = T_world_ee @ T_ee_obj
                quat = np.empty(4)
                mujoco.mju_mat2Quat(quat, T[:3, :3].reshape(-1))
                d.qpos[adr:adr + 3], d.qpos[adr + 3:adr + 7] = T[:3, 3], quat
            if carry:
                self._pools.carry(d, T_world_ee)
            mujoco.mj_kinematics(m, d)
        mujoco.mj_collision(m, d)
        return self._contact_pairs(d)

    def _attach_held_objects(self, names: list[str]) -> None:
        """The named held objects move with the gripper while planning, with their true shape: they
        get the gripper's collision role (checked against the arm and the scene, not the fingers)."""
        w, m = self.world, self._plan_model
        n = w.model.ngeom
        m.geom_contype[:n], m.geom_conaffinity[:n] = self._bits
        self._robot_geom, self._gripper_geom = self._robot_geom0, self._gripper_geom0
        self._held = []
        T_ee_world = np.linalg.inv(w.T_world_ee)
        for name in names:
            body = w.model.body(name).id
            adr = w.model.jnt_qposadr[w.model.body_jntadr[body]]
            self._held.append((adr, T_ee_world @ w.object_pose(name)))
            geoms = np.zeros(m.ngeom, bool)
            geoms[:n] = w.subtree_bodies(name)[w.model.geom_bodyid] & self._colliding
            m.geom_contype[geoms], m.geom_conaffinity[geoms] = 2, 4
            self._robot_geom = self._robot_geom | geoms
            self._gripper_geom = self._gripper_geom | geoms

    def validity_checker(self) -> ValidityFn:
        """is_valid(q (7,)) for the current world state (objects pinched by both fingers count as
        held and move with the gripper). In observed mode the scene is rebuilt from a fresh
        head-camera frame first (`last_scene`). Contacts already present at the start (a finger
        resting on a handle, or on a voxel of it) stay allowed as long as they get no deeper than
        at the start plus ALLOWED_EXTRA_DEPTH."""
        d, w = self._scratch, self.world
        nbody = w.model.nbody
        self._plan_model.body_pos[:nbody] = w.model.body_pos  # welded objects may have moved
        self._plan_model.body_quat[:nbody] = w.model.body_quat
        d.qpos[:w.model.nq] = w.data.qpos
        d.qvel[:] = 0.0
        held = [name for name, obj in w.objects.items() if obj.free and w.grasped(name)]
        if self._pools is not None:
            self.last_scene = observe(w, held, self.observed, self._scene_rng)
            self._pools.place(self.last_scene)
            held = list(self.last_scene.held_unseen)
        self._attach_held_objects(held)
        allowed = self._collisions_at(w.arm_qpos())

        def is_valid(q: np.ndarray) -> bool:
            for pair, depth in self._collisions_at(q).items():
                start = allowed.get(pair)
                if start is None or depth < start - ALLOWED_EXTRA_DEPTH:
                    return False
            return True

        return is_valid

    def solve_ik(self, T_world_ee: np.ndarray, n_seeds: int = 6,
                 max_solutions: int = 3) -> list[np.ndarray]:
        """IK solutions from up to n_seeds seeds (current q, the ready posture, home, random),
        stopping after max_solutions, best first (near the current joints and the elbow-up
        ready posture). Raises IKFailed if no seed converges.
        """
        q_now = self.world.arm_qpos()
        lo, hi = self.world.arm_limits[:, 0], self.world.arm_limits[:, 1]
        seeds = [q_now, assets.READY_QPOS, self.world.home_qpos]
        seeds += [self.rng.uniform(lo, hi) for _ in range(max(0, n_seeds - 3))]
        sols, last = [], None
        for seed in seeds[:n_seeds]:
            try:
                q = self.ik.solve(T_world_ee, seed)
            except IKFailed as exc:
                last = exc
                continue
            if not any(np.allclose(q, s, atol=1e-3) for s in sols):
                sols.append(q)
            if len(sols) >= max_solutions:
                break
        if not sols:
            raise IKFailed(f"no IK solution for the goal pose from {n_seeds} seeds: {last}")
        sols.sort(key=lambda q: float(np.linalg.norm(q - q_now)
                                      + np.linalg.norm(q - assets.READY_QPOS)))
        return sols

    def plan_to(self, T_world_ee: np.ndarray) -> MotionReport:
        """Plan a collision-free joint motion to the pose and execute it at 30 Hz.

        Raises PlanningFailed (robot not moved) if the goal is unreachable or in collision.
        """
        t0 = time.perf_counter()
        T = np.asarray(T_world_ee, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise PlanningFailed("plan_to goal must be a finite (4, 4) pose T_world_ee")
        sols = self.solve_ik(T)
        is_valid = self.validity_checker()
        goals = [q for q in sols if is_valid(q)]
        if not goals:
            raise PlanningFailed("every IK solution of the goal pose is in collision "
                                 "(with the table, an object or the robot itself)")
        lo, hi = self.world.arm_limits[:, 0], self.world.arm_limits[:, 1]
        self._n_plans += 1
        # Plan n of this robot has its own OMPL seed, from (robot seed, n) only: the same episode
        # plans the same paths in any process, after any other episodes.
        seed = int(np.random.SeedSequence([self._seed, self._n_plans]).generate_state(1)[0])
        result, last = None, None
        for q_goal in goals[:3]:
            try:
                result = plan(self.world.arm_qpos(), q_goal, lo, hi, is_valid,
                              self.planner_config, seed=seed)
                break
            except PlanningFailed as exc:
                last = exc
        if result is None:
            raise PlanningFailed(f"no collision-free path to the goal: {last}")
        planning_time = time.perf_counter() - t0
        t1 = time.perf_counter()
        path = []
        for q in result.trajectory[1:]:
            self.world.set_arm_ctrl(q)
            self.world.step(self.world.substeps)
            path.append(self.ee_pose())
        self.hold(5)
        return MotionReport(planning_time_s=planning_time,
                            execution_time_s=time.perf_counter() - t1,
                            n_waypoints=len(result.trajectory),
                            T_world_ee_reached=self.ee_pose(), T_world_ee_path=np.stack(path) if path else None)
