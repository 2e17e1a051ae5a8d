"""`python -m racer_real.serve`: the ZMQ policy server beside the arm (docs/serving.md).

    python -m racer_real.serve --checkpoint CKPT --bind tcp://0.0.0.0:5555 --keys KEYS
    python -m racer_real.serve --checkpoint CKPT --bind tcp://127.0.0.1:5555 --insecure

CKPT/backend.yaml names the backend (`kind: fixed_waypoint`, `kind: scripted_expert`, ...).
With --workdir, authenticated clients may upload episode stores, start fine-tune jobs there and
switch or roll back the served model (docs/serving.md, `python -m racer_real.serving.remote`).
CURVE keys are required
(create them with `python -m racer_real.keys`); `--insecure` is accepted only on loopback.
Prints one `ready ...` line when it listens; stops on SIGINT/SIGTERM or after --duration-s.
"""

from __future__ import annotations

import argparse
import json
import logging
import random
import signal
import sys
import threading

import numpy as np

from racer_real.config import atomic_write_text
from racer_real.errors import ConfigError, RacerError
from racer_real.serving.backend import load_backend
from racer_real.serving.keys import ServerKeys
from racer_real.serving.server import PolicyServer, ServerConfig, is_loopback_endpoint


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.serve", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--checkpoint", required=True, help="checkpoint folder with backend.yaml")
    parser.add_argument("--bind", required=True, help="endpoint to listen on, e.g. tcp://0.0.0.0:5555")
    security = parser.add_mutually_exclusive_group()
    security.add_argument("--keys", help="keys folder (server.key_secret + authorized_clients/)")
    security.add_argument("--insecure", action="store_true",
                          help="no encryption, no authentication: allowed only on a loopback endpoint")
    parser.add_argument("--audit-log", metavar="PATH", help="append every served step here (JSON lines)")
    parser.add_argument("--max-queue", type=int, default=8, help="steps waiting for the backend before `busy`")
    parser.add_argument("--workdir", help="enable remote fine-tuning: uploads, jobs and checkpoints go here")
    parser.add_argument("--admin-clients", help="comma-separated client key names allowed to upload and switch "
                        "models (default: every authorized client)")
    parser.add_argument("--finetune-command", help="the fine-tune command line with {from_sim} {store} {out} {json} "
                        "(default: python -m racer_real.finetune --from-sim {from_sim} {store} --out {out} --json {json})")
    parser.add_argument("--duration-s", type=float, default=None, help="stop after this long (default: never)")
    parser.add_argument("--seed", type=int, default=0, help="seed for backends that sample")
    parser.add_argument("--json", metavar="PATH", help="write the server's figures here when it stops")
    parser.add_argument("-v", "--verbose", action="store_true", help="log every handshake and refused request")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    logging.basicConfig(level=logging.INFO if args.verbose else logging.WARNING,
                        format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    random.seed(args.seed)
    np.random.seed(args.seed)
    result: dict = {"bind": args.bind, "checkpoint": args.checkpoint}
    stop = threading.Event()
    try:
        if args.keys is None and not args.insecure:
            raise ConfigError("pass --keys KEYS (create them with `python -m racer_real.keys create server` and "
                              "`create client NAME`) or, on a loopback endpoint only, --insecure")
        if args.insecure and not is_loopback_endpoint(args.bind):
            raise ConfigError(f"--insecure is allowed only on loopback (tcp://127.0.0.1:PORT), not {args.bind}")
        keys = ServerKeys.load(args.keys) if args.keys else None
        config = ServerConfig(bind=args.bind, max_queue=args.max_queue, audit_log=args.audit_log)
        admin = None
        if args.workdir:
            import shlex

            from racer_real.serving.admin import AdminService
            from racer_real.serving.jobs import DEFAULT_COMMAND

            command = tuple(shlex.split(args.finetune_command)) if args.finetune_command else DEFAULT_COMMAND
            admins = tuple(n for n in (args.admin_clients or "").split(",") if n) or None
            admin = AdminService(args.workdir, args.checkpoint, admins, command)
        server = PolicyServer(load_backend(args.checkpoint), config, keys, admin=admin).start()
    except RacerError as e:
        print(f"error: {e}", file=sys.stderr)
        if args.json:
            atomic_write_text(args.json, json.dumps({**result, "error": str(e)}, indent=2))
        return 2
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    security = f"CURVE, {len(keys.client_names)} authorized clients" if keys else "plaintext on loopback"
    print(f"ready: serving {server.server_id} on {server.endpoint} ({security})", flush=True)
    stop.wait(args.duration_s)
    server.stop()
    result.update(endpoint=server.endpoint, server_id=server.server_id, secure=keys is not None,
                  stats=dict(server.stats))
    print(f"stopped: {dict(server.stats)}", flush=True)
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
