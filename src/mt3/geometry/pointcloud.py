"""Point clouds: (N, 3) float32 arrays named for their frame (`points_cam`, `points_world`).

Depth back-projection uses the OpenCV pinhole model (pixel (u, v) centres at integer
coordinates, camera x right, y down, z forward). Downsampling and outlier removal use Open3D.
"""
from __future__ import annotations

import numpy as np
import open3d as o3d

from mt3.errors import InvalidPointCloud
from mt3.geometry import arrays, se3

_MAX_VOXELS_PER_AXIS = 2**31 - 1


def _invalid(name: str, problem: str) -> InvalidPointCloud:
    return InvalidPointCloud(f"{name} {problem}")


def _scalar(value, name: str) -> float:
    """A finite real number (InvalidPointCloud otherwise)."""
    return float(arrays.real_array(value, name, _invalid, ()))


def validate_points(points: np.ndarray, name: str = "points") -> np.ndarray:
    """Return points as a contiguous (N, 3) float32 array; raise InvalidPointCloud if empty/NaN/bad shape/dtype
    (values beyond float32 count as inf)."""
    arr = arrays.real(points, name, _invalid)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise InvalidPointCloud(f"{name} must have shape (N, 3), got {arr.shape}")
    if arr.shape[0] == 0:
        raise InvalidPointCloud(f"{name} is empty; check the segmentation mask and the depth image")
    with np.errstate(over="ignore"):
        arr = arr.astype(np.float32, copy=False)
    bad = ~np.all(np.isfinite(arr), axis=1)
    if bad.any():
        raise InvalidPointCloud(f"{name} has {int(bad.sum())} of {arr.shape[0]} points with NaN or inf; drop invalid depth first")
    return np.ascontiguousarray(arr)


def _validate_K(K: np.ndarray) -> np.ndarray:
    return arrays.intrinsics(K, _invalid, "intrinsics K")


def depth_to_points_cam(depth: np.ndarray, K: np.ndarray, mask: np.ndarray | None = None) -> np.ndarray:
    """Back-project depth (H, W) metres (0 = invalid) through K to (N, 3) float32 camera-frame points.

    Only pixels with finite depth > 0 (and mask True, if given, (H, W) bool) are kept.
    Raises InvalidPointCloud if nothing is left.
    """
    depth = arrays.real(depth, "depth", _invalid)
    if depth.ndim != 2:
        raise InvalidPointCloud(f"depth must have shape (H, W), got {depth.shape}")
    K = _validate_K(K)
    valid = np.isfinite(depth) & (depth > 0)
    if mask is not None:
        mask = arrays.real(mask, "mask", _invalid)
        if mask.shape != depth.shape:
            raise InvalidPointCloud(f"mask shape {mask.shape} does not match depth shape {depth.shape}")
        valid &= mask.astype(bool)
    v, u = np.nonzero(valid)
    if u.size == 0:
        what = "the mask selects no pixel with valid depth" if mask is not None else "depth has no valid (finite, > 0) pixel"
        raise InvalidPointCloud(f"cannot back-project: {what}")
    z = depth[v, u].astype(np.float64)
    x = (u - K[0, 2]) * z / K[0, 0]
    y = (v - K[1, 2]) * z / K[1, 1]
    return np.stack([x, y, z], axis=1).astype(np.float32)


def depth_to_points_world(
    depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, mask: np.ndarray | None = None
) -> np.ndarray:
    """Back-project depth to (N, 3) float32 world-frame points using the camera pose T_world_cam
    (a rigid (4, 4); the points must stay within float32)."""
    T_world_cam = arrays.rigid_poses(T_world_cam, "T_world_cam", _invalid, single=True)
    with np.errstate(over="ignore"):
        return validate_points(se3.apply(T_world_cam, depth_to_points_cam(depth, K, mask)), "points_world")


def project_points_cam(points_cam: np.ndarray, K: np.ndarray) -> np.ndarray:
    """Pinhole projection of camera-frame points (N, 3) to pixel coordinates (N, 2) float64 (u, v)."""
    p = validate_points(points_cam, "points_cam").astype(np.float64)
    K = _validate_K(K)
    if np.any(p[:, 2] <= 0):
        raise InvalidPointCloud("points_cam has points with z <= 0 (behind the camera)")
    uv = p[:, :2] / p[:, 2:3]
    return uv * np.array([K[0, 0], K[1, 1]]) + np.array([K[0, 2], K[1, 2]])


def to_open3d(points: np.ndarray) -> o3d.geometry.PointCloud:
    """Open3D point cloud of validated points (N, 3)."""
    pcd = o3d.geometry.PointCloud()
    pcd.points = o3d.utility.Vector3dVector(validate_points(points).astype(np.float64))
    return pcd


def _from_open3d(pcd: o3d.geometry.PointCloud) -> np.ndarray:
    return np.asarray(pcd.points, dtype=np.float32).reshape(-1, 3)


def voxel_downsample(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Average the points in each voxel of edge voxel_size metres (Open3D); returns (M, 3) float32."""
    voxel = _scalar(voxel_size, "voxel_size")
    if voxel <= 0:
        raise InvalidPointCloud(f"voxel_size must be a positive number of metres, got {voxel_size}")
    pts = validate_points(points)
    extent = float((pts.max(axis=0).astype(np.float64) - pts.min(axis=0)).max())
    if extent / voxel >= _MAX_VOXELS_PER_AXIS:  # Open3D indexes voxels with int32
        raise InvalidPointCloud(f"voxel_size {voxel:.3g} m is too small for a cloud spanning {extent:.3g} m "
                                f"(over {_MAX_VOXELS_PER_AXIS:.3g} voxels per axis); crop the cloud or use larger voxels")
    return _from_open3d(to_open3d(pts).voxel_down_sample(voxel))


def remove_outliers(points: np.ndarray, nb_neighbors: int = 20, std_ratio: float = 2.0) -> np.ndarray:
    """Statistical outlier removal (Open3D): drop points whose mean neighbour distance is > std_ratio sigma."""
    pts = validate_points(points)
    if _scalar(nb_neighbors, "nb_neighbors") < 1 or _scalar(std_ratio, "std_ratio") <= 0:
        raise InvalidPointCloud(f"need nb_neighbors >= 1 and std_ratio > 0, got {nb_neighbors}, {std_ratio}")
    if pts.shape[0] <= nb_neighbors:
        return pts
    _, idx = to_open3d(pts).remove_statistical_outlier(nb_neighbors=int(nb_neighbors), std_ratio=float(std_ratio))
    return pts[np.asarray(idx, dtype=np.int64)]


def crop(points: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Points inside the axis-aligned box lo <= p <= hi (both (3,), same frame); may return (0, 3)."""
    pts = validate_points(points)
    lo, hi = (arrays.real(b, name, _invalid).astype(np.float64) for b, name in ((lo, "crop lo"), (hi, "crop hi")))
    if lo.shape != (3,) or hi.shape != (3,) or np.isnan(lo).any() or np.isnan(hi).any() or np.any(lo > hi):
        raise InvalidPointCloud(f"crop box needs lo, hi of shape (3,) with lo <= hi (inf allowed), got {lo} and {hi}")
    keep = np.all((pts >= lo) & (pts <= hi), axis=1)
    return pts[keep]


def farthest_point_indices(points: np.ndarray, n: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
    """Indices (min(n, N),) of a farthest-point sample starting at a random point drawn from rng."""
    pts = validate_points(points).astype(np.float64)
    if _scalar(n, "n") < 1:
        raise InvalidPointCloud(f"farthest_point_sample needs n >= 1, got {n}")
    rng = np.random.default_rng(rng)
    N = pts.shape[0]
    n = min(int(n), N)
    idx = np.empty(n, dtype=np.int64)
    idx[0] = rng.integers(N)
    dist = np.sum((pts - pts[idx[0]]) ** 2, axis=1)
    for i in range(1, n):
        idx[i] = int(np.argmax(dist))
        dist = np.minimum(dist, np.sum((pts - pts[idx[i]]) ** 2, axis=1))
    return idx


def farthest_point_sample(points: np.ndarray, n: int, rng: np.random.Generator | int | None = None) -> np.ndarray:
    """Farthest point sample of min(n, N) points (n, 3) float32; deterministic for a given rng/seed."""
    pts = validate_points(points)
    return pts[farthest_point_indices(pts, n, rng)]
