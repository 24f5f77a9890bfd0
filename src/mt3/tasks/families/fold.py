"""Fold a flat cloth in half, and unfold a folded one (`mt3.sim.objects.cloth_panels`).

Both demonstrations pinch the flap's loop (top-down, fingers closing along the fold line) and carry
it around the fold line (`FoldParams.grasp_at`, the fin kept upright while the flap turns under it),
lay the flap down, let go and lift off. Fold: fold joint 0 -> pi; unfold starts folded (fold pi, loop
-pi: where a fold leaves them) and carries it back to 0.

Judged from simulator state, world frame, corners at mid-thickness (`FoldParams.corners_local`):
fold: each free flap corner f-/f+ within TOL of the base corner a-/a+ it is folded onto (a neat fold
stacks them one thickness, 2-4 mm, apart); unfold: every distance between two of the six corners
within TOL of the flat cloth's and every corner within FLAT of the table (a flap tilted by more than
~4 degrees is not spread out: the distances alone would let it stand 40 degrees up). Both: the
gripper released the cloth, the cloth is still (base speed and flap corner speed < LOW_SPEED) and
no base corner moved more than DRAG from where it lay at the episode's start.
"""
from __future__ import annotations

import itertools

import numpy as np

from mt3.tasks import predicates as P
from mt3.tasks.families.articulated import ARC_STEP, back_off
from mt3.tasks.families.common import Monitor
from mt3.tasks.family import APPROACH, CLOSED, FAST, GRIP_WAIT, OPEN, SLOW, Family, Keyframe

TOL = 0.025     # m: corner onto corner (fold), corner pair distances (unfold)
FLAT = 0.01     # m: a corner's height over the table that counts as lying flat (unfold)
DRAG = 0.03     # m a base corner may move from where it lay
CARRY = 0.1     # m/s along the arc


def corners(world, ctx) -> dict[str, np.ndarray]:
    """{corner: (3,) world position} of the target cloth's six corners, from the simulator."""
    base, flap = world.object_pose(ctx.target), world.body_pose(f"{ctx.target}/flap")
    return {k: (flap if k[0] == "f" else base)[:3, :3] @ v + (flap if k[0] == "f" else base)[:3, 3]
            for k, v in ctx.params.corners_local().items()}


class Lay(Monitor):
    """Remembers where the base's corners lay when the episode started (world frame, `start`)."""

    start: dict | None = None

    def update(self, world) -> None:
        if self.start is None:
            self.start = {k: v for k, v in corners(world, self.ctx).items() if k[0] == "a"}


def _settled(world, ctx) -> bool:
    """Released, still, and the base not dragged more than DRAG."""
    k = corners(world, ctx)
    fold_rate = abs(float(world.data.joint(f"{ctx.target}/fold").qvel[0]))
    start = ctx.monitor.start if ctx.monitor is not None else None
    return bool(P.released(world, ctx.target) and P.object_speed(world, ctx.target) < P.LOW_SPEED
                and fold_rate * ctx.params.fold_length < P.LOW_SPEED
                and start is not None and all(np.linalg.norm(k[c] - start[c]) <= DRAG for c in start))


def folded(world, ctx) -> bool:
    k = corners(world, ctx)
    return bool(all(np.linalg.norm(k["f" + s] - k["a" + s]) <= TOL for s in "-+") and _settled(world, ctx))


def unfolded(world, ctx) -> bool:
    k, flat = corners(world, ctx), ctx.params.corners_at(0.0)
    pairs = all(abs(np.linalg.norm(k[u] - k[v]) - np.linalg.norm(flat[u] - flat[v])) <= TOL
                for u, v in itertools.combinations(sorted(k), 2))
    low = all(p[2] - ctx.rest_z <= FLAT for p in k.values())
    return bool(pairs and low and _settled(world, ctx))


def carry(p, q0: float, q1: float) -> list[Keyframe]:
    """Above the loop with the fold at q0, pinch, carry around the fold line to q1 (ARC_STEP steps),
    let go, lift straight up (object-frame keyframes)."""
    n = max(1, int(np.ceil(abs(q1 - q0) / ARC_STEP)))
    start, end = p.grasp_at(q0), p.grasp_at(q1)
    return [Keyframe(back_off(start, APPROACH), OPEN), Keyframe(start, CLOSED, SLOW, GRIP_WAIT),
            *[Keyframe(p.grasp_at(q), CLOSED, CARRY) for q in np.linspace(q0, q1, n + 1)[1:]],
            Keyframe(end, OPEN, SLOW, GRIP_WAIT), Keyframe(back_off(end, APPROACH, upward=True), OPEN, FAST, 0.3)]


FAMILIES = (
    Family("fold", "fold", lambda p, s=None, q=None: carry(p, 0.0, np.pi), folded,
           ("fold the {target}", "fold the {target} in half", "fold the {target} over onto itself"),
           monitor=Lay, targets=frozenset({"articulated"})),
    Family("unfold", "unfold", lambda p, s=None, q=None: carry(p, np.pi, 0.0), unfolded,
           ("unfold the {target}", "spread the {target} out flat", "lay the folded {target} out flat"),
           initial_joints=lambda p, q: {"fold": np.pi, "tab": -np.pi}, monitor=Lay,
           targets=frozenset({"articulated"})),
)
