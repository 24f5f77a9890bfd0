"""The micro-skill registry (data) and the paper's task tables.

`data/micro_skills.csv` has one row per micro skill: `name,family,target,secondary,params`, where
`params` is `key=value;key=value` (numbers parsed). Rows are checked when loaded: the family
exists, the target and secondary categories exist and carry the tags the family needs.
`data/seen_tasks.csv` / `unseen_tasks.csv` are the paper's tables (macro skill, micro skill,
number of tasks), used for the suites' task distribution and for reporting.
"""
from __future__ import annotations

import csv
import functools
from importlib import resources
from types import MappingProxyType
from typing import Any

from mt3.errors import ConfigError
from mt3.sim.objects import CATEGORIES
from mt3.sim.objects.base import lookup
from mt3.tasks.families import FAMILIES
from mt3.tasks.family import MicroSkill

#: The paper's 31 macro skills: short name -> the name in its task tables.
MACROS: dict[str, str] = {
    "place": "place object on/in/next to another object", "pick up": "pick up object",
    "insert": "insert object into another object", "remove": "remove object from another object",
    "wipe": "wipe object with another object", "pour": "pour from container into another container",
    "open": "open object", "close": "close object", "wash": "wash object with water",
    "stack": "stack objects", "hang": "hang object on another object", "press": "press object",
    "scoop": "scoop from container", "dust": "dust object with another object",
    "fill": "fill object with water", "turn on": "turn on device", "stir": "stir in container",
    "fold": "fold object", "reorient": "reorient object", "pull": "pull object", "iron": "iron object",
    "zip": "zip object", "unzip": "unzip object", "unfold": "unfold object", "twist": "twist object",
    "turn off": "turn off device", "sharpen": "sharpen object with another object",
    "push": "push object", "swipe": "swipe on object", "shake": "shake object",
    "light": "light object with lighter",
}


def _data(name: str):
    return resources.files("mt3.tasks").joinpath("data").joinpath(name)


def _value(text: str) -> Any:
    for cast in (int, float):
        try:
            return cast(text)
        except ValueError:
            pass
    return text


def parse_params(text: str) -> MappingProxyType:
    """"a=1;b=0.5;c=x" -> {"a": 1, "b": 0.5, "c": "x"} (read-only)."""
    out: dict[str, Any] = {}
    for item in filter(None, (t.strip() for t in (text or "").split(";"))):
        key, sep, value = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"micro-skill params item {item!r} is not key=value")
        out[key.strip()] = _value(value.strip())
    return MappingProxyType(out)


def _check(row: int, skill: MicroSkill) -> None:
    fam = skill.family
    for role, category, tags in (("target", skill.category, fam.targets),
                                 ("secondary", skill.secondary, fam.secondary_tags)):
        if category is None:
            continue
        if category not in CATEGORIES:
            raise ConfigError(f"micro_skills.csv row {row} ({skill.name!r}): unknown {role} category "
                              f"{category!r}")
        missing = set(tags) - set(CATEGORIES[category].tags)
        if missing:
            raise ConfigError(f"micro_skills.csv row {row} ({skill.name!r}): {role} {category!r} lacks "
                              f"the tags {sorted(missing)} that family {fam.name!r} needs")
    if (fam.secondary_grasp is None) != (skill.secondary is None):
        raise ConfigError(f"micro_skills.csv row {row} ({skill.name!r}): family {fam.name!r} "
                          f"{'needs' if fam.secondary_grasp else 'takes no'} secondary object")
    if fam.macro not in MACROS:
        raise ConfigError(f"family {fam.name!r}: macro {fam.macro!r} is not one of the paper's")


def load_skills(text: str) -> dict[str, MicroSkill]:
    """Parse and check a micro-skill table (the CSV's text)."""
    skills: dict[str, MicroSkill] = {}
    for row, rec in enumerate(csv.DictReader(text.splitlines()), start=2):
        name = (rec.get("name") or "").strip()
        if not name or name in skills:
            raise ConfigError(f"micro_skills.csv row {row}: {'duplicate' if name else 'empty'} name {name!r}")
        family = lookup(FAMILIES, (rec.get("family") or "").strip(), "macro family")
        skill = MicroSkill(name, family, rec["target"].strip(), (rec.get("secondary") or "").strip() or None,
                           parse_params(rec.get("params") or ""))
        _check(row, skill)
        skills[name] = skill
    return skills


SKILLS: dict[str, MicroSkill] = load_skills(_data("micro_skills.csv").read_text())


def get_skill(name: str) -> MicroSkill:
    """SKILLS[name], or UnknownTask naming the closest skills."""
    return lookup(SKILLS, name, "micro skill")


@functools.lru_cache(maxsize=2)
def paper_tasks(split: str = "seen") -> tuple[tuple[str, str, int], ...]:
    """The paper's table for `split` ("seen" or "unseen"): (macro short name, micro skill, tasks)."""
    if split not in ("seen", "unseen"):
        raise ConfigError(f"paper task tables are 'seen' or 'unseen', not {split!r}")
    by_long = {v: k for k, v in MACROS.items()}
    rows = csv.DictReader(_data(f"{split}_tasks.csv").read_text().splitlines())
    return tuple((by_long[r["macro_skill"]], r["micro_skill"], int(r["num_tasks"])) for r in rows)
