"""Typed wrappers over Open3D registration: generalized ICP, overlap scoring, normals, covariances, FPFH.

Every transform returned here is `T_target_source`: `points_target ~= apply(T, points_source)`.
Clouds may be given as (N, 3) arrays or as Open3D clouds from `prepare` (reused across calls).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import open3d as o3d

from mt3.errors import InvalidPointCloud, InvalidTransform
from mt3.geometry import pointcloud, se3

_reg = o3d.pipelines.registration
Cloud = np.ndarray | o3d.geometry.PointCloud


@dataclass(frozen=True)
class RegistrationResult:
    """Outcome of a registration: T_target_source (4, 4) float64, fitness in [0, 1] and inlier RMSE (m)."""

    T_target_source: np.ndarray
    fitness: float
    inlier_rmse: float


#: the smallest eigenvalue a neighbourhood covariance keeps, as a fraction of its largest
PLANE_EPSILON = 1e-3


def prepare(points: Cloud, knn: int = 20) -> o3d.geometry.PointCloud:
    """Open3D cloud with per-point regularised covariances (what GICP needs); arrays are validated
    first. Raw neighbourhood covariances of a flat patch are singular, and Open3D uses given
    covariances as they are, so GICP's system could turn NaN; each eigenvalue is floored at
    PLANE_EPSILON times the largest."""
    pcd = points if isinstance(points, o3d.geometry.PointCloud) else pointcloud.to_open3d(points)
    if len(pcd.points) == 0:
        raise InvalidPointCloud("cannot register an empty point cloud")
    if not pcd.has_covariances():
        pcd.estimate_covariances(o3d.geometry.KDTreeSearchParamKNN(knn=int(knn)))
        vals, vecs = np.linalg.eigh(np.asarray(pcd.covariances))       # ascending eigenvalues
        vals = np.maximum(vals, PLANE_EPSILON * vals[:, 2:])             # no thinner than eps of its largest
        pcd.covariances = o3d.utility.Matrix3dVector(np.einsum("nij,nj,nkj->nik", vecs, vals, vecs))
    return pcd


def estimate_covariances(points: np.ndarray, knn: int = 20) -> np.ndarray:
    """Per-point regularised 3x3 covariance of the knn neighbourhood (see `prepare`), (N, 3, 3) float64."""
    return np.asarray(prepare(points, knn).covariances)


def estimate_normals(points: np.ndarray, knn: int = 20, radius: float | None = None) -> np.ndarray:
    """Unit normals (N, 3) float32 from knn (or hybrid radius/knn) neighbourhoods; sign is arbitrary."""
    pcd = pointcloud.to_open3d(points)
    param = (
        o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius), max_nn=int(knn))
        if radius is not None
        else o3d.geometry.KDTreeSearchParamKNN(knn=int(knn))
    )
    pcd.estimate_normals(param)
    return np.asarray(pcd.normals, dtype=np.float32)


def fpfh_features(points: np.ndarray, radius: float, max_nn: int = 100) -> np.ndarray:
    """Fast point feature histograms (N, 33) float32; normals come from a radius/2 neighbourhood."""
    if radius <= 0:
        raise InvalidPointCloud(f"FPFH radius must be positive metres, got {radius}")
    pcd = pointcloud.to_open3d(points)
    pcd.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=radius / 2.0, max_nn=30))
    feat = _reg.compute_fpfh_feature(pcd, o3d.geometry.KDTreeSearchParamHybrid(radius=float(radius), max_nn=int(max_nn)))
    return np.asarray(feat.data, dtype=np.float32).T.copy()


def _check_init(init: np.ndarray | None) -> np.ndarray:
    if init is None:
        return np.eye(4)
    T = np.asarray(init, dtype=np.float64)
    if T.shape != (4, 4) or not np.all(np.isfinite(T)):
        raise InvalidTransform(f"init must be a finite (4, 4) transform, got shape {T.shape}")
    return T


def gicp(
    source: Cloud,
    target: Cloud,
    max_correspondence_distance: float,
    init: np.ndarray | None = None,
    max_iterations: int = 30,
    knn: int = 20,
    relative_tolerance: float = 1e-6,
) -> RegistrationResult:
    """Open3D generalized ICP (Segal et al. 2009) of source onto target, starting from init.

    Stops after max_iterations or when fitness and RMSE change by less than relative_tolerance.
    fitness: fraction of source points with a target point within max_correspondence_distance;
    inlier_rmse: RMSE of those correspondences (m).
    """
    if not max_correspondence_distance > 0:
        raise InvalidPointCloud(f"max_correspondence_distance must be positive, got {max_correspondence_distance}")
    src, tgt = prepare(source, knn), prepare(target, knn)
    # Open3D linearises rotations about the world origin; solving about the source's centroid keeps
    # the result the same wherever that origin (the robot base) is (covariances are translation-free).
    c = np.asarray(src.points).mean(axis=0)
    to_c, from_c = se3.make(np.eye(3), -c), se3.make(np.eye(3), c)
    result = _reg.registration_generalized_icp(
        o3d.geometry.PointCloud(src).translate(-c),
        o3d.geometry.PointCloud(tgt).translate(-c),
        float(max_correspondence_distance),
        to_c @ _check_init(init) @ from_c,
        _reg.TransformationEstimationForGeneralizedICP(),
        _reg.ICPConvergenceCriteria(relative_fitness=float(relative_tolerance), relative_rmse=float(relative_tolerance),
                                    max_iteration=int(max_iterations)),
    )
    T = from_c @ np.asarray(result.transformation, dtype=np.float64) @ to_c
    return RegistrationResult(T, float(result.fitness), float(result.inlier_rmse))


def evaluate(source: Cloud, target: Cloud, T_target_source: np.ndarray, max_correspondence_distance: float) -> tuple[float, float]:
    """(fitness, inlier_rmse) of source moved by T against target, as Open3D defines them."""
    src = source if isinstance(source, o3d.geometry.PointCloud) else pointcloud.to_open3d(source)
    tgt = target if isinstance(target, o3d.geometry.PointCloud) else pointcloud.to_open3d(target)
    res = _reg.evaluate_registration(src, tgt, float(max_correspondence_distance), _check_init(T_target_source))
    return float(res.fitness), float(res.inlier_rmse)


def symmetric_overlap(
    points_source: np.ndarray, points_target: np.ndarray, T_target_source: np.ndarray, inlier_distance: float
) -> tuple[float, float]:
    """(fitness, inlier_rmse) taking the worse of both directions, so a small cloud lying on a large
    one (or the reverse) does not score as a match. Points are (N, 3) in their own frames."""
    moved = se3.apply(_check_init(T_target_source), pointcloud.validate_points(points_source, "points_source"))
    f1, r1 = evaluate(moved, points_target, np.eye(4), inlier_distance)
    f2, r2 = evaluate(points_target, moved, np.eye(4), inlier_distance)
    return min(f1, f2), max(r1, r2)
