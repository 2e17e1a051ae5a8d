"""`python -m racer_real.serving.remote`: remote few-shot fine-tuning from the robot machine.

    python -m racer_real.serving.remote --server tcp://gpu-box:5555 --client-key robot1.key_secret \\
        --server-key server.key finetune REAL_STORE --switch      # upload, fine-tune, follow, switch
    ... upload REAL_STORE          # only push the store (resumable: run it again after a failure)
    ... status JOB | models | switch JOB | switch initial | rollback

The server must run `serve --workdir DIR --keys KEYS`; only its admin clients may do this.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from racer_real.cli import add_common_args, run_command, progress_bar
from racer_real.errors import ConfigError


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.serving.remote", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--server", required=True, help="policy server endpoint")
    parser.add_argument("--client-key", type=Path, required=True, help="this robot's NAME.key_secret")
    parser.add_argument("--server-key", type=Path, required=True, help="the server's public server.key")
    parser.add_argument("--timeout-s", type=float, default=30.0, help="per request (default 30)")
    parser.add_argument("--workdir", type=Path, default=Path("out/upload"), help="where the store is packed")
    add_common_args(parser, station=False)
    sub = parser.add_subparsers(dest="action", required=True)
    for name in ("upload", "finetune"):
        a = sub.add_parser(name, help="push a store" + (", fine-tune on it and follow the job" if name == "finetune" else ""))
        a.add_argument("store", type=Path)
        if name == "finetune":
            a.add_argument("--switch", action="store_true", help="serve the new checkpoint when the job succeeds")
    sub.add_parser("status", help="a job's state").add_argument("job")
    sub.add_parser("models", help="the current and previous checkpoints")
    sub.add_parser("switch", help="serve a job's checkpoint (or `initial`)").add_argument("job")
    sub.add_parser("rollback", help="serve the previous model again")
    return parser


def _follow(client, job: dict) -> dict:
    bar = progress_bar(total=1.0, desc=f"job {job['job_id']}", bar_format="{l_bar}{bar}| {postfix}")
    while job["state"] == "running":
        time.sleep(1.0)
        job = client.call("job_status", {"job": job["job_id"]})
        progress = job.get("progress", {})
        if "step" in progress and progress.get("total"):
            bar.n = progress["step"] / progress["total"]
        elif "fraction" in progress:
            bar.n = progress["fraction"]
        bar.set_postfix({k: v for k, v in progress.items() if k not in ("fraction",)}, refresh=True)
    bar.close()
    return job


def _run(args) -> dict:
    from racer_real.serving import ClientKeys, PolicyClient
    from racer_real.serving.upload import push_store

    keys = ClientKeys.load(args.client_key, args.server_key)
    with PolicyClient(args.server, keys, timeout_s=args.timeout_s) as client:
        if args.action in ("upload", "finetune"):
            bar = progress_bar(unit="B", unit_scale=True, desc="upload")

            def progress(sent, total):
                bar.total = total
                bar.update(sent - bar.n)

            pushed = push_store(client, args.store, args.workdir, progress=progress)
            bar.close()
            print(f"uploaded {pushed['size']} bytes ({pushed['bytes_sent']} sent now) to {pushed['store']}")
            if args.action == "upload":
                return {"upload": pushed}
            job = _follow(client, client.call("job_start", {"upload": pushed["upload"],
                                                            "switch_on_finish": bool(args.switch)}))
            if args.switch and job["state"] == "succeeded":
                deadline = time.monotonic() + 600
                while not job["switched"] and "failed" not in job["message"] and time.monotonic() < deadline:
                    time.sleep(0.5)
                    job = client.call("job_status", {"job": job["job_id"]})
            print(f"job {job['job_id']}: {job['state']} ({job['message']})")
            return {"upload": pushed, "job": job, "models": client.call("model_status", {}),
                    "ok": job["state"] == "succeeded" and (job["switched"] or not args.switch)}
        if args.action == "status":
            job = client.call("job_status", {"job": args.job})
            print(f"job {job['job_id']}: {job['state']} {job['progress']} {job['message']}")
            return {"job": job}
        if args.action == "switch":
            fields = {"checkpoint": "initial"} if args.job == "initial" else {"job": args.job}
            target = client.call("model_switch", fields)["target"]
            while (status := client.call("model_status", {}))["switching"]:
                time.sleep(0.5)
            if status["current"] != target:
                raise ConfigError(f"switching to {target} failed: {status['error']}")
        elif args.action == "rollback":
            client.call("model_rollback", {})
        status = client.call("model_status", {})
        print(f"serving {status['current']} (previous: {status['previous']}); models {status['model_ids']}")
        return {"models": status}


def main(argv=None) -> int:
    return run_command("serving.remote", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
