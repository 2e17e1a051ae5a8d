"""The robot side of policy serving: the loop (`loop`), its safety check (`safety`), the operator
console (`console`), the environments it acts on (`environment`) and the episode log (`episode_log`)."""

from racer_real.runtime.console import Command, CommandKind, Console, ScriptedConsole, StdinConsole, parse_command
from racer_real.runtime.episode_log import EpisodeLog, read_events, replay
from racer_real.runtime.loop import EpisodeResult, LoopConfig, Outcome, RobotLoop
from racer_real.runtime.safety import SafetyConfig, WaypointValidator

__all__ = ["Command", "CommandKind", "Console", "EpisodeLog", "EpisodeResult", "LoopConfig", "Outcome", "RobotLoop",
           "SafetyConfig", "ScriptedConsole", "StdinConsole", "WaypointValidator", "parse_command", "read_events",
           "replay"]
