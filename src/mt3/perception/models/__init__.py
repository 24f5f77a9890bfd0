"""Learned perception models (pure PyTorch): PointNet++ backbone, occupancy encoder, pose regressor."""
from mt3.perception.models.occupancy import OccupancyConfig, OccupancyEncoder
from mt3.perception.models.pointnet2 import (PointNet2Config, PointNet2Encoder, PointNetFeatures,
                                             ball_query, farthest_point_sample)
from mt3.perception.models.pose_regressor import PoseRegressor, PoseRegressorConfig

__all__ = ["OccupancyConfig", "OccupancyEncoder", "PointNet2Config", "PointNet2Encoder", "PointNetFeatures",
           "PoseRegressor", "PoseRegressorConfig", "ball_query", "farthest_point_sample"]
