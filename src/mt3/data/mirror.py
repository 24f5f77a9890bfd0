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
        self._ids = np.zeros(0, dtype=object)
        self._skill_codes = np.zeros(0, dtype=np.int64)
        self._skill_names: list[str] = []
        self._groups: dict[tuple[str | None, int], tuple[np.ndarray, np.ndarray]] = {}

    def load(self, version: int, table: pa.Table) -> None:
        """Replace the contents with `table` (columns id, skill, encoder, embedding)."""
        ids = table.column("id").combine_chunks().to_numpy(zero_copy_only=False)
        skill_dict = pc.dictionary_encode(table.column("skill").combine_chunks())
        skill_names = skill_dict.dictionary.to_pylist()
        skill_codes = skill_dict.indices.to_numpy(zero_copy_only=False)
        chunks = table.column("embedding").chunks  # combine_chunks() on a list column is slow; go per chunk
        lengths = np.concatenate([np.zeros(0, np.int64)] + [
            pc.fill_null(pc.list_value_length(c), 0).to_numpy(zero_copy_only=False).astype(np.int64) for c in chunks])
        flat = np.concatenate([np.zeros(0, np.float32)] + [
            c.flatten().to_numpy(zero_copy_only=False).astype(np.float32, copy=False) for c in chunks])
        groups: dict[tuple[str | None, int], tuple[np.ndarray, np.ndarray]] = {}
        dims = np.unique(lengths[lengths > 0])
        for dim in dims:
            rows = np.flatnonzero(lengths == dim)
            if len(dims) == 1 and rows.shape[0] == lengths.shape[0]:
                mat = flat.reshape(-1, dim).copy()  # the usual case: every row has one embedding of one dim
            else:
                starts = (np.cumsum(lengths) - lengths)[rows]
                mat = flat[starts[:, None] + np.arange(dim)[None, :]]
            mat /= np.linalg.norm(mat, axis=1, keepdims=True).clip(min=1e-12)
            groups[(None, int(dim))] = (ids[rows], mat)
            codes = skill_codes[rows]
            order = np.argsort(codes, kind="stable")
            bounds = np.searchsorted(codes[order], np.arange(len(skill_names) + 1))
            for code, name in enumerate(skill_names):
                sel = order[bounds[code]:bounds[code + 1]]
                if sel.shape[0]:
                    groups[(name, int(dim))] = (ids[rows][sel], np.ascontiguousarray(mat[sel]))
        self._ids = ids
        self._skill_codes, self._skill_names = skill_codes, skill_names
        self._groups = groups
        self.version = version

    def ids(self, skill: str | None = None) -> list[str]:
        if skill is None:
            return self._ids.tolist()
        if skill not in self._skill_names:
            return []
        return self._ids[self._skill_codes == self._skill_names.index(skill)].tolist()

    def skills(self) -> list[str]:
        return sorted(self._skill_names)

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
