"""Yaw symmetry of rigid objects, and pose errors that do not penalise it.

A shape has yaw symmetry of order n when turning it about its own z axis by 2 pi / n leaves its surface
in place (within a tolerance); order 0 means every yaw does (a bowl, a can). A pose estimate of such an
object is right when it matches the truth up to one of those turns, applied in the object frame:
``T_delta_equiv = T_delta @ T_world_obj @ Rz(s) @ inv(T_world_obj)``.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

from mt3.geometry import se3, so3

#: Yaw steps (deg) tested by :func:`yaw_symmetry_order`; a shape matching itself at all of them is order 0.
SYMMETRY_STEP_DEG = 5.0
#: Grid of equivalent yaws used for order 0 when errors are measured (1 deg apart).
CONTINUOUS_SAMPLES = 360


def yaw_symmetry_order(surface_obj: np.ndarray, tolerance_m: float = 0.004, quantile: float = 0.98,
                       step_deg: float = SYMMETRY_STEP_DEG, max_queries: int = 4000) -> int:
    """Order n of the yaw symmetry of a dense surface sample (N, 3) in the object frame (turns about z
    through the origin): the largest n such that every turn by a multiple of 360/n deg (n dividing
    360/``step_deg``) keeps the ``quantile`` of nearest-surface distances within ``tolerance_m``.
    0 when every tested turn does (continuous symmetry), 1 for an asymmetric shape."""
    pts = np.asarray(surface_obj, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 8 or not np.all(np.isfinite(pts)):
        raise ValueError(f"surface_obj must be finite with shape (N>=8, 3), got {pts.shape}")
    tree = cKDTree(pts)
    probe = pts[np.random.default_rng(0).permutation(len(pts))[:max_queries]]
    steps = int(round(360.0 / step_deg))
    angles = 2.0 * np.pi * np.arange(steps) / steps
    match = np.array([np.quantile(tree.query(probe @ so3.rot_z(a).T)[0], quantile) <= tolerance_m for a in angles])
    if match.all():
        return 0
    return max(n for n in range(1, steps + 1) if steps % n == 0 and match[:: steps // n].all())


def equivalent_turns(order: int, continuous_samples: int = CONTINUOUS_SAMPLES) -> np.ndarray:
    """Object-frame yaws (S,) rad under which a shape of yaw-symmetry ``order`` maps onto itself
    (always starting with 0); order 0 is sampled at ``continuous_samples`` yaws."""
    n = continuous_samples if order == 0 else max(int(order), 1)
    return 2.0 * np.pi * np.arange(n) / n


def yaw_difference(yaw_a: np.ndarray, yaw_b: np.ndarray, order: int | np.ndarray) -> np.ndarray:
    """|yaw_a - yaw_b| (rad, broadcast) modulo the turns of yaw-symmetry ``order`` (0: always 0)."""
    order = np.asarray(order)
    period = 2.0 * np.pi / np.maximum(order, 1)
    d = np.remainder(np.abs(np.asarray(yaw_a, dtype=np.float64) - np.asarray(yaw_b, dtype=np.float64)), period)
    return np.where(order == 0, 0.0, np.minimum(d, period - d))


def equivalent_deltas(T_delta: np.ndarray, T_world_obj: np.ndarray, turns: np.ndarray) -> np.ndarray:
    """T_delta (4, 4) that moves the object from T_world_obj -> (S, 4, 4): the same motion preceded by
    each object-frame turn in ``turns`` (S,), i.e. every transform that puts the shape in the same place."""
    R = so3.rot_z(np.asarray(turns, dtype=np.float64))
    S = se3.make(R, np.zeros((len(R), 3)))
    return T_delta @ T_world_obj @ S @ se3.inverse(T_world_obj)


def symmetric_pose_error(T_est: np.ndarray, T_delta: np.ndarray, T_world_obj: np.ndarray, order: int,
                         point: np.ndarray) -> tuple[float, float]:
    """(rotation error deg, translation error m) of an estimate against the nearest symmetric equivalent
    of the truth; translation is measured where each transform moves ``point`` (3,) (world frame)."""
    cands = equivalent_deltas(T_delta, T_world_obj, equivalent_turns(order))
    rot = np.degrees(se3.rotation_distance(np.broadcast_to(T_est, cands.shape), cands))
    p = np.asarray(point, dtype=np.float64)
    moved = cands[:, :3, :3] @ p + cands[:, :3, 3]
    trans = np.linalg.norm(moved - (T_est[:3, :3] @ p + T_est[:3, 3]), axis=1)
    best = int(np.lexsort((trans, rot))[0])
    return float(rot[best]), float(trans[best])
