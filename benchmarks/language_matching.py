"""How often the skill matcher maps a task's phrasings to its micro skill, with every micro skill known.

The store of the thousand-task suite knows all micro skills, each taught with its first phrasing (what
the scripted demos say); an episode says any of the skill's phrasings (`mt3.tasks.episode`). For every
micro skill of the registry this asks `SkillMatcher` (offline MiniLM) its other phrasings and counts:
right skill, wrong skill (a misread: the robot would act on another task), refused (UnknownSkillError:
the robot does not move). Prints the totals, per match method, and every miss.

    .venv/bin/python benchmarks/language_matching.py
"""
from __future__ import annotations

import collections
import time

from mt3.errors import UnknownSkillError
from mt3.retrieval.language import SkillMatcher
from mt3.tasks.registry import SKILLS


def main() -> None:
    skills = list(SKILLS.values())
    matcher = SkillMatcher([s.name for s in skills], descriptions={s.name: [s.descriptions[0]] for s in skills},
                           nouns={s.name: s.category for s in skills})
    counts, methods, misses = collections.Counter(), collections.Counter(), []
    t0 = time.perf_counter()
    for skill in skills:
        for text in skill.descriptions[1:]:
            try:
                match = matcher.match(text)
            except UnknownSkillError:
                counts["refused"] += 1
                misses.append(("refused", skill.name, text, ""))
                continue
            right = match.skill == skill.name
            counts["right" if right else "wrong"] += 1
            methods[(match.method, right)] += 1
            if not right:
                misses.append(("wrong", skill.name, text, match.skill))
    n = sum(counts.values())
    print(f"{len(skills)} micro skills, {n} test phrasings, {1000 * (time.perf_counter() - t0) / n:.1f} ms each (CPU)")
    for key in ("right", "wrong", "refused"):
        print(f"  {key:8s} {counts[key]:4d}  {100 * counts[key] / n:5.1f}%")
    print("  by method (method, right):", dict(methods))
    for kind, skill, text, got in misses:
        print(f"  {kind:8s} {skill!r:45s} <- {text!r}" + (f" -> {got!r}" if got else ""))


if __name__ == "__main__":
    main()
