"""Coverage of a marked region by a held tool's contact patch, and the raster that covers it
(helpers shared by wipe, dust and iron; not a family module itself).

Region frame: the target's object frame. The region is the xy rectangle `params.region` (lo, hi)
on the target's colliding geom f"{target}/{params.region_geom}", divided into square cells of
about CELL m. After every control period the `Coverage` monitor collects the contacts between any
geom of the held tool's subtree and that geom; when their total normal force (N, `mj_contactForce`)
is at least the family's `min_force` (pressing), the tool's contact patch -- the convex hull of
the contact points in the region's xy, grown by HULL_TOL; a line contact (collinear points: a pad
resting on one edge) marks the cells whose centres lie within half a cell of that segment, a
single point the cell it lies in -- marks every cell whose centre it contains as covered. Everything is read from
`world.data.contact`, nothing from the script.
"""
from __future__ import annotations

import mujoco
import numpy as np

from mt3.geometry import se3, so3
from mt3.tasks.families.common import Monitor, carry
from mt3.tasks.family import FAST, SLOW

CELL = 0.015          # m, nominal cell side
HULL_TOL = 0.002      # m a cell centre may lie outside the contact hull
COVERED = 0.7         # share of the region's cells the patch must have covered
OVERSHOOT = 0.005     # m the demonstration's pad edge passes beyond the region's edge
LAP = 0.6             # stroke spacing as a share of the pad's swath
#: m each further stroke goes deeper (up to MAX_DEEPER): a pressed tool creeps up in the 2F-85's
#: fingers until the push is gone, so the demonstrator presses harder stroke by stroke.
DEEPER, MAX_DEEPER = 0.0015, 0.006


def hull(points: np.ndarray) -> np.ndarray:
    """(K, 2) counter-clockwise convex hull of (N, 2) points (monotone chain; K < 3: degenerate)."""
    pts = np.unique(np.round(points, 6), axis=0)
    if len(pts) < 3:
        return pts

    def half(seq):
        out: list = []
        for p in seq:
            while len(out) >= 2 and np.cross(out[-1] - out[-2], p - out[-2]) <= 0:
                out.pop()
            out.append(p)
        return out[:-1]

    return np.array(half(pts) + half(pts[::-1]))


def inside(poly: np.ndarray, q: np.ndarray, tol: float) -> np.ndarray:
    """(M,) bool: points q (M, 2) within `tol` of the convex polygon `poly` (K >= 3, ccw)."""
    ok = np.ones(len(q), bool)
    for a, b in zip(poly, np.roll(poly, -1, axis=0)):
        e = b - a
        n = np.hypot(*e)
        if n < 1e-9:
            continue
        ok &= (e[0] * (q[:, 1] - a[1]) - e[1] * (q[:, 0] - a[0])) / n >= -tol
    return ok


class Grid:
    """The region [lo, hi] (xy, m) as nx x ny cells of side <= CELL; `covered` (nx*ny,) bool."""

    def __init__(self, lo, hi, cell: float = CELL):
        self.lo, self.hi = np.asarray(lo, float), np.asarray(hi, float)
        n = np.maximum(1, np.ceil((self.hi - self.lo) / cell).astype(int))
        self.shape = (int(n[0]), int(n[1]))
        size = (self.hi - self.lo) / n
        ix, iy = np.meshgrid(np.arange(n[0]), np.arange(n[1]), indexing="ij")
        self.centres = self.lo + (np.stack([ix.ravel(), iy.ravel()], 1) + 0.5) * size
        self.size = size
        self.covered = np.zeros(len(self.centres), bool)

    @property
    def fraction(self) -> float:
        return float(self.covered.mean())

    def mark(self, points_xy: np.ndarray) -> None:
        """Mark the cells under a contact patch given by its contact points (N, 2)."""
        poly = hull(points_xy) if len(points_xy) else points_xy
        if len(poly) >= 3:
            self.covered |= inside(poly, self.centres, HULL_TOL)
            return
        if len(poly) == 2:   # a line contact
            a, e = poly[0], poly[1] - poly[0]
            t = np.clip((self.centres - a) @ e / max(float(e @ e), 1e-12), 0.0, 1.0)
            gap = np.linalg.norm(self.centres - (a + t[:, None] * e), axis=1)
            self.covered |= gap <= self.size.max() / 2
            return
        for p in points_xy:
            k = np.floor((p - self.lo) / self.size).astype(int)
            if np.all(k >= 0) and np.all(k < self.shape):
                self.covered[k[0] * self.shape[1] + k[1]] = True


class Coverage(Monitor):
    """Follows the held tool's contact patch on the target's region (see module doc);
    `fraction` is the share of cells covered so far, `peak_force` the largest total normal force (N)."""

    min_force = 0.5   # N: a family's subclass sets its own

    def __init__(self, ctx):
        super().__init__(ctx)
        self.grid = Grid(*ctx.params.region)
        self.peak_force = 0.0
        self._ids = None
        self._f = np.zeros(6)

    @property
    def fraction(self) -> float:
        return self.grid.fraction

    def _index(self, world):
        m = world.model
        geom = m.geom(f"{self.ctx.target}/{self.ctx.params.region_geom}").id
        tool = world.subtree_bodies(self.ctx.secondary)[m.geom_bodyid]
        return geom, tool

    def update(self, world) -> None:
        if self._ids is None:
            self._ids = self._index(world)
        geom, tool = self._ids
        d, n = world.data, world.data.ncon
        if n == 0:
            return
        g = d.contact.geom[:n]             # -1: a flex's side, never the tool
        hit = (((g[:, 0] == geom) & (g[:, 1] >= 0) & tool[g[:, 1]])
               | ((g[:, 1] == geom) & (g[:, 0] >= 0) & tool[g[:, 0]]))
        idx = np.flatnonzero(hit)
        if not len(idx):
            return
        force = 0.0
        for i in idx:
            mujoco.mj_contactForce(world.model, d, int(i), self._f)
            force += self._f[0]
        self.peak_force = max(self.peak_force, force)
        if force < self.min_force:
            return
        T = np.linalg.inv(world.object_pose(self.ctx.target))
        pts = d.contact.pos[idx] @ T[:3, :3].T + T[:3, 3]
        self.grid.mark(pts[:, :2])


def raster(p, tool, depth: float, speed: float, work_grasp: np.ndarray):
    """Keyframes that sweep the held pad tool over the region: its long side (lx) across the
    strokes (along region y), strokes along region x, rows LAP x lx apart, the pad's face `depth` m
    below the top (negative: above it) and its edges OVERSHOOT past the region's edges. It starts
    6 cm over the region's centre; every further stroke goes DEEPER (see there)."""
    lo, hi = p.region
    # pad x along region -y: the fingers then close along the target's +x, which faces away from
    # the robot (targets are turned by at most +-45 deg), the wrist's comfortable side
    turn = so3.exp(np.array([0.0, 0.0, -np.pi / 2]))
    half = np.array([tool.ly, tool.lx]) / 2 - OVERSHOOT      # the pad centre's inset from the edges
    a, b = lo + half, hi - half
    xs = (a[0], b[0]) if a[0] < b[0] else ((lo[0] + hi[0]) / 2,) * 2
    if a[1] < b[1]:
        rows = np.linspace(a[1], b[1], int(np.ceil((b[1] - a[1]) / (LAP * tool.lx))) + 1)
    else:
        rows = np.array([(lo[1] + hi[1]) / 2])
    z = p.top_height - depth

    def at(x, y, zz):
        return se3.make(turn, np.array([x, y, zz]))

    mid = (lo + hi) / 2   # start over the region's centre: the start pose must be reachable
    poses, speeds = [at(mid[0], mid[1], z + 0.06), at(xs[0], rows[0], z + 0.01)], [FAST, FAST]
    for k, y in enumerate(rows):
        x0, x1 = (xs[0], xs[1]) if k % 2 == 0 else (xs[1], xs[0])
        zk = z - min(k * DEEPER, MAX_DEEPER)
        poses += [at(x0, y, zk), at(x1, y, zk)]
        speeds += [SLOW, speed]
    poses.append(at(poses[-1][0, 3], poses[-1][1, 3], z + 0.06))
    speeds.append(FAST)
    return carry(poses, work_grasp, speeds)


__all__ = ["CELL", "COVERED", "Grid", "Coverage", "raster", "hull", "inside"]
