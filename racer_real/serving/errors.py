"""Typed errors of the policy-serving link; each says what happened and what the caller should do."""

from __future__ import annotations

from racer_real.errors import ProtocolError


class ServerUnavailableError(ProtocolError):
    """No reply within the timeout: the server is gone, stalled or unreachable.

    Nothing was executed on the client's behalf that the client knows of; the robot loop holds
    the arm still. The client has already dropped its socket, so the next call reconnects and
    handshakes again; the motion request is never resent automatically.
    """


class AuthenticationError(ProtocolError):
    """The server refused this client's CURVE key (unknown key, no key, or the wrong server key)."""


class ServerRejectedError(ProtocolError):
    """The server answered a request with a structured error reply."""

    def __init__(self, code: str, message: str, field: str = "", request_id: str = ""):
        self.code = code
        self.field = field
        self.request_id = request_id
        where = f" (field {field!r})" if field else ""
        super().__init__(f"policy server refused request {request_id or '?'}: {code}{where}: {message}")


class SessionLostError(ServerRejectedError):
    """The server does not know our session (it restarted). Nothing was executed; the client has
    forgotten its session and handshakes again on the next call: re-observe and ask again."""
