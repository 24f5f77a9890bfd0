"""MT3 (Ret-Ret): retrieval-based alignment then retrieval-based interaction, retrieving once."""
from __future__ import annotations

from typing import Any

from mt3.policies.base import PhasedPolicy, require_components
from mt3.policies.retrieval_phases import ReplayInteraction, RetrievalAlignment, DemoCache
from mt3.retrieval.hierarchical import HierarchicalRetriever
from mt3.robot.safety import SafetyLimits


def make_mt3_policy(store: Any, *, checkpoint: Any = None, encoder: Any = None, estimator: Any = None,
                    segmenter: Any = None, recognizer: Any = None, camera_check: Any = None, k: int = 5,
                    control_hz: float | None = None, verify_top: int = 3,
                    motion_limits: SafetyLimits | None = SafetyLimits(), **matcher_options: Any) -> PhasedPolicy:
    """The MT3 policy over `store` with the given components (`mt3.api.default_components` chooses
    defaults; the policy layer does not).

    checkpoint: unused (MT3 trains nothing per task); accepted for the shared factory signature.
    k: top-k kept in the Plan. control_hz: robot control rate for the replay (None: the demo's rate).
    verify_top: demos of the top-k tried in turn when the pose estimator refuses one (1 = the paper's MT3).
    recognizer: the shape check of the segmented object (`RetrievalStep`; None: none).
    camera_check: the camera drift check against the retrieved demo's scene (`RetrievalStep`; None: none).
    motion_limits: the speed and acceleration limits the replay keeps within, slowed down where the demo
    is faster (`ReplayInteraction`; the safety monitor's defaults); None: the demo's timing throughout.
    matcher_options: SkillMatcher options (threshold, margin, embedder).
    """
    del checkpoint
    require_components(encoder=encoder, estimator=estimator, segmenter=segmenter)
    demos = DemoCache(store)
    retriever = HierarchicalRetriever(store, encoder, **matcher_options)
    alignment = RetrievalAlignment(store, segmenter=segmenter, encoder=encoder, estimator=estimator,
                                   retriever=retriever, k=k, demos=demos, verify_top=verify_top,
                                   recognizer=recognizer, camera_check=camera_check)
    replay = ReplayInteraction(store, demos=demos, control_hz=control_hz, limits=motion_limits)
    return PhasedPolicy("mt3", alignment, replay, closed_loop=False)
