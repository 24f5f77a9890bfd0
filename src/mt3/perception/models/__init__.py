"""Learned perception models (pure PyTorch): PointNet++ backbone, occupancy encoder, pose regressor."""
from mt3.perception.models.pointnet2 import (PointNet2Config, PointNet2Encoder, PointNetFeatures,
                                             ball_query, farthest_point_sample)

__all__ = ["PointNet2Config", "PointNet2Encoder", "PointNetFeatures", "ball_query", "farthest_point_sample"]
