"""Domain randomisation of rendered training views: the camera, the world frame and the sensor noise.

A learned perception model that has only seen the home scene's head camera fails on another robot
(a different camera height, angle, lens or resolution) and on another world frame (the robot base
elsewhere, a different table height). `DomainRandomization` gives the ranges; per rendered scene
`sample_camera` draws a head camera looking at the task space and `sample_world_offset` a rigid
4-DoF transform T_world_scene of the whole scene (table, object and camera), so points and poses
rendered in the scene frame are reported in a world frame whose origin (the robot base) is anywhere.
Per view `noisy_depth` and `noisy_mask` apply one of several depth- and mask-noise models.

Angles: camera azimuth 0 puts the camera on the robot's side of the look-at point (-x), as the
home head camera; the front half is +-90 deg about it. Elevation is above the table plane.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

from mt3.config import plain_fields
from mt3.errors import ConfigError
from mt3.geometry import se3
from mt3.sim.camera import CameraConfig, DepthNoise

DEPTH_MODELS: dict[str, DepthNoise | None] = {
    "clean": None,
    "d415": DepthNoise(),
    "d435": DepthNoise(sigma_base=0.001, sigma_quad=0.003, quantum=0.001, edge_jump=0.015, edge_dropout=0.8),
    "gaussian": DepthNoise(sigma_base=0.002, sigma_quad=0.0, quantum=1e-6, edge_jump=1e9, edge_dropout=0.0),
}
MASK_MODELS = ("morph", "shift", "dropout", "boundary")


@dataclass(frozen=True)
class DomainRandomization:
    """Ranges (metres, degrees, pixels). resolutions: (width, height) choices. look_jitter_m: the
    look-at point's offset from the task-space centre. world_xy_m / world_yaw_deg / table_z_m: the
    offset of the scene in the world frame (robot base anywhere; table height relative to it).
    depth_models / mask_models: names drawn per view from DEPTH_MODELS / MASK_MODELS; mask_px: the
    largest erosion, dilation or shift; mask_dropout: the largest pixel dropout."""

    distance_m: tuple[float, float] = (0.5, 1.6)
    elevation_deg: tuple[float, float] = (25.0, 80.0)
    azimuth_deg: tuple[float, float] = (-90.0, 90.0)
    hfov_deg: tuple[float, float] = (45.0, 90.0)
    resolutions: tuple[tuple[int, int], ...] = ((320, 240), (640, 480), (848, 480), (1280, 720))
    look_jitter_m: float = 0.12
    world_xy_m: float = 1.0
    world_yaw_deg: float = 180.0
    table_z_m: tuple[float, float] = (-0.4, 0.3)
    depth_models: tuple[str, ...] = tuple(DEPTH_MODELS)
    mask_models: tuple[str, ...] = MASK_MODELS
    mask_px: int = 3
    mask_dropout: float = 0.15

    def __post_init__(self) -> None:
        plain_fields(self)
        for name in ("distance_m", "elevation_deg", "azimuth_deg", "hfov_deg", "table_z_m"):
            lo, hi = getattr(self, name)
            if not lo <= hi:
                raise ConfigError(f"DomainRandomization.{name} must be (lo, hi) with lo <= hi, got {(lo, hi)}")
        if self.distance_m[0] <= 0 or not 0 < self.elevation_deg[0] <= self.elevation_deg[1] <= 90:
            raise ConfigError("camera distance must be > 0 and elevation within (0, 90] degrees")
        if not self.resolutions or any(w < 8 or h < 8 for w, h in self.resolutions):
            raise ConfigError(f"resolutions must be (width, height) pairs of at least 8 px, got {self.resolutions}")
        unknown = (set(self.depth_models) - set(DEPTH_MODELS)) | (set(self.mask_models) - set(MASK_MODELS))
        if unknown or not self.depth_models or not self.mask_models:
            raise ConfigError(f"unknown or empty noise models {sorted(unknown)}; depth: {sorted(DEPTH_MODELS)}, "
                              f"mask: {list(MASK_MODELS)}")
        if self.mask_px < 0 or not 0 <= self.mask_dropout < 1:
            raise ConfigError("mask_px must be >= 0 and mask_dropout in [0, 1)")


def _uniform(rng: np.random.Generator, bounds: tuple[float, float]) -> float:
    return float(rng.uniform(*bounds))


def sample_camera(dr: DomainRandomization, centre_world: np.ndarray, rng: np.random.Generator) -> CameraConfig:
    """A camera (scene frame) at a random distance, elevation and azimuth from a look-at point near
    `centre_world` (3,), with a random horizontal FOV and resolution."""
    target = np.asarray(centre_world, float) + np.r_[rng.uniform(-dr.look_jitter_m, dr.look_jitter_m, 2), 0.0]
    d, el, az = _uniform(rng, dr.distance_m), np.radians(_uniform(rng, dr.elevation_deg)), np.radians(
        _uniform(rng, dr.azimuth_deg))
    eye = target + d * np.array([-np.cos(el) * np.cos(az), -np.cos(el) * np.sin(az), np.sin(el)])
    width, height = dr.resolutions[int(rng.integers(len(dr.resolutions)))]
    return CameraConfig(width=int(width), height=int(height), hfov_deg=_uniform(rng, dr.hfov_deg),
                        position_world=tuple(eye), target_world=tuple(target))


def sample_world_offset(dr: DomainRandomization, rng: np.random.Generator) -> np.ndarray:
    """T_world_scene (4, 4): the scene translated by up to world_xy_m in x and y, by table_z_m in z,
    and turned about z by up to world_yaw_deg."""
    x, y = rng.uniform(-dr.world_xy_m, dr.world_xy_m, 2)
    yaw = np.radians(rng.uniform(-dr.world_yaw_deg, dr.world_yaw_deg))
    return se3.make_4dof(float(x), float(y), _uniform(rng, dr.table_z_m), float(yaw))


def noisy_depth(depth: np.ndarray, dr: DomainRandomization, rng: np.random.Generator) -> np.ndarray:
    """depth (H, W) float32 m through one depth model drawn from `dr.depth_models`."""
    model = DEPTH_MODELS[dr.depth_models[int(rng.integers(len(dr.depth_models)))]]
    return depth.copy() if model is None else model.apply(depth, rng)


def noisy_mask(mask: np.ndarray, dr: DomainRandomization, rng: np.random.Generator, min_pixels: int) -> np.ndarray:
    """mask (H, W) bool through one mask model drawn from `dr.mask_models`: morph (erode or dilate by
    up to mask_px), shift (translate by up to mask_px), dropout (up to mask_dropout of the pixels) or
    boundary (pixels within mask_px of the edge flipped with probability 1/2). An erosion that would
    leave fewer than `min_pixels` keeps the mask."""
    name = dr.mask_models[int(rng.integers(len(dr.mask_models)))]
    k = int(rng.integers(1, dr.mask_px + 1)) if dr.mask_px else 0
    if name == "morph" and k:
        if rng.uniform() < 0.5:
            return ndimage.binary_dilation(mask, iterations=k)
        eroded = ndimage.binary_erosion(mask, iterations=k)
        return eroded if eroded.sum() >= min_pixels else mask
    if name == "shift" and k:
        dy, dx = rng.integers(-k, k + 1, 2)
        return ndimage.shift(mask.astype(np.uint8), (int(dy), int(dx)), order=0, cval=0).astype(bool)
    if name == "dropout":
        return mask & (rng.random(mask.shape) >= rng.uniform(0.0, dr.mask_dropout))
    if name == "boundary" and k:
        band = ndimage.binary_dilation(mask, iterations=k) & ~ndimage.binary_erosion(mask, iterations=k)
        return np.where(band & (rng.random(mask.shape) < 0.5), ~mask, mask)
    return mask
