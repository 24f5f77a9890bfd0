"""`SimWorld`: a compiled tabletop scene (model + data), head camera and robot handles.

Frames: every pose is T_world_x (world = robot base, z up). Gripper command 0 open .. 1 closed.
"""
from __future__ import annotations

import atexit
import weakref

import mujoco
import numpy as np

from mt3.errors import SimError
from mt3.robot.protocol import Observation
from mt3.sim import assets, surface
from mt3.sim.camera import T_MJCAM_CVCAM, CameraConfig, CameraRenderer, DepthNoise
from mt3.sim.scene import (DISTRACTOR_GROUP, HEAD_CAMERA, TABLE_HEIGHT, TASK_SPACE_HEIGHT,
                           TASK_SPACE_XY_HI, TASK_SPACE_XY_LO, SceneConfig, SceneObject, build_spec,
                           pose_to_pos_quat)

GRIPPER_CTRL_MAX = 0.8  # finger joint angle (rad) when fully closed
_STATE_SPEC = mujoco.mjtState.mjSTATE_INTEGRATION
_LIVE_WORLDS: "weakref.WeakSet[SimWorld]" = weakref.WeakSet()
_ATEXIT_REGISTERED = False


def _close_renderers() -> None:
    """Free GL contexts before the EGL display is torn down at interpreter exit (otherwise
    mujoco.Renderer.__del__ prints EGL_NOT_INITIALIZED tracebacks). Registered after the first
    renderer exists, so it runs before mujoco.egl's own eglTerminate hook (atexit is LIFO)."""
    for world in list(_LIVE_WORLDS):
        world.close()


def _register_cleanup() -> None:
    global _ATEXIT_REGISTERED
    if not _ATEXIT_REGISTERED:
        atexit.register(_close_renderers)
        _ATEXIT_REGISTERED = True


def _pose(xpos: np.ndarray, xmat: np.ndarray) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = np.asarray(xmat).reshape(3, 3)
    T[:3, 3] = xpos
    return T


class SimWorld:
    """Owns `model`, `data`, the head camera renderer and index tables for the robot and objects."""

    def __init__(self, model: mujoco.MjModel, *, objects: list[SceneObject], seed: int = 0,
                 depth_noise: bool = False, render: bool = True,
                 camera: CameraConfig | None = None, spec: mujoco.MjSpec | None = None):
        self.model = model
        # MuJoCo's island sleeping: a tree at rest (below opt.sleep_tolerance) is left out of the dynamics
        # and collision detection until an awake tree touches it, so a scene's resting distractors cost
        # nearly nothing. The compiler never lets an actuated tree (the robot) sleep.
        model.opt.enableflags |= int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        #: The spec `model` was compiled from (None if unknown): planners compile copies of it
        #: with extra collision geometry (`mt3.sim.observed_scene`).
        self.spec = spec
        self.data = mujoco.MjData(model)
        self.objects = {o.name: o for o in objects}
        self.seed = int(seed)
        self.rng = np.random.default_rng(self.seed)
        self.depth_noise = DepthNoise() if depth_noise else None
        self.camera_config = camera or CameraConfig()
        self.table_height = TABLE_HEIGHT
        self.task_space = (np.array([*TASK_SPACE_XY_LO, TABLE_HEIGHT]),
                           np.array([*TASK_SPACE_XY_HI, TABLE_HEIGHT + TASK_SPACE_HEIGHT]))
        self.home_qpos = assets.HOME_QPOS.copy()
        self.control_dt = 1.0 / 30.0
        #: Callables `monitor(world)` run after every control period of `step` (for example a
        #: task's record of how long a lighter's tip stayed at a wick).
        self.monitors: list = []
        self._index_robot()
        self._index_objects()
        self._renderer = (CameraRenderer(model, HEAD_CAMERA, self.camera_config.width,
                                         self.camera_config.height) if render else None)
        if render:
            _LIVE_WORLDS.add(self)
            _register_cleanup()
        self.reset()

    # ----------------------------------------------------------------- indexing
    def _index_robot(self) -> None:
        m = self.model
        joints = [m.joint(n) for n in assets.ARM_JOINTS]
        self.arm_qpos_adr = np.array([j.qposadr[0] for j in joints])
        self.arm_dof_adr = np.array([j.dofadr[0] for j in joints])
        self.arm_act = np.array([m.actuator(f"act_{n}").id for n in assets.ARM_JOINTS])
        self.arm_limits = np.array([j.range for j in joints])
        self.gripper_act = np.array([m.actuator(f"{assets.GRIPPER_PREFIX}finger_1").id])
        self.gripper_qpos_adr = m.joint(f"{assets.GRIPPER_PREFIX}finger_joint").qposadr[0]
        self.tcp_site = m.site(f"{assets.GRIPPER_PREFIX}tcp").id
        base = m.body("base").id
        self.robot_bodies = self._subtree(base)
        self.gripper_bodies = self._subtree(
            m.body(f"{assets.GRIPPER_PREFIX}robotiq_85_adapter_link").id)
        self.left_finger_bodies = self._subtree(m.body(f"{assets.GRIPPER_PREFIX}left_inner_finger").id)
        self.right_finger_bodies = self._subtree(
            m.body(f"{assets.GRIPPER_PREFIX}right_inner_finger").id)

    def _subtree(self, body_id: int) -> np.ndarray:
        """(nbody,) bool: bodies in the subtree rooted at body_id (itself included)."""
        parent = self.model.body_parentid
        inside = np.zeros(self.model.nbody, bool)
        inside[body_id] = True
        for b in range(body_id + 1, self.model.nbody):  # children have larger ids than parents
            inside[b] = inside[parent[b]]
        return inside

    def _index_objects(self) -> None:
        m = self.model
        self.labels = list(self.objects)
        self._object_body = {n: m.body(n).id for n in self.labels}
        # geom id -> label index + 1 (0 = not an object); objects are children of the world.
        body_label = np.zeros(m.nbody, np.int32)
        root = m.body_rootid
        for k, name in enumerate(self.labels):
            body_label[root == self._object_body[name]] = k + 1
        self.geom_label = np.concatenate([[0], body_label[m.geom_bodyid]]).astype(np.int32)

    def _body_id(self, name: str) -> int:
        bid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_BODY, name)
        if bid < 0:
            raise SimError(f"no body named {name!r}; objects: {self.labels}")
        return bid

    # ----------------------------------------------------------------- simulation
    def reset(self) -> None:
        """Arm at home, gripper open, objects at their initial poses, zero velocities."""
        mujoco.mj_resetData(self.model, self.data)
        for name, obj in self.objects.items():
            self._write_object_pose(name, obj.T_world_obj)
        self.set_arm_qpos(self.home_qpos)
        self.set_gripper(0.0)
        self._sync()

    def _sync(self) -> None:
        """Forward after an external edit, with every tree woken (an edit may move a sleeping or a
        welded body, whose pose a forward with sleeping on leaves as it was), round-tripping the state
        so that the live data is exactly what `set_state(get_state())` gives (MuJoCo otherwise keeps
        a different warm start, and a replay from a recorded state would not be bit-identical)."""
        flags = self.model.opt.enableflags
        self.model.opt.enableflags = flags & ~int(mujoco.mjtEnableBit.mjENBL_SLEEP)
        try:
            mujoco.mj_forward(self.model, self.data)
            self.set_state(self.get_state())
        finally:
            self.model.opt.enableflags = flags

    def wake(self) -> None:
        """Wake every sleeping tree and recompute the contacts: a sleeping tree keeps none with static
        geometry or with other sleeping trees (a ring asleep on its peg touches nothing), so contact
        queries and success checks wake the world first."""
        if self.data.ntree_awake < self.model.ntree:
            self._sync()

    def step(self, n: int = 1) -> None:
        """n physics steps; every `monitors` callable sees the state after each control period."""
        for k in range(1, int(n) + 1):
            mujoco.mj_step(self.model, self.data)
            if self.monitors and k % self.substeps == 0:
                for monitor in self.monitors:
                    monitor(self)

    def forward(self) -> None:
        """Recompute derived quantities after editing data (qpos, ctrl, ...) directly."""
        self._sync()

    @property
    def substeps(self) -> int:
        """Physics steps per 1/30 s control period."""
        return max(1, int(round(self.control_dt / self.model.opt.timestep)))

    def get_state(self) -> np.ndarray:
        """(S,) float64 full integration state (time, qpos, qvel, act, ctrl, ...)."""
        size = mujoco.mj_stateSize(self.model, _STATE_SPEC)
        state = np.empty(size, np.float64)
        mujoco.mj_getState(self.model, self.data, state, _STATE_SPEC)
        return state

    def set_state(self, state: np.ndarray) -> None:
        size = mujoco.mj_stateSize(self.model, _STATE_SPEC)
        state = np.asarray(state, np.float64).reshape(-1)
        if state.shape != (size,) or not np.all(np.isfinite(state)):
            raise SimError(f"sim state must be {size} finite floats for this scene, got "
                           f"{state.shape}; was it recorded in a different scene?")
        mujoco.mj_setState(self.model, self.data, state, _STATE_SPEC)
        mujoco.mj_forward(self.model, self.data)
        # mj_forward overwrites the solver warm start: restore the recorded one so that
        # stepping from here is bit-identical to stepping from where the state was recorded.
        mujoco.mj_setState(self.model, self.data, state, _STATE_SPEC)

    # ----------------------------------------------------------------- poses
    def body_pose(self, name: str) -> np.ndarray:
        bid = self._body_id(name)
        return _pose(self.data.xpos[bid], self.data.xmat[bid])

    def object_pose(self, name: str) -> np.ndarray:
        if name not in self.objects:
            raise SimError(f"no object labelled {name!r}; objects: {self.labels}")
        return self.body_pose(name)

    def symmetry_order(self, name: str, tolerance_m: float = 0.004) -> int:
        """Ground truth: the yaw-symmetry order of object `name` about the z axis of its pose (0 = any
        yaw, 1 = none; `mt3.sim.surface.symmetry_order`, over its body's geoms and their children's,
        on a grid of at most about a million cells)."""
        pose = self.object_pose(name)
        geoms = np.flatnonzero(self.model.body_rootid[self.model.geom_bodyid] == self._object_body[name])
        if geoms.size == 0:   # nothing to sample: only the true yaw counts
            return 1
        return surface.symmetry_order(self.model, self.data, geoms, surface.mesh_hulls(self.model, geoms), pose,
                                      tolerance_m, max_cells=1e6)

    def set_object_pose(self, name: str, T_world_obj: np.ndarray) -> None:
        """Move an object (free: its freejoint, velocities zeroed; welded: the model body pose)."""
        if name not in self.objects:
            raise SimError(f"no object labelled {name!r}; objects: {self.labels}")
        T = np.asarray(T_world_obj, np.float64)
        if T.shape != (4, 4) or not np.all(np.isfinite(T)):
            raise SimError(f"T_world_obj for {name!r} must be a finite (4, 4) pose")
        self._write_object_pose(name, T)
        self._sync()

    def _write_object_pose(self, name: str, T: np.ndarray) -> None:
        pos, quat = pose_to_pos_quat(T)
        bid = self._object_body[name]
        if self.objects[name].free:
            jnt = self.model.body_jntadr[bid]
            qadr, dadr = self.model.jnt_qposadr[jnt], self.model.jnt_dofadr[jnt]
            self.data.qpos[qadr:qadr + 3] = pos
            self.data.qpos[qadr + 3:qadr + 7] = quat
            self.data.qvel[dadr:dadr + 6] = 0.0
        else:
            self.model.body_pos[bid] = pos
            self.model.body_quat[bid] = quat

    def joint_qpos(self, name: str) -> float | np.ndarray:
        """qpos of a joint by full name ("drawer/slide"): float for hinge/slide, array otherwise."""
        jid = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            raise SimError(f"no joint named {name!r} (use the full prefixed name, e.g. 'drawer/slide')")
        adr = self.model.jnt_qposadr[jid]
        jtype = self.model.jnt_type[jid]
        width = {mujoco.mjtJoint.mjJNT_FREE: 7, mujoco.mjtJoint.mjJNT_BALL: 4}.get(jtype, 1)
        if width == 1:
            return float(self.data.qpos[adr])
        return self.data.qpos[adr:adr + width].copy()

    # ----------------------------------------------------------------- robot
    @property
    def T_world_ee(self) -> np.ndarray:
        """(4, 4) tool-centre-point pose (z along the approach direction)."""
        return _pose(self.data.site_xpos[self.tcp_site], self.data.site_xmat[self.tcp_site])

    def arm_qpos(self) -> np.ndarray:
        return self.data.qpos[self.arm_qpos_adr].copy()

    def set_arm_qpos(self, q: np.ndarray) -> None:
        """Teleport the arm to joint angles q (7,), zero its velocity, hold it there."""
        q = np.asarray(q, np.float64).reshape(-1)
        if q.shape != (7,) or not np.all(np.isfinite(q)):
            raise SimError(f"arm qpos must be 7 finite joint angles, got shape {q.shape}")
        lo, hi = self.arm_limits[:, 0], self.arm_limits[:, 1]
        if np.any(q < lo - 1e-6) or np.any(q > hi + 1e-6):
            raise SimError(f"arm qpos {np.round(q, 3)} outside joint limits")
        self.data.qpos[self.arm_qpos_adr] = q
        self.data.qvel[self.arm_dof_adr] = 0.0
        self.data.ctrl[self.arm_act] = q
        self._sync()

    def set_arm_ctrl(self, q_target: np.ndarray) -> None:
        """Joint position targets (7,) for the arm's position actuators."""
        self.data.ctrl[self.arm_act] = q_target

    def set_gripper(self, closed: float) -> None:
        """Gripper actuator command: 0 open .. 1 closed."""
        closed = float(np.clip(closed, 0.0, 1.0))
        self.data.ctrl[self.gripper_act] = closed * GRIPPER_CTRL_MAX

    @property
    def gripper_command(self) -> float:
        return float(self.data.ctrl[self.gripper_act[0]] / GRIPPER_CTRL_MAX)

    @property
    def gripper_state(self) -> float:
        """Measured finger closure 0 open .. 1 closed."""
        return float(np.clip(self.data.qpos[self.gripper_qpos_adr] / GRIPPER_CTRL_MAX, 0.0, 1.0))

    # ----------------------------------------------------------------- contacts
    def _contact_bodies(self) -> tuple[np.ndarray, np.ndarray]:
        """The two bodies of every contact; a flex side (geom -1: a cloth) counts as the body of
        the flex's first vertex, inside its object's subtree."""
        self.wake()
        n = self.data.ncon
        if not n:
            return np.zeros(0, int), np.zeros(0, int)
        m, geoms = self.model, self.data.contact.geom[:n]
        b = m.geom_bodyid[geoms]
        flex = geoms < 0
        if flex.any():
            b[flex] = m.flex_vertbodyid[m.flex_vertadr[self.data.contact.flex[:n][flex]]]
        return b[:, 0], b[:, 1]

    def subtree_bodies(self, name: str) -> np.ndarray:
        """(nbody,) bool mask of the bodies in the subtree of body `name` (itself included)."""
        return self._subtree(self._body_id(name))

    def contacts_between(self, body_a: str, body_b: str) -> bool:
        """True if any geom in body_a's subtree touches any geom in body_b's subtree."""
        a, b = self.subtree_bodies(body_a), self.subtree_bodies(body_b)
        b1, b2 = self._contact_bodies()
        return bool(np.any((a[b1] & b[b2]) | (a[b2] & b[b1])))

    def _touches(self, side: np.ndarray, target: np.ndarray) -> bool:
        b1, b2 = self._contact_bodies()
        return bool(np.any((side[b1] & target[b2]) | (side[b2] & target[b1])))

    def gripper_contacts(self, name: str) -> bool:
        """True if any part of the gripper touches object `name`."""
        return self._touches(self.gripper_bodies, self.subtree_bodies(name))

    def grasped(self, name: str) -> bool:
        """True if both fingers touch object `name` (a pinch grasp)."""
        target = self.subtree_bodies(name)
        return self._touches(self.left_finger_bodies, target) and \
            self._touches(self.right_finger_bodies, target)

    # ----------------------------------------------------------------- camera
    @property
    def K(self) -> np.ndarray:
        return self.camera_config.K()

    @property
    def T_world_cam(self) -> np.ndarray:
        """(4, 4) OpenCV head-camera pose, from the compiled model."""
        cid = self.model.camera(HEAD_CAMERA).id
        return _pose(self.data.cam_xpos[cid], self.data.cam_xmat[cid]) @ T_MJCAM_CVCAM

    def capture(self) -> Observation:
        """RGB-D + instance masks {label: (H, W) bool} from the head camera, and the EE state."""
        if self._renderer is None:
            raise SimError("this world was built with render=False; rebuild with render=True")
        rgb = self._renderer.rgb(self.data)
        depth = self._renderer.depth(self.data)
        if self.depth_noise is not None:
            depth = self.depth_noise.apply(depth, self.rng)
        label_img = self.geom_label[self._renderer.geom_ids(self.data) + 1]
        masks = {name: label_img == k + 1 for k, name in enumerate(self.labels)}
        return Observation(rgb=rgb, depth=depth, K=self.K, T_world_cam=self.T_world_cam,
                           T_world_ee=self.T_world_ee, gripper=self.gripper_state, masks=masks,
                           timestamp=float(self.data.time))

    def depth_and_geom_ids(self, rng: np.random.Generator | None = None) -> tuple[np.ndarray, np.ndarray]:
        """Head-camera depth (H, W) float32 m (0 = no return; with the world's depth noise, drawn
        from `rng`, default `world.rng`) and the geom id rendered at each pixel (H, W) int32
        (-1 = none), from the same view."""
        if self._renderer is None:
            raise SimError("this world was built with render=False; rebuild with render=True")
        depth = self._renderer.depth(self.data)
        if self.depth_noise is not None:
            depth = self.depth_noise.apply(depth, self.rng if rng is None else rng)
        return depth, self._renderer.geom_ids(self.data)

    def hidden_fraction(self, label: str) -> float:
        """Share of object `label`'s head-camera pixels that distractors hide (0 when it is not in
        view at all)."""
        if self._renderer is None:
            raise SimError("this world was built with render=False; rebuild with render=True")
        k = self.labels.index(label) + 1
        seen = int((self.geom_label[self._renderer.geom_ids(self.data) + 1] == k).sum())
        alone = int((self.geom_label[self._renderer.geom_ids(self.data, DISTRACTOR_GROUP) + 1] == k).sum())
        return 0.0 if alone == 0 else 1.0 - seen / alone

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None

    def __del__(self) -> None:  # release the GL context promptly
        try:
            self.close()
        except Exception:
            pass


def build_world(objects: list[SceneObject], *, seed: int = 0, depth_noise: bool = False,
                render: bool = True, config: SceneConfig | None = None) -> SimWorld:
    """Compile the scene and wrap it in a `SimWorld` with the arm at home and the gripper open.

    seed drives the world's RNG (depth noise, `world.rng`); the same seed gives the same model
    and state. render=False skips the OpenGL renderer (capture() then raises SimError).
    """
    config = config or SceneConfig()
    spec = build_spec(objects, config)
    try:
        model = spec.compile()
    except ValueError as exc:
        raise SimError(f"MuJoCo could not compile the scene: {exc}") from exc
    return SimWorld(model, objects=objects, seed=seed, depth_noise=depth_noise, render=render,
                    camera=config.camera, spec=spec)
