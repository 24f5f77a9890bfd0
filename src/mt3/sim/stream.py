"""A running tap: the stand-in for a stream of water, made of a sink's parked drops.

`Stream(world, label)` is called after every control period (a `SimWorld.monitors` entry; the
families that use a sink install it). Every `every` periods it takes the next parked drop of the
sink labelled `label` (`mt3.sim.objects.particle_library.Sink`), puts it at the spout with a
downward speed, and makes it weigh and collide; from then on the drop is plain physics. A drop
that fell below the sink's `drain_z` (into the basin, or onto the table) is parked again, so a
few drops make an endless stream. Nothing else is moved: whatever catches a drop keeps it.
Positions are in the sink's frame (the sink is welded upright), metres and m/s.
"""
from __future__ import annotations

from collections import deque

import numpy as np

EVERY = 2          # control periods between drops (15 drops/s at 30 Hz)
SPEED = 0.3        # m/s downward at the spout


class Stream:
    def __init__(self, world, label: str, every: int = EVERY, speed: float = SPEED):
        m = world.model
        self.label, self.every, self.speed, self.k = label, int(every), float(speed), 0
        names = self._names(m, label)
        self.bodies = [m.body(n).id for n in names]
        self.geoms = [m.geom(n).id for n in names]
        self.qadr = [int(m.jnt_qposadr[m.joint(f"{n}_x").id]) for n in names]
        self.dadr = [int(m.jnt_dofadr[m.joint(f"{n}_x").id]) for n in names]
        self.park = np.array([m.body_pos[b] for b in self.bodies]).reshape(-1, 3)   # (n, 3) sink frame
        self.parked = deque(range(len(names)))
        self.spout = self.drain_z = None

    @staticmethod
    def _names(m, label: str) -> list[str]:
        import mujoco

        out = []
        while mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, f"{label}/drop{len(out)}") >= 0:
            out.append(f"{label}/drop{len(out)}")
        return out

    def configure(self, spout: np.ndarray, drain_z: float) -> "Stream":
        """Where drops appear (sink frame) and the height below which they drain."""
        self.spout, self.drain_z = np.asarray(spout, float), float(drain_z)
        return self

    def _set(self, world, i: int, q: np.ndarray, v: np.ndarray, live: bool) -> None:
        m, d = world.model, world.data
        d.qpos[self.qadr[i]:self.qadr[i] + 3] = q
        d.qvel[self.dadr[i]:self.dadr[i] + 3] = v
        m.geom_contype[self.geoms[i]] = m.geom_conaffinity[self.geoms[i]] = int(live)
        # the broadphase filters on the body's flags (compiled as the OR of its geoms'), not the geom's
        m.body_contype[self.bodies[i]] = m.body_conaffinity[self.bodies[i]] = int(live)
        m.body_gravcomp[self.bodies[i]] = 0.0 if live else 1.0

    @property
    def live(self) -> list[int]:
        parked = set(self.parked)
        return [i for i in range(len(self.bodies)) if i not in parked]

    def __call__(self, world) -> None:
        if self.spout is None:
            return
        d = world.data
        for i in self.live:   # drained drops go back to the park
            if self.park[i, 2] + d.qpos[self.qadr[i] + 2] < self.drain_z:
                self._set(world, i, np.zeros(3), np.zeros(3), live=False)
                self.parked.append(i)
        self.k += 1
        if self.k % self.every == 0 and self.parked:
            i = self.parked.popleft()
            q = self.spout - self.park[i]
            self._set(world, i, q, np.array([0.0, 0.0, -self.speed]), live=True)
