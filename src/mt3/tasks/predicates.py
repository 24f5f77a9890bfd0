"""Success predicates shared by the micro skills, read from the simulator state.

Every predicate takes a `SimWorld` and object labels as used in the scene
(joints are named f"{label}/..."). Heights and poses are world frame.
"""
from __future__ import annotations

import mujoco
import numpy as np


LOW_SPEED = 0.05          # m/s: "at rest"
LIFT_HEIGHT = 0.05        # m above rest height for "picked up"


def in_gripper(world, label: str) -> bool:
    """Both fingers touch the object (a pinch grasp)."""
    return bool(world.grasped(label))


def released(world, label: str) -> bool:
    """No gripper geom touches the object."""
    return not world.gripper_contacts(label)


def object_speed(world, label: str) -> float:
    """Linear speed (m/s) of the object's root body."""
    vel = np.zeros(6)
    mujoco.mj_objectVelocity(world.model, world.data, mujoco.mjtObj.mjOBJ_BODY,
                             world.model.body(label).id, vel, 0)
    return float(np.linalg.norm(vel[3:]))


def joint_value(world, joint: str) -> float:
    """qpos of a 1-dof joint by full name ("drawer/slide")."""
    return float(world.joint_qpos(joint))


def joint_fraction(world, joint: str) -> float:
    """Joint position as a fraction of its range: 0 at range[0], 1 at range[1]."""
    lo, hi = world.model.joint(joint).range
    return float((joint_value(world, joint) - lo) / (hi - lo))


def lifted(world, label: str, rest_z: float, min_height: float = LIFT_HEIGHT) -> bool:
    """The object's origin is at least `min_height` above `rest_z` (world z)."""
    return float(world.object_pose(label)[2, 3]) >= rest_z + min_height


def resting_in(world, inner: str, outer: str, radius: float, z_lo: float, z_hi: float) -> bool:
    """`inner`'s origin lies within `radius` of `outer`'s vertical axis, its height relative to
    `outer`'s origin is in [z_lo, z_hi], it is nearly still and upright."""
    T_in, T_out = world.object_pose(inner), world.object_pose(outer)
    p = np.linalg.inv(T_out) @ T_in[:, 3]
    upright = float(T_in[2, 2]) > np.cos(np.deg2rad(30))
    return (float(np.hypot(p[0], p[1])) <= radius and z_lo <= float(p[2]) <= z_hi and upright
            and object_speed(world, inner) < LOW_SPEED)


def point_in_object(world, label: str, p_world: np.ndarray) -> np.ndarray:
    """(3,) a world point expressed in an object's frame."""
    T = world.object_pose(label)
    return (np.linalg.inv(T) @ np.append(np.asarray(p_world, float), 1.0))[:3]
