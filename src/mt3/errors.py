"""Every error mt3 raises on bad input. Messages say what was wrong and what to do."""
from __future__ import annotations


class MT3Error(Exception):
    """Base class of all mt3 errors."""


class InvalidDemo(MT3Error, ValueError):
    """A demonstration failed validation; `field` names the offending field."""

    def __init__(self, field: str, problem: str):
        self.field = field
        self.problem = problem
        super().__init__(f"invalid demo field {field!r}: {problem}")


class InvalidPointCloud(MT3Error, ValueError):
    """A point cloud is empty, has NaN/inf, or the wrong shape."""


class StoreError(MT3Error):
    """A DemoStore cannot be opened, read or written; the message has the path and the cause."""


class StoreVersionError(StoreError):
    """A DemoStore was written by a newer or unknown schema version."""


class DemoNotFound(StoreError, KeyError):
    """No demo with the requested id is in the store."""


class UnknownSkillError(MT3Error, LookupError):
    """A command matches no known micro skill; `suggestions` lists the closest ones."""

    def __init__(self, command: str, suggestions: list[str] | tuple[str, ...] = ()):
        self.command = command
        self.suggestions = list(suggestions)
        hint = f" Closest known skills: {', '.join(self.suggestions)}." if self.suggestions else ""
        super().__init__(f"no known micro skill matches {command!r}.{hint}")


class LanguageModelError(MT3Error):
    """The language model server did not answer, or answered with no usable text; the message has its URL."""


class RetrievalFailed(MT3Error):
    """Retrieval found no usable demonstration (for example no demo of the skill)."""


class InvalidObservation(MT3Error, ValueError):
    """An Observation (or one of its arrays) has the wrong shape, dtype or non-finite values."""


class SegmentationFailed(MT3Error):
    """The target object could not be segmented in the observation."""


class ObjectNotRecognized(SegmentationFailed):
    """The segmented object does not have the shape of the noun it was segmented as (a wrong object)."""


class RegistrationFailed(MT3Error):
    """Pose estimation is not confident enough to move the robot on it."""

    def __init__(self, message: str, fitness: float | None = None, inlier_rmse: float | None = None):
        self.fitness = fitness
        self.inlier_rmse = inlier_rmse
        super().__init__(message)



class CameraMoved(RegistrationFailed):
    """The live scene registers to the demos' only with a correction too large to be calibration drift:
    the head camera (or the workcell) has moved since the demos were recorded."""


class PlanningFailed(MT3Error):
    """No collision-free motion to the goal was found; the robot did not move."""


class IKFailed(PlanningFailed):
    """Inverse kinematics found no joint configuration for the goal pose."""


class SafetyViolation(MT3Error):
    """A commanded motion breaks a safety limit (`mt3.robot.safety`); the robot did not make it.

    step: the index of the offending action or trajectory pose (None: a single command). pose: its
    (4, 4) T_world_ee as nested lists (None for a gripper command). limit: the limit's name in
    `SafetyLimits`. value, bound: what was measured and what is allowed.
    """

    def __init__(self, message: str, *, limit: str, step: int | None = None, pose: list | None = None,
                 value: float | None = None, bound: float | None = None):
        self.limit, self.step, self.pose, self.value, self.bound = limit, step, pose, value, bound
        super().__init__(message)


class SimError(MT3Error):
    """The simulator could not build or run the requested scene or task."""


class UnknownTask(SimError, LookupError):
    """A task, micro skill or object category name is not registered."""


class DemoRejected(SimError):
    """A scripted demonstration failed its own success check and was not kept."""


class ModelError(MT3Error):
    """A learned model could not be loaded or saved (missing file, wrong config)."""


class ConfigError(MT3Error, ValueError):
    """A configuration value is invalid."""


class InvalidTransform(MT3Error, ValueError):
    """A rotation, quaternion or rigid transform is malformed (wrong shape, NaN, not orthonormal)."""


class JournalError(MT3Error):
    """A benchmark run's episode journal (`episodes.jsonl`) is corrupted, or does not belong to the run resumed."""
