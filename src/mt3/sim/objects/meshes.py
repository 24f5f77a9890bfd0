"""robosuite's shipped mesh objects (can, bread, milk, lemon, bottle, ...) as scalable, recoloured shapes.

The collision geoms of ``<robosuite assets>/objects/<source>.xml`` are copied into a small child
spec (meshes need a spec to live in, and a category builder only gets the body) that is attached
to the object body, scaled by the instance's `scale` and shifted so the mesh rests on z = 0 centred
on the origin. The mesh extents at scale 1 are measured once per source by compiling it alone.
"""
from __future__ import annotations

import functools
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from mt3.errors import SimError
from mt3.sim import assets
from mt3.sim.objects.shapes import Shape, pinch_z


def source_path(source: str) -> Path:
    return assets.robosuite_assets_dir() / "objects" / f"{source}.xml"


def mjcf_collision_spec(path: Path, scale: float = 1.0, rgba=(0.7, 0.6, 0.5, 1.0), mass: float | None = None,
                        friction: tuple | None = None) -> tuple[mujoco.MjSpec, mujoco.MjsBody]:
    """A spec holding the collision geoms (group 0) of a robosuite object MJCF in one body "mesh",
    scaled; optionally recoloured, with a total mass and (sliding, torsional, rolling) friction."""
    root = ET.parse(path).getroot()
    spec = mujoco.MjSpec()
    for mesh in root.iter("mesh"):
        m = spec.add_mesh()
        m.name = mesh.get("name", "")
        m.file = str((path.parent / mesh.get("file", "")).resolve())
        base = [float(v) for v in mesh.get("scale", "1 1 1").split()]
        m.scale = [b * scale for b in base]
    obj = next((b for b in root.iter("body") if b.get("name") == "object"), None)
    if obj is None:
        raise SimError(f"{path} has no body named 'object'")
    body = spec.worldbody.add_body(name="mesh")
    geoms = [g for g in obj.iter("geom") if g.get("group", "0") == "0"]
    for k, g in enumerate(geoms):
        geom = body.add_geom()
        geom.name = f"g{k}"
        if g.get("mesh"):
            geom.type = mujoco.mjtGeom.mjGEOM_MESH
            geom.meshname = g.get("mesh")
        else:
            geom.type = getattr(mujoco.mjtGeom, f"mjGEOM_{g.get('type', 'sphere').upper()}")
            size = [float(v) * scale for v in g.get("size", "0.01").split()]
            geom.size = size + [0.0] * (3 - len(size))
        geom.pos = [float(v) * scale for v in g.get("pos", "0 0 0").split()]
        if g.get("quat"):
            geom.quat = [float(v) for v in g.get("quat").split()]
        geom.rgba = list(rgba)
        if mass is not None:
            geom.mass = mass / len(geoms)
        if friction is not None:
            geom.friction = list(friction)
            geom.condim = 6
    return spec, body


@functools.lru_cache(maxsize=None)
def extents(source: str) -> tuple[tuple[float, float, float], tuple[float, float, float], float, float]:
    """(lo, hi, r, volume) of a source at scale 1: xyz bounds, xy radius about their centre, m^3."""
    spec, _ = mjcf_collision_spec(source_path(source))
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    pts = []
    for g in range(model.ngeom):
        m = model.geom_dataid[g]
        if model.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH or m < 0:
            raise SimError(f"{source}: only mesh collision geoms are supported")
        v = model.mesh_vert[model.mesh_vertadr[m]: model.mesh_vertadr[m] + model.mesh_vertnum[m]]
        pts.append(data.geom_xpos[g] + v @ data.geom_xmat[g].reshape(3, 3).T)
    pts = np.concatenate(pts)
    lo, hi = pts.min(0), pts.max(0)
    r = float(np.max(np.hypot(pts[:, 0] - (lo[0] + hi[0]) / 2, pts[:, 1] - (lo[1] + hi[1]) / 2)))
    volume = float(model.body_mass[1]) / 1000.0   # compiled at MuJoCo's default density, 1000 kg/m^3
    return tuple(map(float, lo)), tuple(map(float, hi)), r, volume


@dataclass(frozen=True)
class Mesh(Shape):
    """A robosuite mesh object at `scale`, resting on z = 0, its bounds centred on the origin."""

    source: str
    scale: float

    rolling = 0.002   # the convex hulls of round meshes (lemon) would roll away

    @property
    def _size(self) -> np.ndarray:
        lo, hi, *_ = extents(self.source)
        return (np.asarray(hi) - np.asarray(lo)) * self.scale

    @property
    def height(self) -> float:
        return float(self._size[2])

    @property
    def volume(self) -> float:
        return extents(self.source)[3] * self.scale ** 3

    @property
    def footprint_radius(self) -> float:
        return extents(self.source)[2] * self.scale + 0.005

    @property
    def grasp_point(self) -> tuple:
        return (0.0, 0.0, pinch_z(0.0, self.height))

    @property
    def grasp_phi(self) -> float:
        sx, sy, _ = self._size
        return np.pi / 2 if sy <= sx else 0.0

    @property
    def grasp_width(self) -> float:
        return float(min(self._size[:2]))

    @property
    def top_height(self) -> float:
        return self.height

    @property
    def top_radius(self) -> float:
        return float(min(self._size[:2])) / 2

    def build(self, body: mujoco.MjsBody, prefix: str) -> None:
        """Attach the scaled, recoloured collision meshes as a child body (names start with prefix)."""
        lo, hi, *_ = extents(self.source)
        s = self.scale
        _, child = mjcf_collision_spec(source_path(self.source), s, self.rgba, self.mass,
                                       (self.friction, 0.01, self.rolling))
        frame = body.add_frame()
        frame.pos = [-(lo[0] + hi[0]) / 2 * s, -(lo[1] + hi[1]) / 2 * s, -lo[2] * s]
        frame.attach_body(child, prefix, "")
