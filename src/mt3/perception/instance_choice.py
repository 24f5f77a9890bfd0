"""Which of several objects of one noun a demo shows: a rule for a segmenter's `prefer` (two bowls on the table).

A segmenter asked for "the bowl" may find two. In a demo's first frame the one meant is the object
the demonstrated motion goes to: the candidate nearest the gripper's first pose of the interaction
(`segment_near`). Clouds are world-frame (N, 3) float arrays, metres.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from mt3.geometry.pointcloud import depth_to_points_world
from mt3.perception.segmentation import Segmenter, segment_with


def nearest_to(clouds: Sequence[np.ndarray], point_world: np.ndarray) -> int:
    """Index of the cloud with the point closest to `point_world` (3,); empty clouds come last."""
    p = np.asarray(point_world, np.float64).reshape(3)
    gaps = [float(np.min(np.linalg.norm(c - p, axis=1))) if len(c) else np.inf for c in clouds]
    return int(np.argmin(gaps))


def segment_near(segmenter: Segmenter, observation, object_name: str, point_world: np.ndarray) -> np.ndarray:
    """The segmenter's (H, W) mask of `object_name`; of several candidates, the one `nearest_to` the world
    point (3,) (a demo's first gripper position)."""
    def nearest(masks):
        clouds = [depth_to_points_world(observation.depth, observation.K, observation.T_world_cam, m) for m in masks]
        return nearest_to(clouds, point_world)

    return segment_with(segmenter, observation, object_name, prefer=nearest)
