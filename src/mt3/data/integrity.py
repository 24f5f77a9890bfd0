"""Integrity of a DemoStore's LanceDB table: manifests, data-file checksums and damage checks.

The table directory `<store>/db/demos.lance` holds one manifest per committed version in
`_versions/` (a protobuf listing fragments -> data files with their byte sizes) and the data files in
`data/`. LanceDB checks neither data-file sizes nor contents on read: a truncated file fails with an
error that names no file and a flipped byte usually reads back as silently wrong pixels or poses
(measured: 51 of 60 single-byte flips in a fragment of 240x320 demos). So after every commit the
writer seals the data files it can see: `<store>/checksums/<file>` holds "<crc32 hex> <bytes>".
Readers compare file sizes with the manifest and CRC32s with the seals (`IntegrityChecker`), and
raise a `StoreError` that names the damaged file and the repair command.
"""
from __future__ import annotations

import os
import re
import struct
import time
import uuid
import zlib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mt3.data import schema
from mt3.errors import StoreError

SEALS_DIR = "checksums"
_U64_MAX = 2**64 - 1
_FOOTER = struct.Struct("<QHH4s")  # manifest position, format major, minor, b"LANC"
_CHUNK = 1 << 22
_FILE_NAME = re.compile(r"[A-Za-z0-9_-][A-Za-z0-9_.-]*")  # a data file name as LanceDB writes it, no directories


@dataclass(frozen=True)
class DataFile:
    """One data file of a fragment: `path` relative to `data/`, `size` in bytes (None: not recorded)."""

    path: str
    size: int | None


@dataclass(frozen=True)
class Fragment:
    """A LanceDB fragment: `physical_rows` rows (deleted ones included) stored in `files`; `record`: its
    manifest entry's bytes (two versions describe a fragment alike when their records are equal)."""

    id: int
    files: tuple[DataFile, ...]
    physical_rows: int
    record: bytes = b""


def repair_hint(store_path: str | os.PathLike) -> str:
    """The sentence every damage error ends with."""
    return (f"run `mt3 demos repair --store {store_path}` to restore the newest intact version "
            "(damaged files are moved to its quarantine/ folder, nothing is deleted)")


def damage_error(store_path: str | os.PathLike, problems: list[str]) -> StoreError:
    """A StoreError listing `problems` (each names its file) with the repair command."""
    return StoreError(f"{store_path}: the store is damaged: {'; '.join(problems)}; {repair_hint(store_path)}")


# ---------------------------------------------------------------------- manifests
def manifest_files(table_dir: Path) -> dict[int, Path]:
    """{version: manifest path} of every manifest in `table_dir/_versions` (LanceDB v1 or v2 naming)."""
    found: dict[int, Path] = {}
    try:
        entries = list((table_dir / "_versions").iterdir())
    except FileNotFoundError:
        return found
    for entry in entries:
        if entry.suffix != ".manifest" or not entry.stem.isdigit():
            continue
        number = int(entry.stem)
        found[_U64_MAX - number if number > 2**63 else number] = entry  # v2 names count down from u64::MAX
    return found


def manifest_file(table_dir: Path, version: int) -> Path | None:
    """The manifest of `version`, or None when it is not on disk."""
    for name in (f"{_U64_MAX - version}.manifest", f"{version}.manifest"):
        if (table_dir / "_versions" / name).exists():
            return table_dir / "_versions" / name
    return None


def read_manifest(path: Path) -> list[Fragment]:
    """The fragments listed by the manifest at `path`; StoreError naming the file if it is damaged."""
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise StoreError(f"{path} cannot be read ({exc})") from exc
    if len(raw) < _FOOTER.size:
        raise StoreError(f"{path} is truncated ({len(raw)} bytes, a manifest has at least {_FOOTER.size})")
    position, _, _, magic = _FOOTER.unpack_from(raw, len(raw) - _FOOTER.size)
    if magic != b"LANC" or position + 4 > len(raw) - _FOOTER.size:
        raise StoreError(f"{path} is truncated or corrupted (bad footer)")
    (length,) = struct.unpack_from("<I", raw, position)
    if position + 4 + length > len(raw) - _FOOTER.size:
        raise StoreError(f"{path} is truncated or corrupted (its manifest record overruns the file)")
    try:
        fragments = []
        for number, value in _fields(raw[position + 4:position + 4 + length]):
            if number == 2:  # Manifest.fragments
                fragments.append(_fragment(value))
    except (IndexError, ValueError, TypeError, UnicodeDecodeError) as exc:
        raise StoreError(f"{path} is corrupted (its manifest does not decode: {exc})") from exc
    return fragments


def _fragment(message: bytes) -> Fragment:
    """DataFragment: id = 1, files = 2 (DataFile: path = 1, file_size = 6), physical_rows = 4."""
    frag_id = rows = 0
    files = []
    for number, value in _fields(message):
        if number == 1:
            frag_id = _int(value)
        elif number == 4:
            rows = _int(value)
        elif number == 2:
            path, size = None, None
            for sub, sub_value in _fields(value):
                if sub == 1:
                    path = bytes(sub_value).decode()
                elif sub == 6:
                    size = _int(sub_value)
            if path is None or not _FILE_NAME.fullmatch(path):
                raise ValueError(f"data file path {path!r} in fragment {frag_id}")
            files.append(DataFile(path, size))
    return Fragment(frag_id, tuple(files), rows, bytes(message))


def _int(value: int | bytes) -> int:
    if not isinstance(value, int):
        raise ValueError("expected a varint")
    return value


def _fields(buf: bytes):
    """(field number, value) of a protobuf message: int for varints, bytes for the other wire types."""
    i, end = 0, len(buf)
    while i < end:
        key, i = _varint(buf, i)
        number, wire = key >> 3, key & 7
        if wire == 0:
            value, i = _varint(buf, i)
        elif wire == 2:
            n, i = _varint(buf, i)
            if i + n > end:
                raise ValueError("length-delimited field overruns its message")
            value, i = buf[i:i + n], i + n
        elif wire in (1, 5):
            n = 8 if wire == 1 else 4
            if i + n > end:
                raise ValueError("fixed-width field overruns its message")
            value, i = buf[i:i + n], i + n
        else:
            raise ValueError(f"unknown protobuf wire type {wire}")
        if number == 0:
            raise ValueError("protobuf field number 0")
        yield number, value


def _varint(buf: bytes, i: int) -> tuple[int, int]:
    result = shift = 0
    while True:
        byte = buf[i]
        i += 1
        result |= (byte & 0x7F) << shift
        if byte < 0x80:
            return result, i
        shift += 7
        if shift > 63:
            raise ValueError("varint longer than 64 bits")


def schema_problem(fields: Any) -> str | None:
    """What makes the Arrow schema a table version holds not the demo table's (None: it is); a flipped
    manifest byte can rename a column or change its type without LanceDB noticing."""
    missing = [f.name for f in schema.SCHEMA if f.name not in fields.names]
    if missing:
        return f"it lacks the columns {missing}"
    wrong = [f.name for f in schema.SCHEMA if fields.field(f.name).type != f.type]
    if wrong:
        return f"its columns {wrong} have types that are not the demo table's"
    version = (fields.metadata or {}).get(schema.VERSION_KEY, b"")
    if not version.isdigit():
        return f"its schema version {version!r} is not a number"
    return None


# ---------------------------------------------------------------------- data files and seals
def crc32_file(path: Path) -> int:
    """CRC32 of the file's bytes (~1.7 GB/s)."""
    crc = 0
    with open(path, "rb") as fh:
        while chunk := fh.read(_CHUNK):
            crc = zlib.crc32(chunk, crc)
    return crc


def read_seal(seals_dir: Path, name: str) -> tuple[int, int] | None:
    """(crc32, size) recorded for data file `name`, or None when it was never sealed."""
    try:
        crc, size = (seals_dir / name).read_text().split()
        return int(crc, 16), int(size)
    except (OSError, ValueError):
        return None


def write_seal(seals_dir: Path, data_file: Path) -> None:
    """Record the CRC32 and size of `data_file` (atomic: temp file + rename)."""
    seals_dir.mkdir(exist_ok=True)
    tmp = seals_dir / f".{data_file.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}"
    tmp.write_text(f"{crc32_file(data_file):08x} {data_file.stat().st_size}\n")
    os.replace(tmp, seals_dir / data_file.name)


def file_damage(table_dir: Path, seals_dir: Path, data_file: DataFile, crc: bool = True,
                listed_by: Path | None = None) -> str | None:
    """Why `data_file` is damaged (missing, wrong size, CRC32 differs from its seal), or None if intact.

    crc=False checks only existence and sizes (one stat). listed_by: the manifest that lists the file,
    named when the two disagree (then either may be the damaged one).
    """
    path = table_dir / "data" / data_file.path
    manifest = f"manifest {listed_by}" if listed_by else "manifest"
    try:
        size = path.stat().st_size
    except FileNotFoundError:
        return f"{path} is missing (listed by {manifest}, which is damaged unless the file was deleted)"
    if data_file.size is not None and size != data_file.size:
        return f"{path} is truncated or overwritten ({size} bytes; the {manifest} says {data_file.size})"
    seal = read_seal(seals_dir, data_file.path)
    if seal is None:
        return None
    if size != seal[1]:
        return f"{path} is truncated or overwritten ({size} bytes; sealed with {seal[1]})"
    if crc and crc32_file(path) != seal[0]:
        return f"{path} is corrupted (its CRC32 differs from the one sealed at commit)"
    return None


def latest_damage(table_dir: Path, seals_dir: Path) -> list[str]:
    """Problems of the newest version on disk: an unreadable manifest, or damaged data files (full CRC check)."""
    manifests = manifest_files(table_dir)
    if not manifests:
        return [f"{table_dir / '_versions'} has no manifest"]
    latest = manifests[max(manifests)]
    try:
        fragments = read_manifest(latest)
    except StoreError as exc:
        return [str(exc)]
    problems = (file_damage(table_dir, seals_dir, f, listed_by=latest) for frag in fragments for f in frag.files)
    return [p for p in problems if p is not None]


class IntegrityChecker:
    """Per-handle checks of the table versions a DemoStore reads, and sealing after its commits.

    `check(version, crc)` runs once per new version and level: it reads that version's manifest
    (StoreError naming it if damaged), compares the sizes of its data files with the manifest and,
    with crc=True, their CRC32 with the seals. Each file is checked once per handle, so a handle pays
    one pass over the store's bytes on its first read (~1.7 GB/s) and then only for new files.
    """

    def __init__(self, store_path: Path, table_dir: Path):
        self.store_path, self.table_dir = store_path, table_dir
        self.seals_dir = store_path / SEALS_DIR
        self._last: dict[bool, int | None] = {False: None, True: None}  # last version checked, per level
        self._ok: dict[bool, set[str]] = {False: set(), True: set()}  # files found intact, per level
        self._sealed: set[str] = set()

    def _fragments(self, version: int) -> tuple[Path | None, list[Fragment]]:
        """The manifest of `version` and its fragments ((None, []) when it is gone: a concurrent cleanup)."""
        path = manifest_file(self.table_dir, version)
        if path is None:
            return None, []
        try:
            return path, read_manifest(path)
        except StoreError as exc:
            raise damage_error(self.store_path, [str(exc)]) from exc

    def check(self, version: int, crc: bool = True) -> None:
        """Raise a StoreError naming the damaged files of `version` (sizes; CRC32s too if `crc`)."""
        if self._last[crc] == version:
            return
        manifest, fragments = self._fragments(version)
        if manifest is None:
            return
        files = {f.path: f for frag in fragments for f in frag.files}
        todo = [f for name, f in files.items() if name not in self._ok[crc]]
        problems = [p for f in todo if (p := file_damage(self.table_dir, self.seals_dir, f, crc, manifest)) is not None]
        if problems:
            raise damage_error(self.store_path, problems)
        for level in (False, crc):
            self._ok[level].update(files)
            self._last[level] = version

    def full_check(self) -> list[str]:
        """Problems of the newest version on disk, every data file CRC-checked; [] when intact."""
        return latest_damage(self.table_dir, self.seals_dir)

    def seal(self, version: int) -> None:
        """Seal the data files of `version` that have no seal yet and match the manifest's sizes."""
        for frag in self._fragments(version)[1]:
            for f in frag.files:
                if f.path in self._sealed:
                    continue
                path = self.table_dir / "data" / f.path
                if not (self.seals_dir / f.path).exists():
                    if file_damage(self.table_dir, self.seals_dir, f, crc=False) is not None:
                        continue  # never seal a file that already disagrees with its manifest
                    write_seal(self.seals_dir, path)
                self._sealed.add(f.path)

    def prune_seals(self, tmp_age_s: float = 600.0) -> None:
        """Drop the seals of data files that no longer exist (after a cleanup of old versions), and
        temp files older than `tmp_age_s` left by a writer killed while sealing."""
        data = self.table_dir / "data"
        for seal in self.seals_dir.iterdir() if self.seals_dir.is_dir() else []:
            try:
                if seal.name.startswith("."):
                    if time.time() - seal.stat().st_mtime > tmp_age_s:
                        seal.unlink()
                elif not (data / seal.name).exists():
                    seal.unlink()
                    self._sealed.discard(seal.name)
            except FileNotFoundError:
                pass  # another process pruned it first
