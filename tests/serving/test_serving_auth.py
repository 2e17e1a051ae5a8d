"""CURVE ironhouse: authorized keys are served, unknown keys and keyless clients are refused, and
plaintext serving is refused off loopback."""

import subprocess
import sys
import time

import pytest

from racer_real.errors import ConfigError
from racer_real.keys import main as keys_main
from racer_real.serving import (AuthenticationError, ClientKeys, PolicyClient, PolicyServer, ServerConfig,
                                ServerKeys)
from racer_real.serving.keys import create_client_keys, create_server_keys, list_keys
from serving_helpers import REPO, fixed_backend, make_observation, write_checkpoint


@pytest.fixture
def keys_dir(tmp_path):
    folder = tmp_path / "keys"
    create_server_keys(folder)
    create_client_keys(folder, "robot1")
    return folder


def robot_keys(folder, name="robot1"):
    return ClientKeys.load(folder / "client_secrets" / f"{name}.key_secret", folder / "server.key")


def test_authorized_client_is_served_and_named_in_the_audit_log(keys_dir, endpoint, tmp_path):
    config = ServerConfig(bind=endpoint, audit_log=str(tmp_path / "audit.jsonl"))
    with PolicyServer(fixed_backend(), config, ServerKeys.load(keys_dir)) as server:
        with PolicyClient(endpoint, robot_keys(keys_dir), timeout_s=5.0) as client:
            assert client.step(make_observation(), "g", "").waypoint is not None
        assert server.stats["steps_served"] == 1
    assert '"client": "robot1"' in (tmp_path / "audit.jsonl").read_text()


def test_unknown_key_and_no_key_are_refused_while_others_are_served(keys_dir, endpoint, tmp_path):
    stranger_dir = tmp_path / "stranger"
    create_server_keys(stranger_dir)
    create_client_keys(stranger_dir, "mallory")
    stranger = ClientKeys.load(stranger_dir / "client_secrets" / "mallory.key_secret", keys_dir / "server.key")
    wrong_server = ClientKeys.load(keys_dir / "client_secrets" / "robot1.key_secret", stranger_dir / "server.key")
    with PolicyServer(fixed_backend(), ServerConfig(bind=endpoint), ServerKeys.load(keys_dir)) as server:
        for keys in (stranger, None, wrong_server):
            with PolicyClient(endpoint, keys, timeout_s=3.0) as bad:
                t0 = time.perf_counter()
                with pytest.raises(AuthenticationError):
                    bad.step(make_observation(), "g", "")
                assert time.perf_counter() - t0 < 3.0  # refused at the handshake, not left to time out
        with PolicyClient(endpoint, robot_keys(keys_dir), timeout_s=5.0) as good:
            assert good.step(make_observation(), "g", "").waypoint is not None
        assert server.stats["steps_served"] == 1 and server.stats["handshakes"] == 1


def test_plaintext_is_refused_off_loopback():
    with pytest.raises(ConfigError, match="only on loopback"):
        PolicyServer(fixed_backend(), ServerConfig(bind="tcp://0.0.0.0:5555"))
    with pytest.raises(ConfigError, match="only on loopback"):
        PolicyServer(fixed_backend(), ServerConfig(bind="tcp://192.168.1.20:5555"))


def test_keys_command_creates_and_lists(tmp_path):
    folder = tmp_path / "k"
    assert keys_main(["create", "server", "--dir", str(folder)]) == 0
    assert keys_main(["--json", str(tmp_path / "c.json"), "create", "client", "robot2", "--dir", str(folder)]) == 0
    assert keys_main(["create", "client", "robot2", "--dir", str(folder)]) == 2  # never overwrites a key
    assert keys_main(["create", "client", "server", "--dir", str(folder)]) == 2
    assert keys_main(["--json", str(tmp_path / "l.json"), "list", "--dir", str(folder)]) == 0
    listed = list_keys(folder)
    assert list(listed["authorized_clients"]) == ["robot2"] and len(listed["server"]) == 40
    assert (folder / "server.key_secret").stat().st_mode & 0o077 == 0
    assert '"robot2"' in (tmp_path / "l.json").read_text()


def test_serve_command_refuses_insecure_off_loopback_and_missing_keys(tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt")
    for extra in (["--bind", "tcp://0.0.0.0:5555", "--insecure"], ["--bind", "tcp://127.0.0.1:5555"]):
        run = subprocess.run([sys.executable, "-m", "racer_real.serve", "--checkpoint", str(ckpt), *extra,
                              "--json", str(tmp_path / "s.json")], cwd=REPO, capture_output=True, text=True,
                             timeout=60)
        assert run.returncode == 2, run.stderr
        assert "--insecure" in run.stderr or "--keys" in run.stderr
        assert "error" in (tmp_path / "s.json").read_text()
