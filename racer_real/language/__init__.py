"""Heuristic language (one direction table, the paper's thresholds) and the supervisor's prompt."""

from racer_real.language.heuristic import (
    DEFAULT_THRESHOLDS,
    DIRECTIONS,
    FailureAnalysis,
    LanguageThresholds,
    TransitionChange,
    describe_change,
    failure_analysis,
    failure_reason,
    robot_state_description,
)
from racer_real.language.prompt import (
    Assessment,
    SupervisorOutput,
    build_prompt,
    compose_reply,
    parse_reply,
)

__all__ = [
    "DEFAULT_THRESHOLDS", "DIRECTIONS", "FailureAnalysis", "LanguageThresholds", "TransitionChange",
    "describe_change", "failure_analysis", "failure_reason", "robot_state_description",
    "Assessment", "SupervisorOutput", "build_prompt", "compose_reply", "parse_reply",
]
