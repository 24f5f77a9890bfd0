"""Joint-space motion planning with OMPL (RRTConnect + path simplification) over a generic
validity callable, and trapezoidal time parameterisation into a fixed-rate joint trajectory.

Nothing here knows about MuJoCo: the caller supplies `is_valid(q (n,)) -> bool`.

Determinism: a plan depends only on its inputs and its `seed`, never on the plans run before it in
the process or on the CPU's speed. OMPL's random numbers come from a process-global seed generator
that every new `ompl.util.RNG` draws its seed from; `plan_path` reseeds that generator with the
plan's seed and then builds every OMPL object afresh, so all of the plan's samplers start from that
seed. RRTConnect's search is bounded by a budget of collision checks (`max_checks`, where the time
goes) and the path simplification by a fixed number of rounds; `time_limit_s` is only a wall-clock
safety net that a normal machine does not reach.
"""
from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import numpy as np
from ompl import base as ob
from ompl import geometric as og
from ompl import util as ou

from mt3.errors import ConfigError, PlanningFailed

ValidityFn = Callable[[np.ndarray], bool]


@dataclass
class PlannerConfig:
    """RRTConnect settings. resolution: collision-check step along path segments (rad, joint
    space L2). Velocity/acceleration limits apply per joint. max_checks: the search's budget of
    state validity checks (a MuJoCo check takes 30-90 us on one core, so 25,000 is 1-2 s; RRTConnect
    stops at the first iteration past it); time_limit_s: a wall-clock safety net above it.
    simplify_rounds: at most this many rounds of shortcutting, B-spline smoothing and vertex reduction
    (a round that does not leave a shorter valid path is undone and ends them; so does one that adds states)."""

    time_limit_s: float = 10.0
    max_checks: int = 25_000
    simplify_rounds: int = 10
    range: float = 0.0  # 0: OMPL's default step
    resolution: float = 0.01
    max_velocity: float = 1.0  # rad/s per joint
    max_acceleration: float = 2.0  # rad/s^2 per joint
    rate_hz: float = 30.0

    def __post_init__(self) -> None:
        for name in ("time_limit_s", "max_checks", "resolution", "max_velocity", "max_acceleration", "rate_hz"):
            if not getattr(self, name) > 0:
                raise ConfigError(f"PlannerConfig.{name} must be > 0")
        if int(self.simplify_rounds) < 0:
            raise ConfigError(f"PlannerConfig.simplify_rounds must be >= 0, got {self.simplify_rounds}")


@dataclass
class JointPlan:
    """A planned motion: waypoints (K, n) from OMPL, trajectory (T, n) sampled at rate_hz."""

    waypoints: np.ndarray
    trajectory: np.ndarray
    planning_time_s: float
    rate_hz: float

    @property
    def duration_s(self) -> float:
        return (len(self.trajectory) - 1) / self.rate_hz


#: OMPL accepts seeds in [1, 2**31 - 1].
_SEED_RANGE = 2**31 - 2


def _seed_ompl(seed: int) -> None:
    """Reseed OMPL's global seed generator, so every OMPL object built afterwards draws the same
    random stream for the same `seed`. OMPL logs an error when the generator has been used before
    (objects that already exist keep their streams; `plan_path` builds all of its own afresh), so
    logging is off meanwhile."""
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    ou.RNG.setSeed(int(seed) % _SEED_RANGE + 1)
    ou.setLogLevel(ou.LogLevel.LOG_ERROR)


def _check_budget(checks: list[int], max_checks: int, time_limit_s: float) -> ob.PlannerTerminationCondition:
    """A termination condition (RRTConnect evaluates it once per iteration) that is true once
    `checks[0]` exceeds `max_checks` or `time_limit_s` of wall time has passed."""
    deadline = time.perf_counter() + time_limit_s
    return ob.PlannerTerminationCondition(lambda: checks[0] > max_checks or time.perf_counter() > deadline)


def _simplify(path: og.PathGeometric, simplifier: og.PathSimplifier, rounds: int) -> og.PathGeometric:
    """Shorten `path` with OMPL's path simplifier for at most `rounds` rounds (no time limit, so the
    result depends on the random stream only): partial shortcuts, B-spline smoothing (each move
    collision-checked), vertex reduction, collapsing of close vertices. A round's path is kept when it
    is valid and shorter, else the path before it is returned; a round that leaves more states than
    it found is the last. (Near obstacles the smoothing's subdivisions outlive the vertex reduction:
    the states grew round after round, and collapsing close vertices costs their square, so one
    plan of over a thousand states took minutes and gigabytes.)"""
    for _ in range(rounds):
        before = og.PathGeometric(path)
        for _ in range(6):
            if not simplifier.partialShortcutPath(path):
                break
        simplifier.smoothBSpline(path, 3, path.length() / 100.0)
        simplifier.reduceVertices(path)
        simplifier.collapseCloseVertices(path)
        for _ in range(5):
            if not simplifier.reduceVertices(path):
                break
        if not (path.length() < before.length() and path.check()):
            return before
        if path.getStateCount() > before.getStateCount():
            return path
    return path


def segment_is_valid(q_a: np.ndarray, q_b: np.ndarray, is_valid: ValidityFn,
                     resolution: float) -> bool:
    """True if every state on the straight joint-space segment (checked every `resolution`
    rad, end excluded, start excluded) is valid."""
    n = int(np.ceil(np.linalg.norm(q_b - q_a) / resolution))
    return all(is_valid(q_a + (q_b - q_a) * (k / n)) for k in range(1, n))


def plan_path(q_start: np.ndarray, q_goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
              is_valid: ValidityFn, config: PlannerConfig | None = None,
              seed: int = 0) -> np.ndarray:
    """Collision-free joint path (K, n) from q_start to q_goal (RRTConnect, simplified).

    `seed`: OMPL's sampling seed for this plan; the same inputs and seed give the same path in any
    process, whatever was planned before. Raises PlanningFailed if the start or goal is invalid or
    no path is found within the budget (`PlannerConfig.max_checks`).
    """
    config = config or PlannerConfig()
    q_start, q_goal = np.asarray(q_start, float), np.asarray(q_goal, float)
    lower, upper = np.asarray(lower, float), np.asarray(upper, float)
    n = len(lower)
    for label, q in (("start", q_start), ("goal", q_goal)):
        if q.shape != (n,) or not np.all(np.isfinite(q)):
            raise PlanningFailed(f"{label} configuration must be {n} finite joint values")
        if np.any(q < lower - 1e-9) or np.any(q > upper + 1e-9):
            raise PlanningFailed(f"{label} configuration {np.round(q, 3)} is outside joint limits")
        if not is_valid(q):
            raise PlanningFailed(f"{label} configuration is in collision")
    if segment_is_valid(q_start, q_goal, is_valid, config.resolution):
        return np.stack([q_start, q_goal])  # the straight line is free: no search needed
    _seed_ompl(seed)   # before any OMPL object of this plan exists
    space = ob.RealVectorStateSpace(n)
    bounds = ob.RealVectorBounds(n)
    for i in range(n):
        bounds.setLow(i, float(lower[i]))
        bounds.setHigh(i, float(upper[i]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)

    checks = [0]

    def check(state) -> bool:
        checks[0] += 1
        return bool(is_valid(np.array([state[i] for i in range(n)])))

    setup.setStateValidityChecker(check)
    setup.getSpaceInformation().setStateValidityCheckingResolution(
        min(1.0, config.resolution / space.getMaximumExtent()))
    start, goal = space.allocState(), space.allocState()
    for i in range(n):
        start[i], goal[i] = float(q_start[i]), float(q_goal[i])
    setup.setStartAndGoalStates(start, goal)
    planner = og.RRTConnect(setup.getSpaceInformation())
    if config.range > 0:
        planner.setRange(config.range)
    setup.setPlanner(planner)
    solved = setup.solve(_check_budget(checks, int(config.max_checks), config.time_limit_s))
    if not solved or not setup.haveExactSolutionPath():
        raise PlanningFailed(f"RRTConnect found no collision-free path in {checks[0]} collision checks "
                             f"(budget {config.max_checks}, or {config.time_limit_s} s); the goal may be "
                             "enclosed by obstacles")
    path = _simplify(setup.getSolutionPath(), setup.getPathSimplifier(), int(config.simplify_rounds))
    return np.array([[path.getState(k)[i] for i in range(n)] for k in range(path.getStateCount())])


def time_parameterize(waypoints: np.ndarray, max_velocity: float | np.ndarray,
                      max_acceleration: float | np.ndarray, rate_hz: float) -> np.ndarray:
    """Sample a piecewise-linear joint path (K, n) at rate_hz with a trapezoidal velocity profile
    per segment (rest to rest at each waypoint; the slowest joint sets each segment's duration).

    Returns (T, n), first row = waypoints[0], last row = waypoints[-1].
    """
    wp = np.asarray(waypoints, float)
    if wp.ndim != 2 or len(wp) < 1 or not np.all(np.isfinite(wp)):
        raise PlanningFailed("waypoints must be a finite (K, n) array")
    vmax = np.broadcast_to(np.asarray(max_velocity, float), wp.shape[1:])
    amax = np.broadcast_to(np.asarray(max_acceleration, float), wp.shape[1:])
    out = [wp[:1]]
    for a, b in zip(wp[:-1], wp[1:]):
        d = np.abs(b - a)
        if np.all(d < 1e-12):
            continue
        # Scalar trapezoid over s in [0, 1]: s-velocity and s-acceleration limits.
        sv = np.min(vmax / np.maximum(d, 1e-12))
        sa = np.min(amax / np.maximum(d, 1e-12))
        t_acc = sv / sa
        if sa * t_acc**2 >= 1.0:  # triangular profile
            t_acc = np.sqrt(1.0 / sa)
            sv = sa * t_acc
            total = 2 * t_acc
        else:
            total = 2 * t_acc + (1.0 - sa * t_acc**2) / sv
        steps = max(1, int(np.ceil(total * rate_hz)))
        t = np.linspace(0.0, total, steps + 1)[1:]
        s = np.where(t < t_acc, 0.5 * sa * t**2,
                     np.where(t > total - t_acc, 1.0 - 0.5 * sa * (total - t) ** 2,
                              0.5 * sa * t_acc**2 + sv * (t - t_acc)))
        s = np.clip(s, 0.0, 1.0)
        out.append(a + s[:, None] * (b - a))
    return np.concatenate(out, axis=0)


def plan(q_start: np.ndarray, q_goal: np.ndarray, lower: np.ndarray, upper: np.ndarray,
         is_valid: ValidityFn, config: PlannerConfig | None = None, seed: int = 0) -> JointPlan:
    """plan_path + time_parameterize; planning_time_s is wall time of the search."""
    config = config or PlannerConfig()
    t0 = time.perf_counter()
    waypoints = plan_path(q_start, q_goal, lower, upper, is_valid, config, seed)
    elapsed = time.perf_counter() - t0
    traj = time_parameterize(waypoints, config.max_velocity, config.max_acceleration,
                             config.rate_hz)
    return JointPlan(waypoints=waypoints, trajectory=traj, planning_time_s=elapsed,
                     rate_hz=config.rate_hz)
