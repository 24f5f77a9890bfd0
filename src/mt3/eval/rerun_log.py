"""Rerun recordings of bench episodes: one `.rrd` file, one entity tree, per episode.

`TracedRobot` wraps the robot a policy drives and keeps what a recording shows: the first capture, the EE
pose after every command and the EE path of every planned motion. `write_episode` then writes, in the
world frame (m) of the policy:

    camera             Pinhole (K) at T_world_cam;  camera/rgb, camera/target_mask (the true target's)
    clouds/live        the live object cloud the policy segmented (Plan.points_live_world)
    clouds/demo        the retrieved demo's cloud as recorded;  clouds/demo_aligned  moved by T_delta
    alignment          the alignment pose T_world_ee_align (axes)
    trajectory/transferred   T_delta @ the demo's EE path (what MT3 replays)
    trajectory/planned       the EE path of each planned motion
    trajectory/executed      the EE pose after every command
    outcome            a text document: command, success, failure stage, error

Open one with `rerun runs/<name>/rerun/<file>.rrd` (`pip install rerun-sdk` gives the viewer).
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from mt3.geometry import se3


class TracedRobot:
    """A `Robot` that passes every call on and records the first observation, the EE pose after each
    servo / plan_to (`executed`, (n, 4, 4)) and the EE path of each planned motion (`planned`)."""

    def __init__(self, robot: Any):
        self.robot = robot
        self.control_hz = robot.control_hz
        self.first_observation = None
        self.executed: list[np.ndarray] = []
        self.planned: list[np.ndarray] = []

    def __getattr__(self, name: str) -> Any:   # joint_positions, reachability, ... of the wrapped robot
        return getattr(self.robot, name)

    def ee_pose(self) -> np.ndarray:
        return self.robot.ee_pose()

    def capture(self):
        observation = self.robot.capture()
        if self.first_observation is None:
            self.first_observation = observation
        return observation

    def servo(self, T_world_ee: np.ndarray) -> None:
        self.robot.servo(T_world_ee)
        self.executed.append(self.robot.ee_pose())

    def gripper(self, command: str, *args: Any, **kwargs: Any) -> None:
        self.robot.gripper(command, *args, **kwargs)

    def plan_to(self, T_world_ee: np.ndarray):
        report = self.robot.plan_to(T_world_ee)
        path = report.T_world_ee_path if report.T_world_ee_path is not None else report.T_world_ee_reached[None]
        self.planned.append(np.asarray(path))
        self.executed.extend(np.asarray(path))
        return report


def _axes(rr: Any, T: np.ndarray, length: float = 0.05) -> Any:
    """Arrows3D of a pose's x, y, z axes (red, green, blue)."""
    return rr.Arrows3D(origins=np.repeat(T[None, :3, 3], 3, axis=0), vectors=length * T[:3, :3].T,
                       colors=[[255, 0, 0], [0, 255, 0], [0, 0, 255]])


def write_episode(path: Path, trace: TracedRobot, plan: Any, demo: Any, record: dict[str, Any]) -> Path:
    """Write one episode's recording to `path` (.rrd); `plan`/`demo` may be None (no decision was made)."""
    import rerun as rr

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream("mt3", recording_id=f"{record.get('method')}:{record.get('task')}:{record.get('rollout')}")
    rec.save(str(path))
    obs = trace.first_observation
    if obs is not None:
        h, w = obs.depth.shape
        rec.log("camera", rr.Transform3D(translation=obs.T_world_cam[:3, 3], mat3x3=obs.T_world_cam[:3, :3]), static=True)
        rec.log("camera", rr.Pinhole(image_from_camera=obs.K, width=w, height=h), static=True)
        rec.log("camera/rgb", rr.Image(obs.rgb), static=True)
        target = record.get("category")
        if target in (obs.masks or {}):
            rec.log("camera/target_mask", rr.SegmentationImage(obs.masks[target].astype(np.uint8)), static=True)
    if plan is not None and plan.points_live_world is not None:
        rec.log("clouds/live", rr.Points3D(plan.points_live_world, colors=[150, 150, 150]), static=True)
    if demo is not None and plan is not None:
        points = demo.points_world()
        T_delta = np.eye(4) if plan.T_delta is None else np.asarray(plan.T_delta)
        rec.log("clouds/demo", rr.Points3D(points, colors=[60, 120, 230]), static=True)
        rec.log("clouds/demo_aligned", rr.Points3D(se3.apply(T_delta, points), colors=[230, 60, 60]), static=True)
        rec.log("trajectory/transferred", rr.LineStrips3D([(T_delta @ demo.T_world_ee)[:, :3, 3]], colors=[250, 200, 0]),
                static=True)
    if plan is not None and plan.T_world_ee_align is not None:
        rec.log("alignment", _axes(rr, np.asarray(plan.T_world_ee_align)), static=True)
    if trace.planned:
        rec.log("trajectory/planned", rr.LineStrips3D([p[:, :3, 3] for p in trace.planned], colors=[0, 200, 255]),
                static=True)
    if trace.executed:
        rec.log("trajectory/executed", rr.LineStrips3D([np.stack(trace.executed)[:, :3, 3]], colors=[0, 220, 120]),
                static=True)
    outcome = {k: record.get(k) for k in ("method", "task", "rollout", "command", "success", "failure", "error")}
    rec.log("outcome", rr.TextDocument(json.dumps(outcome, indent=1), media_type="text/markdown"), static=True)
    rec.flush()
    rec.disconnect()
    return path


__all__ = ["TracedRobot", "write_episode"]
