"""The vocabulary of the benchmark: keyframes, macro families and micro skills.

A `Family` is code: how one kind of interaction is demonstrated (object-frame keyframes) and
judged (a predicate on simulator state), with its command phrasings. A `MicroSkill` is data:
a registry row naming a family, a target category, an optional secondary (held) category and
parameters (`mt3.tasks.registry`). Adding a micro skill is adding a row.

Keyframes live in the TARGET object's frame, so one script works for any pose of any instance;
the first keyframe is the start (alignment) pose a demonstration is recorded from.

EE frame (tool centre point of the Robotiq 2F-85): z is the approach direction, the fingers close
along y. `topdown(p, phi)` points z down with the fingers closing along angle `phi`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, Callable, Mapping

import numpy as np

from mt3.sim.objects.base import topdown  # noqa: F401  (the families' top-down pinch)

OPEN, CLOSED = 0.0, 1.0
APPROACH = 0.10          # m above the interaction point for the start pose
SLOW, FAST = 0.03, 0.08  # m/s
GRIP_WAIT = 0.3          # s to hold still after the fingers settled
#: The fingertips reach this far beyond the TCP (the pad centre) along the approach axis (m).
TIP_BEYOND_TCP = 0.019


@dataclass(frozen=True)
class Keyframe:
    """Object-frame EE waypoint: reach `T_obj_ee` at `speed` m/s, then command `gripper`, then wait `wait` s."""

    T_obj_ee: np.ndarray
    gripper: float
    speed: float = FAST
    wait: float = 0.0


@dataclass(frozen=True)
class SkillContext:
    """What a success predicate needs: scene labels, instance params, the micro skill's params,
    the table height (world z) and the episode's monitor (see `Family.monitor`), if any."""

    target: str
    params: Any
    secondary: str | None = None
    secondary_params: Any = None
    rest_z: float = 0.0
    skill_params: Mapping[str, Any] = field(default_factory=dict)
    monitor: Any = None


Demonstrator = Callable[[Any, Any, Mapping[str, Any]], list[Keyframe]]
Predicate = Callable[[Any, SkillContext], bool]


@dataclass(frozen=True)
class Family:
    """One macro family.

    macro: the paper's macro skill (short name, `mt3.tasks.registry.MACROS`).
    demonstrator(target_params, secondary_params, skill_params) -> [Keyframe] (target frame).
    success(world, ctx) -> bool, read from simulator state only.
    phrasings: command templates with {target}, {secondary} and any of the micro skill's params
        ("open the {target}", "remove the {item} from the {target}"); >= 3.
    initial_joints(target_params, skill_params) -> {joint suffix: qpos} set before an episode.
    secondary_grasp(secondary_params) -> (4, 4) T_obj_tcp of the grasp the held object starts in.
    fit(target_params, secondary_params, skill_params) -> target_params: a target made to fit the
        held object (a hole sized to its peg); identity by default.
    monitor(ctx) -> callable(world): for predicates on what happened over time (a tip held at a
        wick for 1 s, a card swiped end to end): made at the episode's start, called by the world
        after every control period, read by `success` as `ctx.monitor`.
    targets: category tags a target must carry; secondary_tags likewise for the held object.
    """

    name: str
    macro: str
    demonstrator: Demonstrator
    success: Predicate
    phrasings: tuple[str, ...]
    initial_joints: Callable[[Any, Mapping[str, Any]], dict[str, float]] = field(
        default=lambda p, q: {})
    secondary_grasp: Callable[[Any], np.ndarray] | None = None
    fit: Callable[[Any, Any, Mapping[str, Any]], Any] = field(default=lambda p, s, q: p)
    monitor: Callable[["SkillContext"], Callable[[Any], None]] | None = None
    targets: frozenset = frozenset()
    secondary_tags: frozenset = frozenset()

    def __post_init__(self) -> None:
        if len(self.phrasings) < 3:
            raise ValueError(f"family {self.name!r}: needs >= 3 phrasings, has {len(self.phrasings)}")


def noun(category: str) -> str:
    """The spoken noun of a category ("cabinet_door" -> "cabinet door")."""
    return category.replace("_", " ")


@dataclass(frozen=True)
class MicroSkill:
    """One registry row: `family` applied to `category` (the target), holding `secondary`."""

    name: str
    family: Family
    category: str
    secondary: str | None = None
    params: Mapping[str, Any] = field(default_factory=lambda: MappingProxyType({}))

    @property
    def macro(self) -> str:
        return self.family.macro

    @property
    def descriptions(self) -> tuple[str, ...]:
        """The commands for this skill; the first is the one a demonstration records."""
        sec = noun(self.secondary) if self.secondary else ""
        words = {k: noun(str(v)) for k, v in self.params.items()}
        return tuple(p.format(**words, target=noun(self.category), secondary=sec) for p in self.family.phrasings)

    @property
    def description(self) -> str:
        return self.descriptions[0]

    def demonstrator(self, params: Any, secondary_params: Any = None) -> list[Keyframe]:
        return self.family.demonstrator(params, secondary_params, self.params)

    def success(self, world: Any, ctx: SkillContext) -> bool:
        """The family's predicate on `world` with every tree awake (so every contact is in its data)."""
        world.wake()
        return bool(self.family.success(world, ctx))

    def initial_joints(self, params: Any) -> dict[str, float]:
        return self.family.initial_joints(params, self.params)

    @property
    def secondary_grasp(self) -> Callable[[Any], np.ndarray] | None:
        return self.family.secondary_grasp


def up(T: np.ndarray, dz: float) -> np.ndarray:
    """T raised by dz along world/object z."""
    out = T.copy()
    out[2, 3] += dz
    return out


def shift(T: np.ndarray, d: tuple[float, float, float]) -> np.ndarray:
    """T translated by d (object frame)."""
    out = T.copy()
    out[:3, 3] += np.asarray(d)
    return out
