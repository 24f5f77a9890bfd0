"""Hierarchical retrieval (paper, Methods): language picks the micro skill, geometry picks the demo.

Stage 1: the command is matched to a micro skill (`SkillMatcher` over the store's skills), which
selects every demo of that skill. Stage 2: among those, the demo whose object embedding (shape and
pose, from a `GeometryEncoder`) has the highest cosine similarity to the live object's embedding.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from mt3.errors import ConfigError, RetrievalFailed
from mt3.retrieval.language import Match, SkillMatcher


@dataclass
class Retrieval:
    """The retrieved demo: id, cosine score, top-k (id, score) best first, skill, object noun, live embedding."""

    demo_id: str
    score: float
    topk: list[tuple[str, float]]
    skill: str
    object_name: str
    embedding: np.ndarray
    match: Match | None = None


class HierarchicalRetriever:
    """Language-then-geometry retrieval over a `DemoStore` with one `GeometryEncoder`.

    matcher_options: passed to `SkillMatcher` (threshold, margin, embedder). The matcher is rebuilt
    whenever the store's set of skills changes, so demos added later are found.
    """

    def __init__(self, store: Any, encoder: Any, **matcher_options: Any):
        self.store = store
        self.encoder = encoder
        self.matcher_options = matcher_options
        self._matcher: SkillMatcher | None = None
        self._skills: tuple[str, ...] = ()
        self._object_names: dict[str, tuple[str, str]] = {}  # skill -> (first demo id, its object noun)

    @property
    def matcher(self) -> SkillMatcher:
        """The SkillMatcher over the store's current skills."""
        skills = tuple(sorted(self.store.skills()))
        if self._matcher is None or skills != self._skills:
            nouns = {skill: self.object_name(skill) for skill in skills}
            said = self.store.descriptions() if callable(getattr(self.store, "descriptions", None)) else None
            self._matcher = SkillMatcher(skills, nouns=nouns, **{"descriptions": said, **self.matcher_options})
            self._skills = skills
        return self._matcher

    def match(self, command_or_skill: str) -> Match:
        """The micro skill meant by the command (raises UnknownSkillError with suggestions)."""
        matcher = self.matcher
        if not matcher.skills:
            raise RetrievalFailed("the demo store is empty; add demonstrations with MT3.add_demo(demo) first")
        return matcher.match(command_or_skill)

    def object_name(self, skill: str) -> str:
        """The target object noun of `skill`: the `object_name` of its first stored demo (cached per skill)."""
        ids = self.store.list(skill=skill)
        if not ids:
            raise RetrievalFailed(f"no demo of micro skill {skill!r} in the store; record one first")
        cached = self._object_names.get(skill)
        if cached is None or cached[0] != ids[0]:
            cached = (ids[0], self._demo_object_name(ids[0]))
            self._object_names[skill] = cached
        return cached[1]

    def _demo_object_name(self, demo_id: str) -> str:
        info = getattr(self.store, "info", None)  # a cheap metadata read, when the store offers one
        if callable(info):
            return str(info(demo_id)["object_name"])
        return self.store.get(demo_id).object_name

    def rank(self, skill: str, embedding: np.ndarray, k: int = 5) -> list[tuple[str, float]]:
        """Top-k (demo id, cosine) among the demos of `skill`, best first; RetrievalFailed if none."""
        if k < 1:
            raise ConfigError(f"k must be >= 1, got {k}")
        topk = [(str(i), float(s)) for i, s in self.store.search(np.asarray(embedding, np.float32), skill=skill, k=k)]
        if not topk:
            raise RetrievalFailed(
                f"no demo of micro skill {skill!r} with a {getattr(self.encoder, 'name', '')!r} embedding in the store; "
                "record a demo of it or re-embed the store with this encoder (DemoStore.reembed)"
            )
        return topk

    def retrieve(self, command_or_skill: str, points_live_world: np.ndarray, k: int = 5) -> Retrieval:
        """Match the skill, embed the live object cloud (N, 3) world frame, return the best demo of that skill."""
        match = self.match(command_or_skill)
        embedding = self.encoder.encode(points_live_world)
        topk = self.rank(match.skill, embedding, k)
        demo_id, score = topk[0]
        return Retrieval(demo_id, score, topk, match.skill, self._demo_object_name(demo_id), embedding, match)
