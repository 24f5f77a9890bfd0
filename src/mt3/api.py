"""The public Python API: `MT3(store)` learns a task from one demo (`add_demo`) and decides (`plan`, `policy`).

    from mt3 import MT3, DemoStore
    mt3 = MT3(DemoStore("demos/"))          # default components; the workspace comes from the demos
    mt3.add_demo(demo)                       # validate, object cloud, embed, store
    plan = mt3.plan(observation, "open the drawer")   # the decision, nothing moves
    policy = mt3.policy()                    # a Policy for any Robot: reset(obs, cmd), then act(obs)
"""
from __future__ import annotations

import os
from typing import Any

from mt3.policies.base import Plan, PhasedPolicy
from mt3.robot.protocol import Observation
from mt3.robot.workspace import Workspace


#: Named geometry encoders and pose estimators ("module:class"), for configs and the CLI.
ENCODER_CHOICES: dict[str, str] = {"voxel": "mt3.perception.encoders:VoxelOccupancyEncoder",
                                   "learned": "mt3.perception.learned:LearnedGeometryEncoder"}
ESTIMATOR_CHOICES: dict[str, str] = {"registration": "mt3.perception.pose:RegistrationPoseEstimator",
                                     "learned": "mt3.perception.learned:LearnedPoseEstimator"}
SEGMENTER_CHOICES: dict[str, str] = {"truth": "mt3.perception.segmentation:GroundTruthSegmenter",
                                     "learned": "mt3.perception.learned_segmentation:LearnedSegmenter",
                                     "grounding-dino-sam": "mt3.perception.open_vocab:GroundingDinoSamSegmenter"}
#: Shape checks of the segmented object before any motion ("none": no check).
RECOGNIZER_CHOICES: dict[str, str | None] = {"shape": "mt3.perception.recognition:ShapeRecognizer", "none": None}
#: Camera drift checks of the live scene against the retrieved demo's first frame ("none": the calibration is trusted).
CAMERA_CHECK_CHOICES: dict[str, str | None] = {"demo": "mt3.perception.camera_drift:CameraDriftCheck", "none": None}
DEFAULT_ENCODER, DEFAULT_ESTIMATOR, DEFAULT_SEGMENTER, DEFAULT_RECOGNIZER = "voxel", "learned", "truth", "shape"
DEFAULT_CAMERA_CHECK = "demo"


def _named(kind: str, choices: dict[str, str], value: Any, **kwargs: Any) -> Any:
    """`value` itself, or a fresh instance of the component it names (built with `kwargs`)."""
    if not isinstance(value, str):
        return value
    if value not in choices:
        from mt3.errors import ConfigError

        raise ConfigError(f"unknown {kind} {value!r}; choose one of {', '.join(choices)}")
    import importlib

    if choices[value] is None:
        return None
    module, cls = choices[value].split(":")
    return getattr(importlib.import_module(module), cls)(**kwargs)


#: Encoders that are built over a Workspace (their pose grid spans it).
NEEDS_WORKSPACE = {"voxel"}


def default_components(encoder: Any = None, estimator: Any = None, segmenter: Any = None,
                       workspace: Workspace | None = None, recognizer: Any = None,
                       camera_check: Any = None) -> dict[str, Any]:
    """The geometry encoder, pose estimator, segmenter, recognizer and camera check: each given object is
    kept, a name from ENCODER_CHOICES / ESTIMATOR_CHOICES / SEGMENTER_CHOICES / RECOGNIZER_CHOICES /
    CAMERA_CHECK_CHOICES is built, None gets the default. An encoder that needs a workspace ("voxel") is
    None until one is given; the recognizer and camera check "none" are None (no check).

    This is the single place the defaults are chosen.
    """
    name = DEFAULT_ENCODER if encoder is None else encoder
    if isinstance(name, str) and name in NEEDS_WORKSPACE:
        encoder = None if workspace is None else _named("encoder", ENCODER_CHOICES, name, workspace=workspace)
    else:
        encoder = _named("encoder", ENCODER_CHOICES, name)
    estimator = _named("pose estimator", ESTIMATOR_CHOICES, DEFAULT_ESTIMATOR if estimator is None else estimator)
    segmenter = _named("segmenter", SEGMENTER_CHOICES, DEFAULT_SEGMENTER if segmenter is None else segmenter)
    recognizer = _named("recognizer", RECOGNIZER_CHOICES, DEFAULT_RECOGNIZER if recognizer is None else recognizer)
    camera_check = _named("camera check", CAMERA_CHECK_CHOICES,
                          DEFAULT_CAMERA_CHECK if camera_check is None else camera_check)
    return {"encoder": encoder, "estimator": estimator, "segmenter": segmenter, "recognizer": recognizer,
            "camera_check": camera_check}


def derived_workspace(store: Any) -> Workspace | None:
    """The workspace of a store's demos: their object clouds' bounding box inflated by
    `mt3.robot.workspace.DEFAULT_MARGIN`; None for an empty store."""
    clouds = list(store.clouds())
    return Workspace.from_points(clouds) if clouds else None


def embed_store(store: Any, encoder: Any) -> int:
    """Re-embed the store with `encoder` unless every row already carries its embedding; returns the count."""
    if encoder is None or store.encoder_names() <= {encoder.name}:
        return 0
    return store.reembed(encoder)


class MT3:
    """Multi-Task Trajectory Transfer over a DemoStore (or a store directory path). Works with any Robot.

    workspace: the task-space box (world frame) the encoder's pose grid spans. Without one it is
    derived from the demos (their clouds' bounding box plus a margin) and grows, re-embedding the
    store, when a demo lies outside it. recognizer: the shape check of the segmented object before
    any motion (default "shape", `mt3.perception.recognition.ShapeRecognizer`; "none": no check).
    camera_check: "demo" checks the head camera against the retrieved demo's scene and corrects a small
    drift, refusing a large one (`mt3.perception.camera_drift.CameraDriftCheck`; the default); "none"
    trusts the calibration (for demos recorded in another workcell).
    """

    def __init__(self, store: Any, encoder: Any = None, estimator: Any = None, segmenter: Any = None,
                 workspace: Workspace | None = None, recognizer: Any = None, camera_check: Any = None,
                 **options: Any):
        if isinstance(store, (str, os.PathLike)):
            from mt3.data.store import DemoStore

            store = DemoStore(store)
        self.store = store
        self._encoder_choice, self._fixed_workspace = encoder, workspace is not None
        self.workspace = workspace if workspace is not None else derived_workspace(store)
        parts = default_components(encoder, estimator, segmenter, self.workspace, recognizer, camera_check)
        self.encoder, self.estimator, self.segmenter = parts["encoder"], parts["estimator"], parts["segmenter"]
        self.recognizer, self.camera_check = parts["recognizer"], parts["camera_check"]
        embed_store(store, self.encoder)
        self.options = options  # k and SkillMatcher options (threshold, margin, embedder, llm)
        self._policy: PhasedPolicy | None = None

    def add_demo(self, demo: Any) -> str:
        """Validate `demo`, embed its object cloud with this MT3's encoder, store it; returns its id."""
        return self.add_demos([demo])[0]

    def add_demos(self, demos: list[Any]) -> list[str]:
        """Validate, embed and store several demos in one store commit; returns their ids."""
        from mt3.data.demo import Demo, points_or_raise
        from mt3.errors import InvalidDemo

        for demo in demos:
            if not isinstance(demo, Demo):
                raise InvalidDemo("demo", f"add_demo takes a mt3.data.Demo, got {type(demo).__name__}; build one "
                                          "with Demo(description=..., skill=..., ...) or load_demo_npz(path)")
            demo.validate()
        if self._fixed_workspace or self._encoder_choice not in (None, *NEEDS_WORKSPACE):
            return self.store.add_many(demos, encoder=self.encoder)
        clouds = [points_or_raise(d, self.store.voxel_size) for d in demos]
        if self.workspace is None or not all(self.workspace.contains(c).all() for c in clouds):
            workspace = Workspace.from_points([*self.store.clouds(), *clouds])  # what derived_workspace will say
            encoder = self._encoder_over(workspace)  # a ConfigError here stores nothing
            ids = self.store.add_many(demos)        # stored first, embedded once the workspace is known
            self._set_workspace(workspace, encoder)
            return ids
        return self.store.add_many(demos, encoder=self.encoder)

    def _encoder_over(self, workspace: Workspace) -> Any:
        return default_components(self._encoder_choice, self.estimator, self.segmenter, workspace,
                                  self.recognizer or "none")["encoder"]

    def _set_workspace(self, workspace: Workspace, encoder: Any = None) -> None:
        self.workspace = workspace
        self.encoder = encoder if encoder is not None else self._encoder_over(workspace)
        embed_store(self.store, self.encoder)
        self._policy = None

    def policy(self) -> PhasedPolicy:
        """A fresh MT3 Policy (Ret-Ret) sharing this instance's components."""
        from mt3.errors import RetrievalFailed
        from mt3.policies.mt3 import make_mt3_policy

        if self.encoder is None:
            raise RetrievalFailed("the demo store is empty; add demonstrations with MT3.add_demo(demo) first")
        return make_mt3_policy(self.store, encoder=self.encoder, estimator=self.estimator,
                               segmenter=self.segmenter, recognizer=self.recognizer, camera_check=self.camera_check,
                               **self.options)

    def plan(self, observation: Observation, command: str) -> Plan:
        """The decision for `command` in this observation (retrieved demo, T_delta, alignment pose); nothing moves.

        Raises InvalidObservation (re-validated here, arrays may have been edited), ConfigError for a
        command that is not a string, UnknownSkillError, SegmentationFailed, RetrievalFailed or
        RegistrationFailed.
        """
        if not isinstance(observation, Observation):
            from mt3.errors import InvalidObservation

            raise InvalidObservation(f"plan needs a mt3.robot.Observation, got {type(observation).__name__}; "
                                     "build one with Observation(rgb=..., depth=..., K=..., T_world_cam=..., T_world_ee=...)")
        observation.validate()
        if self._policy is None:
            self._policy = self.policy()
        return self._policy.reset(observation, command)

    def skills(self) -> list[str]:
        """The micro skills with at least one demo."""
        return list(self.store.skills())

    def chain(self, request: str) -> list[str]:
        """The taught micro skills, in order, that a long-horizon `request` ("make tea") needs, from the
        language model given as `MT3(store, llm=LLMSkillChainer(...))`; each is a command for `plan`, to be
        run one after the other on fresh observations. Raises ConfigError without an LLM and
        UnknownSkillError when a step is not a taught skill (or the model answers "none")."""
        from mt3.errors import ConfigError

        llm = self.options.get("llm")
        if llm is None:
            raise ConfigError("MT3.chain needs a language model: MT3(store, llm=LLMSkillChainer(base_url, model))")
        return llm.chain(request, self.skills())

    def __repr__(self) -> str:
        return f"MT3({self.store!r}, encoder={getattr(self.encoder, 'name', type(self.encoder).__name__)!r})"
