"""SE(3): rigid transforms as float64 (..., 4, 4) matrices, batched over leading axes.

Twists are `xi = [v, omega]` (..., 6): `exp` uses the SO(3) left Jacobian so that
`exp(xi)` is the screw motion, `log` is its inverse (|omega| <= pi).
`T_a_b` is the pose of frame b in frame a: `p_a = apply(T_a_b, p_b)`.
"""
from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from mt3.errors import InvalidTransform
from mt3.geometry import so3


def _as_T(T: np.ndarray, name: str = "T") -> np.ndarray:
    arr = np.asarray(T, dtype=np.float64)
    if arr.ndim < 2 or arr.shape[-2:] != (4, 4):
        raise InvalidTransform(f"{name} must have shape (..., 4, 4), got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidTransform(f"{name} contains NaN or inf")
    return arr


def make(R: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Transform (..., 4, 4) from rotation (..., 3, 3) and translation (..., 3) (broadcast)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    if R.shape[-2:] != (3, 3) or t.shape[-1:] != (3,):
        raise InvalidTransform(f"make expects R (..., 3, 3) and t (..., 3), got {R.shape} and {t.shape}")
    batch = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    T = np.zeros(batch + (4, 4))
    T[..., :3, :3] = R
    T[..., :3, 3] = t
    T[..., 3, 3] = 1.0
    return T


def identity(batch: tuple[int, ...] = ()) -> np.ndarray:
    """Identity transform(s) of shape batch + (4, 4)."""
    return np.broadcast_to(np.eye(4), tuple(batch) + (4, 4)).copy()


def inverse(T: np.ndarray) -> np.ndarray:
    """Rigid inverse [R^T, -R^T t] of (..., 4, 4)."""
    T = _as_T(T)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return make(Rt, -np.einsum("...ij,...j->...i", Rt, T[..., :3, 3]))


def compose(*Ts: np.ndarray) -> np.ndarray:
    """Product Ts[0] @ Ts[1] @ ... (broadcast over batch axes)."""
    if not Ts:
        raise InvalidTransform("compose needs at least one transform")
    out = _as_T(Ts[0])
    for T in Ts[1:]:
        out = out @ _as_T(T)
    return out


def _left_jacobian_coeffs(theta2: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(1 - cos t) / t^2 and (t - sin t) / t^3 with Taylor fallbacks near zero."""
    small = theta2 < 1e-6
    t2 = np.where(small, 1.0, theta2)
    t = np.sqrt(t2)
    b = np.where(small, 0.5 - theta2 / 24.0, (1.0 - np.cos(t)) / t2)
    c = np.where(small, 1.0 / 6.0 - theta2 / 120.0, (t - np.sin(t)) / (t2 * t))
    return b, c


def exp(xi: np.ndarray) -> np.ndarray:
    """Twist [v, omega] (..., 6) -> transform (..., 4, 4)."""
    xi = np.asarray(xi, dtype=np.float64)
    if xi.shape[-1:] != (6,) or not np.all(np.isfinite(xi)):
        raise InvalidTransform(f"twist must be finite with shape (..., 6), got {xi.shape}")
    v, w = xi[..., :3], xi[..., 3:]
    W = so3.hat(w)
    b, c = _left_jacobian_coeffs(np.sum(w * w, axis=-1)[..., None, None])
    J = np.eye(3) + b * W + c * (W @ W)
    return make(so3.exp(w), np.einsum("...ij,...j->...i", J, v))


def log(T: np.ndarray) -> np.ndarray:
    """Transform (..., 4, 4) -> twist [v, omega] (..., 6) with |omega| <= pi."""
    T = _as_T(T)
    w = so3.log(T[..., :3, :3])
    theta2 = np.sum(w * w, axis=-1)[..., None, None]
    theta = np.sqrt(theta2)
    small = theta2 < 1e-6
    half = np.where(small, 1.0, theta / 2.0)
    # coefficient of W^2 in J^-1: (1 - (t/2) cot(t/2)) / t^2; finite at t = pi.
    d = np.where(small, 1.0 / 12.0 + theta2 / 720.0, (1.0 - half * np.cos(half) / np.sin(half)) / np.where(small, 1.0, theta2))
    W = so3.hat(w)
    J_inv = np.eye(3) - 0.5 * W + d * (W @ W)
    v = np.einsum("...ij,...j->...i", J_inv, T[..., :3, 3])
    return np.concatenate([v, w], axis=-1)


def apply(T: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Transform points (..., 3) by T (4, 4) (or matching batch); float32 in -> float32 out."""
    T = _as_T(T)
    p = np.asarray(points)
    if p.shape[-1:] != (3,):
        raise InvalidTransform(f"points must have shape (..., 3), got {p.shape}")
    out_dtype = np.float32 if p.dtype == np.float32 else np.float64
    if T.ndim == 2:
        out = np.einsum("ij,...j->...i", T[:3, :3], p.astype(np.float64)) + T[:3, 3]
    else:
        out = np.einsum("...ij,...nj->...ni", T[..., :3, :3], p.astype(np.float64)) + T[..., None, :3, 3]
    return out.astype(out_dtype, copy=False)


def interpolate(T0: np.ndarray, T1: np.ndarray, alpha: float | np.ndarray) -> np.ndarray:
    """Pose interpolation: slerp on rotation, linear on translation; alpha 0 -> T0, 1 -> T1."""
    T0, T1 = _as_T(T0, "T0"), _as_T(T1, "T1")
    a = np.asarray(alpha, dtype=np.float64)
    q = so3.slerp(so3.to_quat_wxyz(T0[..., :3, :3]), so3.to_quat_wxyz(T1[..., :3, :3]), a)
    t = (1.0 - a[..., None]) * T0[..., :3, 3] + a[..., None] * T1[..., :3, 3]
    return make(so3.from_quat_wxyz(q), t)


def translation_distance(Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """Euclidean distance (...,) between the translations, metres."""
    Ta, Tb = _as_T(Ta, "Ta"), _as_T(Tb, "Tb")
    return np.linalg.norm(Ta[..., :3, 3] - Tb[..., :3, 3], axis=-1)


def rotation_distance(Ta: np.ndarray, Tb: np.ndarray) -> np.ndarray:
    """Geodesic angle (...,) in [0, pi] between the rotations, radians."""
    Ta, Tb = _as_T(Ta, "Ta"), _as_T(Tb, "Tb")
    R = np.swapaxes(Ta[..., :3, :3], -1, -2) @ Tb[..., :3, :3]
    return np.linalg.norm(so3.log(R), axis=-1)


def yaw_of(T: np.ndarray) -> np.ndarray:
    """Yaw (...,) of the rotation about world z nearest (Frobenius) to T's rotation."""
    T = _as_T(T)
    R = T[..., :3, :3]
    return np.arctan2(R[..., 1, 0] - R[..., 0, 1], R[..., 0, 0] + R[..., 1, 1])


def make_4dof(x: float | np.ndarray, y: float | np.ndarray, z: float | np.ndarray, yaw: float | np.ndarray) -> np.ndarray:
    """Transform (..., 4, 4) translating by (x, y, z) and rotating by yaw about z (broadcast)."""
    x, y, z, yaw = np.broadcast_arrays(*(np.asarray(a, dtype=np.float64) for a in (x, y, z, yaw)))
    return make(so3.rot_z(yaw), np.stack([x, y, z], axis=-1))


def project_4dof(T: np.ndarray, center: Sequence[float] | np.ndarray = (0.0, 0.0, 0.0)) -> np.ndarray:
    """Nearest x, y, z, yaw transform to T whose rotation is about the vertical axis through center.

    The result rotates by `yaw_of(T)` about the vertical line through `center` (world, (..., 3))
    and moves `center` exactly where T moves it: result = Trans(T c) @ Rz(yaw) @ Trans(-c).
    It is idempotent and the identity on transforms that are already 4-DoF (for any center).
    """
    T = _as_T(T)
    c = np.asarray(center, dtype=np.float64)
    if c.shape[-1:] != (3,) or not np.all(np.isfinite(c)):
        raise InvalidTransform(f"center must be finite with shape (..., 3), got {c.shape}")
    Rz = so3.rot_z(yaw_of(T))
    c_moved = np.einsum("...ij,...j->...i", T[..., :3, :3], c) + T[..., :3, 3]
    return make(Rz, c_moved - np.einsum("...ij,...j->...i", Rz, c))
