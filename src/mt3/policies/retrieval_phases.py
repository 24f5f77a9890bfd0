"""The retrieval-based phases (paper, Methods "Retrieval-based alignment and interaction").

`RetrievalStep` runs once per episode: language -> micro skill -> target noun -> segmentation (of
several objects of the noun, the one most like a demo of the skill: `most_like_a_demo`) ->
live object cloud (world frame) -> geometry embedding -> best demo of that skill -> camera drift check
of the live scene against that demo's first frame, which corrects the live cloud (when a camera check is
given) -> shape check of the live object against that demo's (when a recognizer is given).
`RetrievalAlignment` then estimates `T_delta` (demo object -> live object) and moves the demo's first
EE pose with it; the robot reaches that pose by motion planning (`Action(mode="plan")`).
`ReplayInteraction` replays the demo's EE-frame motion open loop from the pose actually reached,
with the demo's gripper states. MT3 (Ret-Ret) uses both; BC-Ret uses only the replay.
"""
from __future__ import annotations

import time
from typing import Any

import numpy as np

from mt3.data.demo import Demo
from mt3.errors import ConfigError, InvalidTransform, RegistrationFailed, RetrievalFailed
from mt3.geometry import se3
from mt3.policies.base import Action, OpenLoopMotion, Plan
from mt3.policies.retiming import retime_within_limits
from mt3.policies.transfer import (ee_frame_deltas, replay_targets, resample_trajectory, transfer_alignment,
                                   transfer_trajectory)
from mt3.retrieval.hierarchical import HierarchicalRetriever
from mt3.robot.protocol import Observation
from mt3.robot.safety import SafetyLimits


def _read_only(array: np.ndarray) -> np.ndarray:
    array.flags.writeable = False
    return array


class DemoCache:
    """Keeps the last few demos, and their stored object clouds, read from the store (the recognizer, the
    pose estimator and both phases read the same ones per episode)."""

    def __init__(self, store: Any, size: int = 4):
        self.store, self.size = store, size
        self._demos: dict[str, Demo] = {}
        self._points: dict[str, np.ndarray] = {}

    def get(self, demo_id: str) -> Demo:
        return self._cached(self._demos, demo_id, self.store.get)

    def points(self, demo_id: str) -> np.ndarray:
        """The demo's stored object cloud (M, 3) float32, world frame (`DemoStore.points`), read-only (shared)."""
        return self._cached(self._points, demo_id, lambda i: _read_only(self.store.points(i)))

    def _cached(self, cache: dict[str, Any], demo_id: str, read: Any) -> Any:
        if demo_id not in cache:
            if len(cache) >= self.size:
                cache.pop(next(iter(cache)))
            cache[demo_id] = read(demo_id)
        return cache[demo_id]


class RetrievalStep:
    """Hierarchical retrieval from one observation; fills `plan` (skill, object, demo, top-k, timings).

    segmenter: `segment(observation, object_name) -> (H, W) bool`. encoder: a GeometryEncoder.
    recognizer: `check(points_live, points_demo, noun, demo_key) -> Recognition` that raises
    ObjectNotRecognized for a live object unlike the retrieved demo's (`mt3.perception.recognition
    .ShapeRecognizer`; None: no check). camera_check: `check(observation, demo, demo_key, live_mask) -> Drift`
    whose `correction` (4, 4) is applied to the live cloud, or CameraMoved (`mt3.perception.camera_drift
    .CameraDriftCheck`; None: the calibration is trusted).
    voxel_size: metres, the live cloud's downsampling (match the store's). k: top-k kept for diagnostics.
    """

    def __init__(self, store: Any, *, segmenter: Any, encoder: Any, retriever: HierarchicalRetriever | None = None,
                 k: int = 5, voxel_size: float | None = None, demos: DemoCache | None = None, recognizer: Any = None,
                 camera_check: Any = None):
        self.store = store
        self.segmenter = segmenter
        self.encoder = encoder
        self.recognizer, self.camera_check = recognizer, camera_check
        self.retriever = retriever or HierarchicalRetriever(store, encoder)
        self.k = int(k)
        self.voxel_size = float(voxel_size if voxel_size is not None else getattr(store, "voxel_size", 0.005))
        self.demos = demos or DemoCache(store)

    def run(self, observation: Observation, command: str, plan: Plan) -> Demo:
        """Retrieve the demo for `command` in this scene; raises UnknownSkillError, SegmentationFailed (or
        ObjectNotRecognized), RetrievalFailed."""
        from mt3.perception.instance_choice import most_like_a_demo
        from mt3.perception.rgbd import object_points_world
        from mt3.perception.segmentation import segment_with

        timings = plan.timings
        t = time.perf_counter()
        match = self.retriever.match(command)
        plan.skill = match.skill
        plan.object_name = self.retriever.object_name(match.skill)
        plan.extras.update(match_method=match.method, match_score=float(match.score))
        timings["language"] = time.perf_counter() - t

        t = time.perf_counter()

        def best_score(points: np.ndarray) -> float:
            return self.retriever.rank(match.skill, self.encoder.encode(points), 1)[0][1]

        mask = segment_with(self.segmenter, observation, plan.object_name,
                            prefer=most_like_a_demo(observation, best_score, self.voxel_size))
        points_live = object_points_world(observation, mask, voxel_size=self.voxel_size)
        plan.points_live_world = points_live
        timings["segment"] = time.perf_counter() - t

        t = time.perf_counter()
        embedding = self.encoder.encode(points_live)
        timings["embed"] = time.perf_counter() - t

        t = time.perf_counter()
        plan.topk = self.retriever.rank(match.skill, embedding, self.k)
        plan.demo_id, plan.score = plan.topk[0]
        demo = self.demos.get(plan.demo_id)
        timings["retrieve"] = time.perf_counter() - t

        if self.camera_check is not None:
            t = time.perf_counter()
            drift = self.camera_check.check(observation, demo, demo_key=plan.demo_id, live_mask=mask)
            if drift.applied:
                points_live = se3.apply(drift.correction, points_live).astype(points_live.dtype)
                plan.points_live_world = points_live
            plan.extras["camera_drift"] = drift.to_json()
            timings["camera"] = time.perf_counter() - t
        if self.recognizer is not None:
            t = time.perf_counter()
            recognition = self.recognizer.check(points_live, self.demos.points(plan.demo_id), plan.object_name,
                                                demo_key=plan.demo_id)
            plan.extras["recognition"] = recognition.to_json()
            timings["recognize"] = time.perf_counter() - t
        plan.extras.update(demo_description=demo.description, demo_object_name=demo.object_name,
                           n_live_points=int(points_live.shape[0]))
        return demo


class RetrievalAlignment:
    """Ret alignment: retrieve, estimate T_delta, plan to `T_delta @ T_world_ee_demo[0]`.

    estimator: a PoseEstimator. The rotation centre of the 4-DoF estimate is the demo's first EE
    position (the gripper tip). verify_top: when the estimator refuses the best-ranked demo
    (RegistrationFailed), the next ones of the top-k are tried, up to `verify_top` in all; the
    paper's MT3 uses only the best (verify_top=1). If every candidate is refused, the best-ranked
    refusal propagates from `reset`, before any motion. recognizer, camera_check: see `RetrievalStep`.
    """

    def __init__(self, store: Any, *, segmenter: Any, encoder: Any, estimator: Any,
                 retriever: HierarchicalRetriever | None = None, k: int = 5, voxel_size: float | None = None,
                 demos: DemoCache | None = None, verify_top: int = 3, recognizer: Any = None,
                 camera_check: Any = None):
        if verify_top < 1:
            raise ConfigError(f"verify_top must be >= 1, got {verify_top}")
        self.retrieval = RetrievalStep(store, segmenter=segmenter, encoder=encoder, retriever=retriever,
                                       k=max(k, verify_top), voxel_size=voxel_size, demos=demos, recognizer=recognizer,
                                       camera_check=camera_check)
        self.estimator = estimator
        self.verify_top = int(verify_top)
        self._target: Action | None = None

    def _estimate(self, demo_id: str, points_live: np.ndarray, center: np.ndarray):
        points_demo = self.retrieval.demos.points(demo_id)  # the stored object cloud, world frame
        try:
            return self.estimator.estimate(points_demo, points_live, rotation_center=center)
        except InvalidTransform as exc:  # a diverged estimate: never move the robot on it
            raise RegistrationFailed(f"pose estimation produced an invalid transform ({exc}); not moving the robot",
                                     fitness=0.0, inlier_rmse=float("inf")) from exc

    def reset(self, observation: Observation, command: str, plan: Plan) -> None:
        self._target = None
        t0, cpu0 = time.perf_counter(), time.process_time()
        demo = self.retrieval.run(observation, command, plan)
        t = time.perf_counter()
        refused: list[tuple[str, RegistrationFailed]] = []
        for demo_id, score in plan.topk[: self.verify_top]:
            if demo_id != plan.demo_id:
                demo = self.retrieval.demos.get(demo_id)
            center = demo.T_world_ee[0, :3, 3].copy()
            try:
                estimate = self._estimate(demo_id, plan.points_live_world, center)
            except RegistrationFailed as exc:
                refused.append((demo_id, exc))
                continue
            plan.demo_id, plan.score = demo_id, score
            break
        else:
            plan.timings["pose"] = time.perf_counter() - t
            plan.extras["refused"] = [(i, e.fitness, e.inlier_rmse) for i, e in refused]
            first = refused[0][1]
            if len(refused) > 1:
                raise RegistrationFailed(f"{first} (and the next {len(refused) - 1} retrieved demos were refused too)",
                                         fitness=first.fitness, inlier_rmse=first.inlier_rmse) from first
            raise first
        plan.timings["pose"] = time.perf_counter() - t
        plan.extras["refused"] = [(i, e.fitness, e.inlier_rmse) for i, e in refused]
        plan.T_delta = np.asarray(estimate.T_delta, dtype=np.float64)
        plan.fitness, plan.inlier_rmse = float(estimate.fitness), float(estimate.inlier_rmse)
        plan.T_world_ee_align = transfer_alignment(plan.T_delta, demo.T_world_ee[0])
        plan.extras["rotation_center"] = center.tolist()
        plan.extras["pose_source"] = getattr(estimate, "source", "")
        plan.timings["decision"] = time.perf_counter() - t0
        plan.timings["decision_cpu"] = time.process_time() - cpu0   # this process's CPU: blind to other jobs
        self._target = Action(plan.T_world_ee_align.copy(), float(demo.gripper[0]), mode="plan")

    def act(self, observation: Observation) -> Action | None:
        """The alignment pose once (reach it by motion planning), then None."""
        action, self._target = self._target, None
        return action


class ReplayInteraction:
    """Ret interaction: replay the demo's EE-frame deltas open loop from the pose reached, with its gripper.

    Uses `plan.demo_id` when an alignment phase retrieved one (Ret-Ret); otherwise `retrieval`
    (a RetrievalStep, for BC-Ret) retrieves the demo from the current observation.
    control_hz: the robot's control rate; when it differs from the demo's `rate_hz` the demo is re-timed
    so that one `act` is one control period (None: replay one demo sample per step).
    limits: the speed and acceleration limits (a SafetyLimits) the replay keeps within, slowing down where
    the demo is faster (`mt3.policies.retiming`; the demo's own timing elsewhere); None: the demo's timing
    throughout (the safety monitor stops a step that breaks its limits).
    """

    def __init__(self, store: Any, *, retrieval: RetrievalStep | None = None, demos: DemoCache | None = None,
                 control_hz: float | None = None, limits: SafetyLimits | None = SafetyLimits()):
        if control_hz is not None and not control_hz > 0:
            raise ConfigError(f"control_hz must be a positive rate in Hz, got {control_hz}")
        self.control_hz, self.limits = control_hz, limits
        self.store = store
        self.retrieval = retrieval
        self.demos = demos or (retrieval.demos if retrieval is not None else DemoCache(store))
        self._targets = np.zeros((0, 4, 4))
        self._gripper = np.zeros(0)
        self._i = 0
        self._motion: tuple[Demo, tuple[np.ndarray, np.ndarray, float, int]] | None = None   # the last demo's

    def reset(self, observation: Observation, command: str, plan: Plan) -> None:
        if plan.demo_id is not None:
            demo = self.demos.get(plan.demo_id)
        elif self.retrieval is not None:
            demo = self.retrieval.run(observation, command, plan)
        else:
            raise RetrievalFailed("ReplayInteraction needs plan.demo_id from a retrieval alignment phase, "
                                  "or a RetrievalStep to retrieve the demo itself")
        T_demo, gripper, _, slowed = self._demo_motion(demo)
        T_start = np.asarray(observation.T_world_ee, dtype=np.float64)
        self._targets = replay_targets(T_start, ee_frame_deltas(T_demo))
        self._gripper = gripper
        self._i = 1
        plan.extras["replay_start"] = T_start.tolist()
        plan.extras["replay_steps"] = int(len(self._targets) - 1)
        plan.extras["replay_slowed_steps"] = int(slowed)

    def _demo_motion(self, demo: Demo) -> tuple[np.ndarray, np.ndarray, float, int]:
        """The demo's T_world_ee (N, 4, 4) and gripper (N,), re-timed at control_hz if that differs and
        slowed where it breaks `limits`; the rate; the samples the slowing added. Kept for the last demo:
        vetting the plan (`planned_motion`) and the replay (`reset`) read the same one."""
        if self._motion is not None and self._motion[0] is demo:
            return self._motion[1]
        T_demo, gripper, rate = demo.T_world_ee, np.asarray(demo.gripper, dtype=np.float64), demo.rate_hz
        if self.control_hz is not None and abs(self.control_hz - demo.rate_hz) > 1e-9:
            T_demo, gripper = resample_trajectory(T_demo, gripper, demo.timestamps, self.control_hz)
            rate = self.control_hz
        n = len(T_demo)
        if self.limits is not None:
            T_demo, gripper = retime_within_limits(T_demo, gripper, rate, self.limits)
        self._motion = demo, (T_demo, gripper, rate, len(T_demo) - n)
        return self._motion[1]

    def planned_motion(self, plan: Plan) -> OpenLoopMotion | None:
        """What this replay will do once the alignment pose is reached: the demo moved with the object,
        `T_delta @ T_i`; None when no retrieval alignment estimated `T_delta` (BC-Ret aligns by BC)."""
        if plan.T_delta is None or plan.demo_id is None:
            return None
        T_demo, gripper, rate, _ = self._demo_motion(self.demos.get(plan.demo_id))
        return OpenLoopMotion(transfer_trajectory(plan.T_delta, T_demo), gripper, rate)

    def act(self, observation: Observation) -> Action | None:
        """The next replay target with the demo's gripper state at that step; done=True on the last."""
        if self._i >= len(self._targets):
            return None
        i = self._i
        self._i += 1
        return Action(self._targets[i].copy(), float(self._gripper[i]), "servo", done=i == len(self._targets) - 1)
