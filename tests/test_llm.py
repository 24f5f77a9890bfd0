"""LLM retrieval and chaining against a local OpenAI-compatible server that the test starts (real HTTP)."""
from __future__ import annotations

import json
import threading
from http.server import BaseHTTPRequestHandler, ThreadingHTTPServer

import pytest

from mt3.errors import ConfigError, LanguageModelError, UnknownSkillError
from mt3.retrieval.language import SkillMatcher
from mt3.retrieval.llm import LLMSkillChainer, parse_answer

SKILLS = ["insert toast into toaster", "remove toast from toaster", "place toast on plate", "open drawer",
          "pour from kettle into mug"]
#: The scripted "model": the last request -> its answer.
ANSWERS = {"R: pour me a cup of tea": "A: pour from kettle into mug",
           "R: prepare toast": "A: insert toast into toaster, remove toast from toaster, place toast on plate",
           "R: could you get that drawer open for me": "open drawer",
           "R: make me breakfast": "A: none",
           "R: tidy the kitchen": "A: open drawer, put the spoon in the drawer"}


class _Model(BaseHTTPRequestHandler):
    def do_POST(self):  # noqa: N802 (http.server's name)
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        self.server.requests.append((self.path, body))
        answer = ANSWERS.get(body["messages"][-1]["content"], "A: none")
        reply = json.dumps({"id": "c1", "object": "chat.completion", "created": 0, "model": body["model"],
                            "choices": [{"index": 0, "finish_reason": "stop",
                                         "message": {"role": "assistant", "content": answer}}],
                            "usage": {"prompt_tokens": 1, "completion_tokens": 1, "total_tokens": 2}}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(reply)))
        self.end_headers()
        self.wfile.write(reply)

    def log_message(self, *args):
        pass


@pytest.fixture()
def server():
    httpd = ThreadingHTTPServer(("127.0.0.1", 0), _Model)
    httpd.requests = []
    thread = threading.Thread(target=httpd.serve_forever, daemon=True)
    thread.start()
    yield httpd
    httpd.shutdown()
    httpd.server_close()


def _chainer(httpd) -> LLMSkillChainer:
    return LLMSkillChainer(f"http://127.0.0.1:{httpd.server_address[1]}/v1", "local-model", timeout=5)


def test_a_request_maps_to_one_taught_skill_and_the_prompt_lists_them(server):
    assert _chainer(server).match("pour me a cup of tea", SKILLS).skill == "pour from kettle into mug"
    path, body = server.requests[-1]
    assert path == "/v1/chat/completions" and body["model"] == "local-model" and body["temperature"] == 0
    system = body["messages"][0]["content"]
    assert all(s in system for s in SKILLS) and "none" in system
    assert [m["role"] for m in body["messages"][1:3]] == ["user", "assistant"]   # the paper's examples


def test_a_long_horizon_request_chains_known_skills(server):
    assert _chainer(server).chain("prepare toast", SKILLS) == SKILLS[:3]
    with pytest.raises(UnknownSkillError, match="chain of 3"):
        _chainer(server).match("prepare toast", SKILLS)


def test_a_step_that_names_an_unknown_skill_is_refused(server):
    with pytest.raises(UnknownSkillError, match="put the spoon in the drawer") as info:
        _chainer(server).chain("tidy the kitchen", SKILLS)
    assert "open drawer" not in str(info.value.command)
    with pytest.raises(UnknownSkillError):
        _chainer(server).chain("make me breakfast", SKILLS)     # "none"


def test_the_matcher_asks_the_llm_only_when_no_template_matches(server):
    matcher = SkillMatcher(SKILLS, llm=_chainer(server))
    assert matcher.match("open the drawer").method == "template" and not server.requests
    found = matcher.match("could you get that drawer open for me")
    assert (found.skill, found.method) == ("open drawer", "llm") and len(server.requests) == 1
    assert SkillMatcher(SKILLS).llm is None                       # off by default


def test_a_dead_server_and_bad_settings_raise_mt3_errors(server):
    port = server.server_address[1]
    server.shutdown()
    server.server_close()
    with pytest.raises(LanguageModelError, match=f"127.0.0.1:{port}"):
        LLMSkillChainer(f"http://127.0.0.1:{port}/v1", "m", timeout=2).chain("prepare toast", SKILLS)
    for bad in (dict(base_url="localhost:8000", model="m"), dict(base_url="http://x/v1", model=" ")):
        with pytest.raises(ConfigError):
            LLMSkillChainer(**bad)


def test_answers_are_parsed_into_steps():
    assert parse_answer("A: 1. open drawer\n2. place toast on plate.") == ["open drawer", "place toast on plate"]
    assert parse_answer("- `open drawer`; - pick up mug") == ["open drawer", "pick up mug"]
    assert parse_answer("A: None.") == [] and parse_answer("none") == []


def test_mt3_chains_over_the_stores_skills(server, tmp_path):
    from synthetic_rgbd import box_object, make_demo
    from mt3.api import MT3
    from mt3.geometry import se3

    with pytest.raises(ConfigError, match="language model"):
        MT3(tmp_path / "none").chain("prepare toast")
    mt3 = MT3(tmp_path / "store", llm=_chainer(server))
    T = se3.make_4dof(0.62, 0.0, 0.0, 0.1)
    for skill in SKILLS[:3]:
        mt3.add_demo(make_demo(skill, "toast", box_object((0.10, 0.20, 0.12)), T))
    assert mt3.chain("prepare toast") == SKILLS[:3]
    with pytest.raises(UnknownSkillError):          # the model's answer names a skill this store lacks
        mt3.chain("pour me a cup of tea")
    assert all(s in server.requests[-1][1]["messages"][0]["content"] for s in SKILLS[:3])
    assert "open drawer" not in server.requests[-1][1]["messages"][0]["content"]
