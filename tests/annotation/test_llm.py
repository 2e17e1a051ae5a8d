"""The LLM backend against a local chat-completions server (http.server in a thread)."""

import http.server
import json
import re
import threading

import pytest
from annotation_synth import OBJECTS, fruit_episode

from racer_real.annotation.context import step_contexts
from racer_real.annotation.llm import LLMAnnotator, LLMConfig, parse_reply
from racer_real.annotation.template import annotate_template
from racer_real.errors import ConfigError


class FakeLLM(http.server.ThreadingHTTPServer):
    """Answers /v1/chat/completions by echoing the prompt's heuristic; `script` injects faults first."""

    def __init__(self):
        self.requests: list[dict] = []
        self.script: list[str] = []  # "500" | "contradict" | "hallucinate" | "garbage", consumed in order
        super().__init__(("127.0.0.1", 0), Handler)


class Handler(http.server.BaseHTTPRequestHandler):
    def log_message(self, *args):
        pass

    def do_POST(self):
        server: FakeLLM = self.server
        assert self.path == "/v1/chat/completions"
        assert self.headers["Authorization"] == "Bearer sk-test"
        body = json.loads(self.rfile.read(int(self.headers["Content-Length"])))
        server.requests.append(body)
        fault = server.script.pop(0) if server.script else None
        if fault == "500":
            self.send_response(500)
            self.end_headers()
            return
        prompt = body["messages"][1]["content"]
        heuristic = re.search(r"Heuristic instruction: (.*)\.", prompt).group(1)
        target = (re.search(r"Target object: (.*)\.", prompt) or [None, "target"])[1]
        flipped = heuristic.replace("left", "right") if "left" in heuristic else heuristic + " and move up"
        reply = {"simple": heuristic.split(" and ")[0],
                 "rich": f"{heuristic} to get to the {target}, so that the task goes on.",
                 "rich_no_failure_analysis": f"{heuristic} to get to the {target}."}
        if fault == "contradict":
            reply["rich_no_failure_analysis"] = reply["simple"] = flipped
        if fault == "hallucinate":
            reply["rich"] = "Grab the green mug."
        content = "not json at all" if fault == "garbage" else "```json\n" + json.dumps(reply) + "\n```"
        data = json.dumps({"id": "x", "object": "chat.completion", "model": body["model"],
                           "choices": [{"index": 0, "message": {"role": "assistant", "content": content},
                                        "finish_reason": "stop"}]}).encode()
        self.send_response(200)
        self.send_header("Content-Type", "application/json")
        self.send_header("Content-Length", str(len(data)))
        self.end_headers()
        self.wfile.write(data)


@pytest.fixture()
def server():
    s = FakeLLM()
    thread = threading.Thread(target=s.serve_forever, daemon=True)
    thread.start()
    yield s
    s.shutdown()
    s.server_close()


def _config(server) -> LLMConfig:
    return LLMConfig.from_env({"RACER_LLM_URL": f"http://127.0.0.1:{server.server_address[1]}/v1",
                               "RACER_LLM_MODEL": "tiny", "RACER_LLM_API_KEY": "sk-test"})


def _annotate(server, cache, **changes):
    import dataclasses

    episode = fruit_episode()
    contexts = step_contexts(episode, OBJECTS)
    template = annotate_template(contexts, OBJECTS, seed=0, episode_key=episode.episode_id)
    annotator = LLMAnnotator(dataclasses.replace(_config(server), backoff_s=0.01, **changes), cache_dir=cache)
    return annotator, annotator.annotate(episode, contexts, OBJECTS, fallback=template), template


def test_second_pass_is_served_from_the_cache(server, tmp_path):
    first, labels, _ = _annotate(server, tmp_path / "cache")
    n = len(labels)
    assert first.counters() == {"requests": n, "cache_hits": 0, "rejected_replies": 0, "fallbacks": 0}
    assert len(server.requests) == n
    assert labels[2].simple == "move down significantly" and labels[2].heuristic.startswith("move down")
    prompt = server.requests[1]["messages"][1]["content"]
    for part in ("Task: pick up the named fruit", "Task goal: put the apple in the blue bowl", "- apple: colour red",
                 "status: failure", "Current pose: position (0.450, 0.040, 0.132)", "Desired pose:",
                 "Failure: The gripper ended up a little too far right.", "Heuristic instruction: move left"):
        assert part in prompt, part
    second, again, _ = _annotate(server, tmp_path / "cache")
    assert len(server.requests) == n  # nothing sent
    assert second.counters()["cache_hits"] == n and second.counters()["requests"] == 0
    assert again == labels


def test_faults_are_retried_and_bad_replies_rejected(server, tmp_path):
    server.script = ["500", "garbage", "contradict", "hallucinate"]
    annotator, labels, _ = _annotate(server, tmp_path / "cache", max_attempts=5)
    c = annotator.counters()
    assert c["rejected_replies"] == 2 and c["fallbacks"] == 0
    assert c["requests"] == len(labels) + 4
    retry = server.requests[4]["messages"]
    assert retry[-1]["content"].startswith("That reply is wrong: rich names mug")  # the reason goes back


def test_gives_up_to_the_template_after_max_attempts(server, tmp_path):
    server.script = ["500"] * 3
    annotator, labels, template = _annotate(server, tmp_path / "cache", max_attempts=3)
    assert annotator.counters()["fallbacks"] == 1 and labels[0] == template[0]


def test_config_and_reply_errors_say_what_to_do():
    with pytest.raises(ConfigError, match="RACER_LLM_URL"):
        LLMConfig.from_env({})
    with pytest.raises(ValueError, match="no JSON"):
        parse_reply("sure!")
    assert parse_reply('Here: {"simple": "a", "rich": "b  c", "rich_no_failure_analysis": "d"}')["rich"] == "b c"
