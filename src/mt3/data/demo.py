"""The demonstration record: the first RGB-D frame, the target mask, and the interaction-phase trajectory.

A `Demo` holds what MT3 records for one demonstration (paper, Methods): a language description,
the first RGB-D image from a calibrated camera, the target-object mask, and the end-effector poses
`T_world_ee` (N, 4, 4) at `rate_hz` from the alignment pose on, with the gripper state (N,).
It validates itself on construction; `validate()` can be called again after editing arrays.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from datetime import datetime, timezone
from typing import Any

import numpy as np

from mt3.errors import InvalidDemo, InvalidPointCloud
from mt3.geometry import pointcloud, so3

_POSE_ATOL = 1e-5


def utc_now_iso() -> str:
    """The current UTC time as an ISO-8601 string (seconds precision)."""
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


@dataclass(eq=False)
class Demo:
    """One demonstration. Shapes: rgb (H,W,3) uint8, depth (H,W) float32 m (0 = invalid), mask (H,W) bool,
    K (3,3), T_world_cam (4,4), T_world_ee (N,4,4) world frame, gripper (N,) in [0,1] (0 open, 1 closed),
    timestamps (N,) s (default arange(N)/rate_hz), sim_state (S,) float64 or None."""

    description: str
    skill: str
    object_name: str
    rgb: np.ndarray
    depth: np.ndarray
    mask: np.ndarray
    K: np.ndarray
    T_world_cam: np.ndarray
    T_world_ee: np.ndarray
    gripper: np.ndarray
    rate_hz: float = 30.0
    timestamps: np.ndarray | None = None
    sim_state: np.ndarray | None = None
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.metadata = dict(self.metadata) if isinstance(self.metadata, dict) else self.metadata
        if isinstance(self.metadata, dict):
            self.metadata.setdefault("created_at", utc_now_iso())
        self.validate()

    # ------------------------------------------------------------------ derived
    @property
    def n(self) -> int:
        """Number of trajectory samples N."""
        return int(self.T_world_ee.shape[0])

    @property
    def duration(self) -> float:
        """Seconds from the first to the last trajectory sample."""
        return float(self.timestamps[-1] - self.timestamps[0])

    @property
    def image_size(self) -> tuple[int, int]:
        """(H, W) of the RGB-D frame."""
        return int(self.depth.shape[0]), int(self.depth.shape[1])

    def points_world(self, voxel_size: float | None = 0.005) -> np.ndarray:
        """(M, 3) float32 target-object points in the world frame, voxel-downsampled (None or 0: no downsampling)."""
        points = pointcloud.depth_to_points_world(self.depth, self.K, self.T_world_cam, mask=self.mask)
        if voxel_size:
            points = pointcloud.voxel_downsample(points, voxel_size)
        return points

    def allclose(self, other: Demo, *, depth_atol: float = 0.0, rgb_atol: int = 0, pose_atol: float = 0.0) -> bool:
        """True when every field of `other` matches this demo within the given tolerances."""
        if not isinstance(other, Demo):
            return False
        same_text = (self.description, self.skill, self.object_name) == (other.description, other.skill, other.object_name)
        same_meta = json.dumps(self.metadata, sort_keys=True) == json.dumps(other.metadata, sort_keys=True)
        if not (same_text and same_meta and self.rate_hz == other.rate_hz):
            return False
        if self.rgb.shape != other.rgb.shape or self.T_world_ee.shape != other.T_world_ee.shape:
            return False
        if (self.sim_state is None) != (other.sim_state is None):
            return False
        rgb_err = np.abs(self.rgb.astype(np.int16) - other.rgb.astype(np.int16)).max()
        checks = [
            rgb_err <= rgb_atol,
            np.array_equal(self.mask, other.mask),
            np.allclose(self.depth, other.depth, rtol=0.0, atol=depth_atol + 1e-7),
            np.array_equal(self.K, other.K),
            np.allclose(self.T_world_cam, other.T_world_cam, rtol=0.0, atol=pose_atol),
            np.allclose(self.T_world_ee, other.T_world_ee, rtol=0.0, atol=pose_atol),
            np.array_equal(self.gripper, other.gripper),
            np.array_equal(self.timestamps, other.timestamps),
            self.sim_state is None or np.array_equal(self.sim_state, other.sim_state),
        ]
        return bool(all(checks))

    # ------------------------------------------------------------------ validation
    def validate(self) -> None:
        """Check every field; normalise dtypes in place. Raises InvalidDemo(field, problem)."""
        for name in ("description", "skill", "object_name"):
            value = getattr(self, name)
            if not isinstance(value, str) or not value.strip():
                raise InvalidDemo(name, f"must be a non-empty string, got {value!r}")
        if self.skill != self.skill.strip().lower() or "  " in self.skill:
            raise InvalidDemo("skill", f"micro skill names are lowercase '<verb phrase> <object>' with single spaces, "
                                       f"got {self.skill!r}; use {' '.join(self.skill.lower().split())!r}")
        self._validate_images()
        self.K = _finite_array(self.K, "K", (3, 3), np.float64)
        if self.K[0, 0] <= 0 or self.K[1, 1] <= 0 or np.abs(self.K[2] - np.array([0.0, 0.0, 1.0])).max() > 1e-9:
            raise InvalidDemo("K", f"intrinsics need fx, fy > 0 and last row [0, 0, 1], got {self.K.tolist()}")
        self.T_world_cam = _pose_array(self.T_world_cam, "T_world_cam", single=True)
        self.T_world_ee = _pose_array(self.T_world_ee, "T_world_ee", single=False)
        n = self.T_world_ee.shape[0]
        if n < 2:
            raise InvalidDemo("T_world_ee", f"needs at least 2 poses (N >= 2) to define an interaction, got N={n}")
        self.gripper = _finite_array(self.gripper, "gripper", (n,), np.float64)
        if self.gripper.min() < 0.0 or self.gripper.max() > 1.0:
            raise InvalidDemo("gripper", f"values must lie in [0, 1] (0 open, 1 closed), got range "
                                         f"[{self.gripper.min():.3g}, {self.gripper.max():.3g}]")
        self._validate_timing(n)
        if self.sim_state is not None:
            self.sim_state = _finite_array(self.sim_state, "sim_state", None, np.float64)
            if self.sim_state.ndim != 1:
                raise InvalidDemo("sim_state", f"must be a flat (S,) array, got shape {self.sim_state.shape}")
        if not isinstance(self.metadata, dict):
            raise InvalidDemo("metadata", f"must be a dict, got {type(self.metadata).__name__}")
        try:
            json.dumps(self.metadata, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise InvalidDemo("metadata", f"must be JSON-serialisable (str/number/bool/list/dict, no NaN): {exc}") from exc

    def _validate_images(self) -> None:
        rgb = np.asarray(self.rgb)
        if rgb.ndim != 3 or rgb.shape[2] != 3:
            raise InvalidDemo("rgb", f"must have shape (H, W, 3), got {rgb.shape}")
        if rgb.dtype != np.uint8:
            raise InvalidDemo("rgb", f"must be uint8 0..255, got dtype {rgb.dtype}; convert with (rgb * 255).astype(np.uint8)")
        self.rgb = rgb
        hw = rgb.shape[:2]
        depth = np.asarray(self.depth)
        if depth.shape != hw:
            raise InvalidDemo("depth", f"shape {depth.shape} does not match the RGB image {hw}")
        if not np.issubdtype(depth.dtype, np.floating):
            raise InvalidDemo("depth", f"must be float metres, got dtype {depth.dtype}; divide millimetres by 1000")
        depth = depth.astype(np.float32, copy=False)
        if not np.all(np.isfinite(depth)):
            raise InvalidDemo("depth", f"has {int((~np.isfinite(depth)).sum())} NaN/inf pixels; set invalid pixels to 0")
        if depth.min() < 0:
            raise InvalidDemo("depth", f"has negative values (min {depth.min():.3g} m); depth is metres >= 0, 0 = invalid")
        self.depth = depth
        mask = np.asarray(self.mask)
        if mask.shape != hw:
            raise InvalidDemo("mask", f"shape {mask.shape} does not match the RGB-D image {hw}")
        if mask.dtype != bool:
            raise InvalidDemo("mask", f"must be a bool array, got dtype {mask.dtype}; use mask.astype(bool)")
        if not mask.any():
            raise InvalidDemo("mask", "is empty: the target object covers no pixel; check the segmentation")
        if not (depth[mask] > 0).any():
            raise InvalidDemo("depth", "has no valid depth (> 0) inside the mask, so the target object has no points; "
                                       "check that depth and mask come from the same frame")
        self.mask = mask

    def _validate_timing(self, n: int) -> None:
        rate = self.rate_hz
        if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(rate)) or float(rate) <= 0:
            raise InvalidDemo("rate_hz", f"must be a finite positive number of Hz (30.0 for the paper's demos), got {rate!r}")
        self.rate_hz = float(rate)
        if self.timestamps is None:
            self.timestamps = np.arange(n, dtype=np.float64) / self.rate_hz
        self.timestamps = _finite_array(self.timestamps, "timestamps", (n,), np.float64)
        if np.any(np.diff(self.timestamps) <= 0):
            i = int(np.argmax(np.diff(self.timestamps) <= 0))
            raise InvalidDemo("timestamps", f"must be strictly increasing; t[{i}]={self.timestamps[i]:.6g} "
                                            f">= t[{i + 1}]={self.timestamps[i + 1]:.6g}")


def _finite_array(value: Any, name: str, shape: tuple[int, ...] | None, dtype: type) -> np.ndarray:
    try:
        arr = np.asarray(value, dtype=dtype)
    except (TypeError, ValueError) as exc:
        raise InvalidDemo(name, f"is not a numeric array: {exc}") from exc
    if shape is not None and arr.shape != shape:
        raise InvalidDemo(name, f"must have shape {shape}, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InvalidDemo(name, f"has {int((~np.isfinite(arr)).sum())} NaN/inf values")
    return arr


def _pose_array(value: Any, name: str, single: bool) -> np.ndarray:
    arr = _finite_array(value, name, None, np.float64)
    want = "(4, 4)" if single else "(N, 4, 4)"
    if arr.ndim != (2 if single else 3) or arr.shape[-2:] != (4, 4):
        raise InvalidDemo(name, f"must have shape {want}, got {arr.shape}")
    batch = arr.reshape(-1, 4, 4)
    row_err = np.abs(batch[:, 3] - np.array([0.0, 0.0, 0.0, 1.0])).max(axis=1)
    if row_err.max() > 1e-9:
        i = int(np.argmax(row_err > 1e-9))
        raise InvalidDemo(name, f"pose {i} last row must be [0, 0, 0, 1], got {batch[i, 3].tolist()}")
    if not so3.is_rotation(batch[:, :3, :3], atol=_POSE_ATOL):
        i = next(k for k in range(batch.shape[0]) if not so3.is_rotation(batch[k, :3, :3], atol=_POSE_ATOL))
        raise InvalidDemo(name, f"pose {i} rotation is not orthonormal with det +1 (atol {_POSE_ATOL}); "
                                "re-orthonormalise it, e.g. via so3.from_quat_wxyz(so3.to_quat_wxyz(R))")
    return arr


def points_or_raise(demo: Demo, voxel_size: float | None) -> np.ndarray:
    """`demo.points_world(voxel_size)`, turning an empty cloud into InvalidDemo('mask', ...)."""
    try:
        return demo.points_world(voxel_size)
    except InvalidPointCloud as exc:
        raise InvalidDemo("mask", f"gives no usable object points: {exc}") from exc
