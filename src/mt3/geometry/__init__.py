"""mt3.geometry: SO(3)/SE(3) math (`so3`, `se3`), point clouds (`pointcloud`), registration (`registration`).

Only `so3` and `se3` are imported eagerly; `pointcloud` and `registration` load Open3D on first import.
"""
from mt3.geometry import se3, so3

__all__ = ["se3", "so3"]
