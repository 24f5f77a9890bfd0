"""Dense surface samples of a MuJoCo body's geoms (meshes by their convex hull), and its yaw symmetry.

Simulator ground truth, for training labels (`mt3.sim.perception_data`) and failure attribution
(`mt3.sim.world.SimWorld.symmetry_order`); no method reads it.
"""
from __future__ import annotations

import mujoco
import numpy as np
from scipy import ndimage
from scipy.spatial import ConvexHull

from mt3.geometry import se3
from mt3.geometry.symmetry import yaw_symmetry_order


def mesh_hull(model: mujoco.MjModel, g: int) -> np.ndarray:
    """Half-space equations (F, 4) of the convex hull of mesh geom g (mesh frame == geom frame)."""
    m = model.geom_dataid[g]
    adr, num = model.mesh_vertadr[m], model.mesh_vertnum[m]
    return ConvexHull(model.mesh_vert[adr:adr + num].astype(np.float64)).equations


def mesh_hulls(model: mujoco.MjModel, geoms: np.ndarray) -> dict[int, np.ndarray]:
    """{geom id: `mesh_hull`} of the mesh geoms among `geoms`."""
    return {int(g): mesh_hull(model, g) for g in geoms if model.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH}


def inside_geom(gtype: int, size: np.ndarray, p: np.ndarray, hull: np.ndarray | None) -> np.ndarray:
    """Points p (N, 3) in the geom frame inside a MuJoCo primitive (or mesh hull)."""
    G = mujoco.mjtGeom
    if gtype == G.mjGEOM_BOX:
        return np.all(np.abs(p) <= size, axis=1)
    if gtype == G.mjGEOM_SPHERE:
        return np.linalg.norm(p, axis=1) <= size[0]
    if gtype == G.mjGEOM_CYLINDER:
        return (np.hypot(p[:, 0], p[:, 1]) <= size[0]) & (np.abs(p[:, 2]) <= size[1])
    if gtype == G.mjGEOM_CAPSULE:
        z = np.clip(p[:, 2], -size[1], size[1])
        return np.linalg.norm(p - np.stack([0 * z, 0 * z, z], 1), axis=1) <= size[0]
    if gtype == G.mjGEOM_ELLIPSOID:
        return np.sum((p / size) ** 2, axis=1) <= 1.0
    if gtype == G.mjGEOM_MESH and hull is not None:
        return np.all(p @ hull[:, :3].T + hull[:, 3] <= 1e-9, axis=1)
    return np.zeros(len(p), dtype=bool)


def inside(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, hulls: dict[int, np.ndarray],
           points_world: np.ndarray) -> np.ndarray:
    """(N,) bool: world point (N, 3) inside any of `geoms` at their current poses in `data`."""
    out = np.zeros(len(points_world), dtype=bool)
    for g in geoms:
        R = data.geom_xmat[g].reshape(3, 3)
        local = (points_world - data.geom_xpos[g]) @ R
        out |= inside_geom(int(model.geom_type[g]), model.geom_size[g], local, hulls.get(int(g)))
    return out


def aabb(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, T_world_frame: np.ndarray) -> np.ndarray:
    """(2, 3) lo/hi corners of the geoms' bounding boxes in the frame T_world_frame (4, 4)."""
    T_frame_world = se3.inverse(np.asarray(T_world_frame, np.float64))
    signs = np.array(np.meshgrid([-1, 1], [-1, 1], [-1, 1])).reshape(3, -1).T
    corners = []
    for g in geoms:
        c, h = model.geom_aabb[g, :3], model.geom_aabb[g, 3:]
        world = (c + signs * h) @ data.geom_xmat[g].reshape(3, 3).T + data.geom_xpos[g]
        corners.append(se3.apply(T_frame_world, world))
    allc = np.concatenate(corners)
    return np.stack([allc.min(0), allc.max(0)])


def surface_sample(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, hulls: dict[int, np.ndarray],
                   T_world_frame: np.ndarray, spacing_m: float = 0.002) -> np.ndarray:
    """Dense sample (N, 3) of the geoms' surface in the frame T_world_frame: the boundary cells of a
    `spacing_m` occupancy grid over their bounding box."""
    box = aabb(model, data, geoms, T_world_frame)
    axes = [np.arange(lo - spacing_m, hi + 2 * spacing_m, spacing_m) for lo, hi in zip(box[0], box[1])]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1)
    occupied = inside(model, data, geoms, hulls, se3.apply(T_world_frame, grid.reshape(-1, 3)))
    occupied = occupied.reshape(grid.shape[:3])
    return grid[occupied & ~ndimage.binary_erosion(occupied)]


def symmetry_order(model: mujoco.MjModel, data: mujoco.MjData, geoms: np.ndarray, hulls: dict[int, np.ndarray],
                   T_world_frame: np.ndarray, tolerance_m: float = 0.004, max_cells: float | None = None) -> int:
    """Yaw-symmetry order of the geoms about the z axis of T_world_frame (0 = any yaw, 1 = none;
    `mt3.geometry.symmetry`). Thin parts (a card) need a finer grid than 2 mm; `max_cells` coarsens
    the grid of a large body to about that many cells; a body whose surface cannot be sampled
    counts as asymmetric."""
    spacings = [0.002, 0.001, 0.0005]
    if max_cells is not None:
        extent = np.diff(aabb(model, data, geoms, T_world_frame), axis=0)[0] + 0.006
        spacings[0] = max(spacings[0], float(np.cbrt(np.prod(extent) / max_cells)))
    for spacing in spacings:
        surface = surface_sample(model, data, geoms, hulls, T_world_frame, spacing)
        if len(surface) >= 8:
            return yaw_symmetry_order(surface, tolerance_m)
    return 1
