"""Where the benchmark's jobs run: in this process (one worker), or as Ray tasks on a local Ray
instance that mt3 starts and stops itself, or on an existing Ray cluster (`address`).

    with executor(workers=2) as ex:
        for index, result in ex.map(fn, [(a, b), (c, d)]):   # in completion order
            ...

`fn` is a module-level function (Ray ships it by reference) of picklable arguments. A Ray worker is
a separate, long-lived Python process: whatever `fn` builds and caches at module level (a policy, a
model) is built once per worker process and reused by the later jobs it runs, never shipped.
Each job also reports its process's memory (the executor's `memory_mb`, by pid): the peak resident set
(which counts the pages of shared libraries, shared between workers) and the private (anonymous)
resident memory left after the job.
"""
from __future__ import annotations

import ctypes
import gc
import logging
import os
import resource
import signal
import threading
import warnings
from contextlib import contextmanager
from typing import Any, Callable, Iterator, Sequence

from mt3.errors import ConfigError

#: Environment every Ray worker gets (set in this process's value, else the default here): headless
#: rendering, no hub access, one thread per BLAS/OpenMP pool so two workers share two cores.
#: glibc malloc: two arenas (fewer, fuller heaps in these many-threaded processes: torch, Open3D,
#: LanceDB, Ray) and blocks over 128 KiB mapped and unmapped on their own, so the large temporaries of
#: compiling each world's MuJoCo model go back to the OS (about 80 MB less peak, no slower).
WORKER_ENV: dict[str, str] = {"MUJOCO_GL": "egl", "PYOPENGL_PLATFORM": "egl", "HF_HUB_OFFLINE": "1",
                              "TOKENIZERS_PARALLELISM": "false", "OMP_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                              "MALLOC_ARENA_MAX": "2", "MALLOC_MMAP_THRESHOLD_": "131072",
                              "MALLOC_TRIM_THRESHOLD_": "131072"}
#: Shared-memory object store of a local Ray instance (demos travel through it to the driver).
OBJECT_STORE_BYTES = 512 * 2**20


def memory_mb() -> dict[str, float]:
    """This process's peak resident set size so far (`ru_maxrss`) and its private resident memory
    now (`RssAnon` of /proc/self/status, Linux; absent elsewhere), MB."""
    out = {"peak_rss": round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0, 1)}
    try:
        with open("/proc/self/status") as f:
            for line in f:
                if line.startswith("RssAnon:"):
                    out["anon"] = round(int(line.split()[1]) / 1024.0, 1)
    except OSError:
        pass
    return out


#: Starting Ray and warming its workers (imports, policies) costs about 11 s on 2 cores, what one
#: worker spends on about 5 jobs (benchmarks/scaling.py): a run with fewer than this many jobs per
#: extra worker is as fast or faster in process.
JOBS_PER_WORKER = 12


def default_workers(jobs: int | None = None) -> int:
    """The machine's cores, but at most one worker per 2 GiB of its memory (a worker peaks near 1.5 GB)
    and, given the number of `jobs`, one per JOBS_PER_WORKER jobs (so a small run stays in process)."""
    n = os.cpu_count() or 1
    try:
        n = min(n, int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 2**31))
    except (ValueError, OSError, AttributeError):
        pass
    if jobs is not None:
        n = min(n, int(jobs) // JOBS_PER_WORKER)
    return max(1, n)


def release_memory() -> None:
    """Collect garbage and hand the C heap's free pages back to the OS (glibc `malloc_trim`), so a
    long-lived worker does not grow from one simulated world to the next. What survives is frozen
    (`gc.freeze`): the next collection walks only the objects made since, not the policies, models
    and stores of the worker (a full collection over those took 0.2-0.6 s after each job)."""
    gc.collect()
    gc.freeze()
    try:
        ctypes.CDLL("libc.so.6").malloc_trim(0)
    except (OSError, AttributeError):  # not glibc
        pass


def _call(fn: Callable[..., Any], args: tuple) -> tuple[Any, int, dict[str, float]]:
    """Run one job; return its result with the worker's pid and memory (`memory_mb`)."""
    result = fn(*args)
    release_memory()
    return result, os.getpid(), memory_mb()


def _note(table: dict[int, dict[str, float]], pid: int, memory: dict[str, float]) -> None:
    """Keep each worker's largest figures."""
    mine = table.setdefault(pid, {})
    for key, value in memory.items():
        mine[key] = max(value, mine.get(key, 0.0))


class InProcess:
    """Runs the jobs one after another in this process, in order."""

    backend = "in-process"

    def __init__(self) -> None:
        self.workers = 1
        self.memory_mb: dict[int, dict[str, float]] = {}

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        try:
            for index, args in enumerate(jobs):
                result, pid, memory = _call(fn, tuple(args))
                _note(self.memory_mb, pid, memory)
                yield index, result
        finally:
            gc.unfreeze()   # this process goes on after the run: its garbage is collected as usual again


class RayExecutor:
    """Runs each job as a Ray task of one CPU on the connected Ray instance; yields results as they finish."""

    backend = "ray"

    def __init__(self, workers: int) -> None:
        import ray

        self._ray = ray
        self._remote = ray.remote(num_cpus=1)(_call)
        self.workers = workers
        self.memory_mb: dict[int, dict[str, float]] = {}

    def map(self, fn: Callable[..., Any], jobs: Sequence[tuple]) -> Iterator[tuple[int, Any]]:
        ray = self._ray
        index = {self._remote.remote(fn, tuple(args)): i for i, args in enumerate(jobs)}
        pending = list(index)
        try:
            while pending:
                done, pending = ray.wait(pending, num_returns=1)
                for ref in done:
                    result, pid, memory = ray.get(ref)
                    _note(self.memory_mb, pid, memory)
                    yield index[ref], result
        finally:
            for ref in pending:   # a failed job or an abandoned iteration stops the rest
                ray.cancel(ref, force=True)


def worker_env() -> dict[str, str]:
    """WORKER_ENV with this process's values where it sets them."""
    return {key: os.environ.get(key, default) for key, default in WORKER_ENV.items()}


@contextmanager
def executor(workers: int = 1, address: str | None = None) -> Iterator[InProcess | RayExecutor]:
    """An executor for `workers` parallel jobs. One worker and no `address`: in process, no Ray.
    More: a local Ray instance with `workers` CPUs, started here (no dashboard, quiet logs, no usage
    statistics sent) and shut down on exit. `address` ("auto" or "host:port"): join that Ray cluster,
    whose CPUs then set the parallelism (`workers` is ignored); every node needs mt3 installed and the
    run directory at the same path (a shared file system)."""
    if int(workers) < 1:
        raise ConfigError(f"workers must be >= 1, got {workers}")
    if address is None and int(workers) == 1:
        yield InProcess()
        return
    os.environ.setdefault("RAY_USAGE_STATS_ENABLED", "0")   # Ray would otherwise report usage over the network
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - ray is a dependency
        raise ConfigError("parallel runs need Ray (pip install mt3 installs it); use --workers 1") from exc
    if ray.is_initialized():
        raise ConfigError("Ray is already initialised in this process; call ray.shutdown() first")
    options: dict[str, Any] = dict(log_to_driver=False, logging_level=logging.ERROR,
                                   runtime_env={"env_vars": worker_env()})
    if address is None:
        options.update(num_cpus=int(workers), include_dashboard=False, object_store_memory=OBJECT_STORE_BYTES)
    else:
        options.update(address=address)
    with warnings.catch_warnings():   # Ray's processes are fork+exec'd: LanceDB's fork warning does not apply
        warnings.filterwarnings("ignore", message="lancedb fork support", category=RuntimeWarning)
        ray.init(**options)
    previous = _exit_on_sigterm()   # after ray.init, which installs a handler of its own
    try:
        n = int(workers) if address is None else max(1, int(ray.cluster_resources().get("CPU", 1)))
        yield RayExecutor(n)
    finally:
        ray.shutdown()
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _exit_on_sigterm():
    """Make SIGTERM (`kill PID`) raise SystemExit in the main thread, so the local Ray instance is shut
    down on the way out; returns the previous handler (None off the main thread). SIGKILL cannot be
    caught: Ray's own processes then mostly follow the driver, but two small agents may stay behind."""
    if threading.current_thread() is not threading.main_thread():
        return None

    def terminate(signum, frame):
        raise SystemExit(128 + signum)

    return signal.signal(signal.SIGTERM, terminate)
