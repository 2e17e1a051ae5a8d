"""The LLM annotator: any OpenAI-compatible chat-completions endpoint, with an on-disk cache.

Configured from the environment: RACER_LLM_URL (the API base, e.g. https://api.openai.com/v1 or
a local vLLM / Ollama / llama.cpp server's http://127.0.0.1:8000/v1), RACER_LLM_MODEL and
RACER_LLM_API_KEY (optional for local servers). One request per step; the prompt carries what
the paper's does: task description, goal, per-step status, current and desired pose, heuristic
language and the scene objects. The JSON reply is parsed and validated (validate.py); a reply
that fails is asked for again, with exponential backoff on transport errors too. After the
last retry the step keeps its template labels (counted in `counters()["fallbacks"]`).
Replies are cached under the SHA-256 of the request body: a rerun sends nothing.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import logging
import os
import re
import time
import urllib.error
import urllib.request
from pathlib import Path

from scipy.spatial.transform import Rotation

from racer_real.annotation.context import StepContext, heuristic_text
from racer_real.annotation.validate import problems
from racer_real.config import atomic_write_text
from racer_real.dataset import Episode, Instructions, SceneObject
from racer_real.errors import ConfigError
from racer_real.tasks import get_task

logger = logging.getLogger(__name__)

SYSTEM_PROMPT = (
    "You label robot manipulation data with language instructions for a Franka Panda arm seen from a front "
    "camera. Directions are named from the camera's view: backward = towards the camera, forward = away from "
    "it, left, right, up, down. Reply with one JSON object and nothing else.")
REPLY_FIELDS = ("simple", "rich", "rich_no_failure_analysis")


@dataclasses.dataclass(frozen=True, kw_only=True)
class LLMConfig:
    url: str  # API base; "/chat/completions" is appended
    model: str
    api_key: str = ""
    timeout_s: float = 60.0
    max_attempts: int = 4  # requests per step before falling back to the template
    backoff_s: float = 1.0  # first retry delay; doubles each time
    temperature: float = 0.0

    def __post_init__(self):
        if not self.url.startswith(("http://", "https://")):
            raise ConfigError(f"RACER_LLM_URL must be an http(s) URL such as http://127.0.0.1:8000/v1, got {self.url!r}")
        if not self.model:
            raise ConfigError("RACER_LLM_MODEL is empty: set it to the served model's name")
        if self.max_attempts < 1 or self.timeout_s <= 0 or self.backoff_s < 0:
            raise ConfigError("need max_attempts >= 1, timeout_s > 0 and backoff_s >= 0")

    @classmethod
    def from_env(cls, environ=None) -> "LLMConfig":
        env = os.environ if environ is None else environ
        if not env.get("RACER_LLM_URL") or not env.get("RACER_LLM_MODEL"):
            raise ConfigError("the llm backend needs RACER_LLM_URL (e.g. http://127.0.0.1:8000/v1) and "
                              "RACER_LLM_MODEL in the environment (RACER_LLM_API_KEY when the server wants one)")
        return cls(url=env["RACER_LLM_URL"].rstrip("/"), model=env["RACER_LLM_MODEL"],
                   api_key=env.get("RACER_LLM_API_KEY", ""))


def _pose_text(w) -> str:
    rpy = Rotation.from_quat(w.quat_xyzw).as_euler("xyz", degrees=True)
    return (f"position ({w.position[0]:.3f}, {w.position[1]:.3f}, {w.position[2]:.3f}) m, roll/pitch/yaw "
            f"({rpy[0]:.0f}, {rpy[1]:.0f}, {rpy[2]:.0f}) deg, gripper {'open' if w.gripper_open else 'closed'}")


def build_step_prompt(episode: Episode, contexts: list[StepContext], ctx: StepContext,
                      objects: tuple[SceneObject, ...]) -> str:
    try:
        description = get_task(episode.task).description
    except ConfigError:
        description = episode.task.replace("_", " ")
    lines = [f"Task: {description}.", f"Task goal: {episode.goal}.", "Objects in the scene:"]
    lines += [f"- {o.name}: colour {o.colour or 'unknown'}, shape {o.shape or 'unknown'}, position "
              f"({o.position[0]:.2f}, {o.position[1]:.2f}, {o.position[2]:.2f}) m" for o in objects]
    lines.append("Steps so far (status, heuristic):")
    lines += [f"- step {c.index}: {c.status}; {heuristic_text(c.change, c.status)}" for c in contexts[:ctx.index + 1]]
    lines += [f"Current step {ctx.index}, status: {ctx.status}.",
              f"Current pose: {_pose_text(ctx.state)}."]
    if ctx.action is not None:
        lines.append(f"Desired pose: {_pose_text(ctx.action)}.")
    if ctx.failure_reason:
        lines.append(f"Failure: {ctx.failure_reason}")
    if ctx.robot_state:
        lines.append(f"Last step: {ctx.robot_state}")
    lines.append(f"Heuristic instruction: {heuristic_text(ctx.change, ctx.status)}.")
    if ctx.target is not None:
        lines.append(f"Target object: {ctx.target.name}.")
    lines.append(
        'Write JSON {"simple": "...", "rich": "...", "rich_no_failure_analysis": "..."}: simple is a verb plus an '
        "object or a direction (about 4 words); rich (about 18 words) explains the failure if there is one, the "
        "movement in the heuristic's directions, the target's colour, shape and location, and the expected "
        "outcome; rich_no_failure_analysis is rich without the failure explanation. Name only objects listed "
        "above. If the status is catastrophic, tell the robot to stop and ask a human for help.")
    return "\n".join(lines)


def parse_reply(content: str) -> dict[str, str]:
    """The JSON object in a reply (code fences and surrounding prose tolerated)."""
    match = re.search(r"\{.*\}", content, re.DOTALL)
    if not match:
        raise ValueError("the reply holds no JSON object")
    data = json.loads(match.group(0))
    if not isinstance(data, dict) or not all(isinstance(data.get(f), str) for f in REPLY_FIELDS):
        raise ValueError(f"the reply must have string fields {', '.join(REPLY_FIELDS)}")
    return {f: " ".join(data[f].split()) for f in REPLY_FIELDS}


class LLMAnnotator:
    def __init__(self, config: LLMConfig, cache_dir: str | Path):
        self.config = config
        self.cache_dir = Path(cache_dir)
        self.cache_dir.mkdir(parents=True, exist_ok=True)
        self._counts = {"requests": 0, "cache_hits": 0, "rejected_replies": 0, "fallbacks": 0}

    def counters(self) -> dict[str, int]:
        return dict(self._counts)

    def _body(self, prompt: str) -> dict:
        return {"model": self.config.model, "temperature": self.config.temperature,
                "messages": [{"role": "system", "content": SYSTEM_PROMPT}, {"role": "user", "content": prompt}]}

    def _post(self, body: dict) -> str:
        headers = {"Content-Type": "application/json"}
        if self.config.api_key:
            headers["Authorization"] = f"Bearer {self.config.api_key}"
        request = urllib.request.Request(f"{self.config.url}/chat/completions", data=json.dumps(body).encode(),
                                         headers=headers, method="POST")
        self._counts["requests"] += 1
        with urllib.request.urlopen(request, timeout=self.config.timeout_s) as response:
            reply = json.loads(response.read())
        return reply["choices"][0]["message"]["content"]

    def ask(self, prompt: str, ctx: StepContext, objects: tuple[SceneObject, ...]) -> dict[str, str] | None:
        """A validated reply for one step (cached), or None after `max_attempts` failures."""
        body = self._body(prompt)
        key = hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()
        path = self.cache_dir / f"{key}.json"
        if path.is_file():
            self._counts["cache_hits"] += 1
            return json.loads(path.read_text())
        delay = self.config.backoff_s
        for attempt in range(1, self.config.max_attempts + 1):
            try:
                reply = parse_reply(self._post(body))
                found = problems(ctx, objects, reply["simple"], reply["rich"], reply["rich_no_failure_analysis"])
                if not found:
                    atomic_write_text(path, json.dumps(reply), fsync=False)
                    return reply
                self._counts["rejected_replies"] += 1
                logger.info("step %d: reply rejected (%s)", ctx.index, "; ".join(found))
                # Sampling again at temperature 0 would repeat the reply: ask with the reason.
                body = {**body, "messages": body["messages"][:2] + [
                    {"role": "user", "content": "That reply is wrong: " + "; ".join(found) + ". Write it again."}]}
            except (urllib.error.URLError, TimeoutError, ConnectionError, OSError, ValueError, KeyError) as e:
                logger.warning("step %d: request %d failed: %s", ctx.index, attempt, e)
            if attempt < self.config.max_attempts:
                time.sleep(delay)
                delay *= 2
        return None

    def annotate(self, episode: Episode, contexts: list[StepContext], objects: tuple[SceneObject, ...],
                 fallback: list[Instructions]) -> list[Instructions]:
        out = []
        for ctx, template in zip(contexts, fallback):
            reply = self.ask(build_step_prompt(episode, contexts, ctx, objects), ctx, objects)
            if reply is None:
                self._counts["fallbacks"] += 1
                out.append(template)
            else:
                out.append(Instructions(heuristic=template.heuristic, **reply))
        return out

