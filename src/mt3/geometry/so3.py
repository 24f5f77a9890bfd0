"""SO(3): rotation matrices, angle-axis vectors and wxyz quaternions, all batched over leading axes.

`exp(omega)` maps an angle-axis vector (..., 3) (axis * angle, radians) to a rotation (..., 3, 3);
`log(R)` is its inverse with |omega| in [0, pi]. Both are stable near 0 and near pi.
Quaternions are unit wxyz; `to_quat_wxyz` returns the representative with w >= 0.
"""
from __future__ import annotations

import numpy as np

from mt3.errors import InvalidTransform

_EPS = 1e-8


def _as_float(x: np.ndarray, trailing: tuple[int, ...], name: str) -> np.ndarray:
    arr = np.asarray(x, dtype=np.float64)
    if arr.shape[arr.ndim - len(trailing):] != trailing or arr.ndim < len(trailing):
        raise InvalidTransform(f"{name} must have shape (..., {', '.join(map(str, trailing))}), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidTransform(f"{name} contains NaN or inf; check the upstream computation")
    return arr


def hat(omega: np.ndarray) -> np.ndarray:
    """Skew-symmetric matrix (..., 3, 3) with hat(a) @ b == cross(a, b)."""
    w = np.asarray(omega, dtype=np.float64)
    out = np.zeros(w.shape[:-1] + (3, 3))
    out[..., 0, 1], out[..., 0, 2] = -w[..., 2], w[..., 1]
    out[..., 1, 0], out[..., 1, 2] = w[..., 2], -w[..., 0]
    out[..., 2, 0], out[..., 2, 1] = -w[..., 1], w[..., 0]
    return out


def exp(omega: np.ndarray) -> np.ndarray:
    """Rodrigues: angle-axis (..., 3) -> rotation (..., 3, 3); Taylor series near zero."""
    w = _as_float(omega, (3,), "omega")
    theta2 = np.sum(w * w, axis=-1)[..., None, None]
    theta = np.sqrt(theta2)
    small = theta2 < 1e-8
    safe = np.where(small, 1.0, theta)
    a = np.where(small, 1.0 - theta2 / 6.0, np.sin(safe) / safe)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(safe)) / (safe * safe))
    W = hat(w)
    return np.eye(3) + a * W + b * (W @ W)


def to_quat_wxyz(R: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) -> unit quaternion (..., 4) wxyz with w >= 0 (Shepperd's method)."""
    R = _as_float(R, (3, 3), "R")
    m00, m11, m22 = R[..., 0, 0], R[..., 1, 1], R[..., 2, 2]
    tr = m00 + m11 + m22
    cand = np.stack(
        [
            np.stack([1.0 + tr, R[..., 2, 1] - R[..., 1, 2], R[..., 0, 2] - R[..., 2, 0], R[..., 1, 0] - R[..., 0, 1]], -1),
            np.stack([R[..., 2, 1] - R[..., 1, 2], 1.0 + m00 - m11 - m22, R[..., 0, 1] + R[..., 1, 0], R[..., 0, 2] + R[..., 2, 0]], -1),
            np.stack([R[..., 0, 2] - R[..., 2, 0], R[..., 0, 1] + R[..., 1, 0], 1.0 - m00 + m11 - m22, R[..., 1, 2] + R[..., 2, 1]], -1),
            np.stack([R[..., 1, 0] - R[..., 0, 1], R[..., 0, 2] + R[..., 2, 0], R[..., 1, 2] + R[..., 2, 1], 1.0 - m00 - m11 + m22], -1),
        ],
        axis=-2,
    )  # (..., 4, 4): row k is 4*q_k*q scaled; pick the row with the largest diagonal entry
    diag = np.stack([1.0 + tr, 1.0 + m00 - m11 - m22, 1.0 - m00 + m11 - m22, 1.0 - m00 - m11 + m22], -1)
    k = np.argmax(diag, axis=-1)
    q = np.take_along_axis(cand, k[..., None, None], axis=-2)[..., 0, :]
    q = q / np.linalg.norm(q, axis=-1, keepdims=True)
    return np.where(q[..., :1] < 0, -q, q)


def from_quat_wxyz(q_wxyz: np.ndarray) -> np.ndarray:
    """Quaternion (..., 4) wxyz (normalised here) -> rotation (..., 3, 3)."""
    q = _as_float(q_wxyz, (4,), "q_wxyz")
    n = np.linalg.norm(q, axis=-1, keepdims=True)
    if np.any(n < _EPS):
        raise InvalidTransform("quaternion has zero norm; pass a unit quaternion in wxyz order")
    w, x, y, z = np.moveaxis(q / n, -1, 0)
    R = np.empty(q.shape[:-1] + (3, 3))
    R[..., 0, 0] = 1 - 2 * (y * y + z * z)
    R[..., 0, 1] = 2 * (x * y - w * z)
    R[..., 0, 2] = 2 * (x * z + w * y)
    R[..., 1, 0] = 2 * (x * y + w * z)
    R[..., 1, 1] = 1 - 2 * (x * x + z * z)
    R[..., 1, 2] = 2 * (y * z - w * x)
    R[..., 2, 0] = 2 * (x * z - w * y)
    R[..., 2, 1] = 2 * (y * z + w * x)
    R[..., 2, 2] = 1 - 2 * (x * x + y * y)
    return R


def _quat_log(q: np.ndarray) -> np.ndarray:
    """Unit quaternion with w >= 0 (..., 4) -> angle-axis (..., 3), stable near 0 and pi."""
    w, v = q[..., :1], q[..., 1:]
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    small = n < 1e-7
    safe_n = np.where(small, 1.0, n)
    safe_w = np.where(small, np.maximum(w, 1e-12), w)
    scale = np.where(small, 2.0 / safe_w * (1.0 - n * n / (3.0 * safe_w * safe_w)), 2.0 * np.arctan2(n, w) / safe_n)
    return scale * v


def log(R: np.ndarray) -> np.ndarray:
    """Rotation (..., 3, 3) -> angle-axis (..., 3) with angle in [0, pi]."""
    return _quat_log(to_quat_wxyz(R))


def slerp(q0_wxyz: np.ndarray, q1_wxyz: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """Shortest-path spherical interpolation, alpha=0 -> q0, alpha=1 -> q1 (sign of q1 is free)."""
    q0 = _as_float(q0_wxyz, (4,), "q0_wxyz")
    q1 = _as_float(q1_wxyz, (4,), "q1_wxyz")
    q0 = q0 / np.linalg.norm(q0, axis=-1, keepdims=True)
    q1 = q1 / np.linalg.norm(q1, axis=-1, keepdims=True)
    a = np.asarray(alpha, dtype=np.float64)[..., None]
    d = np.sum(q0 * q1, axis=-1, keepdims=True)
    q1 = np.where(d < 0, -q1, q1)
    d = np.abs(d)
    theta = np.arccos(np.clip(d, -1.0, 1.0))
    near = d > 0.9995
    s = np.where(near, 1.0, np.sin(theta))
    c0 = np.where(near, 1.0 - a, np.sin((1.0 - a) * theta) / s)
    c1 = np.where(near, a, np.sin(a * theta) / s)
    q = c0 * q0 + c1 * q1
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def rot_z(yaw: float | np.ndarray) -> np.ndarray:
    """Rotation about world z by yaw (radians): (...,) -> (..., 3, 3)."""
    y = np.asarray(yaw, dtype=np.float64)
    c, s = np.cos(y), np.sin(y)
    R = np.zeros(y.shape + (3, 3))
    R[..., 0, 0], R[..., 0, 1] = c, -s
    R[..., 1, 0], R[..., 1, 1] = s, c
    R[..., 2, 2] = 1.0
    return R


def is_rotation(R: np.ndarray, atol: float = 1e-6) -> bool:
    """True when every matrix in R (..., 3, 3) is finite, orthonormal and has det +1."""
    R = np.asarray(R, dtype=np.float64)
    if R.ndim < 2 or R.shape[-2:] != (3, 3) or not np.all(np.isfinite(R)):
        return False
    ortho = np.allclose(np.swapaxes(R, -1, -2) @ R, np.eye(3), atol=atol)
    return bool(ortho and np.allclose(np.linalg.det(R), 1.0, atol=atol))
