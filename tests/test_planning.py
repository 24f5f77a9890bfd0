"""OMPL RRTConnect planning over a generic validity callable, and time parameterisation."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError, PlanningFailed
from mt3.robot.planning import PlannerConfig, plan, plan_path, time_parameterize

LO, HI = np.array([-1.0, -1.0]), np.array([1.0, 1.0])


def wall_free(q: np.ndarray) -> bool:
    """A wall at |x| < 0.1 blocking y < 0.7: paths must go over the top."""
    return not (abs(q[0]) < 0.1 and q[1] < 0.7)


def inside_shrunk_wall(q: np.ndarray, margin: float = 0.01) -> bool:
    """The wall shrunk by the planner's check resolution (segments are checked every 0.01)."""
    return abs(q[0]) < 0.1 - margin and q[1] < 0.7 - margin


def densify(path: np.ndarray, step: float = 1e-3) -> np.ndarray:
    out = [path[:1]]
    for a, b in zip(path[:-1], path[1:]):
        n = max(1, int(np.ceil(np.linalg.norm(b - a) / step)))
        out.append(a + np.linspace(0, 1, n + 1)[1:, None] * (b - a))
    return np.concatenate(out)


def test_path_goes_around_the_wall_and_is_valid_everywhere():
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    path = plan_path(start, goal, LO, HI, wall_free, PlannerConfig(time_limit_s=1.0))
    np.testing.assert_allclose(path[0], start)
    np.testing.assert_allclose(path[-1], goal)
    dense = densify(path)
    assert not any(inside_shrunk_wall(q) for q in dense)
    assert dense[:, 1].max() >= 0.69  # it had to climb over the wall


def test_trajectory_respects_limits_and_endpoints():
    result = plan(np.array([-0.5, 0.0]), np.array([0.5, 0.0]), LO, HI, wall_free,
                  PlannerConfig(max_velocity=0.8, max_acceleration=1.5, rate_hz=30.0))
    traj = result.trajectory
    np.testing.assert_allclose(traj[0], [-0.5, 0.0])
    np.testing.assert_allclose(traj[-1], [0.5, 0.0])
    vel = np.diff(traj, axis=0) * 30.0
    assert np.abs(vel).max() <= 0.8 + 1e-6
    assert not any(inside_shrunk_wall(q) for q in densify(traj))
    assert result.planning_time_s < 1.0
    assert result.duration_s == pytest.approx((len(traj) - 1) / 30.0)


def test_time_parameterize_trapezoid_rest_to_rest():
    wp = np.array([[0.0, 0.0], [1.0, -0.5]])
    traj = time_parameterize(wp, max_velocity=0.5, max_acceleration=1.0, rate_hz=100.0)
    vel = np.diff(traj, axis=0) * 100.0
    acc = np.diff(vel, axis=0) * 100.0
    assert np.abs(vel[:, 0]).max() == pytest.approx(0.5, abs=0.02)  # reaches cruise speed
    assert np.abs(acc).max() <= 1.0 + 0.05
    # Both joints move proportionally (straight line in joint space).
    np.testing.assert_allclose(traj[:, 1], -0.5 * traj[:, 0], atol=1e-9)
    # Duration of a trapezoid: d / v + v / a = 2 + 0.5 s.
    assert (len(traj) - 1) / 100.0 == pytest.approx(2.5, abs=0.02)


def test_start_or_goal_in_collision_raises():
    with pytest.raises(PlanningFailed, match="start"):
        plan_path(np.array([0.0, 0.0]), np.array([0.5, 0.0]), LO, HI, wall_free)
    with pytest.raises(PlanningFailed, match="goal"):
        plan_path(np.array([0.5, 0.0]), np.array([0.0, 0.2]), LO, HI, wall_free)
    with pytest.raises(PlanningFailed, match="outside joint limits"):
        plan_path(np.array([0.5, 0.0]), np.array([2.0, 0.0]), LO, HI, wall_free)


def test_enclosed_goal_fails_within_time_limit():
    def boxed(q: np.ndarray) -> bool:  # the goal sits inside a closed square ring
        r = np.abs(q - 0.5).max()
        return not (0.15 < r < 0.25)

    with pytest.raises(PlanningFailed, match="no collision-free path"):
        plan_path(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), LO, HI, boxed,
                  PlannerConfig(time_limit_s=0.3))


def test_config_validation():
    with pytest.raises(ConfigError):
        PlannerConfig(max_velocity=0.0)


def test_a_plan_depends_on_its_seed_only_not_on_the_plans_before_it():
    """The same problem and seed give the same waypoints after other plans in this process, and in a
    fresh process; the search and the simplification have no wall-clock limit in the way."""
    start, goal = np.array([-0.5, 0.0]), np.array([0.5, 0.0])
    first = plan_path(start, goal, LO, HI, wall_free, seed=7)
    for seed in range(3):   # other plans advance OMPL's random streams
        plan_path(np.array([-0.6, 0.1]), np.array([0.4, -0.2]), LO, HI, wall_free, seed=seed)
    np.testing.assert_array_equal(plan_path(start, goal, LO, HI, wall_free, seed=7), first)
    slow = PlannerConfig(time_limit_s=30.0)   # a longer safety net changes nothing
    np.testing.assert_array_equal(plan_path(start, goal, LO, HI, wall_free, slow, seed=7), first)
    others = [plan_path(start, goal, LO, HI, wall_free, seed=s) for s in (8, 9, 10)]
    assert any(not np.array_equal(p, first) for p in others)   # the seed does reach the sampler

    import subprocess
    import sys

    code = ("import numpy as np; from mt3.robot.planning import plan_path; "
            "w = lambda q: not (abs(q[0]) < 0.1 and q[1] < 0.7); "
            "print(repr(plan_path(np.array([-0.5, 0.0]), np.array([0.5, 0.0]), -np.ones(2), np.ones(2), w, "
            "seed=7).tolist()))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    np.testing.assert_array_equal(np.array(eval(out)), first)


def test_the_search_stops_at_its_collision_check_budget():
    checks = []

    def boxed(q: np.ndarray) -> bool:
        checks.append(1)
        return not (0.15 < np.abs(q - 0.5).max() < 0.25)

    with pytest.raises(PlanningFailed, match="budget 2000"):
        plan_path(np.array([-0.5, -0.5]), np.array([0.5, 0.5]), LO, HI, boxed,
                  PlannerConfig(max_checks=2000, time_limit_s=60.0))
    assert 2000 < len(checks) < 2000 + 500     # stopped within an iteration past the budget


@pytest.mark.timeout(60)   # the unbounded simplifier took minutes here (seed 4)
def test_simplifying_a_path_through_a_maze_stays_cheap():
    """Near obstacles the B-spline smoothing's subdivisions outlive the vertex reduction; the states
    (and the square cost of collapsing them) must not grow round after round."""
    walls = [(0.2, 0.0, 0.75), (0.4, 0.25, 1.0), (0.6, 0.0, 0.75), (0.8, 0.25, 1.0)]   # x, y from, y to
    budget, checks = 100_000, [0]

    def free(q: np.ndarray) -> bool:
        checks[0] += 1   # past the budget every state is in collision: the simplifier then changes nothing
        return checks[0] <= budget and not any(abs(q[0] - x) < 0.02 and lo <= q[1] <= hi for x, lo, hi in walls)

    for seed in range(6):
        checks[0] = 0
        path = plan_path(np.array([0.1, 0.5]), np.array([0.9, 0.5]), np.zeros(2), np.ones(2), free,
                         PlannerConfig(resolution=0.005, max_checks=50_000), seed=seed)
        assert checks[0] < budget, f"seed {seed}: {checks[0]} collision checks"
        assert len(path) < 40
        np.testing.assert_allclose(path[[0, -1]], [[0.1, 0.5], [0.9, 0.5]])
