"""CURVE keys for the policy link (ZMQ "ironhouse": the server and every client hold a key pair,
and the server admits only client public keys it has on file).

A keys folder on the server machine looks like::

    KEYS/server.key                  server public key   (copy to every robot machine)
    KEYS/server.key_secret           server secret key   (stays on the server, mode 0600)
    KEYS/authorized_clients/NAME.key client public keys the server admits (delete one to revoke)
    KEYS/client_secrets/NAME.key_secret  a client's key pair: move it to that robot machine

A robot machine needs its ``NAME.key_secret`` and the server's ``server.key``.
"""

from __future__ import annotations

import dataclasses
import os
import re
from pathlib import Path

import zmq
import zmq.auth
from zmq.auth.thread import ThreadAuthenticator

from racer_real.errors import ConfigError

SERVER_NAME = "server"
AUTHORIZED_DIR = "authorized_clients"
CLIENT_SECRETS_DIR = "client_secrets"
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def _check_name(name: str) -> str:
    if not _NAME.match(name) or name == SERVER_NAME:
        raise ConfigError(f"key name {name!r} must be 1-64 letters, digits, '_', '.', '-' and not {SERVER_NAME!r}")
    return name


def _load(path: Path, secret: bool) -> tuple[bytes, bytes | None]:
    if not path.is_file():
        raise ConfigError(f"key file {path} does not exist: create it with `python -m racer_real.keys create ...`")
    try:
        public, secret_key = zmq.auth.load_certificate(str(path))
    except (ValueError, OSError) as e:
        raise ConfigError(f"{path} is not a ZMQ CURVE certificate: {e}") from None
    if secret and secret_key is None:
        raise ConfigError(f"{path} holds no secret key: pass the .key_secret file")
    return public, secret_key


def _create(folder: Path, name: str) -> tuple[Path, Path]:
    folder.mkdir(parents=True, exist_ok=True)
    public, secret = folder / f"{name}.key", folder / f"{name}.key_secret"
    if public.exists() or secret.exists():
        raise ConfigError(f"{public} or {secret} exists already; delete them first to replace the key")
    zmq.auth.create_certificates(str(folder), name)
    os.chmod(secret, 0o600)
    return public, secret


def create_server_keys(keys_dir: str | Path) -> Path:
    """Create the server key pair; returns the public key file to copy to robot machines."""
    public, _ = _create(Path(keys_dir), SERVER_NAME)
    return public


def create_client_keys(keys_dir: str | Path, name: str) -> Path:
    """Create a client key pair and authorize its public key; returns the secret file for the robot."""
    _check_name(name)
    keys_dir = Path(keys_dir)
    public, secret = _create(keys_dir / CLIENT_SECRETS_DIR, name)
    authorized = keys_dir / AUTHORIZED_DIR / public.name
    authorized.parent.mkdir(parents=True, exist_ok=True)
    authorized.write_bytes(public.read_bytes())
    return secret


def list_keys(keys_dir: str | Path) -> dict:
    """The server key and the authorized clients, with their public keys (z85)."""
    keys_dir = Path(keys_dir)
    server = keys_dir / f"{SERVER_NAME}.key"
    result = {"keys_dir": str(keys_dir), "server": None, "authorized_clients": {}}
    if server.is_file():
        result["server"] = _load(server, secret=False)[0].decode()
    for path in sorted((keys_dir / AUTHORIZED_DIR).glob("*.key")):
        result["authorized_clients"][path.stem] = _load(path, secret=False)[0].decode()
    return result


@dataclasses.dataclass(frozen=True, kw_only=True)
class ServerKeys:
    """The server's key pair and the folder of client public keys it admits."""

    public: bytes
    secret: bytes
    authorized_dir: Path
    client_names: dict[bytes, str]  # z85 public key -> client name, for the audit log

    @classmethod
    def load(cls, keys_dir: str | Path) -> "ServerKeys":
        keys_dir = Path(keys_dir)
        public, secret = _load(keys_dir / f"{SERVER_NAME}.key_secret", secret=True)
        authorized = keys_dir / AUTHORIZED_DIR
        names = {_load(p, secret=False)[0]: p.stem for p in sorted(authorized.glob("*.key"))}
        if not names:
            raise ConfigError(f"no authorized client keys in {authorized}: create one with "
                              f"`python -m racer_real.keys create client NAME --dir {keys_dir}`")
        return cls(public=public, secret=secret, authorized_dir=authorized, client_names=names)

    def apply(self, socket: zmq.Socket) -> None:
        socket.curve_secretkey = self.secret
        socket.curve_publickey = self.public
        socket.curve_server = True

    def start_authenticator(self, context: zmq.Context) -> ThreadAuthenticator:
        """Start the ZAP handler that admits only the authorized public keys; stop it when done."""
        auth = ThreadAuthenticator(context)
        auth.start()
        auth.configure_curve(domain="*", location=str(self.authorized_dir))
        return auth


@dataclasses.dataclass(frozen=True, kw_only=True)
class ClientKeys:
    """A robot machine's key pair and the server public key it expects."""

    public: bytes
    secret: bytes
    server_public: bytes

    @classmethod
    def load(cls, secret_file: str | Path, server_public_file: str | Path) -> "ClientKeys":
        public, secret = _load(Path(secret_file), secret=True)
        server_public, _ = _load(Path(server_public_file), secret=False)
        return cls(public=public, secret=secret, server_public=server_public)

    def apply(self, socket: zmq.Socket) -> None:
        socket.curve_secretkey = self.secret
        socket.curve_publickey = self.public
        socket.curve_serverkey = self.server_public
