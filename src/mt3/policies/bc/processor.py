"""Trajectory processing for BC: 1 cm subsampling, action-chunk and history labels, augmentation.

Labels follow the paper's appendix "Additional demonstration processing": actions are the relative
poses `inv(T_world_ee_i) @ T_world_ee_j` from the current waypoint i to the next k waypoints, as
translation + angle-axis (6,); the history holds the relative poses from i to the past h waypoints
(most recent first). Past the end of a trajectory the chunk repeats the last waypoint and its terminal
flag is 1; before the start the history repeats the first waypoint.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from mt3.errors import InvalidDemo
from mt3.geometry import pointcloud, se3, so3


def pose_to_vec(T: np.ndarray) -> np.ndarray:
    """(..., 4, 4) pose -> (..., 6) [translation, angle-axis]."""
    return np.concatenate([T[..., :3, 3], so3.log(T[..., :3, :3])], axis=-1)


def vec_to_pose(v: np.ndarray) -> np.ndarray:
    """(..., 6) [translation, angle-axis] -> (..., 4, 4) pose."""
    v = np.asarray(v, dtype=np.float64)
    return se3.make(so3.exp(v[..., 3:]), v[..., :3])


def relative_vecs(T_world_cur: np.ndarray, T_world_other: np.ndarray) -> np.ndarray:
    """Relative poses of (..., n, 4, 4) targets seen from (..., 4, 4) current poses -> (..., n, 6)."""
    T_cur_other = np.einsum("...ij,...njk->...nik", se3.inverse(T_world_cur), T_world_other)
    return pose_to_vec(T_cur_other)


def binarize_gripper(gripper: np.ndarray) -> np.ndarray:
    """(N,) gripper in [0, 1] -> (N,) float32 of 0 (open) / 1 (closed)."""
    return (np.asarray(gripper, dtype=np.float64) > 0.5).astype(np.float32)


def subsample_indices(
    T_world_ee: np.ndarray, gripper: np.ndarray, spacing_m: float = 0.01, rot_spacing_rad: float = 0.1
) -> np.ndarray:
    """Indices (M,) of the waypoints kept: the first and last, every gripper change, and one each time
    the EE has moved `spacing_m` (or turned `rot_spacing_rad`) from the last kept waypoint.

    T_world_ee: (N, 4, 4); gripper: (N,). A gripper change keeps both the last sample before the event
    and the first sample after it, so the event happens in place between two waypoints.
    """
    T = np.asarray(T_world_ee, dtype=np.float64)
    g = binarize_gripper(gripper)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or T.shape[0] < 1:
        raise InvalidDemo("T_world_ee", f"expected (N, 4, 4) with N >= 1, got {T.shape}")
    if g.shape != (T.shape[0],):
        raise InvalidDemo("gripper", f"expected ({T.shape[0]},), got {g.shape}")
    keep = [0]
    for i in range(1, T.shape[0]):
        last = T[keep[-1]]
        moved = se3.translation_distance(last, T[i]) >= spacing_m - 1e-12
        turned = se3.rotation_distance(last, T[i]) >= rot_spacing_rad - 1e-9
        if g[i] != g[i - 1]:
            if keep[-1] != i - 1:
                keep.append(i - 1)
            keep.append(i)
        elif moved or turned:
            keep.append(i)
    if keep[-1] != T.shape[0] - 1:
        keep.append(T.shape[0] - 1)
    return np.asarray(keep, dtype=np.int64)


def chunk_indices(n: int, i: int, k: int) -> tuple[np.ndarray, np.ndarray]:
    """Future waypoint indices (k,) of step i in an n-waypoint trajectory, clipped at the end, and
    terminal flags (k,) float32 (1 where the chunk runs past the last waypoint: nothing left to do)."""
    raw = np.arange(i + 1, i + 1 + k)
    return np.minimum(raw, n - 1), (raw > n - 1).astype(np.float32)


def history_indices(i: int, h: int, start: int = 0) -> np.ndarray:
    """Past waypoint indices (h,) of step i, most recent first, clipped at `start`."""
    return np.maximum(np.arange(i - 1, i - 1 - h, -1), start)


@dataclass
class Labels:
    """Network inputs and targets for one sample (all float32).

    actions: (k, 6) relative poses current -> future; gripper: (k,); terminal: (k,);
    history: (h, 6) relative poses current -> past (most recent first); points_ee: (P, 3).
    """

    actions: np.ndarray
    gripper: np.ndarray
    terminal: np.ndarray
    history: np.ndarray
    points_ee: np.ndarray


def make_labels(
    T_world_ee: np.ndarray,
    T_world_future: np.ndarray,
    gripper_future: np.ndarray,
    terminal: np.ndarray,
    T_world_past: np.ndarray,
    points_world: np.ndarray,
) -> Labels:
    """Express one sample relative to the current EE pose (4,4): chunk (k,4,4), history (h,4,4), cloud."""
    return Labels(
        actions=relative_vecs(T_world_ee, T_world_future).astype(np.float32),
        gripper=np.asarray(gripper_future, dtype=np.float32),
        terminal=np.asarray(terminal, dtype=np.float32),
        history=relative_vecs(T_world_ee, T_world_past).astype(np.float32),
        points_ee=se3.apply(se3.inverse(T_world_ee), np.asarray(points_world, dtype=np.float32)),
    )


# ----------------------------------------------------------------------------- augmentation


def random_unit_vectors(n: int, rng: np.random.Generator) -> np.ndarray:
    v = rng.normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=-1, keepdims=True)


def perturb_pose(
    T_world_ee: np.ndarray,
    trans_range_m: tuple[float, float],
    rot_range_rad: tuple[float, float],
    rng: np.random.Generator,
) -> np.ndarray:
    """Move a (4,4) pose by a random offset of length in trans_range and a rotation (about the EE origin,
    random axis) of angle in rot_range. Uniform in the given ranges."""
    dt = random_unit_vectors(1, rng)[0] * rng.uniform(*trans_range_m)
    dw = random_unit_vectors(1, rng)[0] * rng.uniform(*rot_range_rad)
    R = so3.exp(dw) @ T_world_ee[:3, :3]
    return se3.make(R, T_world_ee[:3, 3] + dt)


def drop_clusters(points: np.ndarray, n_clusters: int, n_drop: int, rng: np.random.Generator) -> np.ndarray:
    """Mask regions of a cloud: FPS `n_clusters` centres, assign every point to its nearest centre,
    drop the points of `n_drop` random clusters. points: (N, 3) -> (N', 3), N' >= 1."""
    if n_drop == 0 or points.shape[0] <= n_clusters:
        return points
    centres = pointcloud.farthest_point_sample(points, n_clusters, rng)
    nearest = np.argmin(((points[:, None, :] - centres[None, :, :]) ** 2).sum(-1), axis=1)
    dropped = rng.choice(centres.shape[0], size=min(n_drop, centres.shape[0] - 1), replace=False)
    keep = ~np.isin(nearest, dropped)
    return points[keep] if keep.any() else points


def resample(points: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    """Exactly n points (n, 3): a random subset, or with repetition when the cloud is smaller."""
    idx = rng.choice(points.shape[0], size=n, replace=points.shape[0] < n)
    return points[idx]


def jitter_history(history: np.ndarray, trans_std: float, rot_std: float, rng: np.random.Generator) -> np.ndarray:
    """Gaussian noise on (h, 6) history labels (translation std in m, angle-axis std in rad)."""
    noise = np.concatenate(
        [rng.normal(0, trans_std, size=history[:, :3].shape), rng.normal(0, rot_std, size=history[:, 3:].shape)],
        axis=-1,
    )
    return (history + noise).astype(np.float32)
