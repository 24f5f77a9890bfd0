"""Small scene pieces shared by the robot tests: a box object, table-top poses and top-down grasps."""
from __future__ import annotations

import mujoco
import numpy as np

from mt3.sim.scene import TABLE_HEIGHT


def box(half, rgba=(0.8, 0.2, 0.2, 1.0), mass=0.1):
    """Builder of a box with half extents `half` (3,) standing on the object frame's origin."""
    def build(body: mujoco.MjsBody, prefix: str) -> None:
        body.add_geom(name=f"{prefix}box", type=mujoco.mjtGeom.mjGEOM_BOX, size=list(half),
                      pos=[0, 0, half[2]], rgba=list(rgba), mass=mass)
    return build


def at(x, y, z=TABLE_HEIGHT):
    """(4, 4) pose at (x, y, z), world-aligned."""
    T = np.eye(4)
    T[:3, 3] = [x, y, z]
    return T


def top_down(x, y, z):
    """TCP pose pointing straight down (ee z = -world z), fingers closing along world y."""
    T = at(x, y, z)
    T[:3, :3] = [[1, 0, 0], [0, -1, 0], [0, 0, -1]]
    return T
