"""A D415-like head camera: pinhole intrinsics, OpenCV extrinsics, RGB/depth/segmentation renders.

Frames: MuJoCo cameras look down their -z axis with y up; `T_world_cam` here is always the
OpenCV camera frame (x right, y down, z forward): T_world_cam = T_world_mjcam @ diag(1, -1, -1, 1).
"""
from __future__ import annotations

import os
from dataclasses import dataclass

import mujoco
import numpy as np

from mt3.errors import ConfigError, SimError

#: OpenCV camera frame expressed in MuJoCo's camera frame (flip y and z).
T_MJCAM_CVCAM = np.diag([1.0, -1.0, -1.0, 1.0])


@dataclass
class CameraConfig:
    """Head camera placement and optics (defaults: a D415 at 640x480, ~65 deg horizontal FOV).

    position_world: (3,) camera centre; target_world: (3,) point the optical axis passes through.
    """

    width: int = 640
    height: int = 480
    hfov_deg: float = 65.0
    position_world: tuple[float, float, float] = (0.02, 0.0, 0.80)
    target_world: tuple[float, float, float] = (0.62, 0.0, -0.10)
    znear: float = 0.05
    zfar: float = 4.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ConfigError(f"camera resolution {self.width}x{self.height} is too small (min 8x8)")
        if not 10.0 <= self.hfov_deg <= 150.0:
            raise ConfigError(f"hfov_deg={self.hfov_deg} outside [10, 150] degrees")
        if np.linalg.norm(np.subtract(self.target_world, self.position_world)) < 1e-3:
            raise ConfigError("camera target_world must differ from position_world")

    @property
    def fy(self) -> float:
        """Focal length in pixels (square pixels: fx == fy)."""
        return 0.5 * self.width / np.tan(np.deg2rad(self.hfov_deg) / 2.0)

    @property
    def fovy_deg(self) -> float:
        """Vertical field of view (degrees), what MuJoCo's camera takes."""
        return float(np.rad2deg(2.0 * np.arctan(0.5 * self.height / self.fy)))

    def K(self) -> np.ndarray:
        """(3, 3) intrinsics; pixel (u, v) integer coordinates are pixel centres."""
        f = self.fy
        return np.array([[f, 0.0, (self.width - 1) / 2.0], [0.0, f, (self.height - 1) / 2.0],
                         [0.0, 0.0, 1.0]])

    def T_world_cam(self) -> np.ndarray:
        """(4, 4) OpenCV camera pose looking from position_world at target_world (world z up)."""
        return look_at(np.asarray(self.position_world, float), np.asarray(self.target_world, float))


def look_at(eye: np.ndarray, target: np.ndarray, up: np.ndarray | None = None) -> np.ndarray:
    """OpenCV camera pose T_world_cam at `eye` (3,) with +z through `target` (3,), image up ~ `up`."""
    up = np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, float)
    z = target - eye
    z = z / np.linalg.norm(z)
    x = np.cross(z, up)
    if np.linalg.norm(x) < 1e-6:
        raise ConfigError("camera looks straight along the up vector; tilt it")
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = eye
    return T


def mujoco_camera_quat_wxyz(T_world_cam: np.ndarray) -> np.ndarray:
    """Quaternion (wxyz) of MuJoCo's camera frame for an OpenCV pose T_world_cam (4, 4)."""
    R = (T_world_cam @ T_MJCAM_CVCAM)[:3, :3]
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, R.reshape(-1))
    return q


class CameraRenderer:
    """Renders one named MuJoCo camera as RGB (H,W,3) uint8, depth (H,W) float32 m, geom ids (H,W)."""

    def __init__(self, model: mujoco.MjModel, camera: str, width: int, height: int):
        self.camera = camera
        try:
            self._renderer = mujoco.Renderer(model, height=height, width=width)
        except Exception as exc:  # no display / no EGL: say how to fix it
            raise SimError(
                f"could not create an OpenGL context for the head camera ({exc}); MUJOCO_GL="
                f"{os.environ.get('MUJOCO_GL')!r}. Set MUJOCO_GL=egl (headless) before Python "
                "imports mujoco, or build the world with render=False") from exc
        #: flex id -> the geom its pixels count as: the first geom of the flex's object (the
        #: subtree of its first vertex body's root), -1 if it has none.
        self._flex_geom = np.full(model.nflex + 1, -1, np.int32)
        for f in range(model.nflex):
            root = model.body_rootid[model.flex_vertbodyid[model.flex_vertadr[f]]]
            own = np.flatnonzero(model.body_rootid[model.geom_bodyid] == root)
            self._flex_geom[f] = own[0] if len(own) and root != 0 else -1
        self._opt = mujoco.MjvOption()
        # Hide site and collision-only groups; show visual geoms (groups 0-2) only.
        self._opt.geomgroup[:] = [1, 1, 1, 0, 0, 0]
        self._opt.sitegroup[:] = 0

    def _update(self, data: mujoco.MjData) -> None:
        self._renderer.update_scene(data, camera=self.camera, scene_option=self._opt)

    def rgb(self, data: mujoco.MjData) -> np.ndarray:
        self._renderer.disable_depth_rendering()
        self._renderer.disable_segmentation_rendering()
        self._update(data)
        return self._renderer.render().copy()

    def depth(self, data: mujoco.MjData) -> np.ndarray:
        """Linear depth along the optical axis (m), from the z-buffer; 0 where nothing was hit."""
        self._renderer.disable_segmentation_rendering()
        self._renderer.enable_depth_rendering()
        self._update(data)
        depth = self._renderer.render().astype(np.float32)
        self._renderer.disable_depth_rendering()
        far = data.model.stat.extent * data.model.vis.map.zfar
        depth[depth >= 0.999 * far] = 0.0
        return depth

    def geom_ids(self, data: mujoco.MjData, hide_group: int | None = None) -> np.ndarray:
        """(H, W) int32 geom id per pixel (a flex's pixels: its object's first geom), -1 for
        background or other non-geom objects; `hide_group`
        leaves that geom group out of the render."""
        self._renderer.disable_depth_rendering()
        self._renderer.enable_segmentation_rendering()
        if hide_group is not None:
            self._opt.geomgroup[hide_group] = 0
        try:
            self._update(data)
        finally:
            if hide_group is not None:
                self._opt.geomgroup[hide_group] = 1
        seg = self._renderer.render()
        self._renderer.disable_segmentation_rendering()
        ids = seg[..., 0].astype(np.int32)
        kind = seg[..., 1]
        flex = kind == int(mujoco.mjtObj.mjOBJ_FLEX)
        ids[kind != int(mujoco.mjtObj.mjOBJ_GEOM)] = -1
        if flex.any():   # a cloth's pixels count as its object's marker geom
            ids[flex] = self._flex_geom[np.clip(seg[..., 0][flex], 0, len(self._flex_geom) - 1)]
        return ids

    def close(self) -> None:
        self._renderer.close()


@dataclass
class DepthNoise:
    """D415-like depth noise: depth-proportional Gaussian, quantisation and edge dropout.

    sigma(z) = sigma_base + sigma_quad * z^2 (m); depth is rounded to `quantum` m; pixels where the
    depth jumps by more than `edge_jump` m to a neighbour are dropped (set 0) with `edge_dropout`.
    """

    sigma_base: float = 0.0005
    sigma_quad: float = 0.0015
    quantum: float = 0.001
    edge_jump: float = 0.02
    edge_dropout: float = 0.5

    def apply(self, depth: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        """Noisy copy of depth (H, W) float32 m; invalid (0) pixels stay 0."""
        valid = depth > 0
        z = depth.astype(np.float64)
        noisy = z + rng.standard_normal(z.shape) * (self.sigma_base + self.sigma_quad * z * z)
        noisy = np.round(noisy / self.quantum) * self.quantum
        jump = np.zeros(z.shape, bool)
        dz_v = np.abs(np.diff(z, axis=0)) > self.edge_jump
        dz_h = np.abs(np.diff(z, axis=1)) > self.edge_jump
        jump[1:] |= dz_v
        jump[:-1] |= dz_v
        jump[:, 1:] |= dz_h
        jump[:, :-1] |= dz_h
        drop = jump & (rng.random(z.shape) < self.edge_dropout)
        out = np.where(valid & ~drop, noisy, 0.0).astype(np.float32)
        out[out < 0] = 0.0
        return out
