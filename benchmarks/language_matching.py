"""How often the skill matcher maps a task's phrasings to its micro skill, with every micro skill known.

The store of the thousand-task suite knows all micro skills, each taught with its first phrasing (what
the scripted demos say); an episode says any of the skill's phrasings (`mt3.tasks.episode`). For every
micro skill of the registry this asks `SkillMatcher` (offline MiniLM) its other phrasings and counts:
right skill, wrong skill (a misread: the robot would act on another task), refused (UnknownSkillError:
the robot does not move). Prints the totals, per match method, and every miss.

Then commands for skills that were never taught: for each micro skill in turn, a matcher that knows all
the others is asked all of that skill's phrasings. The right answer is a refusal; an accepted command is
a misread (the robot would do another task, such as "close drawer" for "open the drawer").

    .venv/bin/python benchmarks/language_matching.py
"""
from __future__ import annotations

import collections
import time

from mt3.errors import UnknownSkillError
from mt3.retrieval.language import SkillMatcher
from mt3.tasks.registry import SKILLS


def taught(skills: list, embedder=None) -> SkillMatcher:
    """A matcher that knows `skills`, each taught with its first phrasing."""
    return SkillMatcher([s.name for s in skills], descriptions={s.name: [s.descriptions[0]] for s in skills},
                        nouns={s.name: s.category for s in skills}, embedder=embedder)


def untaught_commands(skills: list, embedder) -> None:
    """Leave each skill out in turn and ask its phrasings: print how many are refused, and every misread."""
    refused, misreads = 0, []
    for i, skill in enumerate(skills):
        matcher = taught(skills[:i] + skills[i + 1:], embedder)
        for text in skill.descriptions:
            try:
                misreads.append((skill.name, text, matcher.match(text).skill))
            except UnknownSkillError:
                refused += 1
    n = refused + len(misreads)
    print(f"untaught commands: {n} phrasings of {len(skills)} skills, each asked of a matcher knowing the others")
    print(f"  refused  {refused:4d}  {100 * refused / n:5.1f}%")
    print(f"  misread  {len(misreads):4d}  {100 * len(misreads) / n:5.1f}%")
    for skill, text, got in misreads:
        print(f"  misread  {skill!r:45s} <- {text!r} -> {got!r}")


def main() -> None:
    skills = list(SKILLS.values())
    matcher = taught(skills)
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
    untaught_commands(skills, matcher._embedder)


if __name__ == "__main__":
    main()
