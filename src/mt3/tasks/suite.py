"""Tasks (a micro skill on one object instance) and the seeded `TaskSuite`.

`TaskSuite(SuiteConfig(seed=0, n_instances=5))` enumerates skill x instance tasks from the
registries (`SKILLS`, `CATEGORIES`); nothing is written per task. `task.make_scene(rng)`
places the target anywhere in the 80 x 45 cm task space (yaw within +-yaw_range, fronts of
articulated objects turned toward the robot) and 5-20 non-overlapping distractors, which may
be other instances of the target's category (never the same instance).
`mt3.tasks.episode.make_episode(task, rng)` builds the world from a scene.
"""
from __future__ import annotations

import dataclasses
import itertools
import zlib
from collections import Counter
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from mt3.config import plain_fields
from mt3.errors import ConfigError, SimError
from mt3.geometry import se3
from mt3.sim.objects import CATEGORIES, ObjectInstance, make_distractor, make_instance
from mt3.sim.objects.base import TRAINING_SEED, lookup, split_of
from mt3.sim.scene import TABLE_HEIGHT, TASK_SPACE_XY_HI, TASK_SPACE_XY_LO, SceneObject
from mt3.tasks.family import MicroSkill, SkillContext
from mt3.tasks.registry import SKILLS, get_skill, paper_tasks

SPLITS = ("seen", "unseen", "all")
#: How tasks are chosen: None, every selected skill on every instance index; "paper", as many tasks per
#: macro skill and split as the paper's tables give it (`paper_allocation`).
ALLOCATIONS = (None, "paper")
PARK_POSE = se3.make_4dof(0.2, 0.6, TABLE_HEIGHT + 0.6, 0.0)   # secondary objects before the grasp
REACH_SLACK = 0.03        # m the scripted EE keyframes may leave the task space by
CLEARANCE = 0.012         # m between footprints
TARGET_MARGIN = 0.04      # m of free table kept around the target for the gripper
SCENE_TRIES = 5           # target poses tried before a scene that fits no minimum of distractors fails
#: Distractors may also lie a little outside the task space (still on the table, in view).
CLUTTER_XY_LO, CLUTTER_XY_HI = (0.33, -0.52), (0.95, 0.52)


@dataclass
class SuiteConfig:
    """seed: everything (instances, scenes) derives from it. n_instances per category.
    skills: names (None = all registered). yaw_range_deg: +- range of the target yaw.
    distractors: (min, max) count. split: "seen", "unseen" or "all" instances.
    perturb_grasp: held objects start at a grasp perturbed per episode (+-1 cm, +-10 deg).
    same_category: chance that a scene holds 1-2 other instances of the target's category among
    its distractors. per_macro: with `skills` None, only the first k registered micro skills of
    each macro skill. indices: explicit instance indices (instead of 0..n_instances-1).
    allocation: "paper" takes the tasks of `paper_allocation` (n_instances, per_macro and indices are
    then unused; `skills` and `split` still filter them)."""

    seed: int = 0
    n_instances: int = 5
    skills: tuple[str, ...] | None = None
    yaw_range_deg: float = 45.0
    distractors: tuple[int, int] = (5, 20)
    split: str = "all"
    perturb_grasp: bool = True
    same_category: float = 0.5
    per_macro: int | None = None
    indices: tuple[int, ...] | None = None
    allocation: str | None = None

    def __post_init__(self) -> None:
        plain_fields(self)
        if self.allocation not in ALLOCATIONS:
            raise ConfigError(f"SuiteConfig.allocation must be one of {ALLOCATIONS}, got {self.allocation!r}")
        if not 0 <= int(self.seed) < TRAINING_SEED:
            raise ConfigError(f"SuiteConfig.seed must be in [0, {TRAINING_SEED}): seeds from {TRAINING_SEED} on "
                              f"are the perception training stream, got {self.seed}")
        if self.n_instances < 1:
            raise ConfigError(f"SuiteConfig.n_instances must be >= 1, got {self.n_instances}")
        if not 0 <= self.yaw_range_deg <= 180:
            raise ConfigError(f"SuiteConfig.yaw_range_deg must be in [0, 180], got {self.yaw_range_deg}")
        lo, hi = (int(v) for v in self.distractors)
        if not 0 <= lo <= hi:
            raise ConfigError(f"SuiteConfig.distractors must be (min, max) with 0 <= min <= max, got {self.distractors}")
        self.distractors = (lo, hi)
        if not 0.0 <= float(self.same_category) <= 1.0:
            raise ConfigError(f"SuiteConfig.same_category is a probability, got {self.same_category}")
        if self.split not in SPLITS:
            raise ConfigError(f"SuiteConfig.split must be one of {SPLITS}, got {self.split!r}")
        if self.skills is not None:
            self.skills = tuple(get_skill(s).name for s in self.skills)
        if self.per_macro is not None and int(self.per_macro) < 1:
            raise ConfigError(f"SuiteConfig.per_macro must be >= 1, got {self.per_macro}")
        if self.indices is not None:
            self.indices = tuple(int(i) for i in self.indices)
            if not self.indices or min(self.indices) < 0:
                raise ConfigError(f"SuiteConfig.indices must be non-negative instance indices, got {self.indices}")

    def skill_names(self) -> tuple[str, ...]:
        """The micro skills this config selects, in registry order."""
        if self.skills is not None:
            return self.skills
        if self.per_macro is None:
            return tuple(SKILLS)
        taken: dict[str, int] = {}
        out = []
        for name, skill in SKILLS.items():
            if taken.get(skill.macro, 0) < self.per_macro:
                taken[skill.macro] = taken.get(skill.macro, 0) + 1
                out.append(name)
        return tuple(out)

    def instance_indices(self) -> tuple[int, ...]:
        return self.indices if self.indices is not None else tuple(range(self.n_instances))

    def pairs(self) -> list[tuple[str, int]]:
        """The (micro skill, instance index) pairs of the suite, before the split filter."""
        if self.allocation == "paper":
            chosen = set(self.skill_names())
            return [(name, i) for name, i in paper_allocation() if name in chosen]
        return [(name, i) for name in self.skill_names() for i in self.instance_indices()]

    def to_dict(self) -> dict:
        d = asdict(self)
        d["skills"] = list(self.skills) if self.skills is not None else None
        d["distractors"] = list(self.distractors)
        d["indices"] = list(self.indices) if self.indices is not None else None
        return d

    @classmethod
    def from_dict(cls, d: dict) -> "SuiteConfig":
        d = dict(d)
        if d.get("skills") is not None:
            d["skills"] = tuple(d["skills"])
        for key in ("distractors", "indices"):
            if d.get(key) is not None:
                d[key] = tuple(d[key])
        return cls(**d)


#: Suite presets (the `SuiteConfig` fields they set). quick: one micro skill per macro skill, 2 seen
#: + 1 unseen instance each; standard: up to 3 micro skills per macro skill, the same instances;
#: controlled: quick with the target yaw over +-180 deg; thousand: the paper's 1,000 seen and 100 unseen
#: tasks (`paper_allocation`).
SUITES: dict[str, dict[str, Any]] = {
    "quick": dict(per_macro=1, indices=(0, 1, 4)),
    "standard": dict(per_macro=3, indices=(0, 1, 4)),
    "controlled": dict(per_macro=1, indices=(0, 1, 4), yaw_range_deg=180.0),
    "thousand": dict(allocation="paper"),
    "all": dict(),
}


def split_indices(split: str):
    """The instance indices of a split, in order: seen 0, 1, 2, 3, 5, ...; unseen 4, 9, 14, ..."""
    return (i for i in itertools.count() if split_of(i) == split)


def paper_allocation() -> list[tuple[str, int]]:
    """(micro skill, instance index) pairs with the paper's task counts: for each split and macro skill,
    as many tasks as `seen_tasks.csv` / `unseen_tasks.csv` give that macro skill, dealt in turn over its
    registered micro skills (registry order), each on the split's next instance index, so no pair
    repeats. Seen tasks are on seen instances, unseen tasks on unseen ones. A macro skill of the
    tables with no registered micro skill is a ConfigError."""
    out = []
    for split in ("seen", "unseen"):
        need: Counter = Counter()
        for macro, _, n in paper_tasks(split):
            need[macro] += n
        for macro, n in need.items():
            skills = [name for name, s in SKILLS.items() if s.macro == macro]
            if not skills:
                raise ConfigError(f"the paper's {split} table gives macro skill {macro!r} {n} tasks, but no "
                                  "micro skill of it is registered")
            index = list(itertools.islice(split_indices(split), -(-n // len(skills))))
            out += [(skills[j % len(skills)], index[j // len(skills)]) for j in range(n)]
    order = {name: k for k, name in enumerate(SKILLS)}
    return sorted(out, key=lambda p: (order[p[0]], p[1]))


def preset_fields(preset: str, /, **overrides: Any) -> dict[str, Any]:
    """A suite preset's fields with every non-None override applied; explicit `skills` replace
    its `per_macro` selection and an explicit `n_instances` its `indices`."""
    fields = dict(lookup(SUITES, preset, "suite preset"))
    given = {k: v for k, v in overrides.items() if v is not None}
    if "skills" in given:
        fields.pop("per_macro", None)
    if "n_instances" in given:
        fields.pop("indices", None)
    return {**fields, **given}


def suite_config(name: str, **overrides: Any) -> SuiteConfig:
    """The SuiteConfig of a preset (see `preset_fields`)."""
    return SuiteConfig(**preset_fields(name, **overrides))


@dataclass(frozen=True)
class Task:
    """A micro skill on one target instance (+ the held secondary instance for two-object skills)."""

    skill: MicroSkill
    instance: ObjectInstance
    secondary: ObjectInstance | None = None
    yaw_range_deg: float = 45.0
    distractors: tuple[int, int] = (5, 20)
    perturb_grasp: bool = True
    same_category: float = 0.5

    @property
    def id(self) -> str:
        return f"{self.skill.name}/{self.instance.id}"

    @property
    def description(self) -> str:
        """The first phrasing: the command a demonstration records."""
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
        and 5-20 distractors that overlap neither the target's footprint nor each other (beyond the
        minimum count, as many as fit around a large target; a target pose that leaves no room for
        the minimum is redrawn, up to SCENE_TRIES times)."""
        cat = CATEGORIES[self.instance.category]
        for attempt in range(SCENE_TRIES):
            T = self.sample_target_pose(rng)
            objects = [SceneObject(self.target, self.instance.builder(), T, free=cat.free, category=cat.name)]
            if self.secondary is not None:
                sec = CATEGORIES[self.secondary.category]
                objects.append(SceneObject(self.secondary.category, self.secondary.builder(), PARK_POSE.copy(),
                                           free=sec.free, category=sec.name))
            try:
                return objects + self._distractors(T, rng)
            except SimError:
                if attempt == SCENE_TRIES - 1:
                    raise

    def _distractors(self, T_world_target: np.ndarray, rng: np.random.Generator) -> list[SceneObject]:
        """5-20 distractors around the target at T_world_target; SimError when not even the minimum fits."""
        center = (T_world_target @ np.array([*self.instance.footprint_center, 0.0, 1.0]))[:2]
        circles = [(center, self.instance.footprint_radius + TARGET_MARGIN)]
        n = int(rng.integers(self.distractors[0], self.distractors[1] + 1))
        lo, hi = np.array(CLUTTER_XY_LO), np.array(CLUTTER_XY_HI)
        kin = self._same_category_count(n, rng)
        out = []
        for k in range(n):
            try:
                inst, xy = self._place_distractor(k, rng, circles, lo, hi, same=k < kin)
            except SimError:
                if k < self.distractors[0]:
                    raise
                break  # the table is full: a large target keeps the distractors that fit
            circles.append((xy, inst.footprint_radius))
            out.append(SceneObject(f"distractor_{k}", inst.builder(),
                                   se3.make_4dof(xy[0], xy[1], TABLE_HEIGHT, rng.uniform(-np.pi, np.pi)),
                                   free=True, category=inst.category))
        return out

    def _same_category_count(self, n: int, rng: np.random.Generator) -> int:
        """How many distractors are other instances of the target's category (free categories only)."""
        if not CATEGORIES[self.instance.category].free or rng.uniform() >= self.same_category:
            return 0
        return min(n, int(rng.integers(1, 3)))

    def _kin(self, rng: np.random.Generator) -> ObjectInstance:
        """Another instance of the target's category (a different index, never the same instance)."""
        index = (self.instance.index + 1 + int(rng.integers(20))) % 21
        if index == self.instance.index:
            index = (index + 1) % 21
        return make_instance(self.instance.category, index, self.instance.seed)

    def _place_distractor(self, k: int, rng: np.random.Generator, circles: list, lo: np.ndarray,
                          hi: np.ndarray, same: bool = False) -> tuple[ObjectInstance, np.ndarray]:
        """A distractor (a clutter primitive, or with `same` an instance of the target's category)
        and a free xy for it (rejection sampling; a new object when one does not fit; a large
        same-category object that fits nowhere gives way to a clutter primitive)."""
        for attempt in range(10):
            inst = self._kin(rng) if same and attempt < 3 else make_distractor(k, rng)
            r = inst.footprint_radius
            for _ in range(200):
                xy = rng.uniform(lo + r, hi - r)
                if all(np.linalg.norm(xy - c) >= r + rc + CLEARANCE for c, rc in circles):
                    return inst, xy
        raise SimError(f"could not place distractor {k} for task {self.id}; lower SuiteConfig.distractors")

    # ------------------------------------------------------------------ checks
    def context(self, world: Any) -> SkillContext:
        monitors = [m for m in getattr(world, "monitors", ()) if getattr(m, "task_id", None) == self.id]
        return SkillContext(target=self.target, params=self.instance.params,
                            secondary=self.secondary.category if self.secondary else None,
                            secondary_params=self.secondary.params if self.secondary else None,
                            rest_z=float(world.table_height), skill_params=self.skill.params,
                            monitor=monitors[0] if monitors else None)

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
        self.tasks: list[Task] = []
        for name, i in c.pairs():
            skill = SKILLS[name]
            inst = make_instance(skill.category, i, c.seed)
            if c.split != "all" and inst.split != c.split:
                continue
            sec = make_instance(skill.secondary, i, c.seed) if skill.secondary else None
            if sec is not None:  # a receptacle made to fit its held object (a hole to its peg)
                inst = dataclasses.replace(inst, params=skill.family.fit(inst.params, sec.params, skill.params))
            self.tasks.append(Task(skill, inst, sec, c.yaw_range_deg, c.distractors,
                                   c.perturb_grasp, c.same_category))
        self._by_id = {t.id: t for t in self.tasks}

    def __len__(self) -> int:
        return len(self.tasks)

    def __iter__(self):
        return iter(self.tasks)

    def __getitem__(self, key: int | str) -> Task:
        if isinstance(key, str):
            return lookup(self._by_id, key, "task")
        return self.tasks[key]

    def ids(self) -> list[str]:
        return [t.id for t in self.tasks]

    def skills(self) -> list[str]:
        return list(dict.fromkeys(t.skill.name for t in self.tasks))

    def counts(self) -> dict[str, Any]:
        """Tasks per macro skill, micro skill, category and split; distinct object instances."""
        def tally(key) -> dict[str, int]:
            out: dict[str, int] = {}
            for t in self.tasks:
                out[key(t)] = out.get(key(t), 0) + 1
            return out

        instances = {t.instance.id for t in self.tasks} | {t.secondary.id for t in self.tasks if t.secondary}
        split = {"seen": 0, "unseen": 0, **tally(lambda t: t.split)}
        return {"macro": tally(lambda t: t.skill.macro), "micro": tally(lambda t: t.skill.name),
                "category": tally(lambda t: t.instance.category), "split": split,
                "instances": len(instances)}

    def scene_seed(self, task: Task, episode: int) -> list[int]:
        """The seed sequence of scene `episode` of a task: [suite seed, crc32(task id), episode]."""
        return [int(self.config.seed), zlib.crc32(task.id.encode()), int(episode)]

    def scene_rng(self, task: Task, episode: int) -> np.random.Generator:
        """The generator for scene `episode` of a task: depends on (suite seed, task id, episode)
        only, so a task gets the same scenes in any suite (skill filter, split) with that seed."""
        return np.random.default_rng(self.scene_seed(task, episode))


