"""Tasks (a micro skill on one object instance), the seeded `TaskSuite`, and episode setup.

`TaskSuite(SuiteConfig(seed=0, n_instances=5))` enumerates skill x instance tasks from the
registries (`SKILLS`, `CATEGORIES`); nothing is written per task. `task.make_scene(rng)`
places the target anywhere in the 80 x 45 cm task space (yaw within +-yaw_range, fronts of
articulated objects turned toward the robot) and 5-20 non-overlapping distractors.
`make_episode(task, rng)` builds the world, the robot, the initial joint states and (for
two-object skills) puts the secondary object in the closed gripper.
"""
from __future__ import annotations

import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from mt3.errors import ConfigError, SimError
from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES, ObjectInstance, make_distractor, make_instance
from mt3.sim.scene import TABLE_HEIGHT, TASK_SPACE_XY_HI, TASK_SPACE_XY_LO, SceneObject
from mt3.sim.skills import SKILLS, MicroSkill, SkillContext, get_skill

SPLITS = ("seen", "unseen", "all")
PARK_POSE = se3.make_4dof(0.2, 0.6, TABLE_HEIGHT + 0.6, 0.0)   # secondary objects before the grasp
REACH_SLACK = 0.03        # m the scripted EE keyframes may leave the task space by
CLEARANCE = 0.012         # m between footprints
TARGET_MARGIN = 0.04      # m of free table kept around the target for the gripper
#: Distractors may also lie a little outside the task space (still on the table, in view).
CLUTTER_XY_LO, CLUTTER_XY_HI = (0.33, -0.52), (0.95, 0.52)


@dataclass
class SuiteConfig:
    """seed: everything (instances, scenes) derives from it. n_instances per category.
    skills: names (None = all registered). yaw_range_deg: +- range of the target yaw.
    distractors: (min, max) count. split: "seen", "unseen" or "all" instances."""

    seed: int = 0
    n_instances: int = 5
    skills: tuple[str, ...] | None = None
    yaw_range_deg: float = 45.0
    distractors: tuple[int, int] = (5, 20)
    split: str = "all"

    def __post_init__(self) -> None:
        if self.n_instances < 1:
            raise ConfigError(f"SuiteConfig.n_instances must be >= 1, got {self.n_instances}")
        if not 0 <= self.yaw_range_deg <= 180:
            raise ConfigError(f"SuiteConfig.yaw_range_deg must be in [0, 180], got {self.yaw_range_deg}")
        lo, hi = (int(v) for v in self.distractors)
        if not 0 <= lo <= hi:
            raise ConfigError(f"SuiteConfig.distractors must be (min, max) with 0 <= min <= max, got {self.distractors}")
        self.distractors = (lo, hi)
        if self.split not in SPLITS:
            raise ConfigError(f"SuiteConfig.split must be one of {SPLITS}, got {self.split!r}")
        if self.skills is not None:
            self.skills = tuple(get_skill(s).name for s in self.skills)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["skills"] = list(self.skills) if self.skills is not None else None
        d["distractors"] = list(self.distractors)
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SuiteConfig":
        d = dict(d)
        if d.get("skills") is not None:
            d["skills"] = tuple(d["skills"])
        if "distractors" in d:
            d["distractors"] = tuple(d["distractors"])
        return cls(**d)


@dataclass(frozen=True)
class Task:
    """A micro skill on one target instance (+ the held secondary instance for two-object skills)."""

    skill: MicroSkill
    instance: ObjectInstance
    secondary: ObjectInstance | None = None
    yaw_range_deg: float = 45.0
    distractors: tuple[int, int] = (5, 20)

    @property
    def id(self) -> str:
        return f"{self.skill.name}/{self.instance.id}"

    @property
    def description(self) -> str:
        return self.skill.description

    @property
    def target(self) -> str:
        """Scene label of the target (alignment) object: its category noun."""
        return self.instance.category

    @property
    def split(self) -> str:
        return self.instance.split

    # ------------------------------------------------------------------ scene
    def sample_target_pose(self, rng: np.random.Generator) -> np.ndarray:
        """T_world_obj: origin uniform in the task space (kept inside by up to 10 cm), yaw within range,
        resampled until every scripted EE keyframe (e.g. an opened drawer's handle) lies over the
        task space, so the interaction is reachable."""
        r = min(self.instance.footprint_radius, 0.10)
        lo, hi = np.array(TASK_SPACE_XY_LO), np.array(TASK_SPACE_XY_HI)
        sec = self.secondary.params if self.secondary is not None else None
        keys_xy = np.array([k.T_obj_ee[:2, 3] for k in self.skill.demonstrator(self.instance.params, sec)])
        faces = CATEGORIES[self.instance.category].faces_robot
        for _ in range(200):
            x, y = rng.uniform(lo + r, hi - r)
            yaw = np.deg2rad(self.yaw_range_deg) * rng.uniform(-1.0, 1.0)
            if faces:
                yaw += np.arctan2(-y, -x)  # object +x (its front) toward the robot base
            T = se3.make_4dof(x, y, TABLE_HEIGHT, yaw)
            pts = keys_xy @ T[:2, :2].T + T[:2, 3]
            if np.all(pts >= lo - REACH_SLACK) and np.all(pts <= hi + REACH_SLACK):
                return T
        raise SimError(f"task {self.id}: no target pose keeps the interaction inside the task space")

    def make_scene(self, rng: np.random.Generator) -> list[SceneObject]:
        """Target at a random pose, the secondary parked (moved into the gripper by make_episode),
        and 5-20 distractors that overlap neither the target's footprint nor each other."""
        T = self.sample_target_pose(rng)
        cat = CATEGORIES[self.instance.category]
        objects = [SceneObject(self.target, self.instance.builder(), T, free=cat.free, category=cat.name)]
        if self.secondary is not None:
            sec = CATEGORIES[self.secondary.category]
            objects.append(SceneObject(self.secondary.category, self.secondary.builder(), PARK_POSE.copy(),
                                       free=sec.free, category=sec.name))
        center = (T @ np.array([*self.instance.footprint_center, 0.0, 1.0]))[:2]
        circles = [(center, self.instance.footprint_radius + TARGET_MARGIN)]
        n = int(rng.integers(self.distractors[0], self.distractors[1] + 1))
        lo, hi = np.array(CLUTTER_XY_LO), np.array(CLUTTER_XY_HI)
        for k in range(n):
            inst, xy = self._place_distractor(k, rng, circles, lo, hi)
            circles.append((xy, inst.footprint_radius))
            objects.append(SceneObject(f"distractor_{k}", inst.builder(),
                                       se3.make_4dof(xy[0], xy[1], TABLE_HEIGHT, rng.uniform(-np.pi, np.pi)),
                                       free=True, category="distractor"))
        return objects

    def _place_distractor(self, k: int, rng: np.random.Generator, circles: list, lo: np.ndarray,
                          hi: np.ndarray) -> tuple[ObjectInstance, np.ndarray]:
        """A distractor and a free xy for it (rejection sampling; a new shape when one does not fit)."""
        for _ in range(10):
            inst = make_distractor(k, rng)
            r = inst.footprint_radius
            for _ in range(200):
                xy = rng.uniform(lo + r, hi - r)
                if all(np.linalg.norm(xy - c) >= r + rc + CLEARANCE for c, rc in circles):
                    return inst, xy
        raise SimError(f"could not place distractor {k} for task {self.id}; lower SuiteConfig.distractors")

    # ------------------------------------------------------------------ checks
    def context(self, world: Any) -> SkillContext:
        return SkillContext(target=self.target, params=self.instance.params,
                            secondary=self.secondary.category if self.secondary else None,
                            secondary_params=self.secondary.params if self.secondary else None,
                            rest_z=float(world.table_height))

    def success(self, world: Any) -> bool:
        """The micro skill's success predicate on the current simulator state."""
        return bool(self.skill.success(world, self.context(world)))

    def ground_truth(self, world: Any) -> dict:
        """For failure attribution: the target's current pose, instance id and split."""
        out = {"task": self.id, "instance": self.instance.id, "split": self.split,
               "T_world_obj": world.object_pose(self.target)}
        if self.secondary is not None:
            out["secondary_instance"] = self.secondary.id
            out["T_world_secondary"] = world.object_pose(self.secondary.category)
        return out


class TaskSuite:
    """All tasks skill x instance for a config, in a fixed order; deterministic from config.seed."""

    def __init__(self, config: SuiteConfig | None = None):
        self.config = config or SuiteConfig()
        c = self.config
        names = c.skills if c.skills is not None else tuple(SKILLS)
        self.tasks: list[Task] = []
        for name in names:
            skill = SKILLS[name]
            for i in range(c.n_instances):
                inst = make_instance(skill.category, i, c.seed)
                if c.split != "all" and inst.split != c.split:
                    continue
                sec = make_instance(skill.secondary, i, c.seed) if skill.secondary else None
                self.tasks.append(Task(skill, inst, sec, c.yaw_range_deg, c.distractors))
        self._by_id = {t.id: t for t in self.tasks}

    def __len__(self) -> int:
        return len(self.tasks)

    def __iter__(self):
        return iter(self.tasks)

    def __getitem__(self, key: int | str) -> Task:
        if isinstance(key, str):
            from mt3.sim.objects.base import lookup

            return lookup(self._by_id, key, "task")
        return self.tasks[key]

    def ids(self) -> list[str]:
        return [t.id for t in self.tasks]

    def skills(self) -> list[str]:
        return list(dict.fromkeys(t.skill.name for t in self.tasks))

    def scene_rng(self, task: Task, episode: int) -> np.random.Generator:
        """The generator for scene `episode` of a task: depends on (suite seed, task id, episode)
        only, so a task gets the same scenes in any suite (skill filter, split) with that seed."""
        return np.random.default_rng([self.config.seed, zlib.crc32(task.id.encode()), int(episode)])


@dataclass
class Episode:
    """A built world + robot for one task, ready to run (robot at home, physics settled)."""

    world: Any
    robot: Any
    task: Task
    info: dict = field(default_factory=dict)

    def success(self) -> bool:
        return self.task.success(self.world)


def make_episode(task: Task, rng: np.random.Generator, render: bool = True, depth_noise: bool = False) -> Episode:
    """Build the scene, reset the robot to home, set initial joints, grasp the secondary, settle."""
    from mt3.sim.robot import SimRobot
    from mt3.sim.scene import build_world

    objects = task.make_scene(rng)
    world = build_world(objects, seed=int(rng.integers(2**31)), depth_noise=depth_noise, render=render)
    robot = SimRobot(world, seed=int(rng.integers(2**31)))
    for suffix, q in task.skill.initial_joints(task.instance.params).items():
        name = f"{task.target}/{suffix}"
        world.data.joint(name).qpos[0] = q
    world.forward()
    if task.secondary is not None:
        grasp_secondary(world, robot, task)
    robot.hold(10)
    return Episode(world, robot, task, {"n_objects": len(objects)})


def teleport_arm(world: Any, robot: Any, T_world_ee: np.ndarray, carry: str | None = None) -> None:
    """Move the arm to T_world_ee by IK without simulating the motion; a held object (`carry`)
    keeps its pose relative to the EE. Raises IKFailed if unreachable."""
    T_ee_obj = None
    if carry is not None:
        T_ee_obj = se3.inverse(world.T_world_ee) @ world.object_pose(carry)
    q = robot.solve_ik(T_world_ee)[0]
    world.set_arm_qpos(q)
    if T_ee_obj is not None:
        world.set_object_pose(carry, world.T_world_ee @ T_ee_obj)


def grasp_secondary(world: Any, robot: Any, task: Task) -> None:
    """Put the secondary object between the open fingers at the home pose (out of the head
    camera's view) and close the gripper on it."""
    label = task.secondary.category
    T_obj_ee = task.skill.secondary_grasp(task.secondary.params)
    T_world_obj = world.T_world_ee @ se3.inverse(T_obj_ee)
    world.set_gripper(1.0)
    prev = world.gripper_state
    for k in range(60):            # pin the object while the fingers close (until they settle)
        world.set_object_pose(label, T_world_obj)
        robot.hold(1)
        now = world.gripper_state
        if k >= 5 and abs(now - prev) < 1e-3:
            break
        prev = now
    robot.hold(10)
    if not world.grasped(label):
        raise SimError(f"task {task.id}: the {label} did not stay in the gripper at reset")
