"""The workspace: the task-space box in the world (robot base) frame where objects stand and the arm works.

It is given once (to MT3, the geometry encoder and the BC policies), or derived from demonstrations:
the bounding box of their object clouds inflated by `DEFAULT_MARGIN`. Method code holds no
coordinate of any particular world; everything world-specific comes from here.
"""
from __future__ import annotations

import hashlib
import json
from dataclasses import asdict, dataclass
from typing import Iterable

import numpy as np

from mt3.errors import ConfigError, InvalidPointCloud
from mt3.geometry import pointcloud

#: metres added on every side of the demos' object clouds when a workspace is derived from them
DEFAULT_MARGIN = 0.15


@dataclass(frozen=True)
class Workspace:
    """Axis-aligned box lo..hi (3,) metres in the world frame (z up)."""

    lo: tuple[float, float, float]
    hi: tuple[float, float, float]

    def __post_init__(self) -> None:
        try:
            lo, hi = (tuple(float(v) for v in np.asarray(b, dtype=float).ravel()) for b in (self.lo, self.hi))
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"Workspace lo and hi must be 3 numbers each: {exc}") from exc
        if len(lo) != 3 or len(hi) != 3 or not np.all(np.isfinite(lo + hi)) or not np.all(np.subtract(hi, lo) > 0):
            raise ConfigError(f"Workspace needs finite lo < hi, both (3,), got lo={self.lo} hi={self.hi}")
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)

    @classmethod
    def from_points(cls, clouds: Iterable[np.ndarray], margin: float = DEFAULT_MARGIN) -> "Workspace":
        """The bounding box of world-frame clouds (each (N, 3)), inflated by `margin` m on every side."""
        boxes = [(c.min(axis=0), c.max(axis=0)) for c in
                 (pointcloud.validate_points(c, "workspace cloud").astype(np.float64) for c in clouds)]
        if not boxes:
            raise InvalidPointCloud("cannot derive a workspace from no clouds; record a demo or pass a Workspace")
        lo = np.min([b[0] for b in boxes], axis=0)
        hi = np.max([b[1] for b in boxes], axis=0)
        return cls(tuple(lo), tuple(hi)).inflated(margin)

    @property
    def centre(self) -> np.ndarray:
        return (np.asarray(self.lo) + np.asarray(self.hi)) / 2

    @property
    def size(self) -> np.ndarray:
        return np.asarray(self.hi) - np.asarray(self.lo)

    def inflated(self, margin: float) -> "Workspace":
        """The box grown by `margin` m on every side (shrunk when negative)."""
        m = float(margin)
        return Workspace(tuple(np.asarray(self.lo) - m), tuple(np.asarray(self.hi) + m))

    def union(self, other: "Workspace") -> "Workspace":
        return Workspace(tuple(np.minimum(self.lo, other.lo)), tuple(np.maximum(self.hi, other.hi)))

    def contains(self, points_world: np.ndarray, margin: float = 0.0) -> np.ndarray:
        """(N,) bool: each world point (N, 3) inside the box inflated by `margin` m."""
        p = np.asarray(points_world, dtype=np.float64).reshape(-1, 3)
        return np.all((p >= np.asarray(self.lo) - margin) & (p <= np.asarray(self.hi) + margin), axis=1)

    def to_dict(self) -> dict:
        return asdict(self)

    def digest(self) -> str:
        """8 hex characters naming this box (for embedding-space names)."""
        return hashlib.sha1(json.dumps(self.to_dict(), sort_keys=True).encode()).hexdigest()[:8]
