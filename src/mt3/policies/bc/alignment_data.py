"""Synthetic alignment trajectories for the alignment BC policies and MT-ACT+ (paper, Methods
"Simulating alignment trajectories for behavioural cloning").

Start poses are sampled in a cuboid over the workspace (paper: 30 x 80 x 80 cm, cut to the workspace;
`start_region`); each trajectory is
a straight line (slerped orientation) to the demo's first EE pose with waypoints at most `spacing_m`
apart (uniform spacing, the last one exactly at the goal). Because the BC input is the object cloud
in the EE frame, every waypoint reuses the demo's first-frame cloud re-expressed in the virtual EE
frame (done by `processor.make_labels`). Near-target perturbed poses (1 mm - 1 cm, 0.5 - 5 deg) add
samples close to the goal for alignment accuracy.
"""
from __future__ import annotations

import numpy as np

from mt3.errors import ConfigError
from mt3.geometry import se3, so3
from mt3.policies.bc.processor import perturb_pose, random_unit_vectors
from mt3.robot.workspace import Workspace

START_SIZE_M = (0.30, 0.80, 0.80)   # paper: a 30 x 80 x 80 cm cuboid of start positions
START_LIFT_M = 0.30                 # its floor above the workspace's floor (the demos' lowest point - margin)


def linear_trajectory(T_world_start: np.ndarray, T_world_goal: np.ndarray, spacing_m: float = 0.01) -> np.ndarray:
    """Waypoints (M, 4, 4) from start to goal, M >= 2, equally spaced, spacing <= spacing_m."""
    if spacing_m <= 0:
        raise ConfigError(f"spacing_m must be > 0, got {spacing_m}")
    dist = float(se3.translation_distance(T_world_start, T_world_goal))
    n = max(1, int(np.ceil(dist / spacing_m - 1e-9)))
    out = se3.interpolate(T_world_start, T_world_goal, np.arange(n + 1) / n)
    out[-1] = T_world_goal
    return out


#: The start cuboid is at least this tall (m) where the workspace is too low for `lift`.
MIN_START_HEIGHT_M = 0.05


def start_region(workspace: Workspace, size: tuple[float, float, float] = START_SIZE_M,
                 lift: float = START_LIFT_M) -> tuple[tuple[float, ...], tuple[float, ...]]:
    """The paper's start cuboid (30 x 80 x 80 cm by default) over a workspace: centred on it in x and
    y, from `lift` m above its floor up, cut to the workspace (the box a safety monitor lets the arm be
    sent to: a BC episode first moves into this cuboid, so it must be a place the robot may go; at
    least MIN_START_HEIGHT_M tall, from the workspace's top down); returns (lo, hi) world frame."""
    c, half = workspace.centre, np.asarray(size, float) / 2
    ws_lo, ws_hi = np.asarray(workspace.lo, float), np.asarray(workspace.hi, float)
    lo = np.array([c[0] - half[0], c[1] - half[1], ws_lo[2] + lift])
    hi = lo + np.array([2 * half[0], 2 * half[1], size[2]])
    lo, hi = np.maximum(lo, ws_lo), np.minimum(hi, ws_hi)
    lo[2] = min(lo[2], hi[2] - MIN_START_HEIGHT_M)
    return tuple(lo.tolist()), tuple(hi.tolist())


def sample_start_poses(
    T_world_goal: np.ndarray,
    n: int,
    lo: tuple[float, float, float],
    hi: tuple[float, float, float],
    yaw_range_rad: float,
    tilt_rad: float,
    rng: np.random.Generator,
) -> np.ndarray:
    """n start poses (n, 4, 4): positions uniform in the world-frame cuboid [lo, hi]; orientations are
    the goal's turned about the world z axis by a yaw uniform in [-yaw_range, yaw_range], then tilted
    about a random axis by an angle uniform in [0, tilt_rad] (so a robot starting gripper-down at any
    yaw is covered)."""
    positions = rng.uniform(np.asarray(lo), np.asarray(hi), size=(n, 3))
    yaw = so3.rot_z(rng.uniform(-yaw_range_rad, yaw_range_rad, size=n))
    tilt = so3.exp(random_unit_vectors(n, rng) * rng.uniform(0.0, tilt_rad, size=(n, 1)))
    R = np.einsum("nij,njk,kl->nil", tilt, yaw, T_world_goal[:3, :3])
    return se3.make(R, positions)


def alignment_trajectories(
    T_world_goal: np.ndarray,
    n: int,
    rng: np.random.Generator,
    lo: tuple[float, float, float],
    hi: tuple[float, float, float],
    spacing_m: float = 0.01,
    yaw_range_rad: float = np.pi,
    tilt_rad: float = np.deg2rad(15.0),
) -> list[np.ndarray]:
    """n linear trajectories, each (M_j, 4, 4), from random starts in the cuboid to the goal (4, 4)."""
    starts = sample_start_poses(T_world_goal, n, lo, hi, yaw_range_rad, tilt_rad, rng)
    return [linear_trajectory(T_start, T_world_goal, spacing_m) for T_start in starts]


def near_target_poses(
    T_world_goal: np.ndarray,
    n: int,
    trans_range_m: tuple[float, float],
    rot_range_rad: tuple[float, float],
    rng: np.random.Generator,
) -> np.ndarray:
    """n poses (n, 4, 4) perturbed from the goal by trans_range_m metres and rot_range_rad radians."""
    return np.stack([perturb_pose(T_world_goal, trans_range_m, rot_range_rad, rng) for _ in range(n)])
