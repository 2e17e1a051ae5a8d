"""Policy serving over ZMQ: a ROUTER server hosting a `PolicyBackend`, a DEALER client with
Lazy-Pirate reconnects, CURVE keys, and the versioned wire protocol (docs/serving.md)."""

from racer_real.serving.backend import FixedWaypointBackend, FixedWaypointConfig, PolicyBackend, load_backend
from racer_real.serving.client import PolicyClient
from racer_real.serving.errors import (AuthenticationError, ServerRejectedError, ServerUnavailableError,
                                       SessionLostError)
from racer_real.serving.keys import ClientKeys, ServerKeys
from racer_real.serving.protocol import PROTOCOL_VERSION, ServerInfo, StepReply, StepRequest
from racer_real.serving.server import PolicyServer, ServerConfig

__all__ = ["AuthenticationError", "ClientKeys", "FixedWaypointBackend", "FixedWaypointConfig", "PROTOCOL_VERSION",
           "PolicyBackend", "PolicyClient", "PolicyServer", "ServerConfig", "ServerInfo", "ServerKeys",
           "ServerRejectedError", "ServerUnavailableError", "SessionLostError", "StepReply", "StepRequest",
           "load_backend"]
