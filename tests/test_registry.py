"""The micro-skill registry as data, the paper's tables, phrasings and suite presets."""
from __future__ import annotations

import pytest

from mt3.errors import ConfigError, UnknownTask
from mt3.tasks.families import FAMILIES
from mt3.tasks.registry import MACROS, SKILLS, load_skills, paper_tasks, parse_params
from mt3.tasks.suite import SUITES, TaskSuite, suite_config

HEADER = "name,family,target,secondary,params\n"


def test_a_row_of_data_is_a_micro_skill():
    skills = load_skills(HEADER + "press the big button,press_button,button,,\n"
                                  "insert the peg snugly,insert_peg,hole,peg,clearance=0.001\n")
    assert skills["press the big button"].family is FAMILIES["press_button"]
    assert skills["insert the peg snugly"].params["clearance"] == 0.001
    assert skills["insert the peg snugly"].descriptions[0] == "insert the peg into the hole"


@pytest.mark.parametrize("row, message", [
    ("x,no_such_family,button,,", "macro family"),
    ("x,press_button,no_such_category,,", "unknown target category"),
    ("x,pick_up,hole,,", "lacks the tags"),             # a hole is not graspable
    ("x,insert_peg,hole,,", "needs secondary"),
    ("x,press_button,button,mug,", "takes no secondary"),
    ("x,press_button,button,,depth", "key=value"),
])
def test_bad_rows_name_what_is_wrong(row, message):
    with pytest.raises((ConfigError, UnknownTask), match=message):
        load_skills(HEADER + row + "\n")


def test_duplicate_names_are_refused():
    with pytest.raises(ConfigError, match="duplicate"):
        load_skills(HEADER + "a,press_button,button,,\na,press_button,button,,\n")


def test_params_parse_numbers_and_text():
    assert dict(parse_params("a=1; b=0.5;c=x")) == {"a": 1, "b": 0.5, "c": "x"}
    assert dict(parse_params("")) == {}


def test_every_skill_has_three_distinct_phrasings_and_a_paper_macro():
    for skill in SKILLS.values():
        assert len(set(skill.descriptions)) >= 3, skill.name
        assert skill.macro in MACROS


def test_paper_tables_are_read_from_the_package():
    seen, unseen = paper_tasks("seen"), paper_tasks("unseen")
    assert sum(n for *_, n in seen) == 1000 and sum(n for *_, n in unseen) == 100
    assert {m for m, *_ in seen} == set(MACROS)
    assert ("place", "place plate on coaster", 10) in seen


def test_quick_preset_takes_one_micro_skill_per_macro_skill_and_an_unseen_instance():
    suite = TaskSuite(suite_config("quick"))
    counts = suite.counts()
    macros = {s.macro for s in SKILLS.values()}
    assert set(counts["macro"]) == macros
    per_macro = {}
    for name in counts["micro"]:
        per_macro.setdefault(SKILLS[name].macro, []).append(name)
    assert all(len(v) == 1 for v in per_macro.values())
    assert counts["split"]["unseen"] == len(macros) and counts["split"]["seen"] == 2 * len(macros)


def test_presets_and_overrides():
    assert set(SUITES) >= {"quick", "standard"}
    config = suite_config("quick", skills=("press button",), n_instances=5)
    assert config.skill_names() == ("press button",) and config.instance_indices() == tuple(range(5))
    with pytest.raises(UnknownTask, match="quick"):
        suite_config("quik")


def test_bench_presets_take_a_run_name_and_overrides():
    from mt3.eval.runner import preset

    config = preset("quick", name="my-run", seed=2, rollouts=None, n_instances=None)   # as the CLI passes them
    assert config.name == "my-run" and config.seed == 2 and config.rollouts == 2
    assert config.suite_config().skill_names() == suite_config("quick").skill_names()
