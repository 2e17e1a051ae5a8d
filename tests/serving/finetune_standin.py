"""Stand-in for `python -m racer_real.finetune` (written by another helper) with the same command
line: checks the uploaded store, prints JSON progress lines, writes a servable checkpoint whose
fixed waypoint differs from the sim checkpoint's, and its --json result."""

import argparse
import json
import sys
import time
from pathlib import Path

import yaml

parser = argparse.ArgumentParser()
parser.add_argument("--from-sim", required=True)
parser.add_argument("store")
parser.add_argument("--out", required=True)
parser.add_argument("--json")
args = parser.parse_args()
store = Path(args.store)
if not (store / "store.json").is_file():
    sys.exit(f"{store} is not an episode store")
episodes = sorted(p.name for p in store.glob("episode_*"))
for step in range(1, 4):
    print(json.dumps({"step": step, "total": 3, "loss": 1.0 / step, "episodes": len(episodes)}), flush=True)
    time.sleep(0.05)
config = yaml.safe_load((Path(args.from_sim) / "backend.yaml").read_text())
config["waypoint"] = [0.6, 0.1, 0.25, 1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
config["instruction"] = "fine-tuned"
out = Path(args.out)
out.mkdir(parents=True)
(out / "backend.yaml").write_text(yaml.safe_dump(config))
if args.json:
    Path(args.json).write_text(json.dumps({"ok": True, "episodes": len(episodes)}))
