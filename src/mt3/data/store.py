"""DemoStore: demonstrations in an embedded LanceDB database inside one directory (no server).

Layout: `<path>/mt3_store.json` (format name + schema version) and `<path>/db/` (LanceDB, table
"demos", one complete demo per row, see `mt3.data.schema`). Each `add` is one LanceDB commit of one
complete row, so a crash mid-add leaves the previous version intact; concurrent appends from several
processes are merged by LanceDB's optimistic commits (retried here on conflict).

Search keeps an in-memory mirror of (id, skill, unit embedding) that reloads only when the table
version changes (one cheap manifest check per call), and ranks by cosine similarity in numpy.

Integrity (`mt3.data.integrity`): after each commit the data files are sealed with their CRC32 in
`<path>/checksums/`; each newly seen version's files are checked against their manifest sizes and
seals, and a damaged file raises a StoreError naming it and `mt3 demos repair --store PATH`
(`mt3.data.repair.repair_store`).
"""
from __future__ import annotations

import json
import os
import time
import uuid
import warnings
from collections.abc import Callable, Iterator, Sequence
from datetime import timedelta
from pathlib import Path
from typing import Any, TypeVar

import lancedb
import numpy as np
import pyarrow as pa

from mt3.data import codec, schema
from mt3.data.demo import Demo, points_or_raise, utc_now_iso
from mt3.data.integrity import IntegrityChecker, damage_error, manifest_files, repair_hint, schema_problem
from mt3.data.mirror import EmbeddingMirror
from mt3.errors import DemoNotFound, MT3Error, StoreError, StoreVersionError

MANIFEST = "mt3_store.json"
FORMAT = "mt3-demo-store"
TABLE = "demos"
_DB_DIR = "db"
FRAGMENT_ROWS = 256  # compacted fragments stop growing here (~25-40 MB of demos), bounding rewrite cost
AUTO_CLEANUP_AGE = timedelta(seconds=30)  # versions younger than this survive auto-compaction (live readers)
_T = TypeVar("_T")


class DemoStore:
    """Demos in a LanceDB directory. `path` is created when missing unless `create=False`.

    rgb_format: "jpeg" (default, ~50 KB at 640x480, lossy) or "png" (lossless); voxel_size: metres for
    the stored object cloud (`points(id)`); the encoder of each row is recorded by name.
    auto_compact_every: after this many commits by this handle, merge small LanceDB fragments and drop
    versions older than 30 s (None: never; call `compact()` yourself).
    """

    def __init__(self, path: str | os.PathLike, create: bool = True, *, rgb_format: str = "jpeg",
                 jpeg_quality: int = 90, voxel_size: float = 0.005, auto_compact_every: int | None = 64):
        if rgb_format not in ("jpeg", "png"):
            raise StoreError(f"rgb_format must be 'jpeg' or 'png', got {rgb_format!r}")
        if not 1 <= int(jpeg_quality) <= 100 or not voxel_size > 0:
            raise StoreError(f"need 1 <= jpeg_quality <= 100 and voxel_size > 0, got {jpeg_quality}, {voxel_size}")
        if auto_compact_every is not None and int(auto_compact_every) < 1:
            raise StoreError(f"auto_compact_every must be >= 1 or None, got {auto_compact_every}")
        self.path = Path(path)
        self.rgb_format, self.jpeg_quality, self.voxel_size = rgb_format, int(jpeg_quality), float(voxel_size)
        self.auto_compact_every = None if auto_compact_every is None else int(auto_compact_every)
        self._commits_since_compact = 0
        if self.path.exists() and not self.path.is_dir():
            raise StoreError(f"{self.path} is a file, not a DemoStore directory")
        if not (self.path / MANIFEST).exists():
            if not create:
                raise StoreError(f"{self.path} is not a DemoStore (no {MANIFEST}); pass create=True to make one")
            self._initialise()
        self.manifest = self._read_manifest()
        self._integrity = IntegrityChecker(self.path, table_dir(self.path))
        self._table = self._open_table()
        self._mirror = EmbeddingMirror()
        self._integrity.check(self.version, crc=False)  # sizes only; reads CRC-check each file once

    # ------------------------------------------------------------------ opening
    def _initialise(self) -> None:
        own = {_DB_DIR, MANIFEST}
        if self.path.exists():
            foreign = [p.name for p in self.path.iterdir() if p.name not in own and not p.name.startswith(f".{MANIFEST}")]
            if foreign:
                raise StoreError(f"{self.path} is not a DemoStore (no {MANIFEST}) and is not empty "
                                 f"(has {sorted(foreign)[:5]}); choose an empty or new directory")
        self.path.mkdir(parents=True, exist_ok=True)
        db = self._connect()
        if TABLE not in self._table_names(db):
            try:
                db.create_table(TABLE, schema=schema.SCHEMA, exist_ok=True)
            except Exception as exc:  # another process may have created it a moment earlier
                if TABLE not in self._table_names(db):
                    raise StoreError(f"{self.path}: cannot create the demos table ({exc})") from exc
        manifest = {"format": FORMAT, "schema_version": schema.SCHEMA_VERSION, "table": TABLE, "created_at": utc_now_iso()}
        tmp = self.path / f".{MANIFEST}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
        tmp.write_text(json.dumps(manifest, indent=2))
        try:
            os.link(tmp, self.path / MANIFEST)  # atomic and never overwrites a concurrent creator's manifest
        except FileExistsError:
            pass
        finally:
            tmp.unlink()

    def _read_manifest(self) -> dict[str, Any]:
        where = self.path / MANIFEST
        try:
            manifest = json.loads(where.read_text())
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise StoreError(f"{where} is unreadable or corrupted ({exc}); run `mt3 demos repair --store {self.path}` "
                             "to rewrite it from the table (or restore it from a backup)") from exc
        if not isinstance(manifest, dict) or manifest.get("format") != FORMAT:
            raise StoreError(f"{where} is not a DemoStore manifest (format {manifest.get('format') if isinstance(manifest, dict) else None!r}, "
                             f"expected {FORMAT!r})")
        version = manifest.get("schema_version")
        if not isinstance(version, int) or isinstance(version, bool) or version < 1:
            raise StoreVersionError(f"{self.path} has unknown schema version {version!r}; this mt3 reads version "
                                    f"{schema.SCHEMA_VERSION}")
        if version > schema.SCHEMA_VERSION:
            raise StoreVersionError(f"{self.path} was written with schema version {version}, newer than this mt3's "
                                    f"{schema.SCHEMA_VERSION}; upgrade mt3 to open it")
        return manifest

    def _open_table(self) -> Any:
        try:
            table = self._connect().open_table(TABLE)
            fields = table.schema
        except Exception as exc:
            problems = self._integrity.full_check()
            if not problems and (versions := manifest_files(self._integrity.table_dir)):
                problems = [f"LanceDB cannot load the newest manifest {versions[max(versions)]} "
                            f"({type(exc).__name__}: {exc})"]
            if problems:
                raise damage_error(self.path, problems) from exc
            raise StoreError(f"{self.path}: cannot open the LanceDB table {TABLE!r} ({type(exc).__name__}: {exc}); "
                             "the store is corrupted or incomplete") from exc
        versions = manifest_files(self._integrity.table_dir)
        newest = versions[max(versions)] if versions else self._integrity.table_dir
        if (problem := schema_problem(fields)) is not None:
            raise damage_error(self.path, [f"the newest manifest {newest} does not hold the demo table's schema: {problem}"])
        table_version = (fields.metadata or {}).get(schema.VERSION_KEY, b"?").decode()
        if table_version != str(self.manifest["schema_version"]):
            raise StoreVersionError(f"{self.path}: table schema version {table_version!r} does not match the manifest's "
                                    f"{self.manifest['schema_version']}; if no other mt3 version wrote to this store, "
                                    f"its newest manifest {newest} is damaged: {repair_hint(self.path)}")
        return table

    def _connect(self) -> Any:
        try:  # interval 0: every read checks for commits made by other processes
            return lancedb.connect(str(self.path / _DB_DIR), read_consistency_interval=timedelta(0))
        except Exception as exc:
            raise StoreError(f"{self.path}: cannot open the LanceDB database ({exc})") from exc

    @staticmethod
    def _table_names(db: Any) -> list[str]:
        listing = db.list_tables()
        return list(getattr(listing, "tables", listing))

    # ------------------------------------------------------------------ writing
    def add(self, demo: Demo, embedding: np.ndarray | None = None, encoder: Any = None) -> str:
        """Store `demo` atomically and return its id.

        encoder: a GeometryEncoder (its `name` is recorded; it computes the embedding from the demo's
        object cloud when `embedding` is None) or an encoder name string.
        """
        return self.add_many([demo], None if embedding is None else [embedding], encoder)[0]

    def add_many(self, demos: Sequence[Demo], embeddings: Sequence[np.ndarray] | np.ndarray | None = None,
                 encoder: Any = None) -> list[str]:
        """Store several demos in one atomic commit (all or none); returns their ids in order."""
        if embeddings is not None and len(embeddings) != len(demos):
            raise StoreError(f"got {len(embeddings)} embeddings for {len(demos)} demos")
        encoder_name = self._encoder_name(encoder)
        rows = []
        for i, demo in enumerate(demos):
            if not isinstance(demo, Demo):
                raise StoreError(f"add expects mt3.data.Demo objects, got {type(demo).__name__}")
            demo.validate()
            points = points_or_raise(demo, self.voxel_size)
            emb = None if embeddings is None else embeddings[i]
            if emb is None and encoder is not None:
                if isinstance(encoder, str):
                    raise StoreError(f"encoder {encoder!r} is only a name; pass the encoder object to compute "
                                     "embeddings, or pass the embedding")
                emb = encoder.encode(points)
            emb = None if emb is None else schema.check_embedding(emb)
            dim = getattr(encoder, "dim", None)
            if emb is not None and isinstance(dim, int) and emb.shape[0] != dim:
                raise StoreError(f"embedding has dim {emb.shape[0]} but encoder {encoder_name!r} has dim {dim}")
            rows.append(schema.demo_to_row(demo, uuid.uuid4().hex, points, emb, encoder_name,
                                           self.rgb_format, self.jpeg_quality))
        if not rows:
            return []
        table = schema.rows_to_table(rows)
        ids = [row["id"] for row in rows]
        self._write(lambda: self._table.add(table), done=lambda: self._count(f"id = '{ids[0]}'") > 0)
        self._after_commit()
        return ids

    def remove(self, demo_id: str) -> None:
        """Delete one demo; raises DemoNotFound if it is not stored."""
        where = _id_filter(demo_id)
        if self._count(where) == 0:
            raise DemoNotFound(f"no demo {demo_id!r} in {self.path}")
        self._write(lambda: self._table.delete(where))
        self._after_commit()

    def reembed(self, encoder: Any, batch_size: int = 256) -> int:
        """Recompute every row's embedding with `encoder` from its stored cloud, in one commit; returns the count."""
        if isinstance(encoder, str) or not hasattr(encoder, "encode"):
            raise StoreError("reembed needs a GeometryEncoder object with encode(points_world) and a name")
        ids, embs = [], []
        for batch in self._scan(["id", "points", "n_points"], batch_size):
            for row in batch:
                points = codec.decode_array(row["points"], "<f4", (row["n_points"], 3), "points")
                ids.append(row["id"])
                embs.append(schema.check_embedding(encoder.encode(points)).tolist())
        if not ids:
            return 0
        update = pa.table({"id": ids, "encoder": [encoder.name] * len(ids),
                           "embedding": pa.array(embs, type=pa.list_(pa.float32()))})
        self._write(lambda: self._table.merge_insert("id").when_matched_update_all().execute(update))
        self._seal()
        return len(ids)

    def compact(self, older_than: timedelta = timedelta(0)) -> dict[str, int]:
        """Merge small files and drop versions older than `older_than`; returns bytes/files before and after.

        With the default (drop every old version) run it only while no other process uses the store.
        """
        before = disk_usage(self.path)
        self._optimize(older_than)
        after = disk_usage(self.path)
        return {"bytes_before": before[0], "files_before": before[1], "bytes_after": after[0], "files_after": after[1]}

    def _optimize(self, older_than: timedelta) -> None:
        options = {"target_rows_per_fragment": FRAGMENT_ROWS}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)
            self._write(lambda: self._table.optimize(cleanup_older_than=older_than, compaction_options=options))
        self._commits_since_compact = 0
        self._seal()
        self._integrity.prune_seals()

    def _after_commit(self) -> None:
        """Every `auto_compact_every` commits, compact and drop versions older than AUTO_CLEANUP_AGE.

        Each LanceDB commit writes a manifest listing every fragment, so without this a store grown by
        single adds uses O(n^2) bytes (measured: 1,500 adds of tiny demos -> 151 MB, 0.4 MB compacted).
        """
        self._seal()
        self._commits_since_compact += 1
        if self.auto_compact_every is None or self._commits_since_compact < self.auto_compact_every:
            return
        try:
            self._optimize(AUTO_CLEANUP_AGE)
        except StoreError as exc:  # the data is committed; only housekeeping failed
            warnings.warn(f"DemoStore auto-compaction failed, will retry after more commits: {exc}", stacklevel=3)

    def _seal(self) -> None:
        """Seal the new data files of the current version (a failure only warns: the data is committed)."""
        try:
            self._integrity.seal(self.version)
        except (StoreError, OSError) as exc:
            warnings.warn(f"DemoStore could not seal new data files with their checksums: {exc}", stacklevel=3)

    def _write(self, op: Callable[[], _T], done: Callable[[], bool] | None = None, tries: int = 8) -> _T:
        """Run a LanceDB write, retrying commit conflicts with backoff (skipping the retry if `done()`)."""
        for attempt in range(tries):
            try:
                return op()
            except Exception as exc:
                if isinstance(exc, MT3Error):
                    raise
                retry = "conflict" in str(exc).lower() or "retry" in str(exc).lower()
                if not retry or attempt == tries - 1:
                    self._raise_damage(exc)
                    raise StoreError(f"{self.path}: write failed ({type(exc).__name__}: {exc})") from exc
                time.sleep(0.005 * 2 ** attempt)
                if done is not None and done():
                    return None  # type: ignore[return-value]
        raise AssertionError("unreachable")

    @staticmethod
    def _encoder_name(encoder: Any) -> str | None:
        if encoder is None or isinstance(encoder, str):
            return encoder
        name = getattr(encoder, "name", None)
        if not isinstance(name, str) or not name:
            raise StoreError(f"encoder {encoder!r} has no `name` string to record")
        return name

    # ------------------------------------------------------------------ reading
    def get(self, demo_id: str) -> Demo:
        """The stored demo (RGB exact for PNG, depth within 0.5 mm, everything else exact)."""
        return schema.row_to_demo(self._row(demo_id, schema.DEMO_COLUMNS))

    def points(self, demo_id: str) -> np.ndarray:
        """(M, 3) float32 stored object cloud, world frame, downsampled at `voxel_size`."""
        row = self._row(demo_id, ["id", "points", "n_points"])
        return codec.decode_array(row["points"], "<f4", (row["n_points"], 3), "points")

    def clouds(self, batch_size: int = 256) -> Iterator[np.ndarray]:
        """Every stored object cloud ((M, 3) float32, world frame), in storage order."""
        for batch in self._scan(["points", "n_points"], batch_size):
            for row in batch:
                yield codec.decode_array(row["points"], "<f4", (row["n_points"], 3), "points")

    def encoder_names(self) -> set[str | None]:
        """The distinct encoder names of the stored embeddings (None: rows stored without one)."""
        return {row["encoder"] for batch in self._scan(["encoder"], 1024) for row in batch}

    def embedding(self, demo_id: str) -> np.ndarray | None:
        """The stored (D,) float32 embedding (not normalised), or None if the demo has none."""
        emb = self._row(demo_id, ["id", "embedding"])["embedding"]
        return None if emb is None else np.asarray(emb, dtype=np.float32)

    def encoder(self, demo_id: str) -> str | None:
        """Name of the encoder that made the demo's embedding."""
        return self._row(demo_id, ["id", "encoder"])["encoder"]

    def list(self, skill: str | None = None) -> list[str]:
        """Ids of all demos, or of one micro skill's demos, in storage order."""
        return self._fresh_mirror().ids(skill)

    def skills(self) -> list[str]:
        """Sorted distinct micro skills in the store."""
        return self._fresh_mirror().skills()

    def info(self, demo_id: str) -> dict[str, Any]:
        """A demo's id, skill, description and object name, without decoding its images or trajectory."""
        return self._row(demo_id, ["id", "skill", "description", "object_name"])

    def descriptions(self) -> dict[str, list[str]]:
        """{micro skill: the distinct descriptions its demos were recorded with}, one scan of two columns."""
        out: dict[str, list[str]] = {}
        for rows in self._scan(["skill", "description"], 1024):
            for row in rows:
                texts = out.setdefault(row["skill"], [])
                if row["description"] not in texts:
                    texts.append(row["description"])
        return out

    def search(self, embedding: np.ndarray, skill: str | None = None, k: int = 5) -> list[tuple[str, float]]:
        """Up to k (id, cosine similarity) of the demos (of `skill` if given) nearest `embedding`, best first.

        Demos stored without an embedding are skipped; an unknown skill gives [].
        """
        query = schema.check_embedding(embedding, "search embedding")
        if int(k) < 1:
            raise StoreError(f"k must be >= 1, got {k}")
        return self._fresh_mirror().search(query, skill, int(k))

    def __len__(self) -> int:
        return self._count(None)

    def __contains__(self, demo_id: object) -> bool:
        return isinstance(demo_id, str) and self._count(_id_filter(demo_id)) > 0

    def __repr__(self) -> str:
        return f"DemoStore({str(self.path)!r}, {len(self)} demos)"

    def stats(self) -> dict[str, Any]:
        """rows, fragments (LanceDB files of the current version), version, and bytes/files on disk."""
        lance = self._read(self._table.stats)
        size, files = disk_usage(self.path)
        return {"rows": int(lance["num_rows"]), "fragments": int(lance["fragment_stats"]["num_fragments"]),
                "version": self.version, "bytes_on_disk": size, "files_on_disk": files,
                "schema_version": self.manifest["schema_version"]}

    @property
    def version(self) -> int:
        """The LanceDB table version (one more per commit, including other processes')."""
        return self._read(lambda: self._table.version)

    def _verify(self) -> None:
        """Check the files of the current version once per version (StoreError naming damaged files)."""
        self._integrity.check(self.version)

    def _fresh_mirror(self) -> EmbeddingMirror:
        version = self.version
        self._integrity.check(version)
        if self._mirror.version != version:
            self._mirror.load(version, self._read(
                lambda: self._table.search().select(schema.INDEX_COLUMNS).limit(None).to_arrow()))
        return self._mirror

    def _row(self, demo_id: str, columns: list[str]) -> dict[str, Any]:
        where = _id_filter(demo_id)
        self._verify()
        rows = self._read(lambda: self._table.search().where(where).select(columns).limit(1).to_arrow().to_pylist())
        if not rows:
            raise DemoNotFound(f"no demo {demo_id!r} in {self.path}; see DemoStore.list()")
        return rows[0]

    def _scan(self, columns: list[str], batch_size: int) -> Iterator[list[dict[str, Any]]]:
        self._verify()
        reader = self._read(lambda: iter(self._table.search().select(columns).limit(None).to_batches(batch_size)))
        while True:
            batch = self._read(lambda: next(reader, None))
            if batch is None:
                return
            yield batch.to_pylist()

    def _count(self, where: str | None) -> int:
        return self._read(lambda: self._table.count_rows(where))

    def _read(self, op: Callable[[], _T]) -> _T:
        try:
            return op()
        except MT3Error:
            raise
        except Exception as exc:
            self._raise_damage(exc)
            raise self._read_error(exc) from exc

    def _raise_damage(self, exc: Exception) -> None:
        """After a failed LanceDB call: raise a StoreError naming the damaged files, if a full check finds any."""
        problems = self._integrity.full_check()
        if problems:
            raise damage_error(self.path, problems) from exc

    def _read_error(self, exc: Exception) -> StoreError:
        """A failed read whose data files all pass their checks: the newest manifest is the suspect."""
        versions = manifest_files(self._integrity.table_dir)
        suspect = (f"its data files pass their size and checksum checks, so if this persists the newest manifest "
                   f"{versions[max(versions)]} is damaged" if versions else "if this persists, the store is damaged")
        return StoreError(f"{self.path}: read failed ({type(exc).__name__}: {exc}); {suspect}: {repair_hint(self.path)}")


def table_dir(path: str | os.PathLike) -> Path:
    """The LanceDB table directory of the DemoStore at `path`."""
    return Path(path) / _DB_DIR / f"{TABLE}.lance"


def _id_filter(demo_id: str) -> str:
    if not isinstance(demo_id, str):
        raise DemoNotFound(f"demo ids are strings, got {type(demo_id).__name__}")
    return "id = '" + demo_id.replace("'", "''") + "'"


def disk_usage(path: str | os.PathLike) -> tuple[int, int]:
    """(bytes, files) under `path`."""
    total = files = 0
    for root, _, names in os.walk(path):
        for name in names:
            try:
                total += os.path.getsize(os.path.join(root, name))
                files += 1
            except OSError:
                pass
    return total, files
