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
from mt3.geometry import arrays, pointcloud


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
            _check_text(getattr(self, name), name)
        if self.skill != self.skill.strip().lower() or "  " in self.skill:
            raise InvalidDemo("skill", f"micro skill names are lowercase '<verb phrase> <object>' with single spaces, "
                                       f"got {self.skill!r}; use {' '.join(self.skill.lower().split())!r}")
        self._validate_images()
        self.K = arrays.intrinsics(self.K, InvalidDemo)
        self.T_world_cam = arrays.rigid_poses(self.T_world_cam, "T_world_cam", InvalidDemo, single=True)
        self.T_world_ee = arrays.rigid_poses(self.T_world_ee, "T_world_ee", InvalidDemo, single=False)
        n = self.T_world_ee.shape[0]
        if n < 2:
            raise InvalidDemo("T_world_ee", f"needs at least 2 poses (N >= 2) to define an interaction, got N={n}")
        self.gripper = arrays.unit_interval(self.gripper, "gripper", InvalidDemo, (n,))
        self._validate_timing(n)
        if self.sim_state is not None:
            self.sim_state = arrays.real_array(self.sim_state, "sim_state", InvalidDemo)
            if self.sim_state.ndim != 1:
                raise InvalidDemo("sim_state", f"must be a flat (S,) array, got shape {self.sim_state.shape}")
        if not isinstance(self.metadata, dict):
            raise InvalidDemo("metadata", f"must be a dict, got {type(self.metadata).__name__}")
        try:
            json.dumps(self.metadata, allow_nan=False, sort_keys=True)  # as the store writes it
        except (TypeError, ValueError, RecursionError) as exc:
            raise InvalidDemo("metadata", f"must be JSON-serialisable with str keys (str/number/bool/list/dict, "
                                          f"no NaN): {type(exc).__name__}: {exc}") from exc

    def _validate_images(self) -> None:
        self.rgb = arrays.rgb_image(self.rgb, InvalidDemo)
        hw = self.rgb.shape[:2]
        depth, n_invalid = arrays.depth_image(self.depth, hw, InvalidDemo)
        if n_invalid:
            raise InvalidDemo("depth", f"has {n_invalid} NaN/inf pixels; set invalid pixels to 0")
        self.depth = depth
        self.mask = mask = arrays.bool_mask(self.mask, hw, InvalidDemo)
        if not mask.any():
            raise InvalidDemo("mask", "is empty: the target object covers no pixel; check the segmentation")
        if not (depth[mask] > 0).any():
            raise InvalidDemo("depth", "has no valid depth (> 0) inside the mask, so the target object has no points; "
                                       "check that depth and mask come from the same frame")

    def _validate_timing(self, n: int) -> None:
        rate = self.rate_hz
        if isinstance(rate, bool) or not isinstance(rate, (int, float, np.floating, np.integer)) \
                or not math.isfinite(float(rate)) or float(rate) <= 0:
            raise InvalidDemo("rate_hz", f"must be a finite positive number of Hz (30.0 for the paper's demos), got {rate!r}")
        self.rate_hz = float(rate)
        if self.timestamps is None:
            self.timestamps = np.arange(n, dtype=np.float64) / self.rate_hz
        self.timestamps = arrays.real_array(self.timestamps, "timestamps", InvalidDemo, (n,))
        if np.any(np.diff(self.timestamps) <= 0):
            i = int(np.argmax(np.diff(self.timestamps) <= 0))
            raise InvalidDemo("timestamps", f"must be strictly increasing; t[{i}]={self.timestamps[i]:.6g} "
                                            f">= t[{i + 1}]={self.timestamps[i + 1]:.6g}")


def _check_text(value: Any, name: str) -> None:
    """A non-empty str that can be stored (encodable as UTF-8: no lone surrogates)."""
    if not isinstance(value, str) or not value.strip():
        raise InvalidDemo(name, f"must be a non-empty string, got {value!r:.200}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise InvalidDemo(name, f"is not valid Unicode text ({exc.reason} at index {exc.start}); "
                                "decode the bytes it came from correctly") from exc


def points_or_raise(demo: Demo, voxel_size: float | None) -> np.ndarray:
    """`demo.points_world(voxel_size)`, turning an empty cloud into InvalidDemo('mask', ...)."""
    try:
        return demo.points_world(voxel_size)
    except InvalidPointCloud as exc:
        raise InvalidDemo("mask", f"gives no usable object points: {exc}") from exc
