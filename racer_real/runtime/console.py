"""The operator console of the robot loop.

    <any text>      an instruction that overrides the supervisor for the next step (RACER+H)
    goal <text>     change the task goal mid-episode ("No, I changed my mind, ...")
    pause / resume  hold the arm / carry on
    done            the operator judges the task achieved (ends the episode as a success)
    abort           stop the episode (the arm holds)

`StdinConsole` reads lines on a daemon thread so the loop never blocks on the keyboard;
`ScriptedConsole` plays commands at given step numbers (tests, scripted "humans", `--operator-script`).
"""

from __future__ import annotations

import abc
import dataclasses
import enum
import queue
import sys
import threading
from pathlib import Path
from typing import TextIO

from racer_real.errors import ConfigError


class CommandKind(str, enum.Enum):
    INSTRUCTION = "instruction"
    GOAL = "goal"
    PAUSE = "pause"
    RESUME = "resume"
    ABORT = "abort"
    DONE = "done"


@dataclasses.dataclass(frozen=True, kw_only=True)
class Command:
    kind: CommandKind
    text: str = ""


def parse_command(line: str) -> Command | None:
    """One console line -> a Command; blank lines are None."""
    line = line.strip()
    if not line:
        return None
    word, _, rest = line.partition(" ")
    lowered = word.lower()
    if lowered in ("pause", "resume", "abort", "done") and not rest.strip():
        return Command(kind=CommandKind(lowered))
    if lowered == "goal":
        if not rest.strip():
            raise ConfigError("`goal` needs the new goal text, e.g. `goal put the lemon in the blue bowl`")
        return Command(kind=CommandKind.GOAL, text=rest.strip())
    return Command(kind=CommandKind.INSTRUCTION, text=line)


class Console(abc.ABC):
    """Where the operator's commands come from. `poll(step)` never blocks."""

    @abc.abstractmethod
    def poll(self, step: int) -> list[Command]:
        """Commands that arrived (or fall due) by loop step `step`, oldest first."""

    def say(self, text: str) -> None:
        """Show the operator a line (the supervisor's instruction, a hold, the outcome)."""

    def close(self) -> None:
        """Stop reading."""


class StdinConsole(Console):
    def __init__(self, stream: TextIO = sys.stdin, out: TextIO = sys.stdout):
        self._queue: queue.Queue[Command] = queue.Queue()
        self._out = out
        self._thread = threading.Thread(target=self._read, args=(stream,), name="racer-console", daemon=True)
        self._thread.start()

    def _read(self, stream: TextIO) -> None:
        for line in stream:
            try:
                command = parse_command(line)
            except ConfigError as e:
                self.say(f"console: {e}")
                continue
            if command is not None:
                self._queue.put(command)

    def poll(self, step: int) -> list[Command]:
        commands = []
        while True:
            try:
                commands.append(self._queue.get_nowait())
            except queue.Empty:
                return commands

    def say(self, text: str) -> None:
        print(text, file=self._out, flush=True)


class ScriptedConsole(Console):
    """Commands at fixed loop steps: [(step, "goal No, I changed my mind, ..."), (3, "pause"), ...]."""

    def __init__(self, script: list[tuple[int, str]] = (), echo: TextIO | None = None):
        self._pending = sorted(((int(step), parse_command(line)) for step, line in script), key=lambda x: x[0])
        self._pending = [(step, c) for step, c in self._pending if c is not None]
        self._echo = echo
        self.said: list[str] = []

    @classmethod
    def from_file(cls, path: str | Path, echo: TextIO | None = None) -> "ScriptedConsole":
        """Lines `STEP COMMAND...`; '#' starts a comment."""
        script = []
        for n, line in enumerate(Path(path).read_text().splitlines(), 1):
            line = line.split("#", 1)[0].strip()
            if not line:
                continue
            step, _, command = line.partition(" ")
            if not step.isdigit() or not command.strip():
                raise ConfigError(f"{path}:{n}: expected `STEP COMMAND`, e.g. `1 goal put the lemon in the blue bowl`")
            script.append((int(step), command))
        return cls(script, echo)

    def poll(self, step: int) -> list[Command]:
        due = [c for s, c in self._pending if s <= step]
        self._pending = [(s, c) for s, c in self._pending if s > step]
        return due

    def say(self, text: str) -> None:
        self.said.append(text)
        if self._echo is not None:
            print(text, file=self._echo, flush=True)
