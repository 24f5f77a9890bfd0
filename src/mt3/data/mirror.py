"""In-memory mirror of a DemoStore's (id, skill, unit embedding) columns for fast filtered cosine search.

The store reloads it when the LanceDB table version changes. Rows are grouped by (skill, dim) into
contiguous float32 matrices, so a skill-filtered search is one matrix-vector product plus a top-k.
"""
from __future__ import annotations

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from mt3.errors import StoreError


class EmbeddingMirror:
    """Unit embeddings grouped by skill. `version` is the table version it was loaded from (-1: never)."""

    def __init__(self) -> None:
        self.version = -1
        self._ids: list[str] = []
        self._skill_of: list[str] = []
        self._groups: dict[tuple[str | None, int], tuple[np.ndarray, np.ndarray]] = {}

    def load(self, version: int, table: pa.Table) -> None:
        """Replace the contents with `table` (columns id, skill, encoder, embedding)."""
        ids = table.column("id").to_pylist()
        skills = table.column("skill").to_pylist()
        emb_col = table.column("embedding").combine_chunks()
        lengths = pc.fill_null(pc.list_value_length(emb_col), 0).to_numpy(zero_copy_only=False).astype(np.int64)
        flat = emb_col.flatten().to_numpy(zero_copy_only=False).astype(np.float32, copy=False)
        offsets = np.concatenate([[0], np.cumsum(lengths)])
        ids_arr = np.asarray(ids, dtype=object)
        skills_arr = np.asarray(skills, dtype=object)
        groups: dict[tuple[str | None, int], tuple[np.ndarray, np.ndarray]] = {}
        for dim in np.unique(lengths[lengths > 0]):
            rows = np.flatnonzero(lengths == dim)
            starts = offsets[rows]
            mat = flat[starts[:, None] + np.arange(dim)[None, :]]
            mat /= np.linalg.norm(mat, axis=1, keepdims=True).clip(min=1e-12)
            groups[(None, int(dim))] = (ids_arr[rows], mat)
            row_skills = skills_arr[rows]
            for skill in set(row_skills.tolist()):
                sel = row_skills == skill
                groups[(skill, int(dim))] = (ids_arr[rows][sel], np.ascontiguousarray(mat[sel]))
        self._ids, self._skill_of = ids, skills
        self._groups = groups
        self.version = version

    def ids(self, skill: str | None = None) -> list[str]:
        if skill is None:
            return list(self._ids)
        return [i for i, s in zip(self._ids, self._skill_of) if s == skill]

    def skills(self) -> list[str]:
        return sorted(set(self._skill_of))

    def search(self, query: np.ndarray, skill: str | None, k: int) -> list[tuple[str, float]]:
        """Top-k (id, cosine) among rows of `skill` (all if None) whose embedding has the query's dim."""
        group = self._groups.get((skill, int(query.shape[0])))
        if group is None:
            other = sorted({d for (s, d) in self._groups if s == skill})
            if other:
                raise StoreError(f"search embedding has dim {query.shape[0]} but the stored embeddings"
                                 f"{'' if skill is None else ' of ' + repr(skill)} have dim {other}; embed the query "
                                 "with the store's encoder or call DemoStore.reembed(encoder)")
            return []
        ids, mat = group
        scores = mat @ (query / np.linalg.norm(query))
        k = min(k, scores.shape[0])
        top = np.argpartition(-scores, k - 1)[:k] if k < scores.shape[0] else np.arange(scores.shape[0])
        top = top[np.argsort(-scores[top], kind="stable")]
        return [(str(ids[i]), float(scores[i])) for i in top]
