"""`python -m racer_real.runtime replay EPISODE_DIR --out video.mp4|video.gif`: an episode log
(from `python -m racer_real.run`) as a video with goal, instruction and outcome captioned."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from racer_real.cli import add_common_args, run_command


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m racer_real.runtime", description=__doc__,
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="action", required=True)
    rep = sub.add_parser("replay", help="episode log -> captioned video")
    rep.add_argument("episode_dir", type=Path)
    rep.add_argument("--out", type=Path, required=True, help="video file (.mp4 or .gif)")
    rep.add_argument("--fps", type=float, default=1.0, help="frames (keyframes) per second (default 1)")
    add_common_args(rep, station=False)
    return parser


def _run(args) -> dict:
    from racer_real.runtime.episode_log import read_events, replay

    out = replay(args.episode_dir, args.out, args.fps)
    steps = sum(e["type"] == "step" for e in read_events(args.episode_dir))
    print(f"wrote {out} ({steps} steps)")
    return {"video": str(out), "steps": steps}


def main(argv=None) -> int:
    return run_command("runtime", _run, build_parser(), argv)


if __name__ == "__main__":
    sys.exit(main())
