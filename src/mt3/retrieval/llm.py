"""LLM retrieval and skill chaining (paper, Appendix "Large language models for language-based retrieval").

`LLMSkillChainer` asks any OpenAI-compatible chat server (the `openai` package, any `base_url`: a
hosted model, vLLM, llama.cpp, Ollama) to map a free-form request onto the taught micro skills, with the
paper's prompt: one skill's exact name, a comma-separated chain of them for a long-horizon request, or
"none". The answer is guarded: every step must name a known skill (after `language.normalise`), else
`UnknownSkillError`; a server that does not answer raises `LanguageModelError`. Nothing here moves a robot.

It is off by default. `SkillMatcher(..., llm=chainer)` (and so `MT3(store, llm=chainer)`) asks it only for
commands the templates do not parse, in place of the MiniLM fallback; `MT3.chain(request)` gives a chain.
"""
from __future__ import annotations

import os
import re
from typing import Iterable, Sequence

from mt3.errors import ConfigError, LanguageModelError, UnknownSkillError
from mt3.retrieval.language import MAX_COMMAND_CHARS, Match, normalise

#: The paper's instructions (its appendix), with the table given inline instead of as a CSV attachment.
INSTRUCTIONS = (
    "You are a robotic agent. Below is a table with the names of all the skills I have taught you. From here "
    "on, I will request you to do a task, marked \"R:\". You then answer \"A:\" with one of the following:\n"
    "- If the requested task can be interpreted as one of the skills in the table, answer with the exact name "
    "of that skill as it is written in the table.\n"
    "- If the request is a longer-horizon task, answer with a list of skills, separated by commas, which "
    "together would probably complete it. Every skill must be written exactly as in the table.\n"
    "- If the request is likely not achievable with the taught skills, answer \"none\".\n"
    "You only have one arm: whenever you pick something up, place it down before interacting with another "
    "object; if no placing skill was taught for that object but one would be needed, answer \"none\". When "
    "a request is very similar to a taught skill that needs an object in hand, assume the object is in hand.\n"
    "Answer with the skill names only, no explanation.\n\nTaught skills:\n{table}"
)
#: The paper's worked examples, as chat turns.
EXAMPLES = (("take out my trousers from the laundry machine", "remove trousers from washing machine"),
            ("make tea", "pick up teabag from teabox, insert teabag into mug, pick up kettle, pour from kettle into mug"),
            ("prepare me a steak", "none"))
MAX_STEPS = 20


class LLMSkillChainer:
    """A guarded client of an OpenAI-compatible chat-completions server.

    base_url: the server's API root ("http://localhost:8000/v1"). model: its model name. api_key: the
    server's key (default $OPENAI_API_KEY, or a placeholder for local servers that need none).
    timeout: seconds per request; no retries, so a dead server fails fast.
    """

    def __init__(self, base_url: str, model: str, api_key: str | None = None, timeout: float = 30.0):
        if not isinstance(base_url, str) or not re.match(r"^https?://", base_url):
            raise ConfigError(f"LLMSkillChainer.base_url must be an http(s) URL such as "
                              f"'http://localhost:8000/v1', got {base_url!r}")
        if not isinstance(model, str) or not model.strip():
            raise ConfigError("LLMSkillChainer.model must name the server's model")
        if not timeout > 0:
            raise ConfigError(f"LLMSkillChainer.timeout must be > 0 s, got {timeout}")
        import openai

        self.base_url, self.model = base_url, model
        self._client = openai.OpenAI(base_url=base_url, api_key=api_key or os.environ.get("OPENAI_API_KEY", "none"),
                                     timeout=float(timeout), max_retries=0)

    def messages(self, request: str, skills: Sequence[str]) -> list[dict[str, str]]:
        """The chat turns sent for `request`: the instructions with the skill table, the examples, the request."""
        table = "\n".join(sorted(dict.fromkeys(skills)))
        turns = [{"role": "system", "content": INSTRUCTIONS.format(table=table)}]
        for r, a in EXAMPLES:
            turns += [{"role": "user", "content": f"R: {r}"}, {"role": "assistant", "content": f"A: {a}"}]
        return turns + [{"role": "user", "content": f"R: {request}"}]

    def ask(self, request: str, skills: Sequence[str]) -> str:
        """The server's raw answer to `request`; LanguageModelError when it does not give one."""
        import openai

        try:
            reply = self._client.chat.completions.create(model=self.model, temperature=0.0,
                                                          messages=self.messages(request, skills))
            text = reply.choices[0].message.content if reply.choices else None
        except openai.OpenAIError as exc:
            raise LanguageModelError(f"the language model at {self.base_url} did not answer: {exc}") from exc
        if not isinstance(text, str) or not text.strip():
            raise LanguageModelError(f"the language model at {self.base_url} gave an empty answer")
        return text

    def chain(self, request: str, skills: Iterable[str]) -> list[str]:
        """The known micro skills, in order, that the model says complete `request` (one for a
        single-stage request). UnknownSkillError when it answers "none", names a skill not in `skills`
        (the message names it and the closest known ones) or gives more than MAX_STEPS steps."""
        known = {normalise(s): s for s in skills}
        if not isinstance(request, str) or not normalise(request) or len(request) > MAX_COMMAND_CHARS:
            raise UnknownSkillError(str(request)[:80], list(known.values())[:3])
        steps = parse_answer(self.ask(request, list(known.values())))
        if not steps:
            raise UnknownSkillError(request, [])   # the model's "none": no taught skill does it
        if len(steps) > MAX_STEPS:
            raise UnknownSkillError(f"{request} (the model answered {len(steps)} steps, more than {MAX_STEPS})")
        out = []
        for step in steps:
            if normalise(step) not in known:
                import difflib

                raise UnknownSkillError(f"{step} (a step the language model gave for {request!r})",
                                        difflib.get_close_matches(step, list(known.values()), n=3, cutoff=0.3))
            out.append(known[normalise(step)])
        return out

    def match(self, command: str, skills: Iterable[str]) -> Match:
        """The one known skill meant by `command`; a chain of several is an UnknownSkillError (use `chain`)."""
        steps = self.chain(command, skills)
        if len(steps) != 1:
            raise UnknownSkillError(f"{command} (a chain of {len(steps)} skills: {', '.join(steps)}; run them "
                                    "one by one, see MT3.chain)", steps)
        return Match(steps[0], "llm", 1.0)


def parse_answer(text: str) -> list[str]:
    """A model's answer -> its steps: "A:" dropped, split at commas, semicolons and new lines, list
    markers and quotes stripped; [] for "none"."""
    text = re.sub(r"^\s*(?:A\s*:)\s*", "", text.strip(), flags=re.IGNORECASE)
    steps = []
    for part in re.split(r"[,;\n]+", text):
        part = re.sub(r"^\s*(?:[-*\u2022]|\d+[.)])\s*", "", part).strip().strip("\"'`.").strip()
        if part:
            steps.append(part)
    return [] if [normalise(s) for s in steps] == ["none"] else steps
