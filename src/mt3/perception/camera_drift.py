"""Camera drift: has the head camera moved since the demos were recorded?

MT3 reads object poses through the head camera's extrinsics (`Observation.T_world_cam`). A camera
bumped by 1 cm and 1 degree after calibration moves every live object by about 2 cm in the world
frame, and the transferred trajectory with it. Each stored demo holds the first depth frame of its
scene, taken with the camera as calibrated; the static part of that scene (the table top and its
edges, the robot at its home pose, the floor) has not moved since. `CameraDriftCheck.check`
registers the live depth cloud to the retrieved demo's (Open3D point-to-plane ICP with a Tukey
loss, coarse to fine, from no motion; the objects and distractors, which differ between the two
scenes, are its outliers) and returns the world-frame correction C (4, 4) that brings the live
scene onto the demo's: C @ T_world_cam is the camera pose that the static scene agrees with, and
C applied to a live world-frame cloud corrects it.

- A correction larger than `max_translation` / `max_rotation_deg` is not a small drift: the
  camera (or the workcell) has moved and the check raises `CameraMoved` before any motion.
- The target object is left out of both clouds (its live mask and the demo's), so its own motion
  is not read as the camera's. A scene that fixes the camera in fewer than 6 DoF (a bare table
  fixes only its height and tilt) is not corrected at all (`observability`, `applied` False),
  and the calibration is trusted, unless the directions it does fix disagree by over a third of
  `max_translation` (then `CameraMoved`).
- Too few points agreeing after the fit (`min_fitness`) means the two scenes do not match: the
  camera has moved further than the fit reaches, or looks at another workcell than the demos'. The
  check cannot vouch for the calibration and raises `CameraMoved` too (use it only with demos
  recorded in this workcell, by this camera).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mt3.errors import CameraMoved, ConfigError
from mt3.geometry import se3, so3
from mt3.geometry.pointcloud import depth_to_points_world, to_open3d, voxel_downsample
from mt3.robot.protocol import Observation


@dataclass
class Drift:
    """One check: the correction C (4, 4) world frame (identity when not applied), the fit's translation
    (m) and rotation (deg), the share of live points that agree with the demo's scene after it (when no
    fit was run: within the coarsest ICP distance), the scene's `observability` before the fit, and
    whether C was applied (not when the scene fixes the camera too poorly)."""

    correction: np.ndarray
    translation_m: float
    rotation_deg: float
    fitness: float
    observability: float
    applied: bool

    def to_json(self) -> dict[str, Any]:
        return {"translation_m": self.translation_m, "rotation_deg": self.rotation_deg, "fitness": self.fitness,
                "observability": self.observability, "applied": self.applied}


class CameraDriftCheck:
    """`check(observation, demo, demo_key)` -> Drift, or CameraMoved before any motion.

    stride: every stride-th pixel of each depth image is used; voxel_size (m): both clouds are then
    downsampled to it, and the live one thinned to max_points. distances (m): the ICP's coarse-to-fine
    correspondence distances, `iterations` each. max_translation (m), max_rotation_deg: the largest
    correction applied. min_fitness: the share of live points within the final ICP distance needed to
    trust the fit. min_observability: the least `observability` for which the correction is applied.
    The demo's cloud (with normals) is cached by `demo_key`, for the last `cache_size` demos.
    """

    name = "demo"

    def __init__(self, voxel_size: float = 0.02, max_translation: float = 0.03, max_rotation_deg: float = 3.0,
                 min_fitness: float = 0.5, distances: tuple[float, ...] = (0.05, 0.025, 0.012), stride: int = 2,
                 max_points: int = 3000, iterations: int = 15, min_observability: float = 0.02,
                 cache_size: int = 16):
        if not (voxel_size > 0 and max_translation > 0 and max_rotation_deg > 0 and 0 < min_fitness <= 1
                and distances and all(d > 0 for d in distances) and stride >= 1 and max_points >= 100
                and iterations >= 1 and 0 <= min_observability < 1):
            raise ConfigError(f"CameraDriftCheck needs positive sizes and min_fitness in (0, 1], got voxel_size="
                              f"{voxel_size}, max_translation={max_translation}, max_rotation_deg="
                              f"{max_rotation_deg}, min_fitness={min_fitness}, distances={distances}, stride={stride}, "
                              f"max_points={max_points}, iterations={iterations}, "
                              f"min_observability={min_observability}")
        self.voxel_size, self.max_translation = float(voxel_size), float(max_translation)
        self.max_rotation_deg, self.min_fitness = float(max_rotation_deg), float(min_fitness)
        self.distances = tuple(float(d) for d in distances)
        self.stride, self.max_points, self.iterations = int(stride), int(max_points), int(iterations)
        self.min_observability, self.cache_size = float(min_observability), max(int(cache_size), 1)
        self._references: dict[str, Any] = {}

    def _cloud(self, depth: np.ndarray, K: np.ndarray, T_world_cam: np.ndarray, exclude: np.ndarray | None,
               normals: bool) -> Any:
        """Every `stride`-th pixel's point (world frame) outside `exclude` (H, W) bool, voxelised; the live
        cloud then thinned to `max_points` (a fixed stream), the demo's given normals."""
        import open3d as o3d

        s = self.stride
        depth = np.where(exclude, 0.0, depth) if exclude is not None else depth
        K_sub = np.diag([1.0 / s, 1.0 / s, 1.0]) @ K   # pixel (s u, s v) of the image is (u, v) of the subsample
        points = depth_to_points_world(np.ascontiguousarray(depth[::s, ::s]), K_sub, T_world_cam)
        cloud = to_open3d(voxel_downsample(points, self.voxel_size))
        if normals:
            cloud.estimate_normals(o3d.geometry.KDTreeSearchParamHybrid(radius=2 * self.voxel_size, max_nn=30))
        elif len(cloud.points) > self.max_points:
            keep = np.random.default_rng(0).choice(len(cloud.points), self.max_points, replace=False)
            cloud = cloud.select_by_index(np.sort(keep).tolist())
        return cloud

    def _reference(self, demo: Any, demo_key: str | None) -> tuple[Any, Any]:
        """The demo's scene cloud (its object left out, normals estimated) and a KD-tree of it, cached."""
        from scipy.spatial import cKDTree

        cached = self._references.get(demo_key) if demo_key is not None else None
        if cached is None:
            cloud = self._cloud(demo.depth, demo.K, demo.T_world_cam, demo.mask, normals=True)
            cached = cloud, cKDTree(np.asarray(cloud.points))
            if demo_key is not None:
                if len(self._references) >= self.cache_size:   # about 1 MB each: keep the last few
                    self._references.pop(next(iter(self._references)))
                self._references[demo_key] = cached
        return cached

    def observability(self, points: np.ndarray, reference: Any, tree: Any,
                      distance: float) -> tuple[float, float, float]:
        """(share of the scene's points (N, 3) matched within `distance` m, observability, median
        point-to-plane distance of the matched points in m). Observability: how well the matched points
        fix all 6 DoF of the camera, in [0, 1], the sqrt of the smallest over the largest eigenvalue of
        the point-to-plane normal matrix (rotations scaled by the cloud's RMS radius). A bare table fixes
        only 3 (height, tilt): about 0."""
        dist, idx = tree.query(points, distance_upper_bound=distance)
        hit = np.isfinite(dist)
        if hit.sum() < 100:
            return float(hit.mean()) if len(hit) else 0.0, 0.0, float("inf")
        q, n = np.asarray(reference.points)[idx[hit]], np.asarray(reference.normals)[idx[hit]]
        residual = float(np.median(np.abs(((points[hit] - q) * n).sum(1))))
        p = points[hit] - points[hit].mean(0)
        radius = float(np.sqrt((p ** 2).sum(1).mean())) or 1.0
        J = np.concatenate([np.cross(p, n) / radius, n], axis=1)   # (M, 6): d(residual)/d(rotation, translation)
        eig = np.linalg.eigvalsh(J.T @ J)
        return float(hit.mean()), float(np.sqrt(max(eig[0], 0.0) / eig[-1])), residual

    def check(self, observation: Observation, demo: Any, demo_key: str | None = None,
              live_mask: np.ndarray | None = None) -> Drift:
        """The live scene of `observation` (without the target's pixels `live_mask` (H, W) bool) against
        the first depth frame of `demo` (a Demo; without its object's mask)."""
        import open3d as o3d

        reference, tree = self._reference(demo, demo_key)
        live = self._cloud(observation.depth, observation.K, observation.T_world_cam, live_mask, normals=False)
        reg = o3d.pipelines.registration
        C, fitness = np.eye(4), 0.0
        near, observed, residual = self.observability(np.asarray(live.points), reference, tree, self.distances[0])
        if near >= self.min_fitness and observed < self.min_observability:   # a bare table: a fit could slide on it
            if residual > self.max_translation / 3:   # but it does fix the height and the tilt
                raise CameraMoved(
                    f"the head camera's view of the table is {100 * residual:.1f} cm off the demo's (median "
                    f"point-to-plane distance; the scene is too bare to correct the camera in every direction): the "
                    "camera has moved since the demos were recorded. Recalibrate it (T_world_cam). Not moving the "
                    "robot", fitness=near)
            return Drift(np.eye(4), 0.0, 0.0, near, observed, applied=False)
        if len(live.points) >= 100 and len(reference.points) >= 100:
            for d in self.distances:
                result = reg.registration_icp(live, reference, d, C,
                                              reg.TransformationEstimationPointToPlane(reg.TukeyLoss(k=d)),
                                              reg.ICPConvergenceCriteria(max_iteration=self.iterations))
                C, fitness = np.asarray(result.transformation), float(result.fitness)
        if not np.all(np.isfinite(C)):
            C, fitness = np.eye(4), 0.0
        translation = float(np.linalg.norm(C[:3, 3]))
        rotation = float(np.rad2deg(np.linalg.norm(so3.log(C[:3, :3]))))
        if fitness < self.min_fitness:
            raise CameraMoved(
                f"only {100 * fitness:.0f}% of the head camera's view matches the demo's scene after the fit (min "
                f"{100 * self.min_fitness:.0f}%): the camera has moved since the demos were recorded, or this is not "
                "their workcell. Recalibrate the camera (T_world_cam), or pass camera_check='none' for demos from "
                "elsewhere. Not moving the robot", fitness=fitness)
        if translation > self.max_translation or rotation > self.max_rotation_deg:
            raise CameraMoved(
                f"the head camera's view disagrees with the demo's by {100 * translation:.1f} cm and {rotation:.1f} "
                f"deg (a correction above {100 * self.max_translation:.1f} cm / {self.max_rotation_deg} deg is not "
                f"applied; {100 * fitness:.0f}% of the scene agrees after the fit): the camera has moved since the "
                "demos were recorded. Recalibrate it (T_world_cam). Not moving the robot", fitness=fitness)
        return Drift(se3.make(C[:3, :3], C[:3, 3]), translation, rotation, fitness, observed, applied=True)
