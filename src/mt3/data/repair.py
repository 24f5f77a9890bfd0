"""Repair a damaged DemoStore: restore the newest intact LanceDB version and keep every readable demo.

`repair_store(path)` (the `mt3 demos repair --store PATH` command):
1. moves unreadable manifests (`db/demos.lance/_versions/*.manifest`) and an unreadable
   `mt3_store.json` to `<path>/quarantine/<UTC time>-<id>/` (a fresh mt3_store.json is written from
   the table's schema version);
2. checks each fragment of the newest version: its data files against the manifest's sizes and the
   CRC32 seals, and its rows as read back by LanceDB (decoded into Demos when a file has no seal);
3. when a fragment is damaged: restores the newest version whose fragments are all intact
   (`table.restore`, which commits a copy of it as a new version; the damaged versions stay in the
   history, unreferenced), re-adds the rows of the newest version's intact fragments that the
   restored version lacks, and moves the damaged data files (with their seals) to the quarantine folder.
Nothing is deleted. Run it while no other process writes to the store. Demos removed after the
restored version come back (their removal lived only in the damaged versions).
"""
from __future__ import annotations

import json
import os
import uuid
from dataclasses import dataclass, field
from datetime import datetime, timedelta, timezone
from pathlib import Path
from typing import Any

import lancedb
import pyarrow as pa

from mt3.data import codec, schema
from mt3.data.demo import utc_now_iso
from mt3.data.integrity import (SEALS_DIR, Fragment, IntegrityChecker, file_damage, manifest_file, manifest_files,
                                read_manifest, read_seal, schema_problem)
from mt3.data.store import _DB_DIR, FORMAT, MANIFEST, TABLE, DemoStore, table_dir
from mt3.errors import StoreError

QUARANTINE = "quarantine"
_MAX_REFUSED = 3  # newest manifests that LanceDB refuses, moved aside before deciding they are not the cause


@dataclass
class RepairReport:
    """What `repair_store` found and did. `restored_version` is None when no fragment was damaged."""

    store: Path
    latest_version: int
    restored_version: int | None
    version: int
    rows: int
    salvaged: int = 0
    lost: int = 0
    damage: list[str] = field(default_factory=list)
    quarantined: list[Path] = field(default_factory=list)

    @property
    def repaired(self) -> bool:
        return self.restored_version is not None or bool(self.quarantined)

    def summary(self) -> str:
        """A few lines for people: what was damaged, what was restored, what moved where."""
        if not self.repaired:
            return f"{self.store}: nothing to repair; version {self.version} with {self.rows} demos reads back intact"
        lines = [f"{self.store}: damaged: {problem}" for problem in self.damage]
        if self.restored_version is None:
            lines.append(f"version {self.version} ({self.rows} demos) reads back intact and is the current one")
        else:
            lines.append(f"restored version {self.restored_version} of {self.latest_version} as version {self.version}: "
                         f"{self.rows} demos ({self.salvaged} re-added from intact fragments of version "
                         f"{self.latest_version}, {self.lost} of its demos lost)")
        lines += [f"quarantined {p}" for p in self.quarantined]
        return "\n".join(lines)


def repair_store(path: str | os.PathLike) -> RepairReport:
    """Make the store at `path` read back cleanly again (see the module docstring); StoreError if no version is intact."""
    store = Path(path)
    tdir = table_dir(store)
    manifests = manifest_files(tdir)
    if not manifests:
        raise StoreError(f"{store} has no LanceDB table versions in {tdir / '_versions'}; it is not a DemoStore "
                         "(nothing to repair)")
    quarantine = _Quarantine(store)
    damage: list[str] = []
    readable: dict[int, list[Fragment]] = {}
    for version, manifest in sorted(manifests.items()):
        try:
            readable[version] = read_manifest(manifest)
        except StoreError as exc:
            damage.append(str(exc))
    if not readable:
        raise StoreError(f"{store}: every table manifest is damaged ({'; '.join(damage)[:1000]}); no version can "
                         "be restored (nothing was moved), restore the store from a backup")
    for version in sorted(set(manifests) - set(readable)):
        quarantine.move(manifests[version], "_versions")
    table = _open(store, readable, manifests, quarantine, damage)
    _repair_store_manifest(store, table, quarantine, damage)
    checker = _FragmentChecker(table, tdir, store / SEALS_DIR)
    head = max(readable)
    bad = checker.damaged(head, readable[head])
    if not bad:
        return RepairReport(store, max(manifests), None, head, table.count_rows(), damage=damage,
                            quarantined=quarantine.moved)
    damage += [reason for _, reason in bad]
    good = next((v for v in sorted(readable, reverse=True) if v < head and not checker.damaged(v, readable[v])), None)
    if good is None:
        raise StoreError(f"{store}: no intact table version: {'; '.join(damage)}; restore the store from a backup")
    table.checkout(good)
    good_ids = set(table.search().select(["id"]).limit(None).to_arrow().column("id").to_pylist())
    good_files = {f.path for frag in readable[good] for f in frag.files}
    salvage = [rows for frag, rows in checker.intact_rows(head, readable[head]) if not {f.path for f in frag.files} <= good_files]
    salvage_rows = _without_ids(salvage, good_ids)
    head_rows = _live_rows(table, head, readable[head])
    table.checkout_latest()
    table.restore(good)
    if salvage_rows.num_rows:
        table.add(salvage_rows)
    for name in sorted(checker.damaged_files - good_files):  # files that passed their checks stay
        if (tdir / "data" / name).exists():
            quarantine.move(tdir / "data" / name, "data")
            if (store / SEALS_DIR / name).exists():
                quarantine.move(store / SEALS_DIR / name, SEALS_DIR)
    IntegrityChecker(store, tdir).seal(table.version)
    final = DemoStore(store, create=False, auto_compact_every=None)
    still = checker.damaged(final.version, read_manifest(manifest_files(tdir)[final.version]))
    if still:
        raise StoreError(f"{store}: the repaired version {final.version} is still damaged: "
                         f"{'; '.join(r for _, r in still)}; restore the store from a backup")
    rows = len(final)
    return RepairReport(store, max(manifests), good, final.version, rows, salvaged=salvage_rows.num_rows,
                        lost=max(0, head_rows - rows), damage=damage, quarantined=quarantine.moved)


class _FragmentChecker:
    """Verdicts on fragments, cached by manifest record: damaged files, rows LanceDB cannot read, Demos that do
    not decode. `damaged_files` collects the data files that fail their own checks (size, CRC32, decoding)."""

    def __init__(self, table: Any, tdir: Path, seals_dir: Path):
        self.table, self.tdir, self.seals_dir = table, tdir, seals_dir
        self._verdicts: dict[bytes, str | None] = {}
        self.damaged_files: set[str] = set()

    def damaged(self, version: int, fragments: list[Fragment]) -> list[tuple[Fragment, str]]:
        """(fragment, reason) for each damaged fragment of `version`."""
        todo = [frag for frag in fragments if self._key(frag) not in self._verdicts]
        if todo:
            self.table.checkout(version)
            for frag in todo:
                self._verdicts[self._key(frag)] = self._check(frag, manifest_file(self.tdir, version))
        return [(frag, v) for frag in fragments if (v := self._verdicts[self._key(frag)]) is not None]

    def intact_rows(self, version: int, fragments: list[Fragment]) -> list[tuple[Fragment, pa.Table]]:
        """The live rows of each intact fragment of `version` (all columns)."""
        self.table.checkout(version)
        return [(frag, self._take(frag)) for frag in fragments if self._verdicts.get(self._key(frag), "") is None]

    @staticmethod
    def _key(frag: Fragment) -> bytes:
        return frag.record or repr(frag).encode()

    def _take(self, frag: Fragment) -> pa.Table:
        return self.table.take_row_ids([(frag.id << 32) + k for k in range(frag.physical_rows)]).to_arrow()

    def _check(self, frag: Fragment, manifest: Path | None) -> str | None:
        name = self.tdir / "data" / (frag.files[0].path if frag.files else f"fragment-{frag.id}")
        for f in frag.files:
            if (problem := file_damage(self.tdir, self.seals_dir, f, listed_by=manifest)) is not None:
                self.damaged_files.add(f.path)
                return problem
        sealed = all(read_seal(self.seals_dir, f.path) is not None for f in frag.files)
        try:
            rows = self._take(frag) if frag.physical_rows else None
        except Exception as exc:
            if sealed:  # the files hold the committed bytes: the manifest describes them wrongly
                return (f"{manifest} describes fragment {frag.id} so that LanceDB cannot read it "
                        f"({type(exc).__name__}: {str(exc)[:200]})")
            self.damaged_files.update(f.path for f in frag.files)
            return f"{name} cannot be read by LanceDB ({type(exc).__name__}: {str(exc)[:200]})"
        if rows is None or sealed:
            return None  # sealed: the bytes are the ones committed
        try:
            for row in rows.to_pylist():
                schema.row_to_demo(row)
                codec.decode_array(row["points"], "<f4", (row["n_points"], 3), "points")
                if row["embedding"] is not None:
                    schema.check_embedding(row["embedding"])
        except StoreError as exc:
            self.damaged_files.update(f.path for f in frag.files)
            return f"{name} holds a row that does not decode ({exc})"
        return None


def _live_rows(table: Any, version: int, fragments: list[Fragment]) -> int:
    """Rows of `version` as its manifest summary counts them (physical rows if LanceDB gives no summary)."""
    for entry in table.list_versions():
        if entry.get("version") == version and "total_rows" in (entry.get("metadata") or {}):
            return int(entry["metadata"]["total_rows"])
    return sum(frag.physical_rows for frag in fragments)


def _without_ids(tables: list[pa.Table], ids: set[str]) -> pa.Table:
    """Rows of `tables` (in SCHEMA) whose id is not in `ids`, as one table."""
    rows = [t.select(schema.SCHEMA.names).cast(schema.SCHEMA) for t in tables]
    merged = pa.concat_tables(rows) if rows else schema.SCHEMA.empty_table()
    keep = [i for i, demo_id in enumerate(merged.column("id").to_pylist()) if demo_id not in ids]
    return merged.take(pa.array(keep, type=pa.int64()))


def _open(store: Path, readable: dict[int, list[Fragment]], manifests: dict[int, Path], quarantine: _Quarantine,
          damage: list[str]) -> Any:
    """The LanceDB table at the newest version that LanceDB loads with the demo schema.

    The manifests of newer versions (damaged, although they parse here) are quarantined: those LanceDB
    refuses one by one (opening reads only the newest manifest; if the third such move does not help,
    the moved manifests go back and this raises), those with a wrong schema only once an older version
    with the right one is found.
    """
    refused: list[int] = []
    while True:
        try:
            table = lancedb.connect(str(store / _DB_DIR), read_consistency_interval=timedelta(0)).open_table(TABLE)
        except Exception as exc:
            text = f"{type(exc).__name__}: {str(exc)[:300]}"
            if len(readable) < 2 or len(refused) == _MAX_REFUSED:
                for version in refused:  # not the manifests' fault after all: undo
                    os.replace(quarantine.moved.pop(), manifests[version])
                    damage.pop()
                raise StoreError(f"{store}: LanceDB cannot open the table ({text}); restore the store from a "
                                 "backup") from exc
            refused.insert(0, max(readable))
            _reject(refused[0], f"LanceDB cannot load it ({text[:200]})", readable, manifests, quarantine, damage)
            continue
        problems: dict[int, str] = {}
        for version in sorted(readable, reverse=True):
            table.checkout(version)
            if (problem := schema_problem(table.schema)) is None:
                break
            problems[version] = problem
        else:
            raise StoreError(f"{store}: no table version holds the demo table's schema ({problems}); it is not a "
                             "DemoStore table or every version is damaged; restore the store from a backup")
        if not problems:
            table.checkout_latest()
            return table
        for version, problem in problems.items():
            _reject(version, f"it does not hold the demo table's schema: {problem}", readable, manifests, quarantine,
                    damage)


def _reject(version: int, why: str, readable: dict[int, list[Fragment]], manifests: dict[int, Path],
            quarantine: _Quarantine, damage: list[str]) -> None:
    damage.append(f"{manifests[version]}: {why}")
    quarantine.move(manifests[version], "_versions")
    del readable[version]


def _repair_store_manifest(store: Path, table: Any, quarantine: _Quarantine, damage: list[str]) -> None:
    """Replace an unreadable mt3_store.json by one written from the table's schema version."""
    where = store / MANIFEST
    try:
        manifest = json.loads(where.read_text())
        if isinstance(manifest, dict) and manifest.get("format") == FORMAT:
            return
    except (OSError, UnicodeDecodeError, json.JSONDecodeError):
        pass  # missing or unreadable: rewritten below
    version = (table.schema.metadata or {}).get(schema.VERSION_KEY)
    if version is None or not version.decode().isdigit():
        raise StoreError(f"{where} is damaged and the table records no schema version to rewrite it from; "
                         "restore the store from a backup")
    if where.exists():
        damage.append(f"{where} is not a readable DemoStore manifest")
        quarantine.move(where, "")
    else:
        damage.append(f"{where} is missing")
    where.write_text(json.dumps({"format": FORMAT, "schema_version": int(version.decode()), "table": TABLE,
                                 "created_at": utc_now_iso(), "repaired": True}, indent=2))


class _Quarantine:
    """A fresh `<store>/quarantine/<UTC time>-<id>/` folder that damaged files are moved into (same file system)."""

    def __init__(self, store: Path):
        stamp = datetime.now(timezone.utc).strftime("%Y%m%dT%H%M%SZ")
        self.dir = store / QUARANTINE / f"{stamp}-{uuid.uuid4().hex[:6]}"
        self.moved: list[Path] = []

    def move(self, path: Path, sub: str) -> None:
        dest = self.dir / sub / path.name
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(path, dest)
        self.moved.append(dest)
