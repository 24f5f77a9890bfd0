"""Crash, concurrency and corruption trials of a DemoStore, measured (issue 14, item 5).

Used by `benchmarks/store_durability.py` (the figures), `tests/test_store_durability.py` (a short
run) and `tests/store_worker.py`. A trial demo is a pure function of (tag, k), so a checker
regenerates what each row must hold and compares it exactly with what reads back (after the
codec's own round trip: JPEG or PNG RGB, millimetre depth), points and embedding included.

Writers and readers are processes forked from a forkserver that has imported LanceDB once (a fresh
interpreter spends 2-4 s importing it on the 2-core test machine). A writer logs "begin k n" before
each `add_many` of demos k .. k+n-1 and "added k id" per demo once that call returned, with one
os.write per batch, so a SIGKILL never leaves a half-logged commit.
"""
from __future__ import annotations

import dataclasses
import json
import multiprocessing
import os
import shutil
import time
import warnings
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from mt3.data import codec
from mt3.data.demo import Demo
from mt3.data.integrity import manifest_files, read_manifest
from mt3.data.repair import repair_store
from mt3.data.store import DemoStore, table_dir
from mt3.data.synthetic import synthetic_demo
from mt3.errors import StoreError

EMBEDDING_DIM = 16
TRIAL_CREATED_AT = "2025-01-01T00:00:00+00:00"
DAMAGE_KINDS = ("truncate data", "flip data", "truncate manifest", "flip manifest")
# The forkserver never runs LanceDB before it forks, so LanceDB's fork warning does not apply to it.
warnings.filterwarnings("ignore", message="lancedb fork support is experimental", category=RuntimeWarning)


# ---------------------------------------------------------------------- trial demos
def trial_demo(tag: str, k: int, height: int = 48) -> Demo:
    """Demo k of writer `tag` (height x 4/3 height pixels, 30 poses); metadata holds tag and k."""
    rng = np.random.default_rng([zlib.crc32(tag.encode()), k])
    demo = synthetic_demo(rng, skill="pick up mug" if k % 2 else "open drawer", height=height,
                          width=height * 4 // 3, n=30)
    demo.metadata.update(tag=tag, k=k, created_at=TRIAL_CREATED_AT)
    return demo


def trial_embedding(tag: str, k: int) -> np.ndarray:
    """The (16,) float32 embedding stored with demo k of `tag`."""
    return np.random.default_rng([zlib.crc32(tag.encode()), k, 1]).normal(size=EMBEDDING_DIM).astype(np.float32)


def add_loop(path: str | os.PathLike, tag: str, n: int, *, height: int = 48, batch: int = 1,
             auto_compact_every: int | None = 64, emit: Callable[[str], Any] = print) -> None:
    """Add demos 0 .. n-1 of `tag` (n = 0: until killed) in `add_many` calls of `batch`, logging each through `emit`."""
    store = DemoStore(path, auto_compact_every=auto_compact_every)
    k = 0
    while n == 0 or k < n:
        ks = list(range(k, k + batch if n == 0 else min(k + batch, n)))
        demos = [trial_demo(tag, j, height) for j in ks]
        emit(f"begin {k} {len(ks)}")
        ids = store.add_many(demos, embeddings=[trial_embedding(tag, j) for j in ks])
        emit("\n".join(f"added {j} {demo_id}" for j, demo_id in zip(ks, ids)))
        k += len(ks)


def read_back_problem(store: DemoStore, demo_id: str) -> str | None:
    """Why row `demo_id` differs from the trial demo its metadata names (None: identical after the codec)."""
    back = store.get(demo_id)
    tag, k = back.metadata.get("tag"), back.metadata.get("k")
    if not isinstance(tag, str) or not isinstance(k, int):
        return f"row {demo_id} is not a trial demo (metadata {back.metadata})"
    demo = trial_demo(tag, k, back.rgb.shape[0])
    expected = dataclasses.replace(
        demo, rgb=codec.decode_rgb(codec.encode_rgb(demo.rgb, store.rgb_format, store.jpeg_quality)),
        depth=codec.decode_depth(codec.encode_depth(demo.depth)))
    if not back.allclose(expected):
        return f"row {demo_id} ({tag} {k}) reads back different from what was added"
    if not np.array_equal(store.points(demo_id), demo.points_world(store.voxel_size)):
        return f"row {demo_id} ({tag} {k}) has a different object cloud"
    if not np.array_equal(store.embedding(demo_id), trial_embedding(tag, k)):
        return f"row {demo_id} ({tag} {k}) has a different embedding"
    return None


# ---------------------------------------------------------------------- processes and logs
@dataclasses.dataclass
class WriterLog:
    """What a writer logged: `batches` [(tag, first k, size)] begun, `committed` {id: (tag, k)}, its last line."""

    batches: list[tuple[str, int, int]]
    committed: dict[str, tuple[str, int]]
    last: str

    @classmethod
    def read(cls, path: Path, tag: str) -> WriterLog:
        lines = path.read_text().splitlines() if path.exists() else []
        batches = [(tag, int(w[1]), int(w[2])) for w in (line.split() for line in lines) if w[0] == "begin"]
        committed = {w[2]: (tag, int(w[1])) for w in (line.split() for line in lines) if w[0] == "added"}
        return cls(batches, committed, lines[-1] if lines else "")


def _context() -> Any:
    ctx = multiprocessing.get_context("forkserver")
    ctx.set_forkserver_preload(["mt3.data.durability"])
    return ctx


def _writer(path: str, tag: str, n: int, height: int, batch: int, auto_compact_every: int | None, log: str) -> None:
    fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_APPEND, 0o644)
    add_loop(path, tag, n, height=height, batch=batch, auto_compact_every=auto_compact_every,
             emit=lambda text: os.write(fd, (text + "\n").encode()))


def _reader(path: str, stop: str, out: str, seed: int) -> None:
    """Read and search until `stop` exists; write {reads, searches, errors, mismatches, problems} to `out`."""
    rng = np.random.default_rng(seed)
    counts: dict[str, Any] = {"reads": 0, "searches": 0, "errors": 0, "mismatches": 0, "problems": []}
    store = DemoStore(path, create=False, auto_compact_every=None)
    while not os.path.exists(stop):
        try:
            ids = store.list()
            if ids:
                problem = read_back_problem(store, ids[int(rng.integers(len(ids)))])
                counts["reads"] += 1
                counts["mismatches"] += problem is not None
                hits = store.search(rng.normal(size=EMBEDDING_DIM), k=5)
                counts["searches"] += 1
                if not min(5, len(ids)) <= len(hits) <= 5:  # the store only grows: at least as many as listed
                    problem = f"search gave {len(hits)} hits among {len(ids)}+ demos"
                    counts["mismatches"] += 1
                if problem:
                    counts["problems"].append(problem)
        except StoreError as exc:
            counts["errors"] += 1
            counts["problems"].append(str(exc)[:500])
    Path(out).write_text(json.dumps(counts))


def start_writer(path: Path, tag: str, log: Path, *, n: int = 0, height: int = 48, batch: int = 4,
                 auto_compact_every: int | None = 5) -> Any:
    """A forked writer process running `add_loop` into `log`."""
    proc = _context().Process(target=_writer, args=(str(path), tag, n, height, batch, auto_compact_every, str(log)))
    proc.start()
    return proc


def _wait_for(condition: Callable[[], bool], timeout_s: float, what: str) -> None:
    deadline = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > deadline:
            raise TimeoutError(f"{what} did not happen within {timeout_s} s")
        time.sleep(0.002)


# ---------------------------------------------------------------------- audit
def audit(path: Path, committed: dict[str, tuple[str, int]], batches: list[tuple[str, int, int]] = (),
          read: list[str] | None = None) -> dict[str, Any]:
    """Open the store afresh and count: committed demos lost, corrupt reads (a read raising or differing),
    batches present only in part, duplicated (tag, k), rows read. read: the ids to read back (None: all)."""
    result: dict[str, Any] = {"rows": 0, "read": 0, "lost": 0, "corrupt": 0, "half_batches": 0, "duplicates": 0,
                              "problems": []}
    try:
        store = DemoStore(path, create=False, auto_compact_every=None)
        keys = _keys(store)
    except StoreError as exc:
        result.update(corrupt=1, lost=len(committed), problems=[str(exc)])
        return result
    result["rows"] = len(keys)
    result["lost"] = sum(demo_id not in keys for demo_id in committed)
    result["duplicates"] = len(keys) - len(set(keys.values()))
    present = set(keys.values())
    result["half_batches"] = sum(0 < sum((tag, j) in present for j in range(k, k + n)) < n for tag, k, n in batches)
    for demo_id in [i for i in (keys if read is None else read) if i in keys]:
        try:
            problem = read_back_problem(store, demo_id)
        except StoreError as exc:
            problem = str(exc)
        result["read"] += 1
        if problem:
            result["corrupt"] += 1
            result["problems"].append(problem[:500])
    return result


def _keys(store: DemoStore) -> dict[str, tuple[str, int]]:
    """{id: (tag, k)} from each row's metadata column."""
    rows = store._scan(["id", "metadata"], 1024)  # one pass over two small columns
    return {row["id"]: (meta.get("tag"), meta.get("k")) for batch in rows for row in batch
            for meta in [json.loads(row["metadata"])]}


def _add(total: dict[str, Any], part: dict[str, Any]) -> None:
    """Fold one audit into the run's figures: reads and corrupt reads add up, states (lost, ...) take the worst."""
    for key in ("corrupt", "read"):
        total[key] = total.get(key, 0) + part[key]
    for key in ("lost", "half_batches", "duplicates"):
        total[key] = max(total.get(key, 0), part[key])
    total.setdefault("problems", []).extend(part["problems"])


# ---------------------------------------------------------------------- the three trials
def kill_trials(root: Path, trials: int, rng: np.random.Generator, *, batch: int = 4, height: int = 48,
                auto_compact_every: int = 5, max_delay_s: float = 0.4, sample: int = 16,
                timeout_s: float = 120.0) -> dict[str, Any]:
    """`trials` writers into one store, each SIGKILLed U(0, max_delay_s) after its first `add_many` began.

    After each kill the store is reopened: every committed demo must be there, no batch in part, the
    new rows and `sample` older ones read back exactly; a full audit of every row ends the run.
    """
    path = root / "kill"
    DemoStore(path)
    committed: dict[str, tuple[str, int]] = {}
    batches: list[tuple[str, int, int]] = []
    total: dict[str, Any] = {"trials": trials, "killed_in_add_many": 0}
    t0 = time.perf_counter()
    for trial in range(trials):
        tag, log = f"kill{trial}", root / f"kill{trial}.log"
        proc = start_writer(path, tag, log, batch=batch, height=height, auto_compact_every=auto_compact_every)
        _wait_for(lambda: log.exists() and log.stat().st_size > 0, timeout_s, f"writer {tag}'s first add_many")
        time.sleep(float(rng.uniform(0.0, max_delay_s)))
        proc.kill()
        proc.join(timeout_s)
        entry = WriterLog.read(log, tag)
        total["killed_in_add_many"] += entry.last.startswith("begin")
        committed.update(entry.committed)
        batches += entry.batches
        older = sorted(set(committed) - set(entry.committed))
        picks = list(entry.committed) + [str(i) for i in rng.choice(older, size=min(sample, len(older)), replace=False)]
        part = audit(path, committed, batches, read=picks)
        _add(total, part)
    final = audit(path, committed, batches)
    _add(total, final)
    total.update(committed=len(committed), rows=final["rows"], seconds=time.perf_counter() - t0,
                 fragments=DemoStore(path, create=False, auto_compact_every=None).stats()["fragments"])
    return total


def concurrent_trial(root: Path, rng: np.random.Generator, *, writers: int = 4, batches: int = 30, batch: int = 4,
                     height: int = 48, auto_compact_every: int = 8, timeout_s: float = 240.0) -> dict[str, Any]:
    """`writers` processes each adding `batches` batches (auto-compacting) while a reader reads and searches."""
    path = root / "concurrent"
    DemoStore(path).add(trial_demo("seed", 0), embedding=trial_embedding("seed", 0))  # the reader starts non-empty
    stop, out = root / "concurrent.stop", root / "concurrent.reader.json"
    t0 = time.perf_counter()
    reader = _context().Process(target=_reader, args=(str(path), str(stop), str(out), int(rng.integers(2**31))))
    reader.start()
    logs = {f"w{i}": root / f"concurrent.w{i}.log" for i in range(writers)}
    procs = [start_writer(path, tag, log, n=batches * batch, batch=batch, height=height,
                          auto_compact_every=auto_compact_every) for tag, log in logs.items()]
    for proc in procs:
        proc.join(timeout_s)
    write_s = time.perf_counter() - t0
    stop.touch()
    reader.join(timeout_s)
    counts = json.loads(out.read_text()) if out.exists() else {"reads": 0, "searches": 0, "errors": 1, "mismatches": 0,
                                                                "problems": ["the reader wrote no counts"]}
    entries = [WriterLog.read(log, tag) for tag, log in logs.items()]
    committed = {k: v for e in entries for k, v in e.committed.items()}
    result = audit(path, committed, [b for e in entries for b in e.batches])
    return {"writers": writers, "exit_codes": [p.exitcode for p in procs], "committed": len(committed),
            "expected": writers * batches * batch, "rows": result["rows"], "lost": result["lost"],
            "corrupt": result["corrupt"] + counts["errors"] + counts["mismatches"],
            "half_batches": result["half_batches"], "duplicates": result["duplicates"],
            "reader_reads": counts["reads"], "reader_searches": counts["searches"],
            "problems": result["problems"] + counts["problems"], "seconds": time.perf_counter() - t0,
            "write_seconds": write_s}


def build_trial_store(path: Path, batches: int = 6, batch: int = 4, height: int = 48) -> list[list[str]]:
    """A sealed store of `batches` add_many commits (no compaction); returns the ids of each commit."""
    store = DemoStore(path, auto_compact_every=None)
    return [store.add_many([trial_demo("base", k, height) for k in range(b * batch, (b + 1) * batch)],
                           embeddings=[trial_embedding("base", k) for k in range(b * batch, (b + 1) * batch)])
            for b in range(batches)]


def damage(path: Path, kind: str, rng: np.random.Generator) -> Path:
    """Damage the newest fragment's data file or the newest manifest of the store at `path`; returns that file.

    kind: "truncate data" / "truncate manifest" cut the file at a random length; "flip data" /
    "flip manifest" XOR 1-8 random bytes with random non-zero values.
    """
    tdir = table_dir(path)
    manifests = manifest_files(tdir)
    newest = manifests[max(manifests)]
    if kind.endswith("data"):
        fragment = max(read_manifest(newest), key=lambda frag: frag.id)
        target = tdir / "data" / fragment.files[0].path
    else:
        target = newest
    data = bytearray(target.read_bytes())
    if kind.startswith("truncate"):
        del data[int(rng.integers(0, len(data))):]
    else:
        for pos in rng.choice(len(data), size=int(rng.integers(1, 9)), replace=False):
            data[pos] ^= int(rng.integers(1, 256))
    target.write_bytes(bytes(data))
    return target


def corruption_trials(root: Path, rng: np.random.Generator, repeats: int = 5, kinds: tuple[str, ...] = DAMAGE_KINDS,
                      batches: int = 6, batch: int = 4) -> dict[str, dict[str, Any]]:
    """Per damage kind, `repeats` damaged copies of one store: is it detected (a StoreError naming the file and
    the repair command), does `repair_store` bring back every demo outside the damaged commit, exactly?"""
    base = root / "damage-base"
    commits = build_trial_store(base, batches, batch)
    committed = {demo_id: ("base", b * batch + i) for b, ids in enumerate(commits) for i, demo_id in enumerate(ids)}
    survivors = {demo_id: key for demo_id, key in committed.items() if demo_id not in commits[-1]}
    results: dict[str, dict[str, Any]] = {}
    for kind in kinds:
        r = {"cases": repeats, "detected": 0, "harmless": 0, "silent": 0, "unnamed": 0, "repaired": 0,
             "lost": 0, "corrupt_after": 0, "problems": []}
        t0 = time.perf_counter()
        for case in range(repeats):
            path = root / f"damage-{kind.replace(' ', '-')}-{case}"
            shutil.copytree(base, path)
            target = damage(path, kind, rng)
            before = audit(path, committed)
            if before["corrupt"] == 0 and before["lost"] == 0:
                r["harmless"] += 1  # e.g. a flipped byte in a manifest's timestamp: every read is exact
            elif any(target.name in p and "mt3 demos repair" in p for p in before["problems"]):
                r["detected"] += 1
            elif any("damaged" in p or "StoreError" in p for p in before["problems"]):
                r["unnamed"] += 1
                r["problems"].append(before["problems"][0])
            else:
                r["silent"] += 1
                r["problems"].append(before["problems"][0])
            try:
                repair_store(path)
            except StoreError as exc:
                r["problems"].append(f"repair failed: {exc}")
                continue
            after = audit(path, committed if before["corrupt"] == 0 and before["lost"] == 0 else survivors)
            r["repaired"] += after["lost"] == 0 and after["corrupt"] == 0
            r["lost"] += after["lost"]
            r["corrupt_after"] += after["corrupt"]
            r["problems"] += after["problems"]
            shutil.rmtree(path)
        r["seconds"] = time.perf_counter() - t0
        results[kind] = r
    return results
