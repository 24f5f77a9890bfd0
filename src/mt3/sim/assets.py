"""Load the Sawyer arm and Robotiq 2F-85 MJCF assets that robosuite ships (assets only).

robosuite's environment classes are never imported (importing robosuite prints warnings and is
slow): the package directory is located with importlib and the XML files are parsed with
`mujoco.MjSpec`. The parsed, patched arm+gripper spec is cached; callers get a fresh copy.
"""
from __future__ import annotations

import functools
import importlib.util
import os
from pathlib import Path

import mujoco
import numpy as np

from mt3.errors import SimError

ROBOT_PREFIX = "robot/"
GRIPPER_PREFIX = "gripper/"
ARM_JOINTS = tuple(f"right_j{i}" for i in range(7))
#: Home: arm swung back to the robot's right, out of the head camera's view of the whole task
#: space (TCP at about (-0.25, -0.45, 0.30), pointing down).
HOME_QPOS = np.array([-2.3262, -1.4506, -0.0877, 1.8138, 0.0118, 1.2086, 0.8986])
#: Working posture (robosuite's Sawyer neutral: elbow up, gripper down over the table); IK is
#: regularised toward it and goal IK solutions near it are preferred.
READY_QPOS = np.array([0.0, -1.18, 0.0, 2.18, 0.0, 0.57, 3.3161])
#: Tool centre point on the adapter z axis (m): the fingertip pad centre when half closed (the
#: pads sit 1.1 cm behind it fully open and 0.5 cm beyond it fully closed).
TCP_OFFSET = 0.14
#: Joint position servo gains (kp N m / rad, kv N m s / rad) for the shoulder..wrist joints.
#: kv = 2 * 0.8 * sqrt(kp * I_eff) with I_eff ~ [1, 1, .5, .5, .2, .2, .1] kg m^2 (10 cm circle
#: tracked within ~2 mm at 30 Hz).
ARM_KP = np.array([2400.0, 2400.0, 1500.0, 1500.0, 600.0, 600.0, 300.0])
ARM_KV = np.array([78.0, 78.0, 44.0, 44.0, 17.5, 17.5, 8.8])
ARM_FORCE = np.array([80.0, 80.0, 40.0, 40.0, 9.0, 9.0, 9.0])
GRIPPER_ARMATURE = 0.005
GRIPPER_DAMPING = 0.1
#: Geom groups: 0-2 rendered by the head camera, 3 robot collision proxies, 4 the robot's own head.
COLLISION_GROUP = 3
HEAD_GROUP = 4
_DUPLICATE_MESH = (
    '<mesh name="robotiq_arg2f_base_link" '
    'file="meshes/robotiq_85_gripper/robotiq_arg2f_base_link_vis.stl" />'
)


def robosuite_assets_dir() -> Path:
    """robosuite's `models/assets` directory, without importing robosuite.

    `$MT3_ROBOSUITE_ASSETS` names the directory directly (for example a copy of it, when
    robosuite itself is not installed); otherwise the installed package is located by importlib.
    """
    override = os.environ.get("MT3_ROBOSUITE_ASSETS")
    if override:
        path = Path(override)
    else:
        spec = importlib.util.find_spec("robosuite")
        if spec is None or not spec.submodule_search_locations:
            raise SimError("robosuite's MJCF assets are needed: run scripts/setup.sh, or "
                           "`pip install --no-deps robosuite==1.5.2`, or set MT3_ROBOSUITE_ASSETS")
        path = Path(list(spec.submodule_search_locations)[0]) / "models" / "assets"
    if not (path / "robots" / "sawyer" / "robot.xml").is_file():
        raise SimError(f"robosuite assets not found under {path} (no robots/sawyer/robot.xml); "
                       "`pip install --no-deps robosuite==1.5.2` or fix MT3_ROBOSUITE_ASSETS")
    return path


def _load_gripper(assets: Path) -> mujoco.MjSpec:
    xml = (assets / "grippers" / "robotiq_gripper_85.xml").read_text()
    # The 2F-85 XML declares mesh robotiq_arg2f_base_link twice (the 2nd file is missing).
    xml = xml.replace(_DUPLICATE_MESH, "")
    grip = mujoco.MjSpec.from_string(xml)
    grip.meshdir = str(assets / "grippers")
    # robosuite writes the gripper's angles in radians and relies on the arm's <compiler
    # angle="radian"/>; MuJoCo >= 3.6 keeps a child spec's own compiler through attach.
    grip.compiler.degree = False
    for sensor in list(grip.sensors):
        grip.delete(sensor)
    adapter = grip.body("robotiq_85_adapter_link")
    adapter.add_site(name="tcp", pos=[0, 0, TCP_OFFSET], size=[0.004, 0, 0], rgba=[0, 1, 0, 0.0],
                     group=3)
    for geom in grip.geoms:
        if geom.contype or geom.conaffinity:
            geom.group = COLLISION_GROUP
            # Fingers grip: high friction, soft-but-stiff contacts, full torsional friction.
            geom.friction = [2.0, 0.05, 0.001]
            geom.condim = 4
            geom.solref = [0.01, 1.0]
            geom.solimp = [0.95, 0.99, 0.001, 0.5, 2]
    for body in grip.bodies:
        if body.name:
            body.gravcomp = 1.0
    for joint in grip.joints:
        joint.armature = GRIPPER_ARMATURE
        joint.damping = [GRIPPER_DAMPING, 0.0, 0.0]
    _make_parallel_linkage(grip)
    return grip


#: (joint, coefficient): every linkage joint mimics finger_joint (as the 2F-85 URDF does).
_MIMIC = (("left_inner_knuckle_joint", 1.0), ("left_inner_finger_joint", -1.0),
          ("right_outer_knuckle_joint", 1.0), ("right_inner_knuckle_joint", 1.0),
          ("right_inner_finger_joint", -1.0))


def _make_parallel_linkage(grip: mujoco.MjSpec) -> None:
    """Turn robosuite's soft tendon-coupled 2F-85 into a rigid 1-DoF parallel gripper.

    robosuite couples the six linkage joints by weak tendon springs and lets the linkage
    meshes collide with each other; in MuJoCo that linkage flops and jams. Here the
    joints follow finger_joint by joint equalities (parallel fingertip pads at every width),
    gripper-internal contacts are excluded and one position actuator drives finger_joint.
    """
    for tendon in list(grip.tendons):
        grip.delete(tendon)
    for act in list(grip.actuators):
        if act.name != "finger_1":
            grip.delete(act)
    for joint, coef in _MIMIC:
        grip.add_equality(type=mujoco.mjtEq.mjEQ_JOINT, name1=joint, name2="finger_joint",
                          data=[0.0, coef] + [0.0] * (mujoco.mjNEQDATA - 2),
                          solref=[0.005, 1.0])
    names = [b.name for b in grip.bodies if b.name]
    for i, a in enumerate(names):
        for b in names[i + 1:]:
            grip.add_exclude(bodyname1=a, bodyname2=b)


def _patch_robot(robot: mujoco.MjSpec) -> None:
    """Replace torque motors by joint position servos; weightless links (gravity compensated)."""
    for act in list(robot.actuators):
        robot.delete(act)
    for i, name in enumerate(ARM_JOINTS):
        joint = robot.joint(name)
        joint.damping = [0.0, 0.0, 0.0]
        joint.armature = 0.1
        act = robot.add_actuator(name=f"act_{name}", target=name,
                                 trntype=mujoco.mjtTrn.mjTRN_JOINT)
        act.gaintype = mujoco.mjtGain.mjGAIN_FIXED
        act.gainprm[0] = float(ARM_KP[i])
        act.biastype = mujoco.mjtBias.mjBIAS_AFFINE
        act.biasprm[:3] = [0.0, -float(ARM_KP[i]), -float(ARM_KV[i])]
        act.ctrlrange = joint.range
        act.ctrllimited = mujoco.mjtLimited.mjLIMITED_TRUE
        act.forcerange = [-ARM_FORCE[i], ARM_FORCE[i]]
        act.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
    for body in robot.bodies:
        if body.name:
            body.gravcomp = 1.0
    for geom in robot.geoms:
        if geom.contype or geom.conaffinity:
            geom.group = COLLISION_GROUP  # collision proxies: not rendered
    for name in ("head", "screen"):
        for geom in robot.body(name).geoms:
            geom.group = max(geom.group, HEAD_GROUP)  # the head camera sits inside the head
    # The base is welded to the world, so MuJoCo's parent-child filter does not cover it.
    robot.add_exclude(bodyname1="right_arm_base_link", bodyname2="right_l0")
    robot.body("right_hand").add_site(name="gripper_mount", pos=[0, 0, 0])


@functools.lru_cache(maxsize=1)
def _cached_arm_spec() -> mujoco.MjSpec:
    assets = robosuite_assets_dir()
    robot = mujoco.MjSpec.from_file(str(assets / "robots" / "sawyer" / "robot.xml"))
    robot.meshdir = str(assets / "robots" / "sawyer")
    _patch_robot(robot)
    grip = _load_gripper(assets)
    robot.attach(grip, site=robot.site("gripper_mount"), prefix=GRIPPER_PREFIX)
    _inline_meshes(robot)
    return robot


def _inline_meshes(spec: mujoco.MjSpec) -> None:
    """Replace mesh files by their decoded vertices and faces (in the mesh file's frame, scale
    applied), so later compiles skip reading and parsing ~240k vertices of OBJ/STL (about half
    of a scene's compile time). Geometry matches the file-based model to ~1e-6 m."""
    try:
        model = spec.compile()
    except ValueError as exc:
        raise SimError(f"the Sawyer + Robotiq assets do not compile: {exc}") from exc
    for mesh in spec.meshes:
        i = model.mesh(mesh.name).id
        va, vn = model.mesh_vertadr[i], model.mesh_vertnum[i]
        fa, fn = model.mesh_faceadr[i], model.mesh_facenum[i]
        R = np.zeros(9)
        mujoco.mju_quat2Mat(R, model.mesh_quat[i])
        # Compiled vertices are centred and aligned to the mesh's inertia frame: undo that.
        verts = model.mesh_vert[va:va + vn].astype(np.float64) @ R.reshape(3, 3).T + model.mesh_pos[i]
        mesh.file = ""
        mesh.scale = [1.0, 1.0, 1.0]
        mesh.uservert = verts.reshape(-1).tolist()
        mesh.userface = model.mesh_face[fa:fa + fn].reshape(-1).tolist()


def arm_spec() -> mujoco.MjSpec:
    """A fresh copy of the patched Sawyer + Robotiq 2F-85 spec (gripper names prefixed "gripper/")."""
    return _cached_arm_spec().copy()
