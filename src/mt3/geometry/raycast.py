"""Ray-cast depth images of triangle meshes with Open3D (synthetic partial views for tests/benchmarks).

The depth follows the OpenCV pinhole model of `mt3.geometry.pointcloud`: pixel (u, v) centres at
integer coordinates, depth = camera z (metres), 0 where no surface is hit.
"""
from __future__ import annotations

import numpy as np
import open3d as o3d

from mt3.errors import InvalidTransform


def look_at(eye: np.ndarray, target: np.ndarray) -> np.ndarray:
    """T_world_cam (4, 4) of an OpenCV camera at eye looking at target, image x horizontal (world z up)."""
    eye, target = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    z = target - eye
    x = np.cross(z, [0.0, 0.0, 1.0])
    if np.linalg.norm(z) < 1e-9 or np.linalg.norm(x) < 1e-9:
        raise InvalidTransform("look_at needs eye != target and a non-vertical viewing direction")
    z, x = z / np.linalg.norm(z), x / np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, np.cross(z, x), z], axis=1)
    T[:3, 3] = eye
    return T


def raycast_depth(
    meshes: list[o3d.geometry.TriangleMesh], K: np.ndarray, T_world_cam: np.ndarray, height: int, width: int
) -> np.ndarray:
    """Depth (height, width) float32 of world-frame meshes seen by the camera (K, T_world_cam)."""
    scene = o3d.t.geometry.RaycastingScene()
    for mesh in meshes:
        scene.add_triangles(o3d.t.geometry.TriangleMesh.from_legacy(mesh))
    K = np.asarray(K, dtype=np.float64)
    v, u = np.mgrid[0:height, 0:width]
    rays_cam = np.stack([(u - K[0, 2]) / K[0, 0], (v - K[1, 2]) / K[1, 1], np.ones((height, width))], -1).reshape(-1, 3)
    rays_world = rays_cam @ np.asarray(T_world_cam)[:3, :3].T  # z-component 1 in the camera: t_hit is depth
    origins = np.broadcast_to(np.asarray(T_world_cam)[:3, 3], rays_world.shape)
    hit = scene.cast_rays(o3d.core.Tensor(np.hstack([origins, rays_world]).astype(np.float32)))["t_hit"].numpy()
    return np.where(np.isfinite(hit), hit, 0.0).reshape(height, width).astype(np.float32)


def place(mesh: o3d.geometry.TriangleMesh, T_world_obj: np.ndarray) -> o3d.geometry.TriangleMesh:
    """Copy of mesh, re-centred on its bounding-box centre (the object frame origin) and moved to T_world_obj."""
    out = o3d.geometry.TriangleMesh(mesh)
    out.translate(-out.get_axis_aligned_bounding_box().get_center())
    return out.transform(np.asarray(T_world_obj, dtype=np.float64))
