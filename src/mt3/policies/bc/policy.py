"""The BC phases and the four BC methods behind the `Policy` interface.

`BCPhase` runs one trained `BCModel` closed loop: at each waypoint it expresses the target object's
cloud (world frame) in the current EE frame, adds the task embedding and the history of the last h
waypoints (relative poses), predicts a chunk of k relative poses + gripper + terminal (z = 0), and
servos towards the first pose of the chunk at a bounded speed; it re-queries once that pose is
reached. The terminal output ends the phase: once it says the chunk's first pose is the last, that
pose is reached and the phase ends (`chunk_ends`). Closed loop (interaction and full policies by
default) it re-segments the target from a fresh image before every query, and asks for no image in
between.

Methods (paper, Fig. 2B): BC-BC = PhasedPolicy(BC alignment, BC interaction); BC-Ret = PhasedPolicy(BC
alignment, ReplayInteraction retrieving its own demo); Ret-BC = PhasedPolicy(RetrievalAlignment, BC
interaction); MT-ACT+ = one BCPhase over the whole trajectory (`BCPolicy`).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass, replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

from mt3.errors import ConfigError, InvalidPointCloud, SegmentationFailed
from mt3.geometry import se3
from mt3.policies.base import Action, PhasedPolicy, Plan, require_components
from mt3.policies.bc.model import BCModel
from mt3.policies.bc.processor import relative_vecs, resample, vec_to_pose
from mt3.policies.bc.train import read_method_dir
from mt3.robot.protocol import Observation

CLOUD_UPDATES = ("once", "every_step")


@dataclass
class RolloutConfig:
    """How a BC phase turns predictions into servo targets.

    control_hz: the robot's control rate; speeds are per second. cloud_update: "once" re-uses the cloud
    observed at the phase start (lets rollouts skip rendering); "every_step" re-segments each observation;
    None: as the policy was trained (`BCConfig.closed_loop`: every step for interaction and full policies).
    """

    control_hz: float = 30.0
    max_speed_m_s: float = 0.08
    max_ang_speed_rad_s: float = 0.8
    reach_tol_m: float = 0.002
    reach_tol_rad: float = 0.03
    max_steps_per_waypoint: int = 20
    terminal_threshold: float = 0.5
    gripper_settle_steps: int = 15
    cloud_update: str | None = None
    voxel_size: float = 0.005
    seed: int = 0

    def __post_init__(self) -> None:
        if self.cloud_update is not None and self.cloud_update not in CLOUD_UPDATES:
            raise ConfigError(f"cloud_update={self.cloud_update!r}; choose one of {CLOUD_UPDATES}")
        for name in ("control_hz", "max_speed_m_s", "max_ang_speed_rad_s", "reach_tol_m", "reach_tol_rad",
                     "max_steps_per_waypoint"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"RolloutConfig.{name} must be > 0")
        if not 0 < self.terminal_threshold < 1 or self.gripper_settle_steps < 0:
            raise ConfigError("RolloutConfig needs 0 < terminal_threshold < 1 and gripper_settle_steps >= 0")


def chunk_ends(terminal: np.ndarray, threshold: float) -> tuple[bool, bool]:
    """From a chunk's terminal probabilities (k,): (the trajectory has ended here, it ends at the chunk's
    first pose). The second reads the label as trained: terminal[j] is 1 where waypoint j runs past the
    last one, so terminal[1] says the first pose is the last. Waiting for terminal[0] alone asks the
    policy to know it sits exactly on its goal; within a few mm it keeps predicting "one more step"."""
    return bool(terminal[0] >= threshold), bool(len(terminal) > 1 and terminal[1] >= threshold)


def predict_chunk(model: BCModel, T_world_ee: np.ndarray, past: list[np.ndarray], points_world: np.ndarray,
                  text: torch.Tensor, rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """One query of a BC policy at EE pose T_world_ee (4,4): the poses it queried at before (oldest first;
    the last h are its history), the target's cloud (P,3) world and the task embedding (1,D). Returns the
    chunk as world targets (k,4,4), gripper probabilities (k,) and terminal probabilities (k,)."""
    cfg = model.config
    recent = past[-cfg.history:][::-1] or [T_world_ee]  # most recent first
    recent = recent + [recent[-1]] * (cfg.history - len(recent))
    history = relative_vecs(T_world_ee, np.stack(recent)).astype(np.float32)
    points_ee = se3.apply(se3.inverse(T_world_ee), resample(points_world, cfg.n_points, rng))
    device = next(model.parameters()).device
    rel, grip, term = model.predict(torch.as_tensor(points_ee[None], device=device, dtype=torch.float32),
                                    torch.as_tensor(history[None], device=device), text.to(device))
    targets = T_world_ee @ vec_to_pose(rel[0].cpu().numpy().astype(np.float64))
    return targets, grip[0].cpu().numpy(), term[0].cpu().numpy()


class BCPhase:
    """One BC policy as a Phase; `act` returns None once the terminal output fires.

    skills: {micro skill: target object noun} from training (to segment when no earlier phase has set
    `plan.object_name`); descriptions: {skill: [task descriptions]} for the skill matcher.
    entry_region: (lo (3,), hi (3,)) world box the training trajectories started in (alignment and
    MT-ACT+ policies): an episode starting outside it first moves, by motion planning and keeping its
    orientation, to the nearest point of the box, so the policy starts inside its training distribution.
    """

    def __init__(self, model: BCModel, *, role: str, skills: dict[str, str], segmenter: Any, embedder: Any,
                 descriptions: dict[str, list[str]] | None = None, rollout: RolloutConfig | None = None,
                 entry_region: tuple[Any, Any] | None = None):
        self.model = model.eval()
        self.role = role
        self.skills = dict(skills)
        self.descriptions = descriptions or {}
        self.segmenter = segmenter
        self.embedder = embedder
        self.rollout = rollout or RolloutConfig()
        if self.rollout.cloud_update is None:
            closed = model.config.closed_loop and model.config.phase != "alignment"
            self.rollout = replace(self.rollout, cloud_update="every_step" if closed else "once")
        self.entry_region = None if entry_region is None else (np.asarray(entry_region[0], dtype=np.float64),
                                                               np.asarray(entry_region[1], dtype=np.float64))
        self._matcher = None
        self._reset_state()

    def _reset_state(self) -> None:
        self._object_name = ""
        self._text = torch.zeros(1, self.model.config.text_dim)
        self._points_world: np.ndarray | None = None
        self._past: list[np.ndarray] = []
        self._target: np.ndarray | None = None
        self._gripper = 0.0
        self._settle = 0
        self._steps_on_target = 0
        self._finished = False
        self._last = False   # the current target is the trajectory's last pose (`chunk_ends`)
        self._entered = self.entry_region is None
        self._rng = np.random.default_rng(self.rollout.seed)
        self.n_queries = 0

    @property
    def gripper(self) -> float:
        """The gripper state this phase last commanded (0 open, 1 closed)."""
        return self._gripper

    # ------------------------------------------------------------------ perception
    def _resolve_object(self, command: str, plan: Plan) -> str:
        if plan.object_name:
            return plan.object_name
        if self._matcher is None:
            from mt3.retrieval.language import SkillMatcher

            self._matcher = SkillMatcher(self.skills, descriptions=self.descriptions, embedder=self.embedder,
                                         nouns=self.skills)
        match = self._matcher.match(command)
        plan.skill, plan.object_name = match.skill, self.skills[match.skill]
        plan.extras.update(match_method=match.method, match_score=float(match.score))
        return plan.object_name

    def _observe(self, observation: Observation) -> np.ndarray:
        from mt3.perception.rgbd import object_points_world

        mask = self.segmenter.segment(observation, self._object_name)
        return object_points_world(observation, mask, voxel_size=self.rollout.voxel_size)

    # ------------------------------------------------------------------ Phase
    def reset(self, observation: Observation, command: str, plan: Plan) -> None:
        self._reset_state()
        self._object_name = self._resolve_object(command, plan)
        try:
            self._points_world = self._observe(observation)
        except (SegmentationFailed, InvalidPointCloud):
            # An interaction phase starts where its alignment left the gripper, over the object, which can
            # hide it from the camera: it starts from the cloud the episode saw before the arm moved.
            if plan.points_live_world is None:
                raise
            self._points_world = plan.points_live_world
        if plan.points_live_world is None:
            plan.points_live_world = self._points_world
        self._text = torch.as_tensor(np.asarray(self.embedder.embed([command]), dtype=np.float32).reshape(1, -1))
        self._gripper = 1.0 if observation.gripper >= 0.5 else 0.0
        plan.extras[f"bc_{self.role}"] = {"n_points": int(self._points_world.shape[0]), **asdict(self.rollout)}

    def query(self, T_world_ee: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Network prediction at the current pose: chunk (k,4,4) world targets, gripper (k,), terminal (k,)."""
        self.n_queries += 1
        return predict_chunk(self.model, T_world_ee, self._past, self._points_world, self._text, self._rng)

    def _reached(self, T: np.ndarray) -> bool:
        return bool(se3.translation_distance(T, self._target) <= self.rollout.reach_tol_m
                    and se3.rotation_distance(T, self._target) <= self.rollout.reach_tol_rad)

    def act(self, observation: Observation) -> Action | None:
        if self._finished:
            return None
        T = np.asarray(observation.T_world_ee, dtype=np.float64)
        r = self.rollout
        if not self._entered:
            self._entered = True
            lo, hi = self.entry_region
            inside = np.clip(T[:3, 3], lo, hi)
            if not np.allclose(inside, T[:3, 3]):
                return Action(se3.make(T[:3, :3], inside), self._gripper, "plan")
        if self._settle > 0:
            self._settle -= 1
            return Action(T, self._gripper, "servo", observe=self._settle == 0)
        if self._target is None or self._reached(T) or self._steps_on_target >= r.max_steps_per_waypoint:
            if self._last:
                self._finished = True
                return None
            if r.cloud_update == "every_step":   # each decision sees the target as it is now
                try:
                    self._points_world = self._observe(observation)
                except (SegmentationFailed, InvalidPointCloud):
                    pass  # hidden this frame (e.g. by the gripper): keep the last cloud
            targets, grip, term = self.query(T)
            ended, self._last = chunk_ends(term, r.terminal_threshold)
            if ended:
                self._finished = True
                return None
            self._past.append(T)
            self._target, self._steps_on_target = targets[0], 0
            wanted = 1.0 if grip[0] >= 0.5 else 0.0
            if wanted != self._gripper:
                self._gripper, self._settle = wanted, r.gripper_settle_steps
                return Action(T, self._gripper, "servo")
        self._steps_on_target += 1
        dist = float(se3.translation_distance(T, self._target))
        ang = float(se3.rotation_distance(T, self._target))
        dt = 1.0 / r.control_hz
        alpha = min(1.0, r.max_speed_m_s * dt / max(dist, 1e-9), r.max_ang_speed_rad_s * dt / max(ang, 1e-9))
        # The next act decides (queries the network, or ends the phase) when this step reaches the target or
        # uses up the waypoint's steps: only then does it need a fresh image.
        deciding = alpha >= 1.0 or self._steps_on_target >= r.max_steps_per_waypoint
        return Action(se3.interpolate(T, self._target, alpha), self._gripper, "servo", observe=deciding)


class BCPolicy:
    """A single BC phase as a whole Policy (MT-ACT+): `done` when its terminal output fires."""

    def __init__(self, name: str, phase: BCPhase, closed_loop: bool = True):
        self.name = name
        self.phase = phase
        self.closed_loop = closed_loop
        self._plan: Plan | None = None

    def reset(self, observation: Observation, command: str) -> Plan:
        self._plan = Plan(method=self.name, command=command)
        self.phase.reset(observation, command, self._plan)
        return self._plan

    def act(self, observation: Observation) -> Action:
        if self._plan is None:
            raise RuntimeError(f"{self.name}: call reset(observation, command) before act()")
        action = self.phase.act(observation)
        if action is None:
            return Action(np.asarray(observation.T_world_ee, dtype=np.float64), self.phase.gripper, "servo", done=True)
        return action


# ----------------------------------------------------------------------------- factories


def load_models(method: str, checkpoint: str | Path | None, device: str = "cpu") -> tuple[dict[str, Any], dict[str, BCModel]]:
    """method.json and the trained BCModels {role: model} of a method directory written by `train`."""
    if checkpoint is None:
        raise ConfigError(f"{method} is a trained policy: pass checkpoint=DIR from "
                          f"`mt3 train --method {method} --store STORE --out DIR`")
    info = read_method_dir(checkpoint, method)
    models = {role: BCModel.from_pretrained(Path(checkpoint) / file, device=device)
              for role, file in info["policies"].items()}
    return info, models


def _embedder(embedder: Any) -> Any:
    if embedder is not None:
        return embedder
    from mt3.retrieval.text_embedding import TextEmbedder

    return TextEmbedder()


def _rollout(rollout: RolloutConfig | dict[str, Any] | None) -> RolloutConfig:
    if isinstance(rollout, dict):
        return RolloutConfig(**rollout)
    return rollout or RolloutConfig()


def _phases(method: str, checkpoint: Any, segmenter: Any, embedder: Any, rollout: Any,
            device: str) -> tuple[dict[str, BCPhase], bool]:
    """The method's BC phases {role: BCPhase}, and whether any re-segments every step (a closed-loop policy)."""
    info, models = load_models(method, checkpoint, device)
    r = _rollout(rollout)
    emb = _embedder(embedder)
    phases = {role: BCPhase(m, role=role, skills=info["skills"], descriptions=info.get("descriptions"),
                            segmenter=segmenter, embedder=emb, rollout=r,
                            entry_region=(m.config.start_lo, m.config.start_hi) if m.config.phase != "interaction" else None)
              for role, m in models.items()}
    return phases, any(p.rollout.cloud_update == "every_step" for p in phases.values())


def make_mtact(store: Any, *, checkpoint: Any = None, segmenter: Any = None, embedder: Any = None,
               encoder: Any = None, estimator: Any = None, recognizer: Any = None, camera_check: Any = None,
               rollout: Any = None,
               device: str = "cpu") -> BCPolicy:
    """MT-ACT+: one BC policy over whole trajectories (alignment + interaction). `store`, `encoder`,
    `estimator`, `recognizer` and `camera_check` are unused (BC keeps no demos and retrieves nothing); accepted for the
    shared factory signature."""
    require_components(segmenter=segmenter)
    phases, closed = _phases("mtact", checkpoint, segmenter, embedder, rollout, device)
    return BCPolicy("mtact", phases["policy"], closed_loop=closed)


def make_bc_bc(store: Any, *, checkpoint: Any = None, segmenter: Any = None, embedder: Any = None,
               encoder: Any = None, estimator: Any = None, recognizer: Any = None, camera_check: Any = None,
               rollout: Any = None,
               device: str = "cpu") -> PhasedPolicy:
    """BC-BC: BC alignment then BC interaction (two separately trained policies); `encoder`, `estimator`,
    `recognizer` and `camera_check` are unused (nothing is retrieved)."""
    require_components(segmenter=segmenter)
    phases, closed = _phases("bc-bc", checkpoint, segmenter, embedder, rollout, device)
    return PhasedPolicy("bc-bc", phases["alignment"], phases["interaction"], closed_loop=closed)


def make_bc_ret(store: Any, *, checkpoint: Any = None, segmenter: Any = None, encoder: Any = None,
                estimator: Any = None, recognizer: Any = None, camera_check: Any = None, embedder: Any = None,
                rollout: Any = None,
                device: str = "cpu", k: int = 5, **matcher_options: Any) -> PhasedPolicy:
    """BC-Ret: BC alignment, then the retrieved demo's interaction replayed from the pose reached
    (retrieval runs when the interaction starts, from the episode's object cloud; `estimator` unused)."""
    from mt3.policies.retrieval_phases import ReplayInteraction, RetrievalStep
    from mt3.retrieval.hierarchical import HierarchicalRetriever

    require_components(segmenter=segmenter, encoder=encoder)
    phases, closed = _phases("bc-ret", checkpoint, segmenter, embedder, rollout, device)
    retriever = HierarchicalRetriever(store, encoder, **matcher_options)
    retrieval = RetrievalStep(store, segmenter=segmenter, encoder=encoder, retriever=retriever, k=k,
                              recognizer=recognizer, camera_check=camera_check)
    return PhasedPolicy("bc-ret", phases["alignment"], ReplayInteraction(store, retrieval=retrieval),
                        closed_loop=closed)


def make_ret_bc(store: Any, *, checkpoint: Any = None, segmenter: Any = None, encoder: Any = None,
                estimator: Any = None, recognizer: Any = None, camera_check: Any = None, embedder: Any = None,
                rollout: Any = None,
                device: str = "cpu", k: int = 5, **matcher_options: Any) -> PhasedPolicy:
    """Ret-BC: retrieval + pose estimation + motion planning to the alignment pose, then BC interaction."""
    from mt3.policies.retrieval_phases import RetrievalAlignment
    from mt3.retrieval.hierarchical import HierarchicalRetriever

    require_components(segmenter=segmenter, encoder=encoder, estimator=estimator)
    phases, closed = _phases("ret-bc", checkpoint, segmenter, embedder, rollout, device)
    retriever = HierarchicalRetriever(store, encoder, **matcher_options)
    alignment = RetrievalAlignment(store, segmenter=segmenter, encoder=encoder, estimator=estimator,
                                   retriever=retriever, k=k, recognizer=recognizer, camera_check=camera_check)
    return PhasedPolicy("ret-bc", alignment, phases["interaction"], closed_loop=closed)
