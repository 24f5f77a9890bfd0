"""Re-timing an open-loop motion so that it keeps within the robot's speed and acceleration limits.

A recorded demo can hold a jolt: a control period in which contact pushed the held tool, and the arm
with it (a pressed iron, water drops on a held bowl), or a sharp corner between two scripted
keyframes. Replayed as recorded, such a step breaks the safety monitor's limits
(`mt3.robot.safety.SafetyLimits`) and the monitor stops the episode mid-motion. `retime_within_limits`
slows the motion where it must, along the same path, the way a robot's trajectory time-parameterisation
does: through segment i (demo sample i to i+1) the path parameter advances r_i <= 1 samples per
control period, and the r_i of the segments around each step that breaks `headroom` times a limit are
lowered until none does. Poses between samples are interpolated on SE(3). A motion that keeps within
the limits is returned as it is: ordinary demos replay exactly as recorded.
"""
from __future__ import annotations

import numpy as np

from mt3.errors import InvalidTransform
from mt3.geometry import se3

#: Each round multiplies the rate of the segments around a step that still breaks a limit by this,
#: down to MIN_RATE (50 times slower than the demo).
SLOWDOWN, MIN_RATE = 0.7, 0.02


def limit_excess(T_world_ee: np.ndarray, rate_hz: float, max_speed: float, max_angular_speed: float,
                 max_acceleration: float) -> np.ndarray:
    """(N,) bool: whether reaching pose k from pose k-1, one period of `rate_hz` later, breaks a limit
    (speed and angular speed from k-1 to k, acceleration over k-2, k-1, k), as the safety monitor
    computes them. T_world_ee: (N, 4, 4)."""
    T = np.asarray(T_world_ee, np.float64)
    bad = np.zeros(len(T), bool)
    if len(T) < 2:
        return bad
    v = np.diff(T[:, :3, 3], axis=0) * rate_hz
    w = se3.rotation_distance(T[:-1], T[1:]) * rate_hz
    bad[1:] = (np.linalg.norm(v, axis=1) > max_speed) | (w > max_angular_speed)
    bad[2:] |= np.linalg.norm(np.diff(v, axis=0), axis=1) * rate_hz > max_acceleration
    return bad


def _path_parameter(rates: np.ndarray) -> np.ndarray:
    """The path parameter s (M,) at each control period, from 0 to len(rates): a period spent partly in
    segment i and partly in i+1 advances each at its own rate."""
    n, s, out = len(rates), 0.0, [0.0]
    while s < n:
        left = 1.0   # of this control period
        while left > 1e-12 and s < n:
            i = min(int(s), n - 1)
            to_end = (i + 1 - s) / rates[i]   # periods to the end of segment i
            if to_end > left:
                s, left = s + left * rates[i], 0.0
            else:
                s, left = float(i + 1), left - to_end
        out.append(min(s, float(n)))
    return np.asarray(out)


def _along(T: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Poses (M, 4, 4) at path parameters s (M,) of the samples T (N, 4, 4) (a sample itself where s is whole)."""
    i = np.minimum(np.floor(s).astype(int), len(T) - 2)
    out = se3.interpolate(T[i], T[i + 1], s - i)
    whole = s == np.round(s)
    out[whole] = T[np.round(s[whole]).astype(int)]
    return out


def retime_within_limits(T_world_ee: np.ndarray, gripper: np.ndarray, rate_hz: float, limits: object,
                         headroom: float = 0.9, max_rounds: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The motion (M >= N, 4, 4) and its gripper states (M,), sampled at `rate_hz`, slowed where needed to
    keep within `headroom` times `limits`' max_speed (m/s), max_angular_speed (rad/s) and max_acceleration
    (m/s^2) (a SafetyLimits); the same start and end, the same path, each gripper state held from the
    sample that sets it. Returns the inputs themselves when they already keep within the limits; after
    `max_rounds`, or with every rate it would lower at MIN_RATE, the slowest motion tried (the safety
    monitor still judges it); a zero limit leaves the motion as it is (nothing keeps within it)."""
    T = np.asarray(T_world_ee, np.float64)
    g = np.asarray(gripper, np.float64)
    if T.ndim != 3 or T.shape[1:] != (4, 4) or g.shape != (len(T),) or not rate_hz > 0:
        raise InvalidTransform(f"need T_world_ee (N, 4, 4), gripper (N,) and rate_hz > 0, got {T.shape}, "
                               f"{g.shape}, {rate_hz}")
    bounds = (rate_hz, headroom * limits.max_speed, headroom * limits.max_angular_speed,
              headroom * limits.max_acceleration)
    if len(T) < 3 or min(bounds[1:]) <= 0 or not limit_excess(T, *bounds).any():
        return T_world_ee, gripper
    segment_speed = np.maximum(np.linalg.norm(np.diff(T[:, :3, 3], axis=0), axis=1) * rate_hz / bounds[1],
                               se3.rotation_distance(T[:-1], T[1:]) * rate_hz / bounds[2])
    rates = np.clip(1.0 / np.maximum(segment_speed, 1e-12), MIN_RATE, 1.0)
    for _ in range(max_rounds):
        s = _path_parameter(rates)
        out = _along(T, s)
        bad = np.flatnonzero(limit_excess(out, *bounds))
        slower = rates.copy()
        for k in bad:   # the segments that periods k-2 .. k pass through
            lo, hi = int(s[max(k - 2, 0)]), min(int(np.ceil(s[k])), len(rates))
            slower[lo:max(hi, lo + 1)] *= SLOWDOWN
        slower = np.maximum(slower, MIN_RATE)
        if len(bad) == 0 or np.array_equal(slower, rates):
            break
        rates = slower
    return out, g[np.minimum(np.floor(s + 1e-9).astype(int), len(T) - 1)]
