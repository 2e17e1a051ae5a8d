"""`python -m racer_real.keys`: create and list the CURVE keys of the policy link.

    python -m racer_real.keys create server --dir KEYS          # once, on the GPU box
    python -m racer_real.keys create client robot1 --dir KEYS   # one per robot machine
    python -m racer_real.keys list --dir KEYS

Then copy KEYS/server.key and KEYS/client_secrets/robot1.key_secret to robot1's machine and
delete the secret from the server. Revoke a client by deleting KEYS/authorized_clients/NAME.key
and restarting `serve`.
"""

from __future__ import annotations

import argparse
import json
import sys

from racer_real.config import atomic_write_text
from racer_real.errors import ConfigError, RacerError
from racer_real.serving import keys as k


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.keys", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--seed", type=int, default=0,
                        help="accepted for the common command line; keys always come from libsodium's CSPRNG")
    parser.add_argument("--json", metavar="PATH", help="write what was created or listed here")
    sub = parser.add_subparsers(dest="action", required=True)
    create = sub.add_parser("create", help="create a key pair")
    create.add_argument("role", choices=["server", "client"])
    create.add_argument("name", nargs="?", help="client name (required for a client key)")
    create.add_argument("--dir", default="keys", help="keys folder (default: ./keys)")
    listing = sub.add_parser("list", help="show the server key and the authorized clients")
    listing.add_argument("--dir", default="keys", help="keys folder (default: ./keys)")
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.action == "create":
            if args.role == "server":
                path = k.create_server_keys(args.dir)
                print(f"server key pair created; copy the public key {path} to every robot machine")
                result = {"action": "create", "role": "server", "public_key_file": str(path)}
            else:
                if not args.name:
                    raise ConfigError("a client key needs a name: `create client NAME`")
                path = k.create_client_keys(args.dir, args.name)
                print(f"client {args.name!r} authorized; move {path} to that robot machine "
                      f"(with {args.dir}/{k.SERVER_NAME}.key) and delete it here")
                result = {"action": "create", "role": "client", "name": args.name, "secret_key_file": str(path)}
        else:
            result = {"action": "list", **k.list_keys(args.dir)}
            print(f"server public key: {result['server'] or '(none: run `create server`)'}")
            for name, public in result["authorized_clients"].items():
                print(f"  authorized client {name}: {public}")
            if not result["authorized_clients"]:
                print("  no authorized clients (run `create client NAME`)")
    except RacerError as e:
        print(f"error: {e}", file=sys.stderr)
        if args.json:
            atomic_write_text(args.json, json.dumps({"action": args.action, "error": str(e)}, indent=2))
        return 2
    if args.json:
        atomic_write_text(args.json, json.dumps(result, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
