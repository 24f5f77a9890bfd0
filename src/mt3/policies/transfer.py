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


def resample_trajectory(T_world_ee: np.ndarray, gripper: np.ndarray, timestamps: np.ndarray, rate_hz: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """The demo re-timed at `rate_hz` (for a robot whose control rate differs from the demo's).

    Poses are interpolated on SE(3) between neighbouring samples; the gripper keeps the state of the
    latest sample at or before each new time. Returns T (M, 4, 4), gripper (M,), same start and end.
    """
    T = _trajectory(T_world_ee, "T_world_ee")
    t = np.asarray(timestamps, dtype=np.float64)
    g = np.asarray(gripper, dtype=np.float64)
    if t.shape != (len(T),) or g.shape != (len(T),) or not rate_hz > 0:
        raise InvalidTransform(f"need timestamps and gripper of shape ({len(T)},) and rate_hz > 0, "
                               f"got {t.shape}, {g.shape}, {rate_hz}")
    duration = t[-1] - t[0]
    m = max(int(round(duration * rate_hz)), 0) + 1
    t_new = t[0] + np.minimum(np.arange(m) / rate_hz, duration)
    t_new[-1] = t[-1]
    i = np.clip(np.searchsorted(t, t_new, side="right") - 1, 0, len(T) - 1)
    j = np.minimum(i + 1, len(T) - 1)
    span = np.where(j > i, t[j] - t[i], 1.0)
    alpha = np.clip((t_new - t[i]) / span, 0.0, 1.0)
    out = np.stack([se3.interpolate(T[a], T[b], float(w)) for a, b, w in zip(i, j, alpha)])
    return out, g[i]
