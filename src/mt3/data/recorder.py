"""Record a demonstration on any robot while a person moves the arm (kinesthetic teaching or teleoperation).

MT3's demonstration (paper, Methods) is the first RGB-D frame of the head camera, the target's mask, and
the end-effector poses and gripper state at 30 Hz from the alignment pose on. `DemoRecorder` takes them
from any `mt3.robot.Robot` that can also report its gripper (`gripper_state()`: 0 open .. 1 closed, as
commanded) -- the robot's own teach mode, or a teleoperation device, moves the arm; the recorder only
reads it:

    recorder = DemoRecorder(robot, "open the drawer")   # skill and object noun parsed from the description
    recorder.start()        # arm at the alignment pose: the first frame, the mask, the first sample
    ...                     # the person demonstrates; recorder.sample() at 30 Hz (see `record_for`)
    demo = recorder.stop()  # a validated Demo (InvalidDemo when too short)

The first frame should be taken with the arm out of the camera's view of the object (the home pose),
before the person moves it to the alignment pose: `start(observation)` takes a frame captured earlier.
"""
from __future__ import annotations

import time
from typing import Any, Callable

import numpy as np

from mt3.data.demo import Demo
from mt3.errors import ConfigError, InvalidDemo
from mt3.robot.protocol import Observation

MIN_SAMPLES = 10
MIN_MASK_PIXELS = 50


def parse_description(description: str, object_name: str | None = None, skill: str | None = None) -> tuple[str, str]:
    """(micro skill, target object noun) of a demonstration description ("open the drawer" -> ("open
    drawer", "drawer")); a two-object skill needs `object_name` (which one is the target is the skill's
    business: the bowl in "place the mug in the bowl", the plate in "wipe the plate with the sponge")."""
    from mt3.retrieval.language import parse_command

    parsed = parse_command(description)   # UnknownSkillError when no template fits
    if object_name is None:
        if len(parsed.objects) != 1:
            raise ConfigError(f"{description!r} names {len(parsed.objects)} objects ({', '.join(parsed.objects)}); "
                              "say which is the target the demo aligns to (--object)")
        object_name = parsed.objects[0]
    return skill or parsed.skill, object_name


class DemoRecorder:
    """One demonstration from `robot` (a `Robot` with `gripper_state()`).

    segmenter: gives the target's mask in the first frame (`segment(observation, object_name)`; default:
    mt3.api's, which reads the simulator's masks). rate_hz: the sampling rate `record_for` keeps.
    """

    def __init__(self, robot: Any, description: str, *, object_name: str | None = None, skill: str | None = None,
                 segmenter: Any = None, rate_hz: float = 30.0, metadata: dict[str, Any] | None = None):
        if not callable(getattr(robot, "gripper_state", None)):
            raise ConfigError(f"{type(robot).__name__} has no gripper_state(); a robot to teach on must report "
                              "its gripper (0 open .. 1 closed) besides the Robot protocol")
        if not rate_hz > 0:
            raise ConfigError(f"rate_hz must be > 0, got {rate_hz}")
        self.robot, self.description, self.rate_hz = robot, description, float(rate_hz)
        self.skill, self.object_name = parse_description(description, object_name, skill)
        if segmenter is None:
            from mt3.api import default_components

            segmenter = default_components()["segmenter"]
        self.segmenter, self.metadata = segmenter, dict(metadata or {})
        self._first: tuple[Observation, np.ndarray] | None = None
        self._poses: list[np.ndarray] = []
        self._grips: list[float] = []
        self._times: list[float] = []
        self._t0 = 0.0

    def start(self, observation: Observation | None = None) -> None:
        """Begin at the alignment pose: the first frame (`observation`, or a capture now) and its mask
        (SegmentationFailed when the target is not found; of several objects of the noun, the one nearest
        the gripper), then the first sample."""
        from mt3.perception.instance_choice import segment_near

        obs = observation if observation is not None else self.robot.capture()
        mask = np.asarray(segment_near(self.segmenter, obs, self.object_name, obs.T_world_ee[:3, 3]), bool)
        if int(mask.sum()) < MIN_MASK_PIXELS:
            raise InvalidDemo("mask", f"the {self.object_name!r} covers {int(mask.sum())} pixels of the first frame "
                                      f"(< {MIN_MASK_PIXELS}); move the arm out of the camera's view and start again")
        self._first = (obs, mask)
        self._poses, self._grips, self._times = [], [], []
        self._t0 = time.monotonic()
        self.sample()

    def sample(self, t: float | None = None) -> None:
        """Record the current EE pose and gripper at time `t` (s since start; default the wall clock)."""
        if self._first is None:
            raise ConfigError("call start() before sample()")
        self._poses.append(np.asarray(self.robot.ee_pose(), np.float64).copy())
        self._grips.append(float(self.robot.gripper_state()))
        self._times.append(time.monotonic() - self._t0 if t is None else float(t))

    def stop(self) -> Demo:
        """The recorded Demo (validated); InvalidDemo when fewer than MIN_SAMPLES samples were taken."""
        if self._first is None:
            raise ConfigError("call start() before stop()")
        if len(self._poses) < MIN_SAMPLES:
            raise InvalidDemo("T_world_ee", f"{len(self._poses)} samples recorded, fewer than {MIN_SAMPLES}; "
                                            "demonstrate for longer")
        obs, mask = self._first
        return Demo(description=self.description, skill=self.skill, object_name=self.object_name, rgb=obs.rgb,
                    depth=obs.depth, mask=mask, K=obs.K, T_world_cam=obs.T_world_cam,
                    T_world_ee=np.stack(self._poses), gripper=np.asarray(self._grips), rate_hz=self.rate_hz,
                    timestamps=np.asarray(self._times),
                    metadata={"source": "recorded", "robot": type(self.robot).__name__, **self.metadata})

    def record_for(self, seconds: float | None = None, stop: Callable[[], bool] = lambda: False) -> Demo:
        """Sample at `rate_hz` in real time until `stop()` says so or `seconds` have passed; then `stop()`."""
        period = 1.0 / self.rate_hz
        k = 1
        while not stop() and (seconds is None or k * period <= seconds):
            delay = self._t0 + k * period - time.monotonic()
            if delay > 0:
                time.sleep(delay)
            self.sample()
            k += 1
        return self.stop()


__all__ = ["DemoRecorder", "parse_description"]
