"""Trajectory transfer (Vitiello et al. 2023; the paper's Eq. for T_WE^Test).

Alignment: `T_world_ee_align = T_delta @ T_world_ee_demo[0]`, where `T_delta` maps the demo object
onto the live object (`points_live ≈ apply(T_delta, points_demo)`).
Interaction: the demo's motion as end-effector-frame deltas `inv(T_i) @ T_{i+1}` (the demonstrated
velocities times dt, expressed in the EE frame), re-accumulated open loop from the pose actually reached.
"""
from __future__ import annotations

import numpy as np

from mt3.errors import InvalidTransform
from mt3.geometry import se3


def _trajectory(T_world_ee: np.ndarray, name: str) -> np.ndarray:
    T = np.asarray(T_world_ee, dtype=np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or T.shape[0] < 1:
        raise InvalidTransform(f"{name} must have shape (N, 4, 4) with N >= 1, got {T.shape}")
    return se3.compose(T)  # validates finiteness


def transfer_alignment(T_delta: np.ndarray, T_world_ee_demo0: np.ndarray) -> np.ndarray:
    """The live alignment pose (4, 4): the demo's first EE pose carried along with the object."""
    return se3.compose(T_delta, T_world_ee_demo0)


def transfer_trajectory(T_delta: np.ndarray, T_world_ee_demo: np.ndarray) -> np.ndarray:
    """The whole demo trajectory (N, 4, 4) moved rigidly with the object: `T_delta @ T_i`."""
    return se3.compose(T_delta, _trajectory(T_world_ee_demo, "T_world_ee_demo"))


def ee_frame_deltas(T_world_ee_demo: np.ndarray) -> np.ndarray:
    """Relative motions `inv(T_i) @ T_{i+1}` (N-1, 4, 4), each expressed in the EE frame at step i."""
    T = _trajectory(T_world_ee_demo, "T_world_ee_demo")
    return se3.inverse(T[:-1]) @ T[1:]


def replay_targets(T_world_ee_start: np.ndarray, deltas: np.ndarray) -> np.ndarray:
    """Open-loop targets (N, 4, 4): start, then start @ d_0, start @ d_0 @ d_1, ... (N = len(deltas) + 1)."""
    start = se3.compose(T_world_ee_start)
    if start.shape != (4, 4):
        raise InvalidTransform(f"T_world_ee_start must have shape (4, 4), got {start.shape}")
    d = np.asarray(deltas, dtype=np.float64).reshape(-1, 4, 4)
    out = np.empty((len(d) + 1, 4, 4))
    out[0] = start
    for i, delta in enumerate(d):
        out[i + 1] = out[i] @ delta
    return out
