"""Remote few-shot fine-tuning through the server: a store is pushed in checksummed chunks and
resumes across a server restart, a fine-tune job runs and its checkpoint is served, the previous
model is rolled back to, and only authenticated admin clients get in."""

import hashlib
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from racer_real.dataset.store import EpisodeStore
from racer_real.serving import ClientKeys, PolicyClient, PolicyServer, ServerConfig, ServerKeys, ServerRejectedError
from racer_real.serving.admin import AdminService
from racer_real.serving.keys import create_client_keys, create_server_keys
from racer_real.serving.upload import push_store
from serving_helpers import fixed_backend, make_observation, write_checkpoint

STANDIN = (sys.executable, str(Path(__file__).with_name("finetune_standin.py")), "--from-sim", "{from_sim}",
           "{store}", "--out", "{out}", "--json", "{json}")


@pytest.fixture
def keys_dir(tmp_path):
    folder = tmp_path / "keys"
    create_server_keys(folder)
    create_client_keys(folder, "robot1")
    create_client_keys(folder, "robot2")
    return folder


def robot_keys(folder, name="robot1"):
    return ClientKeys.load(folder / "client_secrets" / f"{name}.key_secret", folder / "server.key")


def make_store(folder: Path, files: int = 6, size: int = 70_000) -> Path:
    EpisodeStore(folder, create=True)
    rng = np.random.default_rng(0)
    for i in range(files):
        episode = folder / f"episode_{i // 2:06d}"
        episode.mkdir(exist_ok=True)
        (episode / f"{i:04d}_rgb.png").write_bytes(rng.bytes(size))
    return folder


def digests(folder: Path) -> dict:
    return {str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
            for p in sorted(folder.rglob("*")) if p.is_file()}


def start_server(endpoint, keys_dir, workdir, ckpt, admins=("robot1",)):
    admin = AdminService(workdir, ckpt, admin_clients=admins, finetune_command=STANDIN)
    return PolicyServer(fixed_backend(), ServerConfig(bind=endpoint), ServerKeys.load(keys_dir), admin=admin).start()


def wait_for(predicate, timeout_s=30.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        value = predicate()
        if value:
            return value
        time.sleep(0.05)
    raise AssertionError("timed out")


def test_upload_resumes_after_a_server_restart_then_finetune_switch_and_rollback(keys_dir, endpoint, tmp_path):
    ckpt = write_checkpoint(tmp_path / "sim_ckpt")
    workdir = tmp_path / "server_work"
    store = make_store(tmp_path / "real_store")
    servers = [start_server(endpoint, keys_dir, workdir, ckpt)]
    chunks = []

    def progress(sent, total):
        chunks.append(sent)
        if len(chunks) == 3:  # the GPU box restarts mid-upload; the partial upload stays on its disk
            servers[0].stop()
            servers.append(start_server(endpoint, keys_dir, workdir, ckpt))

    try:
        with PolicyClient(endpoint, robot_keys(keys_dir), timeout_s=2.0) as client:
            pushed = push_store(client, store, tmp_path / "robot_work", progress=progress, retry_pause_s=0.2)
            assert pushed["bytes_sent"] == pushed["size"], "resumed at the server's offset, nothing sent twice"
            assert len(chunks) > 4 and chunks[-1] == pushed["size"]
            assert digests(Path(pushed["store"])) == digests(store)
            # Pushing the same store again is a no-op: the upload id is the archive's sha256.
            assert push_store(client, store, tmp_path / "robot_work")["bytes_sent"] == 0

            before = client.step(make_observation(), "g", "")
            job = client.call("job_start", {"upload": pushed["upload"], "switch_on_finish": True})
            job = wait_for(lambda: (j := client.call("job_status", {"job": job["job_id"]}))["state"] != "running" and j)
            assert job["state"] == "succeeded" and job["progress"]["step"] == 3 and job["progress"]["episodes"] == 3
            wait_for(lambda: client.call("job_status", {"job": job["job_id"]})["switched"])
            after = client.step(make_observation(), "g", "")
            assert after.instruction == "fine-tuned" and after.waypoint.position[0] == pytest.approx(0.6)

            status = client.call("model_rollback", {})
            assert status["current"] == str(ckpt.resolve()) and status["previous"] == job["out"]
            rolled = client.step(make_observation(), "g", "")
            np.testing.assert_allclose(rolled.waypoint.to_array(), before.waypoint.to_array())

            client.call("model_switch", {"job": job["job_id"]})
            wait_for(lambda: client.call("model_status", {})["current"] == job["out"])
            assert client.step(make_observation(), "g", "").instruction == "fine-tuned"
    finally:
        for server in servers:
            server.stop()


def test_only_authenticated_admin_clients_get_in(keys_dir, endpoint, tmp_path):
    ckpt = write_checkpoint(tmp_path / "ckpt")
    server = start_server(endpoint, keys_dir, tmp_path / "work", ckpt)
    try:
        with PolicyClient(endpoint, robot_keys(keys_dir, "robot2"), timeout_s=5.0) as other:
            assert other.step(make_observation(), "g", "").waypoint is not None  # it may drive, not administer
            for kind in ("upload_begin", "model_rollback", "model_switch"):
                with pytest.raises(ServerRejectedError, match="not an admin") as e:
                    other.call(kind, {"sha256": "0" * 64, "size": 1, "name": "x"})
                assert e.value.code == "unauthorized"
        with PolicyClient(endpoint, robot_keys(keys_dir), timeout_s=5.0) as admin:
            begin = admin.call("upload_begin", {"sha256": "a" * 64, "size": 10, "name": "s"})
            assert begin["received"] == 0
            with pytest.raises(ServerRejectedError) as e:
                admin.call("upload_chunk", {"upload": "a" * 64, "offset": 0, "chunk_sha256": "0" * 64}, (b"x" * 5,))
            assert e.value.code == "bad_checksum"
            with pytest.raises(ServerRejectedError) as e:
                admin.call("upload_chunk", {"upload": "a" * 64, "offset": 4,
                                            "chunk_sha256": hashlib.sha256(b"x").hexdigest()}, (b"x",))
            assert e.value.code == "bad_offset"
            with pytest.raises(ServerRejectedError) as e:
                admin.call("model_rollback", {})
            assert e.value.code == "conflict"
    finally:
        server.stop()
    # Plaintext on loopback: the link works, administration does not.
    plain = PolicyServer(fixed_backend(), ServerConfig(bind=endpoint),
                         admin=AdminService(tmp_path / "work2", ckpt, finetune_command=STANDIN)).start()
    try:
        with PolicyClient(endpoint, timeout_s=5.0) as client:
            with pytest.raises(ServerRejectedError, match="need an authenticated client"):
                client.call("model_status", {})
    finally:
        plain.stop()


def test_remote_command_uploads_finetunes_and_switches_a_serve_process(keys_dir, tmp_path):
    import json
    import shlex
    import subprocess

    from serving_helpers import REPO, free_port, spawn_serve, stop_process

    endpoint = f"tcp://127.0.0.1:{free_port()}"
    ckpt = write_checkpoint(tmp_path / "ckpt")
    server = spawn_serve(ckpt, endpoint, "--keys", str(keys_dir), "--workdir", str(tmp_path / "work"),
                         "--admin-clients", "robot1", "--finetune-command", shlex.join(STANDIN))
    secret, public = keys_dir / "client_secrets" / "robot1.key_secret", keys_dir / "server.key"
    try:
        run = subprocess.run([sys.executable, "-m", "racer_real.serving.remote", "--server", endpoint, "--client-key",
                              str(secret), "--server-key", str(public), "--workdir", str(tmp_path / "robot"),
                              "--json", str(tmp_path / "remote.json"), "finetune", str(make_store(tmp_path / "s")),
                              "--switch"], cwd=REPO, capture_output=True, text=True, timeout=120)
        assert run.returncode == 0, run.stderr[-2000:]
        result = json.loads((tmp_path / "remote.json").read_text())
        assert result["job"]["state"] == "succeeded" and result["models"]["current"] == result["job"]["out"]
        with PolicyClient(endpoint, robot_keys(keys_dir), timeout_s=5.0) as client:
            assert client.step(make_observation(), "g", "").instruction == "fine-tuned"
    finally:
        stop_process(server)
