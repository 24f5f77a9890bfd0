"""The one interface every method implements: `Policy.reset(obs, command) -> Plan`, then `act(obs) -> Action`.

A method from the paper is an alignment phase followed by an interaction phase; each phase is either
retrieval-based (Ret) or behavioural cloning (BC). `PhasedPolicy` composes the two, so MT3 (Ret-Ret),
Ret-BC, BC-Ret and BC-BC share one rollout loop; MT-ACT+ implements `Policy` directly.
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import Any, Literal, Protocol, runtime_checkable

import numpy as np

from mt3.errors import ConfigError
from mt3.robot.protocol import Observation

ActionMode = Literal["plan", "servo"]


@dataclass
class Action:
    """One policy output.

    T_world_ee: (4, 4) target pose. gripper: 0 open .. 1 closed.
    mode: "plan" = reach the pose with `Robot.plan_to` (collision-free motion planning);
    "servo" = track it for one control period with `Robot.servo`.
    done: the policy signals the task is complete (after this action, if any motion).
    observe: a closed-loop policy's next `act` reads a fresh image (False: it will only interpolate towards
    a target it has, so a rollout may pass the last image with the new EE pose and skip rendering).
    """

    T_world_ee: np.ndarray
    gripper: float
    mode: ActionMode = "servo"
    done: bool = False
    observe: bool = True


@dataclass
class OpenLoopMotion:
    """The motion an open-loop policy commits to at reset, vetted whole before its first step
    (`mt3.robot.safety.SafetyMonitor.check_plan`). T_world_ee: (N, 4, 4). gripper: (N,) 0 open .. 1 closed.
    rate_hz: samples per second."""

    T_world_ee: np.ndarray
    gripper: np.ndarray
    rate_hz: float


@dataclass
class Plan:
    """Everything needed to explain a decision (filled by the phases as they run)."""

    method: str
    command: str
    skill: str = ""
    object_name: str = ""
    demo_id: str | None = None
    score: float | None = None
    topk: list[tuple[str, float]] = field(default_factory=list)
    T_delta: np.ndarray | None = None
    fitness: float | None = None
    inlier_rmse: float | None = None
    T_world_ee_align: np.ndarray | None = None
    points_live_world: np.ndarray | None = None
    motion: OpenLoopMotion | None = None
    timings: dict[str, float] = field(default_factory=dict)
    extras: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        """JSON-serialisable summary (arrays as nested lists; the live cloud and the motion are omitted)."""
        out = asdict(self)
        out.pop("points_live_world")
        out.pop("motion")
        for key, value in list(out.items()):
            if isinstance(value, np.ndarray):
                out[key] = value.tolist()
        out["topk"] = [[i, float(s)] for i, s in self.topk]
        return out


@runtime_checkable
class Policy(Protocol):
    """A manipulation policy: one `reset` per episode, then `act` once per control step."""

    name: str
    closed_loop: bool  # needs a fresh image every step (False: only the EE pose after reset)

    def reset(self, observation: Observation, command: str) -> Plan: ...

    def act(self, observation: Observation) -> Action: ...


class Phase(Protocol):
    """One phase (alignment or interaction). `act` returns None when the phase has finished."""

    def reset(self, observation: Observation, command: str, plan: Plan) -> None: ...

    def act(self, observation: Observation) -> Action | None: ...


class PhasedPolicy:
    """Alignment phase, then interaction phase, sharing one `Plan` (e.g. the retrieved demo).

    closed_loop: whether `act` needs a fresh camera image every step (BC phases do); an open-loop
    policy such as MT3 only reads the EE pose after `reset`, so rollouts skip rendering.
    """

    def __init__(self, name: str, alignment: Phase, interaction: Phase, closed_loop: bool = True):
        self.name = name
        self.closed_loop = closed_loop
        self.alignment = alignment
        self.interaction = interaction
        self._plan: Plan | None = None
        self._command = ""
        self._in_interaction = False
        self._refusal: Exception | None = None  # what the last reset raised: act raises it again, never moves

    @property
    def current_plan(self) -> Plan | None:
        """This episode's plan so far (partly filled when a phase raised during reset)."""
        return self._plan

    def reset(self, observation: Observation, command: str) -> Plan:
        self._plan = Plan(method=self.name, command=command)
        self._command = command
        self._in_interaction = False
        self._refusal = None
        try:
            self.alignment.reset(observation, command, self._plan)
        except Exception as exc:
            self._refusal = exc
            raise
        planned = getattr(self.interaction, "planned_motion", None)   # an open-loop interaction's commitment
        if planned is not None:
            self._plan.motion = planned(self._plan)
        return self._plan

    def act(self, observation: Observation) -> Action:
        if self._plan is None:
            raise RuntimeError(f"{self.name}: call reset(observation, command) before act()")
        if self._refusal is not None:  # the plan is partly filled (a demo id, say): never act on it
            raise self._refusal
        if not self._in_interaction:
            action = self.alignment.act(observation)
            if action is not None:
                return action
            self._in_interaction = True
            self.interaction.reset(observation, self._command, self._plan)
        action = self.interaction.act(observation)
        if action is None:  # interaction finished without an explicit terminal action
            return Action(observation.T_world_ee, observation.gripper, "servo", done=True)
        return action


def require_components(**components: Any) -> None:
    """ConfigError naming the perception components a policy was built without."""
    missing = [name for name, value in components.items() if value is None]
    if missing:
        raise ConfigError(f"the policy needs its {', '.join(missing)} passed in; build them with "
                          "mt3.api.default_components(..., workspace=...) or use mt3.MT3(store)")
