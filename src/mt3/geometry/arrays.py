"""Checks of the arrays a user hands in: real arrays, rigid poses, intrinsics, RGB-D frames, masks.

Shared by `mt3.data.Demo` and `mt3.robot.Observation` so both apply one set of rules. Every check
takes `fail(field, problem) -> Exception` (for example `InvalidDemo`) and raises what it returns;
problems read after the field's name: "must be (H, W, 3) uint8, got ...". Only numpy is imported,
so an Observation built every control step stays cheap.
"""
from __future__ import annotations

from typing import Any, Callable

import numpy as np

from mt3.geometry import so3

Fail = Callable[[str, str], Exception]

POSE_ATOL = 1e-5
#: Float depth whose valid pixels have a median above this many metres is taken for millimetres.
MAX_MEDIAN_DEPTH_M = 20.0
MM_HINT = "divide millimetres by 1,000"
_REAL_KINDS = "biuf"  # bool, signed and unsigned integers, floats


def as_array(value: Any, name: str, fail: Fail) -> np.ndarray:
    """np.asarray(value), with a ragged nested sequence refused."""
    try:
        return np.asarray(value)
    except (TypeError, ValueError) as exc:
        raise fail(name, f"is not an array: {exc}") from exc


def real(value: Any, name: str, fail: Fail) -> np.ndarray:
    """np.asarray(value) of bool, integer or float dtype (str, object, complex and datetime refused)."""
    arr = as_array(value, name, fail)
    if arr.dtype.kind not in _REAL_KINDS:
        raise fail(name, f"must be real numbers, got dtype {arr.dtype}")
    return arr


def real_array(value: Any, name: str, fail: Fail, shape: tuple[int, ...] | None = None,
               dtype: type = np.float64) -> np.ndarray:
    """`value` as a finite array of `dtype` (of `shape` if given); refuses str, object and complex."""
    arr = real(value, name, fail)
    if shape is not None and arr.shape != shape:
        raise fail(name, f"must have shape {shape}, got {arr.shape}")
    with np.errstate(over="ignore"):
        arr = arr.astype(dtype, copy=False)
    if not np.all(np.isfinite(arr)):
        raise fail(name, f"has {int((~np.isfinite(arr)).sum())} NaN/inf values")
    return arr


def unit_interval(value: Any, name: str, fail: Fail, shape: tuple[int, ...] | None = ()) -> np.ndarray:
    """A finite float64 array of `shape` with every value in [0, 1] (a gripper state: 0 open, 1 closed)."""
    arr = real_array(value, name, fail, shape)
    if arr.size and (arr.min() < 0.0 or arr.max() > 1.0):
        raise fail(name, f"values must lie in [0, 1] (0 open, 1 closed), got range [{arr.min():.3g}, {arr.max():.3g}]; "
                         "clip or rescale the gripper reading")
    return arr


def rigid_poses(value: Any, name: str, fail: Fail, single: bool) -> np.ndarray:
    """Float64 (4, 4) (single) or (N, 4, 4) rigid transforms: last row [0, 0, 0, 1], rotations in SO(3)."""
    arr = real_array(value, name, fail)
    want = "(4, 4)" if single else "(N, 4, 4)"
    if arr.ndim != (2 if single else 3) or arr.shape[-2:] != (4, 4):
        raise fail(name, f"must have shape {want}, got {arr.shape}")
    batch = arr.reshape(-1, 4, 4)
    if batch.shape[0] == 0:
        return arr
    row_err = np.abs(batch[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    if row_err.max() > 1e-9:
        i = int(np.argmax(row_err > 1e-9))
        raise fail(name, f"pose {i} last row must be [0, 0, 0, 1], got {batch[i, 3].tolist()}")
    with np.errstate(over="ignore", invalid="ignore"):  # huge entries: not a rotation, no warning
        R = batch[:, :3, :3]
        bad = None if _surely_rotations(R) or so3.is_rotation(R, atol=POSE_ATOL) else \
            next(k for k in range(batch.shape[0]) if not so3.is_rotation(R[k], atol=POSE_ATOL))
    if bad is not None:
        raise fail(name, f"pose {bad} rotation is not orthonormal with det +1 (atol {POSE_ATOL}); "
                         "re-orthonormalise it, e.g. via so3.from_quat_wxyz(so3.to_quat_wxyz(R))")
    return arr


def _surely_rotations(R: np.ndarray) -> bool:
    """A fast, stricter form of so3.is_rotation (|R^T R - I|, |det R - 1| <= POSE_ATOL); when it
    says False, so3.is_rotation decides."""
    err = np.abs(np.swapaxes(R, -1, -2) @ R - np.eye(3)).max()
    return bool(err <= POSE_ATOL and np.abs(np.linalg.det(R) - 1.0).max() <= POSE_ATOL)


def intrinsics(value: Any, fail: Fail, name: str = "K") -> np.ndarray:
    """Float64 (3, 3) pinhole intrinsics with fx, fy > 0 and last row [0, 0, 1]."""
    K = real_array(value, name, fail, (3, 3))
    if K[0, 0] <= 0 or K[1, 1] <= 0 or np.abs(K[2] - np.array([0.0, 0.0, 1.0])).max() > 1e-9:
        raise fail(name, f"intrinsics need fx, fy > 0 and last row [0, 0, 1], got {K.tolist()}")
    return K


def rgb_image(value: Any, fail: Fail, name: str = "rgb") -> np.ndarray:
    """The (H, W, 3) uint8 colour image (H, W >= 1), not copied."""
    rgb = as_array(value, name, fail)
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise fail(name, f"must be (H, W, 3) uint8, got shape {rgb.shape} dtype {rgb.dtype}; "
                         "convert floats in [0, 1] with (rgb * 255).astype(np.uint8)")
    if rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise fail(name, f"is empty (shape {rgb.shape}); pass the camera frame")
    return rgb


def depth_image(value: Any, hw: tuple[int, int], fail: Fail, name: str = "depth") -> tuple[np.ndarray, int]:
    """(depth (H, W) float32 metres with NaN/inf pixels set to 0 (= invalid), how many there were).

    Refuses a shape other than `hw`, integer depth and float depth whose valid pixels' median (over
    a 1-in-256 pixel sample) exceeds MAX_MEDIAN_DEPTH_M (both are millimetres: divide by 1,000), and
    negative values. Copies only when converting or zeroing.
    """
    depth = as_array(value, name, fail)
    if depth.shape != tuple(hw):
        raise fail(name, f"has shape {depth.shape}, rgb is {tuple(hw)}; register depth to the colour image first")
    if depth.dtype.kind in "biu":
        raise fail(name, f"must be float metres, got dtype {depth.dtype} (millimetres?); {MM_HINT}: "
                         "depth.astype(np.float32) / 1000")
    if depth.dtype.kind != "f":
        raise fail(name, f"must be float metres, got dtype {depth.dtype}")
    with np.errstate(over="ignore", invalid="ignore"):
        depth = depth.astype(np.float32, copy=False)
        lo, hi = depth.min(), depth.max()  # NaN propagates: both finite means every pixel is
    n_invalid = 0
    if not (np.isfinite(lo) and np.isfinite(hi)):
        finite = np.isfinite(depth)
        n_invalid = int(depth.size - np.count_nonzero(finite))
        depth = np.where(finite, depth, np.float32(0.0))
        lo = depth.min()
    if lo < 0:
        raise fail(name, f"has negative values (min {lo:.3g} m); depth is metres >= 0, 0 = invalid")
    sample = depth[::16, ::16]
    sample = sample[sample > 0]
    if sample.size and float(np.median(sample)) > MAX_MEDIAN_DEPTH_M:
        raise fail(name, f"median valid depth is {float(np.median(sample)):.4g} m (> {MAX_MEDIAN_DEPTH_M:g} m): "
                         f"this looks like millimetres; {MM_HINT}")
    return depth, n_invalid


def bool_mask(value: Any, hw: tuple[int, int], fail: Fail, name: str = "mask") -> np.ndarray:
    """An (H, W) bool mask of the frame `hw`, not copied."""
    mask = as_array(value, name, fail)
    if mask.shape != tuple(hw):
        raise fail(name, f"has shape {mask.shape}, the image is {tuple(hw)}; masks are per pixel of the frame")
    if mask.dtype != bool:
        raise fail(name, f"must be a bool array, got dtype {mask.dtype}; use mask.astype(bool)")
    return mask
