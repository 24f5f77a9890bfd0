"""Language retrieval: a command such as "Please open the drawer!" -> micro skill "open drawer".

`parse_command` is a template parser over the paper's macro-skill families (seen_tasks.csv):
it normalises case and punctuation, drops politeness and articles, and rewrites verb and
preposition synonyms into the canonical "<verb> <object> [<preposition> <object>]" form.
`SkillMatcher` looks the parsed skill up among the known skills and, only when that fails,
falls back to MiniLM sentence embeddings, accepting a skill only above a threshold, with a
margin over the runner-up, and when the command neither says its opposite (`contradicts`) nor
names another taught object in place of one of its own. Otherwise it raises `UnknownSkillError`
with the closest skills.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field
from typing import Iterable, Literal, Mapping, Sequence

import numpy as np

from mt3.errors import ConfigError, UnknownSkillError

_ARTICLES = {"the", "a", "an", "some", "this", "that", "these", "those", "my", "your"}
_POLITE_WORDS = {"please", "kindly", "pls", "robot"}
_POLITE_PREFIX = re.compile(
    r"^(?:(?:can|could|would|will) you |i (?:want|need|would like) you to |go ahead and |now |then )+"
)


#: Words that, after the object, name the state another macro skill reaches ("twist the jar open" is open,
#: not twist) or a source object ("lift the knife out of the block" is remove, not pick up): a one-object
#: command with one of them there is not matched by its object noun.
_STATE_WORDS = frozenset({"open", "closed", "shut", "on", "off", "out", "from"})

#: Word pairs of opposite meaning. A semantic match is refused when the command says one side and the matched
#: skill's name the other (and the command never the other): with "open drawer" not taught, "open the drawer"
#: scores 0.83 against "close drawer", over the threshold.
_OPPOSITES: tuple[tuple[frozenset[str], frozenset[str]], ...] = (
    (frozenset({"open"}), frozenset({"close", "closed", "shut"})),
    (frozenset({"on", "up"}), frozenset({"off", "down"})),
    (frozenset({"zip"}), frozenset({"unzip"})),
    (frozenset({"fold"}), frozenset({"unfold"})),   # not "folded": "lay the folded cloth out flat" unfolds it
)

#: Longer commands are refused (UnknownSkillError) before any template or text model sees them.
MAX_COMMAND_CHARS = 500


def normalise(text: str) -> str:
    """Lowercase, punctuation to spaces (hyphens kept), politeness and articles dropped.

    A non-string raises ConfigError."""
    if not isinstance(text, str):
        raise ConfigError(f"a command is a string such as 'open the drawer', got {type(text).__name__}")
    text = text.lower().replace("\u2019", "'")
    text = re.sub(r"[^a-z0-9\-' ]+", " ", text)
    text = re.sub(r"(?<![a-z0-9])[-']|[-'](?![a-z0-9])", " ", text)  # stray dashes / quotes
    text = " ".join(text.split())
    text = _POLITE_PREFIX.sub("", text)
    words = [w for w in text.split() if w not in _POLITE_WORDS and w not in _ARTICLES]
    return " ".join(words)


@dataclass(frozen=True)
class ParsedCommand:
    """A command in canonical form: macro family, micro-skill name, object nouns (in command order)."""

    macro: str
    skill: str
    objects: list[str] = field(default_factory=list)


@dataclass(frozen=True)
class _Template:
    macro: str
    pattern: re.Pattern[str]
    verb: str  # canonical verb phrase
    preps: Mapping[str, str] | None = None  # surface preposition -> canonical (two-object forms)
    prefix: str = ""  # canonical word between verb and first object ("from" in "pour from X")

    def parse(self, text: str) -> ParsedCommand | None:
        m = self.pattern.match(text)
        if m is None:
            return None
        x = m.group("x").strip()
        head = f"{self.verb} {self.prefix + ' ' if self.prefix else ''}{x}"
        if self.preps is None:
            return ParsedCommand(self.macro, head, [x])
        y = m.group("y").strip()
        return ParsedCommand(self.macro, f"{head} {self.preps[m.group('prep')]} {y}", [x, y])


def _alt(words: Iterable[str]) -> str:
    return "|".join(sorted((re.escape(w) for w in words), key=len, reverse=True))


def _one(macro: str, verb: str, verbs: Sequence[str] = (), particle_forms: Sequence[str] = ()) -> list[_Template]:
    """'<verb> X', plus particle forms such as 'turn|on' for 'turn X on'."""
    out = [_Template(macro, re.compile(rf"^(?:{_alt([verb, *verbs])}) (?P<x>.+)$"), verb)]
    for form in particle_forms:
        v, particle = form.split("|")
        out.append(_Template(macro, re.compile(rf"^{re.escape(v)} (?P<x>.+) {re.escape(particle)}$"), verb))
    return out


def _two(
    macro: str, verb: str, preps: Mapping[str, str], verbs: Sequence[str] = (), lead: Sequence[str] = (), prefix: str = ""
) -> list[_Template]:
    """'<verb> [lead] X <prep> Y' with preposition synonyms mapped to canonical ones."""
    lead_re = rf"(?:(?:{_alt(lead)}) )?" if lead else ""
    pattern = re.compile(rf"^(?:{_alt([verb, *verbs])}) {lead_re}(?P<x>.+?) (?P<prep>{_alt(preps)}) (?P<y>.+)$")
    return [_Template(macro, pattern, verb, dict(preps), prefix)]


_ON = {"on": "on", "onto": "on", "on top of": "on", "upon": "on"}
_IN = {"in": "in", "into": "in", "inside": "in", "inside of": "in"}
_NEXT = {"next to": "next to", "beside": "next to", "by": "next to", "near": "next to"}
_WITH = {"with": "with", "using": "with"}
_FROM = {"from": "from", "out of": "from", "off": "from", "off of": "from"}

PLACE = "place object on/in/next to another object"

TEMPLATES: list[_Template] = [
    *_two(PLACE, "place", {**_ON, **_IN, **_NEXT}, verbs=("put", "set", "lay", "drop")),
    *_two("insert object into another object", "insert", {"into": "into", "in": "into", "inside": "into"}),
    *_two("pour from container into another container", "pour",
          {"into": "into", "in": "into", "to": "into", "onto": "into"}, lead=("from", "out of", "contents of"), prefix="from"),
    *_two("remove object from another object", "remove", _FROM, verbs=("take", "take out", "pull out")),
    *_two("scoop from container", "scoop", _FROM),
    *_two("stir in container", "stir", _IN),
    *_two("hang object on another object", "hang", _ON),
    *_two("stack objects", "stack", _ON),
    *_two("swipe on object", "swipe", {**_ON, "through": "on", "across": "on"}),
    *_two("wipe object with another object", "wipe", _WITH, verbs=("clean",)),
    *_two("wash object with water", "wash", _WITH, verbs=("rinse",)),
    *_two("dust object with another object", "dust", _WITH),
    *_two("light object with lighter", "light", _WITH),
    *_two("sharpen object with another object", "sharpen", _WITH),
    *_two("fill object with water", "fill", _WITH),
    *_one("turn on device", "turn on", ("switch on",), ("turn|on", "switch|on")),
    *_one("turn off device", "turn off", ("switch off",), ("turn|off", "switch|off")),
    *_one("pick up object", "pick up", ("lift", "grab", "grasp", "lift up"), ("pick|up",)),
    *_one("open object", "open", (), ("pull|open", "slide|open", "push|open", "swing|open", "pop|open",
                                      "slide|out", "pull|out")),
    *_one("close object", "close", ("shut",),
          ("push|shut", "push|closed", "slide|shut", "slide|closed", "swing|shut", "pull|shut", "pull|closed")),
    *_one("press object", "press"),
    *_one("push object", "push"),
    *_one("pull object", "pull"),
    *_one("twist object", "twist"),
    *_one("reorient object", "reorient"),
    *_one("shake object", "shake"),
    *_one("fold object", "fold"),
    *_one("unfold object", "unfold"),
    *_one("iron object", "iron"),
    *_one("unzip object", "unzip"),
    *_one("zip object", "zip"),
    *_one("stack objects", "stack"),
    *_one("wipe object with another object", "wipe", ("clean",)),
    *_one("wash object with water", "wash", ("rinse",)),
    *_one("dust object with another object", "dust"),
    *_one("fill object with water", "fill"),
    *_one("scoop from container", "scoop"),
]


def contradicts(command: str, skill: str) -> bool:
    """Whether `command` says the opposite of micro skill `skill`: a word of one side of an `_OPPOSITES`
    pair in the command and of the other in the skill's name (and not in the command), or both parse to
    the same macro skill and objects with another relation ("place the mug in the bowl" is not "place mug
    next to bowl")."""
    said, named = (set(normalise(t).replace("'s", "").split()) for t in (command, skill))
    for a, b in _OPPOSITES:
        if (said & a and named & b and not said & b) or (said & b and named & a and not said & a):
            return True
    c, s = try_parse(command), try_parse(skill)
    return bool(c and s and c.macro == s.macro and len(c.objects) == 2 and c.skill != s.skill
                and c.objects == s.objects)


def try_parse(text: str) -> ParsedCommand | None:
    """`parse_command`, returning None when no template matches."""
    norm = normalise(text)
    for template in TEMPLATES:
        parsed = template.parse(norm)
        if parsed is not None:
            return parsed
    return None


def parse_command(text: str) -> ParsedCommand:
    """Parse a command into its canonical micro skill; raises UnknownSkillError if no template fits.

    "Please open the drawer." -> ParsedCommand("open object", "open drawer", ["drawer"]);
    "put the mug into the bowl" -> (PLACE, "place mug in bowl", ["mug", "bowl"]).
    """
    parsed = try_parse(text)
    if parsed is None:
        raise UnknownSkillError(text)
    return parsed


def describe(skill: str) -> str:
    """A natural phrasing of a canonical skill name: "place mug in bowl" -> "place the mug in the bowl"."""
    parsed = try_parse(skill)
    if parsed is None:
        return skill
    out, cursor = parsed.skill, 0
    for obj in parsed.objects:  # objects appear left to right; put "the" before each
        at = out.find(obj, cursor)
        if at < 0:
            continue
        out = f"{out[:at]}the {obj}{out[at + len(obj):]}"
        cursor = at + len("the ") + len(obj)
    return out


@dataclass(frozen=True)
class Match:
    """The micro skill chosen for a command, how (template or semantic), and its score (1.0 for templates)."""

    skill: str
    method: Literal["template", "semantic", "llm"]
    score: float


class SkillMatcher:
    """Map commands to one of `known_skills`: template + exact lookup, then a guarded semantic fallback.

    descriptions: optional extra phrasings per skill (for example the demos' descriptions): exact
    matches of their skill (unless two skills share one), and texts for the semantic fallback. threshold: minimum cosine for a semantic match. margin: minimum lead over the
    runner-up skill. embedder: anything with `embed(texts) -> (n, D)` unit rows (default: MiniLM,
    loaded only when a command does not match a template). llm: an `mt3.retrieval.llm.LLMSkillChainer`
    asked instead of the embeddings when no template matches (off by default). nouns: {skill: its target
    object's noun} (the demos' object names): a one-object command whose parsed macro skill is exactly one
    known one-object skill's, and whose object phrase starts with that skill's noun (followed by no state
    word, `_STATE_WORDS`), is a template match too ("reorient the lying can to stand upright" ->
    "reorient lying can").
    """

    def __init__(
        self,
        known_skills: Iterable[str],
        descriptions: Mapping[str, Iterable[str]] | None = None,
        threshold: float = 0.75,
        margin: float = 0.1,
        embedder=None,
        llm=None,
        nouns: Mapping[str, str] | None = None,
    ):
        if not 0.0 < threshold <= 1.0:
            raise ConfigError(f"threshold must be in (0, 1], got {threshold}")
        if not 0.0 <= margin < 1.0:
            raise ConfigError(f"margin must be in [0, 1), got {margin}")
        self.skills: list[str] = sorted(dict.fromkeys(known_skills))
        self.threshold = float(threshold)
        self.margin = float(margin)
        self._embedder = embedder
        self.llm = llm
        self._by_norm: dict[str, str] = {}
        self._one_object: dict[str, tuple[str, str]] = {}   # skill -> (macro, its noun's normal form)
        # skill -> the object phrases its name parses to, then those of each of its descriptions that parses
        # to as many (the teacher's own words: "stir the teaspoon in the cup" names stir spoon in cup's objects)
        self._objects: dict[str, list[list[str]]] = {}
        for skill in self.skills:
            self._by_norm.setdefault(normalise(skill), skill)
            canon = try_parse(skill)
            if canon is not None:
                self._objects[skill] = [[normalise(o) for o in canon.objects]]
                self._by_norm.setdefault(canon.skill, skill)
                noun = (nouns or {}).get(skill)
                if noun and len(canon.objects) == 1:
                    self._one_object[skill] = (canon.macro, normalise(noun.replace("_", " ")))
        said: dict[str, set[str]] = {}   # a demo's own command (and its parse) is an exact phrase of its skill
        for skill in self.skills:
            namings = self._objects.get(skill)
            for text in (descriptions or {}).get(skill, ()):
                canon = try_parse(text)
                for form in {normalise(text), *([canon.skill] if canon else [])}:
                    said.setdefault(form, set()).add(skill)
                words = [normalise(o) for o in canon.objects] if canon is not None else []
                if namings and len(words) == len(namings[0]) and words not in namings:
                    namings.append(words)
        self._all_objects = {o for namings in self._objects.values() for objects in namings for o in objects}
        for form, owners in said.items():
            if len(owners) == 1 and form not in self._by_norm:   # a phrase two skills were taught with is no exact match
                self._by_norm[form] = next(iter(owners))
        self._texts: list[tuple[str, str]] = []  # (skill, phrasing)
        for skill in self.skills:
            phrasings = {skill, describe(skill), *(descriptions or {}).get(skill, ())}
            self._texts.extend((skill, p) for p in sorted(phrasings))
        self._text_vectors: np.ndarray | None = None

    def _embed(self, texts: list[str]) -> np.ndarray:
        if self._embedder is None:
            from mt3.retrieval.text_embedding import TextEmbedder

            self._embedder = TextEmbedder()
        return np.asarray(self._embedder.embed(texts), dtype=np.float32)

    def lookup(self, command: str) -> Match | None:
        """The template/exact match only (never loads the text model); None if there is none."""
        norm = normalise(command)
        if norm in self._by_norm:
            return Match(self._by_norm[norm], "template", 1.0)
        parsed = try_parse(command)
        if parsed is not None and parsed.skill in self._by_norm:
            return Match(self._by_norm[parsed.skill], "template", 1.0)
        if parsed is not None and len(parsed.objects) == 1:
            phrase = parsed.objects[0]
            hits = [s for s, (macro, noun) in self._one_object.items() if macro == parsed.macro
                    and (phrase == noun or phrase.startswith(noun + " "))
                    and not set(phrase[len(noun):].split()) & _STATE_WORDS]
            if len(hits) == 1:
                return Match(hits[0], "template", 1.0)
        return None

    def _names_objects(self, text: str, skill: str) -> bool:
        """Whether `text` (a normalised command in spaces) names every object of `skill` (whole words:
        "dinner plate" names "plate"), by its name's words or by one of its descriptions'."""
        return any(all(self._names(text, o) for o in objects) for objects in self._objects.get(skill, []))

    def _names_another_object(self, text: str, skill: str) -> bool:
        """Whether `text` (a normalised command in spaces) names some known skill's object that is not one of
        `skill`'s in place of one of `skill`'s ("pick up the mug", with pick up mug untaught, is not pick up
        cup): False when it names every object of `skill`."""
        mine = {o for objects in self._objects.get(skill, []) for o in objects}
        if mine and self._names_objects(text, skill):
            return False
        return any(self._names(text, o) for o in self._all_objects - set(mine) if not any(o in m.split() for m in mine))

    @staticmethod
    def _names(text: str, phrase: str) -> bool:
        """Whether `text` (normalised, in spaces) names `phrase` as whole words (or its plural, possessive)."""
        return f" {phrase} " in text or f" {phrase}'s " in text or f" {phrase}s " in text

    def scores(self, command: str) -> list[tuple[str, float]]:
        """Semantic similarity of the command to every known skill (max over phrasings), best first."""
        if not self.skills:
            return []
        if self._text_vectors is None:
            self._text_vectors = self._embed([t for _, t in self._texts])
        parsed = try_parse(command)
        queries = list(dict.fromkeys([normalise(command) or command] + ([parsed.skill] if parsed else [])))
        sims = (self._embed(queries) @ self._text_vectors.T).max(axis=0)  # best query per phrasing
        best: dict[str, float] = {}
        for (skill, _), s in zip(self._texts, sims):
            best[skill] = max(best.get(skill, -1.0), float(s))
        return sorted(best.items(), key=lambda kv: -kv[1])

    def match(self, command: str) -> Match:
        """The unique micro skill meant by `command`; raises UnknownSkillError with the top-3 otherwise
        (a semantic match the command `contradicts`, or that names another known object in place of one of
        the skill's, too; at once, without the text model, for a command with
        no words or over MAX_COMMAND_CHARS)."""
        too_long = isinstance(command, str) and len(command) > MAX_COMMAND_CHARS
        if too_long or not normalise(command):
            shown = command if len(command) <= 80 else f"{command[:80]}... ({len(command)} characters)"
            raise UnknownSkillError(shown, self.skills[:3])
        found = self.lookup(command)
        if found is not None:
            return found
        if self.llm is not None:
            return self.llm.match(command, self.skills)
        ranked = self.scores(command)
        if not ranked:
            raise UnknownSkillError(command, [])
        text = f" {normalise(command)} "
        named = [(skill, score) for skill, score in ranked if self._names_objects(text, skill)]
        if named:   # the skills whose every object the command names compete among themselves
            ranked = named
        best_skill, best = ranked[0]
        runner_up = ranked[1][1] if len(ranked) > 1 else -1.0
        if (best >= self.threshold and best - runner_up >= self.margin and not contradicts(command, best_skill)
                and not self._names_another_object(text, best_skill)):
            return Match(best_skill, "semantic", best)
        raise UnknownSkillError(command, [s for s, _ in ranked[:3]])
