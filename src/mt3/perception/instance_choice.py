"""Which of several objects of one noun a demo shows: a rule for a segmenter's `prefer` (two bowls on the table).

A segmenter asked for "the bowl" may find two. In a demo's first frame the one meant is the object
the demonstrated motion goes to: the candidate nearest the gripper's first pose of the interaction
(`segment_near`). In a rollout nothing has moved yet; the command names only the noun, so MT3 takes
the candidate most like an object the user demonstrated the skill with: the one whose cloud's best
retrieval score is highest (`most_like_a_demo`). Clouds are world-frame (N, 3) float arrays, metres.
"""
from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from mt3.errors import InvalidPointCloud
from mt3.geometry.pointcloud import depth_to_points_world
from mt3.perception.rgbd import object_points_world
from mt3.perception.segmentation import Prefer, Segmenter, segment_with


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


def most_like_a_demo(observation, score: Callable[[np.ndarray], float], voxel_size: float = 0.005) -> Prefer:
    """A `prefer` rule: the candidate mask whose object cloud (world frame, downsampled to `voxel_size`)
    has the highest `score` (for MT3, the cosine of its best-retrieved demo of the skill). A candidate
    whose cloud is unusable (InvalidPointCloud: no depth, outside the encoder's workspace) comes last."""
    def prefer(masks: Sequence[np.ndarray]) -> int:
        scores = []
        for mask in masks:
            try:
                scores.append(float(score(object_points_world(observation, mask, voxel_size=voxel_size))))
            except InvalidPointCloud:
                scores.append(-np.inf)
        return int(np.argmax(scores))

    return prefer
