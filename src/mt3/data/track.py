"""The target object's cloud through a demonstration: what closed-loop BC trains on.

A `Demo` keeps only its first RGB-D frame. Closed-loop BC re-segments the target every control step
(the paper tracks it with XMem), so its training data needs the object as seen during the demo too: an
`ObjectTrack` holds the target's world-frame cloud at some of the demo's trajectory samples (the
scripted demonstrator captures one every few control periods; frames where the target is hidden are
left out). It lives beside the demo store, one `<demo id>.npz` per demo (`save_tracks` / `load_tracks`).
"""
from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from mt3.errors import InvalidPointCloud, StoreError
from mt3.geometry.pointcloud import validate_points


@dataclass(eq=False)
class ObjectTrack:
    """steps (F,) int64 strictly increasing trajectory sample indices; clouds: F arrays (P_i, 3) float32, world."""

    steps: np.ndarray
    clouds: list[np.ndarray]

    def __post_init__(self) -> None:
        self.steps = np.asarray(self.steps, dtype=np.int64).reshape(-1)
        if len(self.clouds) != self.steps.shape[0] or not len(self.clouds):
            raise InvalidPointCloud(f"an object track needs one cloud per step and at least one, got "
                                    f"{len(self.clouds)} clouds for {self.steps.shape[0]} steps")
        if np.any(np.diff(self.steps) <= 0) or self.steps[0] < 0:
            raise InvalidPointCloud(f"object track steps must be increasing sample indices >= 0, got {self.steps[:8]}")
        self.clouds = [validate_points(c, f"track cloud at step {s}") for s, c in zip(self.steps.tolist(), self.clouds)]

    def frame_at(self, samples: np.ndarray) -> np.ndarray:
        """(M,) index into `clouds` of the latest frame at or before each trajectory sample (M,) (the first
        frame for samples before it): what the robot would have seen at that sample."""
        return np.maximum(np.searchsorted(self.steps, np.asarray(samples), side="right") - 1, 0)

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        sizes = np.asarray([c.shape[0] for c in self.clouds], dtype=np.int64)
        tmp = path.with_name(path.name + ".tmp.npz")
        np.savez_compressed(tmp, steps=self.steps, sizes=sizes, points=np.concatenate(self.clouds))
        tmp.replace(path)
        return path

    @classmethod
    def load(cls, path: str | Path) -> ObjectTrack:
        try:
            with np.load(path) as data:
                steps, sizes, points = data["steps"], data["sizes"], data["points"]
        except (OSError, KeyError, ValueError, zipfile.BadZipFile) as exc:
            raise StoreError(f"cannot read object track {path}: {exc}") from exc
        if sizes.sum() != points.shape[0]:
            raise StoreError(f"object track {path} is corrupt: {sizes.sum()} points listed, {points.shape[0]} stored")
        return cls(steps, np.split(points, np.cumsum(sizes)[:-1]))


def save_tracks(directory: str | Path, tracks: dict[str, ObjectTrack]) -> None:
    """Write `{demo id: track}` as `directory/<demo id>.npz`."""
    for demo_id, track in tracks.items():
        track.save(Path(directory) / f"{demo_id}.npz")


def load_tracks(directory: str | Path | None) -> dict[str, ObjectTrack]:
    """`{demo id: track}` of a directory written by `save_tracks` ({} when there is none)."""
    if directory is None or not Path(directory).is_dir():
        return {}
    return {p.name[:-len(".npz")]: ObjectTrack.load(p) for p in sorted(Path(directory).glob("*.npz"))
            if not p.name.endswith(".tmp.npz")}
