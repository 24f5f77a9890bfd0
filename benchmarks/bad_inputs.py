"""The "Bad inputs and faults" table of the README: each bad input handed to mt3, what it answers, and
whether the robot moved; then, from a fault run of the bench, each fault's outcome.

Inputs go through the public entry points (`Observation(...)`, `MT3.add_demo`, `MT3.plan`, `DemoStore`,
the config classes) and, for motions, through `mt3.robot.safety.SafetyMonitor` over a simulated robot
in a real MuJoCo scene; "moved" compares its joints before and after. An exception that is not an
`mt3.errors` one is printed as ESCAPED (a bug).

    MUJOCO_GL=egl .venv/bin/python benchmarks/bad_inputs.py [--run RUN_DIR ...]
"""
from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
from pathlib import Path
from typing import Any, Callable

import numpy as np

from mt3 import MT3, DemoStore
from mt3.data.synthetic import synthetic_demo
from mt3.errors import MT3Error
from mt3.robot.protocol import Observation

Row = tuple[str, str, str]   # (input, outcome, robot moved)


def outcome(action: Callable[[], Any]) -> str:
    """The mt3 error an action raises (class: first sentence), "accepted: ..." if none, or ESCAPED."""
    try:
        result = action()
    except MT3Error as exc:
        first = str(exc).split("; ")[0].split(". ")[0]
        return f"`{type(exc).__name__}`: {first[:150]}"
    except Exception as exc:  # noqa: BLE001 - exactly what the table must expose
        return f"ESCAPED `{type(exc).__name__}`: {str(exc)[:120]}"
    return f"accepted{': ' + result if isinstance(result, str) else ''}"


def _demo(**changes: Any):
    demo = synthetic_demo(0, skill="pick up mug", object_name="mug", height=96, width=128)
    return dataclasses.replace(demo, **changes)


def _observation(demo, **changes: Any) -> dict[str, Any]:
    fields = dict(rgb=demo.rgb, depth=demo.depth, K=demo.K, T_world_cam=demo.T_world_cam,
                  T_world_ee=demo.T_world_ee[0], masks={"mug": demo.mask})
    return {**fields, **changes}


def data_rows(tmp: Path) -> list[Row]:
    """Demos, observations, clouds, commands, stores and configs: nothing here can move a robot."""
    mt3 = MT3(DemoStore(tmp / "store"))
    good = _demo()
    mt3.add_demo(good)
    depth_mm = (good.depth * 1000).astype(np.uint16)
    nan_depth = good.depth.copy()
    nan_depth[:4] = np.nan
    bent = good.T_world_ee.copy()
    bent[3, :3, :3] *= 1.1

    def plan(**changes: Any) -> Callable[[], Any]:
        return lambda: mt3.plan(Observation(**_observation(good, **changes)), "pick up the mug")

    checked = MT3(mt3.store, camera_check="demo")
    moved = good.T_world_cam.copy()
    moved[:3, 3] += (0.0, 0.0, 0.03)

    def accepted_nan() -> str:
        obs = Observation(**_observation(good, depth=nan_depth))
        mt3.plan(obs, "pick up the mug")
        return f"{obs.n_invalid_depth} NaN pixels counted and set to 0 (invalid); the plan went on"

    encoder = mt3.encoder
    from mt3.errors import StoreError  # noqa: F401  (documentation: what a damaged store raises)

    not_a_store = tmp / "junk"
    not_a_store.mkdir()
    (not_a_store / "file.txt").write_text("hello")
    rows = [
        ("Demo: depth as uint16 millimetres", outcome(lambda: mt3.add_demo(_demo(depth=depth_mm)))),
        ("Demo: NaN depth pixels", outcome(lambda: mt3.add_demo(_demo(depth=nan_depth)))),
        ("Demo: empty target mask", outcome(lambda: mt3.add_demo(_demo(mask=np.zeros_like(good.mask))))),
        ("Demo: a non-rigid pose in T_world_ee", outcome(lambda: mt3.add_demo(_demo(T_world_ee=bent)))),
        ("Demo: a single pose (no motion)", outcome(lambda: mt3.add_demo(_demo(T_world_ee=good.T_world_ee[:1],
                                                                              gripper=good.gripper[:1],
                                                                              timestamps=None)))),
        ("Demo: gripper 2.0", outcome(lambda: mt3.add_demo(_demo(gripper=good.gripper * 0 + 2.0)))),
        ("Demo: NaN in metadata", outcome(lambda: mt3.add_demo(_demo(metadata={"x": float("nan")})))),
        ("Observation: depth as uint16 millimetres", outcome(lambda: Observation(**_observation(good, depth=depth_mm)))),
        ("Observation: float depth in millimetres", outcome(lambda: Observation(**_observation(good, depth=good.depth * 1000)))),
        ("Observation: NaN depth pixels", outcome(accepted_nan)),
        ("Observation: float RGB", outcome(lambda: Observation(**_observation(good, rgb=good.rgb / 255.0)))),
        ("Observation: depth of another size than RGB", outcome(lambda: Observation(**_observation(good, depth=good.depth[:-1])))),
        ("plan: the target's mask is empty", outcome(plan(masks={"mug": np.zeros_like(good.mask)}))),
        ("plan: no mask for the target", outcome(plan(masks={}))),
        ("plan (camera_check='demo'): the camera 3 cm higher than calibrated (only a table to see)",
         outcome(lambda: checked.plan(Observation(**_observation(good, T_world_cam=moved)), "pick up the mug"))),
        ("plan: unknown command", outcome(lambda: mt3.plan(Observation(**_observation(good)), "juggle the chainsaws"))),
        ("plan: empty command", outcome(lambda: mt3.plan(Observation(**_observation(good)), "   "))),
        ("plan: a 100,000-character command", outcome(lambda: mt3.plan(Observation(**_observation(good)), "mug " * 25_000))),
        ("encoder: empty cloud", outcome(lambda: encoder.encode(np.zeros((0, 3), np.float32)))),
        ("encoder: NaN cloud", outcome(lambda: encoder.encode(np.full((100, 3), np.nan, np.float32)))),
        ("DemoStore: a directory that is not a store", outcome(lambda: DemoStore(not_a_store, create=False))),
        ("DemoStore: its data files truncated", outcome(lambda: _truncated_store(tmp))),
        ("bench: unknown fault", outcome(lambda: _config(faults=("gremlins",)))),
        ("bench: unknown method", outcome(lambda: _config(methods=("magic",)))),
    ]
    return [(name, result, "no motion possible") for name, result in rows]


def _config(**kwargs: Any):
    from mt3.eval.runner import BenchConfig

    return BenchConfig(**kwargs)


def _truncated_store(tmp: Path) -> Any:
    from mt3.eval.faults import break_store

    store = DemoStore(tmp / "broken")
    store.add(_demo())
    break_store(tmp / "broken")
    return DemoStore(tmp / "broken", create=False).get(store.list()[0])


def motion_rows() -> list[Row]:
    """Commands to a simulated robot through the safety monitor; whether its joints changed."""
    from mt3.policies.retiming import retime_within_limits
    from mt3.robot.safety import SafetyLimits, SafetyMonitor
    from mt3.robot.workspace import Workspace
    from mt3.sim.scene import TABLE_HEIGHT
    from mt3.tasks.episode import make_episode
    from mt3.tasks.suite import SuiteConfig, TaskSuite

    task = next(iter(TaskSuite(SuiteConfig(skills=("pick up mug",), n_instances=1))))
    episode = make_episode(task, np.random.default_rng(0))
    robot = episode.robot
    workspace = Workspace((0.2, -0.5, -0.25), (1.05, 0.55, 0.35))
    T0 = np.eye(4)
    T0[:3, :3], T0[:3, 3] = np.diag([1.0, -1.0, -1.0]), [0.55, 0.0, 0.15]   # top-down, over the table

    def at(dx: float = 0.0, dy: float = 0.0, dz: float = 0.0) -> np.ndarray:
        T = T0.copy()
        T[:3, 3] += [dx, dy, dz]
        return T

    jolty = np.stack([at(dx=0.004 * i + (0.03 if i >= 20 else 0.0)) for i in range(40)])

    def replay(monitor: SafetyMonitor, T_world_ee: np.ndarray) -> str:
        """Servo through the poses (N, 4, 4), one per control period."""
        for T in T_world_ee:
            monitor.servo(T)
        return f"{len(T_world_ee)} periods for the demo's {len(jolty)}, every one within the limits"

    far_box, fast = Workspace((-2.0, -2.0, -0.5), (2.0, 2.0, 2.0)), dict(max_speed=100.0, max_acceleration=1e6)
    cases = [
        ("plan_to: a pose 0.6 m further out, inside a generous workspace", far_box, {}, lambda m: m.plan_to(at(dx=0.6))),
        ("plan_to: a pose 0.2 m outside the workspace", workspace, {}, lambda m: m.plan_to(at(dy=0.75))),
        ("servo: a target 3 cm into the table", workspace, {}, lambda m: m.servo(at(dz=TABLE_HEIGHT - 0.03 - T0[2, 3]))),
        ("servo: a 10 cm jump in one 1/30 s period (3 m/s)", workspace, {}, lambda m: m.servo(at(dx=0.1))),
        ("servo: a NaN pose", workspace, {}, lambda m: m.servo(np.full((4, 4), np.nan))),
        ("open-loop plan: one unreachable pose at step 20 of 40", far_box, fast,
         lambda m: m.check_trajectory(np.stack([at(dx=0.005 * i + (0.6 if i == 20 else 0.0)) for i in range(40)]))),
        ("gripper: close right after opening", workspace, {}, lambda m: (m.gripper("open"), m.gripper("close"))),
        ("replay as recorded: a demo with a jolt (one 3.4 cm step among 4 mm ones, 1/30 s each)", workspace, {},
         lambda m: replay(m, jolty)),
        ("replay slowed to the limits (`retime_within_limits`): the same demo", workspace, {},
         lambda m: replay(m, retime_within_limits(jolty, np.zeros(len(jolty)), robot.control_hz, m.limits)[0])),
    ]
    rows = []
    try:
        for name, box, limits, action in cases:
            robot.plan_to(T0)   # every case starts from rest over the table
            monitor = SafetyMonitor(robot, box, SafetyLimits(table_z=TABLE_HEIGHT, **limits))
            q0 = robot.joint_positions()
            result = outcome(lambda: action(monitor))
            moved = not np.allclose(q0, robot.joint_positions(), atol=1e-3)
            rows.append((name, result, "yes" if moved else "no"))
    finally:
        episode.world.close()
    return rows


def fault_rows(runs: list[Path]) -> list[Row]:
    """One row per fault of bench runs' episodes (results.json; mt3 only), counted as the report's fault
    table counts them; a later run's row of a fault replaces an earlier one's."""
    from mt3.eval.fault_report import fault_rows as count

    rows: dict[str, Row] = {}
    for run in runs:
        for r in count(json.loads((run / "results.json").read_text())["episodes"]):
            if r["fault"] == "none" or r["method"] != "mt3":
                continue
            n = r["episodes"]
            rows[r["fault"]] = (f"bench fault: {r['fault']} (`{run.name}`)",
                                f"{r['successes']}/{n} succeeded, {r['refusals']}/{n} refused before moving "
                                f"({r['refused_by_planning_or_safety']} by planning or the safety monitor)",
                                f"in {r['moved']}/{n}, {r['unsafe']} of them unsafe")
    return list(rows.values())


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--run", type=Path, nargs="*", default=[], help="bench run directories made with --faults")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        rows = data_rows(Path(tmp)) + motion_rows() + fault_rows(args.run)
    print("| input or fault | what mt3 does | robot moved |")
    print("|---|---|---|")
    for name, result, moved in rows:
        print(f"| {name} | {result.replace('|', '/')} | {moved} |")
    escaped = [r for r in rows if r[1].startswith("ESCAPED")]
    print(f"\n{len(rows)} rows, {len(escaped)} escaped mt3.errors")


if __name__ == "__main__":
    main()
