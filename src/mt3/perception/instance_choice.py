"""Which of several objects of one noun is meant: rules for a segmenter's `prefer` (two bowls on the table).

A segmenter asked for "the bowl" may find two. Two cues choose without privileged knowledge:
- when recording a demo, the object the demonstrated motion goes to: the candidate nearest the
  gripper's first pose of the interaction (`nearest_to`);
- when acting, the object most like the retrieved demo's: the candidate whose height and width
  are closest to those of the object of the demo it retrieves (`size_distance`). A seen object is
  the very object of its demo; another instance of its category has other dimensions.
Clouds are world-frame (N, 3) float arrays, metres.
"""
from __future__ import annotations

from typing import Sequence

import numpy as np

from mt3.geometry.pointcloud import depth_to_points_world
from mt3.perception.recognition import horizontal_extent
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


def size_distance(points_a: np.ndarray, points_b: np.ndarray) -> float:
    """|log| of the height ratio plus |log| of the width ratio of two clouds (0 for equal sizes): height
    is the 1st-99th percentile span of z, width `horizontal_extent` (both unchanged by a turn about z)."""
    def size(points: np.ndarray) -> np.ndarray:
        lo, hi = np.percentile(points[:, 2], [1, 99])
        return np.maximum([hi - lo, horizontal_extent(points)], 1e-3)

    return float(np.abs(np.log(size(points_a) / size(points_b))).sum())
