"""The public Python API: `MT3(store)` learns a task from one demo (`add_demo`) and decides (`plan`, `policy`).

    from mt3 import MT3, DemoStore
    mt3 = MT3(DemoStore("demos/"))          # default encoder, pose estimator and segmenter
    mt3.add_demo(demo)                       # validate, object cloud, embed, store
    plan = mt3.plan(observation, "open the drawer")   # the decision, nothing moves
    policy = mt3.policy()                    # a Policy for any Robot: reset(obs, cmd), then act(obs)
"""
from __future__ import annotations

import os
from typing import Any

from mt3.policies.base import Plan, PhasedPolicy
from mt3.robot.protocol import Observation


#: Named geometry encoders and pose estimators ("module:class"), for configs and the CLI.
ENCODER_CHOICES: dict[str, str] = {"voxel": "mt3.perception.encoders:VoxelOccupancyEncoder",
                                   "learned": "mt3.perception.learned:LearnedGeometryEncoder"}
ESTIMATOR_CHOICES: dict[str, str] = {"registration": "mt3.perception.pose:RegistrationPoseEstimator",
                                     "learned": "mt3.perception.learned:LearnedPoseEstimator"}
DEFAULT_ENCODER, DEFAULT_ESTIMATOR = "voxel", "learned"


def _named(kind: str, choices: dict[str, str], value: Any) -> Any:
    """`value` itself, or a fresh instance of the component it names."""
    if not isinstance(value, str):
        return value
    if value not in choices:
        from mt3.errors import ConfigError

        raise ConfigError(f"unknown {kind} {value!r}; choose one of {', '.join(choices)}")
    import importlib

    module, cls = choices[value].split(":")
    return getattr(importlib.import_module(module), cls)()


def default_components(encoder: Any = None, estimator: Any = None, segmenter: Any = None) -> dict[str, Any]:
    """The geometry encoder, pose estimator and segmenter: each given object is kept, a name from
    ENCODER_CHOICES / ESTIMATOR_CHOICES is built, None gets the default.

    This is the single place the defaults are chosen.
    """
    encoder = _named("encoder", ENCODER_CHOICES, DEFAULT_ENCODER if encoder is None else encoder)
    estimator = _named("pose estimator", ESTIMATOR_CHOICES, DEFAULT_ESTIMATOR if estimator is None else estimator)
    if segmenter is None:
        from mt3.perception.segmentation import GroundTruthSegmenter

        segmenter = GroundTruthSegmenter()
    return {"encoder": encoder, "estimator": estimator, "segmenter": segmenter}


class MT3:
    """Multi-Task Trajectory Transfer over a DemoStore (or a store directory path). Works with any Robot."""

    def __init__(self, store: Any, encoder: Any = None, estimator: Any = None, segmenter: Any = None, **options: Any):
        if isinstance(store, (str, os.PathLike)):
            from mt3.data.store import DemoStore

            store = DemoStore(store)
        self.store = store
        parts = default_components(encoder, estimator, segmenter)
        self.encoder, self.estimator, self.segmenter = parts["encoder"], parts["estimator"], parts["segmenter"]
        self.options = options  # k and SkillMatcher options (threshold, margin, embedder)
        self._policy: PhasedPolicy | None = None

    def add_demo(self, demo: Any) -> str:
        """Validate `demo`, embed its object cloud with this MT3's encoder, store it; returns its id."""
        demo.validate()
        return self.store.add(demo, encoder=self.encoder)

    def add_demos(self, demos: list[Any]) -> list[str]:
        """`add_demo` for several demos in one store commit."""
        for demo in demos:
            demo.validate()
        return self.store.add_many(demos, encoder=self.encoder)

    def policy(self) -> PhasedPolicy:
        """A fresh MT3 Policy (Ret-Ret) sharing this instance's components."""
        from mt3.policies.mt3 import make_mt3_policy

        return make_mt3_policy(self.store, encoder=self.encoder, estimator=self.estimator,
                               segmenter=self.segmenter, **self.options)

    def plan(self, observation: Observation, command: str) -> Plan:
        """The decision for `command` in this observation (retrieved demo, T_delta, alignment pose); nothing moves.

        Raises UnknownSkillError, SegmentationFailed, RetrievalFailed or RegistrationFailed.
        """
        if self._policy is None:
            self._policy = self.policy()
        return self._policy.reset(observation, command)

    def skills(self) -> list[str]:
        """The micro skills with at least one demo."""
        return list(self.store.skills())

    def __repr__(self) -> str:
        return f"MT3({self.store!r}, encoder={getattr(self.encoder, 'name', type(self.encoder).__name__)!r})"
