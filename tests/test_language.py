"""Language retrieval: template parsing, exact lookup, guarded semantic fallback (MiniLM)."""
from __future__ import annotations

import numpy as np
import pytest

from mt3.errors import ConfigError, UnknownSkillError
from mt3.retrieval import text_embedding
from mt3.retrieval.language import SkillMatcher, describe, normalise, parse_command

PLACE = "place object on/in/next to another object"


@pytest.mark.parametrize(
    "command, macro, skill, objects",
    [
        ("Please open the drawer!", "open object", "open drawer", ["drawer"]),
        ("close the drawer.", "close object", "close drawer", ["drawer"]),
        ("Could you pick up the mug?", "pick up object", "pick up mug", ["mug"]),
        ("pick the mug up", "pick up object", "pick up mug", ["mug"]),
        ("place the mug in the bowl", PLACE, "place mug in bowl", ["mug", "bowl"]),
        ("put the mug into the bowl", PLACE, "place mug in bowl", ["mug", "bowl"]),
        ("place the plate on the coaster", PLACE, "place plate on coaster", ["plate", "coaster"]),
        ("place shoe next to shoe", PLACE, "place shoe next to shoe", ["shoe", "shoe"]),
        ("insert the peg into the hole", "insert object into another object", "insert peg into hole", ["peg", "hole"]),
        ("pour from the coffee press into the mug", "pour from container into another container",
         "pour from coffee press into mug", ["coffee press", "mug"]),
        ("remove the trash bag from the bin", "remove object from another object", "remove trash bag from bin",
         ["trash bag", "bin"]),
        ("take the bowl out of the microwave", "remove object from another object", "remove bowl from microwave",
         ["bowl", "microwave"]),
        ("stir the spoon in the mug", "stir in container", "stir spoon in mug", ["spoon", "mug"]),
        ("wipe the window with a towel", "wipe object with another object", "wipe window with towel",
         ["window", "towel"]),
        ("press the button", "press object", "press button", ["button"]),
        ("push the tray", "push object", "push tray", ["tray"]),
        ("turn the lamp on", "turn on device", "turn on lamp", ["lamp"]),
        ("switch off the lamp", "turn off device", "turn off lamp", ["lamp"]),
        ("lift the box", "pick up object", "pick up box", ["box"]),
        ("hang the mug on the hanger", "hang object on another object", "hang mug on hanger", ["mug", "hanger"]),
        ("stack the cup on the plate", "stack objects", "stack cup on plate", ["cup", "plate"]),
        ("stack bowls", "stack objects", "stack bowls", ["bowls"]),
        ("scoop egg from pan", "scoop from container", "scoop egg from pan", ["egg", "pan"]),
        ("unzip the case", "unzip object", "unzip case", ["case"]),
        ("zip the case", "zip object", "zip case", ["case"]),
        ("place kettle on left-stove", PLACE, "place kettle on left-stove", ["kettle", "left-stove"]),
    ],
)
def test_templates(command: str, macro: str, skill: str, objects: list[str]) -> None:
    parsed = parse_command(command)
    assert (parsed.macro, parsed.skill, parsed.objects) == (macro, skill, objects)


def test_normalise_and_describe() -> None:
    assert normalise("  Could you PLEASE open the Drawer?! ") == "open drawer"
    assert describe("place mug in bowl") == "place the mug in the bowl"
    assert describe("open drawer") == "open the drawer"


def test_no_template_raises() -> None:
    with pytest.raises(UnknownSkillError):
        parse_command("bake a cake")


def test_paper_skill_names_are_fixed_points() -> None:
    """Every canonical skill name in the paper's seen task list parses to itself."""
    from mt3.tasks.registry import paper_tasks

    skills = {name for _, name, _ in paper_tasks("seen")}
    assert len(skills) > 100
    mismatched = {s: parse_command(s).skill for s in skills if parse_command(s).skill != s}
    assert not mismatched


SKILLS = ["open drawer", "close drawer", "pick up mug", "place mug in bowl", "insert peg into hole", "press button"]


def test_template_match_does_not_load_model(monkeypatch: pytest.MonkeyPatch) -> None:
    def fail() -> None:
        raise AssertionError("the text model must not load for template matches")

    monkeypatch.setattr(text_embedding, "_load_model", fail)
    matcher = SkillMatcher(SKILLS)
    m = matcher.match("Open the drawer, please")
    assert (m.skill, m.method, m.score) == ("open drawer", "template", 1.0)
    assert matcher.match("put the mug into the bowl").skill == "place mug in bowl"


def test_bad_config_raises() -> None:
    with pytest.raises(ConfigError):
        SkillMatcher(SKILLS, threshold=1.5)


@pytest.fixture(scope="module")
def matcher() -> SkillMatcher:
    return SkillMatcher(SKILLS)  # loads MiniLM once, on the first semantic query


def test_embedder_unit_norm_and_cached(matcher: SkillMatcher) -> None:
    emb = text_embedding.TextEmbedder()
    v = emb.embed(["open the drawer", "open the drawer", "press the button"])
    assert v.shape == (3, 384) and v.dtype == np.float32
    np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-5)
    np.testing.assert_array_equal(v[0], v[1])
    assert float(v[0] @ v[2]) < 0.9


@pytest.mark.parametrize(
    "command, skill",
    [("pull the drawer open", "open drawer"), ("hit the button", "press button"), ("put the peg in the hole", "insert peg into hole")],
)
def test_semantic_paraphrase(matcher: SkillMatcher, command: str, skill: str) -> None:
    m = matcher.match(command)
    assert m.skill == skill
    assert m.method in ("semantic", "template")
    assert m.score >= matcher.threshold


def test_unseen_paraphrase_is_semantic(matcher: SkillMatcher) -> None:
    m = matcher.match("yank the drawer open")
    assert m.method == "semantic" and m.skill == "open drawer"


def test_resultative_forms_are_templates() -> None:
    assert parse_command("push the drawer shut").skill == "close drawer"
    assert parse_command("pull the drawer open").skill == "open drawer"
    assert parse_command("push the tray").skill == "push tray"


def test_simulated_commands_reach_their_skill_or_are_refused() -> None:
    """Among all registered micro skills, taught with their demos' commands (the first phrasing, as a store
    gives them): each demo's command reaches its skill;
    of all phrasings, >= 85% do (templates or semantic) and the rest are refused, never misread
    as another skill except between skills of the same object and verb."""
    from mt3.tasks.registry import SKILLS as REGISTRY

    everything = SkillMatcher(list(REGISTRY), descriptions={n: [s.description] for n, s in REGISTRY.items()})
    reached = total = 0
    for name, skill in REGISTRY.items():
        assert everything.match(skill.description).skill == name, skill.description
        for command in skill.descriptions:
            total += 1
            try:
                got = everything.match(command).skill
            except UnknownSkillError:
                continue                          # refused: the robot does not move
            reached += got == name
            assert got == name or REGISTRY[got].category == skill.category, (command, got, name)  # same object
    assert reached / total >= 0.85, f"{reached}/{total}"


def test_unrelated_command_raises_with_suggestions(matcher: SkillMatcher) -> None:
    with pytest.raises(UnknownSkillError) as info:
        matcher.match("bake a chocolate cake")
    assert len(info.value.suggestions) == 3
    assert set(info.value.suggestions) <= set(SKILLS)


def test_unknown_object_is_not_picked_silently(matcher: SkillMatcher) -> None:
    with pytest.raises(UnknownSkillError) as info:
        matcher.match("open the fridge")
    assert info.value.suggestions[0] == "open drawer"


@pytest.mark.parametrize("command", ["use the drawer", "operate the drawer", "the drawer"])
def test_ambiguous_command_raises(matcher: SkillMatcher, command: str) -> None:
    """Close to both drawer skills with no clear margin: refuse rather than pick one silently."""
    with pytest.raises(UnknownSkillError) as info:
        matcher.match(command)
    assert set(info.value.suggestions[:2]) == {"open drawer", "close drawer"}


def test_a_one_object_command_matches_by_its_target_noun_within_its_macro_skill():
    from mt3.retrieval.language import SkillMatcher

    skills = ["reorient lying can", "push box forward", "twist jar", "pick up knife", "open jar"]
    nouns = {"reorient lying can": "lying_can", "push box forward": "box", "twist jar": "jar",
             "pick up knife": "knife", "open jar": "jar"}
    m = SkillMatcher(skills, nouns=nouns, embedder=_NoEmbedder())
    assert m.lookup("reorient the lying can to stand upright").skill == "reorient lying can"
    assert m.lookup("push the box into the marked zone").skill == "push box forward"
    assert m.lookup("twist the jar open") is None          # a state word after the noun: not twist
    assert m.lookup("lift the knife out of the knife block") is None   # a source object: not pick up
    assert m.lookup("push the crate into the zone") is None             # another object
    assert SkillMatcher(skills, embedder=_NoEmbedder()).lookup("push the box into the marked zone") is None


class _NoEmbedder:
    def embed(self, texts):
        raise AssertionError("the template lookup must not need the text model")


def test_a_command_naming_one_skills_objects_picks_it_among_near_twins() -> None:
    """The semantic fallback ranks only the skills whose every object the command names, when there are
    any: a long paraphrase is no longer refused for its twins' closeness (other object, same verb)."""
    twins = ["wipe plate with towel", "wipe plate with sponge", "wipe shelf with towel", "wipe tray with towel"]
    m = SkillMatcher(twins)
    command = "wipe the dirty patch off the dinner plate with the towel"
    scores = dict(m.scores(command))
    assert scores["wipe plate with towel"] - max(v for k, v in scores.items() if k != "wipe plate with towel") < m.margin
    assert m.match(command).skill == "wipe plate with towel"   # the twins alone would have been too close
    with pytest.raises(UnknownSkillError):   # naming none of them as a whole: the twins still compete
        m.match("wipe the window clean with the cloth")


def test_a_skills_objects_include_those_its_demos_descriptions_name() -> None:
    """Taught as "stir the teaspoon in the cup", stir spoon in cup is the skill a command naming the teaspoon
    and the cup means; without the description the command names only pick up cup's objects, and is refused."""
    skills = ["stir spoon in cup", "pick up cup", "place cup on plate"]
    command = "give the cup a stir with the teaspoon"
    with pytest.raises(UnknownSkillError) as info:
        SkillMatcher(skills).match(command)
    assert info.value.suggestions[0] != "stir spoon in cup"
    taught = SkillMatcher(skills, descriptions={"stir spoon in cup": ["stir the teaspoon in the cup"]})
    assert taught.match(command).skill == "stir spoon in cup"
    assert taught._names_objects(" stir cup with teaspoon ", "stir spoon in cup")
    assert taught._names_objects(" stir spoon in cup ", "stir spoon in cup")      # the name's words still do
    assert not taught._names_objects(" stir teaspoon ", "stir spoon in cup")     # not every object


def test_contradicts_opposite_words_and_relations() -> None:
    from mt3.retrieval.language import contradicts

    assert contradicts("open the drawer", "close drawer") and contradicts("swing the door closed", "open door")
    assert contradicts("turn the lamp on", "turn off lamp") and contradicts("flip the switch down", "turn on switch")
    assert contradicts("unzip the pouch", "zip pouch") and contradicts("unfold the towel", "fold towel")
    assert contradicts("place the mug in the bowl", "place mug next to bowl")
    assert not contradicts("shut the drawer tight", "close drawer")
    assert not contradicts("switch the lamp off now", "turn off lamp")
    assert not contradicts("lay the folded towel out and fold it again", "fold towel")   # says both sides
    assert not contradicts("put the mug beside the bowl", "place mug next to bowl")
    assert not contradicts("lay the folded cloth out flat", "unfold cloth")   # a state the command undoes
    assert not contradicts("place the cup in the bowl", "place mug in bowl")   # other objects: not this rule's


@pytest.mark.parametrize("command, closest", [
    ("open the drawer", "close drawer"), ("turn the lamp on", "turn off lamp"), ("unfold the towel", "fold towel"),
    ("place the mug in the bowl", "place mug next to bowl")])
def test_an_untaught_opposite_is_refused_though_it_scores_over_the_threshold(command: str, closest: str) -> None:
    """With only the opposite skill taught, the text model scores it over the threshold and margin; the robot
    must not do the opposite of what it was told."""
    m = SkillMatcher(["close drawer", "pick up mug", "turn off lamp", "place mug next to bowl", "fold towel"])
    (best, score), (_, runner_up) = m.scores(command)[:2]
    assert best == closest and score >= m.threshold and score - runner_up >= m.margin
    with pytest.raises(UnknownSkillError) as info:
        m.match(command)
    assert info.value.suggestions[0] == closest
    assert m.match("shut the drawer tight").skill == "close drawer"   # a synonym is no opposite


def test_a_command_naming_another_known_object_in_place_of_the_skills_is_refused() -> None:
    """With pick up mug untaught, "pick up the mug" scores over the threshold against pick up cup; but the
    command names a known object (the mug of place mug in bowl) that pick up cup has not, and not the cup."""
    m = SkillMatcher(["pick up cup", "place mug in bowl", "dust tray with brush", "dust tray with duster"])
    (best, score), (_, runner_up) = m.scores("pick up the mug")[:2]
    assert best == "pick up cup" and score >= m.threshold and score - runner_up >= m.margin
    with pytest.raises(UnknownSkillError):
        m.match("pick up the mug")
    assert m.match("grab the cup and raise it").skill == "pick up cup"   # its own object: matched
    known = SkillMatcher(["pick up cup", "pick up mug", "place mug in bowl"])
    assert not known._names_another_object(" pick up cup next to mug ", "pick up cup")   # names the cup too
    assert known._names_another_object(" pick up mug ", "pick up cup")
