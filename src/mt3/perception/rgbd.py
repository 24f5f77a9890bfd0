"""RGB-D observation + object mask -> the object's point cloud in the world frame."""
from __future__ import annotations

import numpy as np

from mt3.errors import InvalidPointCloud
from mt3.geometry import pointcloud
from mt3.robot.protocol import Observation


def object_points_world(
    observation: Observation,
    mask: np.ndarray,
    voxel_size: float = 0.005,
    nb_neighbors: int = 20,
    std_ratio: float = 2.0,
) -> np.ndarray:
    """Masked depth back-projected to world (N, 3) float32, statistical outliers removed, voxel downsampled.

    Raises InvalidPointCloud when the mask has no pixel with valid depth.
    """
    return masked_points_world(observation.depth, observation.K, observation.T_world_cam, mask, voxel_size,
                               nb_neighbors, std_ratio)


def masked_points_world(depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray,
                        voxel_size: float = 0.005, nb_neighbors: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """`object_points_world` from the bare depth (H, W) m, intrinsics K (3, 3), camera pose (4, 4) and mask (H, W)."""
    points_world = pointcloud.depth_to_points_world(depth, K, T_world_cam, mask)
    points_world = pointcloud.remove_outliers(points_world, nb_neighbors=nb_neighbors, std_ratio=std_ratio)
    if len(points_world) == 0:
        raise InvalidPointCloud("every masked point was removed as an outlier; check the mask and depth")
    return pointcloud.voxel_downsample(points_world, voxel_size)
