"""Crash-safe log of one robot-loop episode, and its replay into a captioned video.

Layout of an episode folder (``LOGDIR/<time>_<task>_<id>/``)::

    events.jsonl      one JSON object a line: start, step, hold, refused, operator, goal, pause, end
    0000_rgb.png ...  the observation of every step (lossless), written atomically
    0000_depth.png    depth in uint16 millimetres (racer_real.dataset's encoding)

Each line is written with one `write`, flushed and fsynced before the arm moves, so a killed
process (SIGKILL, power cut) loses at most the line being written; readers skip a torn last
line. Everything up to the crash replays. (`dataset.EpisodeWriter` is all-or-nothing by design:
right for training data, wrong for a flight recorder.)
"""

from __future__ import annotations

import json
import os
import re
import time
from pathlib import Path

import numpy as np

from racer_real.config import atomic_write_bytes
from racer_real.errors import DatasetError

EVENTS_FILE = "events.jsonl"


def _safe_name(text: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.-]+", "-", text)[:80] or "episode"


def _new_folder(root: Path, name: str) -> Path:
    """A folder that did not exist: parallel evaluation workers start episodes in the same second."""
    root.mkdir(parents=True, exist_ok=True)
    for n in range(1000):
        folder = root / (name if n == 0 else f"{name}_{n}")
        try:
            folder.mkdir()
            return folder
        except FileExistsError:
            continue
    raise DatasetError(f"could not create a new episode folder under {root} named {name}_*: clean the log folder")


class EpisodeLog:
    """Appends the events of one episode; `folder` is created at construction."""

    def __init__(self, root: str | Path, task: str, episode_id: str, save_depth: bool = True):
        self.folder = _new_folder(Path(root), f"{time.strftime('%Y%m%d-%H%M%S')}_{task or 'episode'}_"
                                              f"{_safe_name(episode_id)}")
        self._save_depth = save_depth
        self._file = open(self.folder / EVENTS_FILE, "a", encoding="utf-8")
        self._t0 = time.time()

    def event(self, kind: str, **fields) -> None:
        record = {"type": kind, "t_s": round(time.time() - self._t0, 4), **fields}
        self._file.write(json.dumps(record, default=_plain) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def images(self, stem: str, rgb: np.ndarray, depth_m: np.ndarray) -> dict:
        from racer_real.dataset.store import encode_depth_png, encode_rgb_png

        names = {"rgb": f"{stem}_rgb.png"}
        atomic_write_bytes(self.folder / names["rgb"], encode_rgb_png(rgb))
        if self._save_depth:
            names["depth"] = f"{stem}_depth.png"
            atomic_write_bytes(self.folder / names["depth"], encode_depth_png(depth_m))
        return names

    def close(self) -> None:
        if not self._file.closed:
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _plain(value):
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, (np.floating, np.integer, np.bool_)):
        return value.item()
    return str(value)


def read_events(folder: str | Path) -> list[dict]:
    """The events of an episode folder; a torn last line (the writer was killed) is skipped."""
    path = Path(folder) / EVENTS_FILE
    if not path.is_file():
        raise DatasetError(f"{folder} is not an episode log (no {EVENTS_FILE}); pass the episode folder itself")
    events = []
    for line in path.read_text(encoding="utf-8").splitlines():
        try:
            events.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return events


def _wrap(text: str, fits) -> list[str]:
    lines, line = [], ""
    for word in text.split():
        if line and not fits(f"{line} {word}"):
            lines.append(line)
            line = word
        else:
            line = f"{line} {word}".strip()
    return lines + ([line] if line else [])


def caption_frame(rgb: np.ndarray, lines: list[str]) -> np.ndarray:
    """The frame with a dark band below it holding `lines` (wrapped to the frame width)."""
    import cv2

    h, w = rgb.shape[:2]
    scale = max(0.4, w / 1400)
    line_h = int(28 * scale) + 6
    font = cv2.FONT_HERSHEY_SIMPLEX

    def fits(text: str) -> bool:
        return cv2.getTextSize(text, font, scale, 1)[0][0] <= w - 16

    wrapped = [piece for text in lines for piece in _wrap(text, fits)]
    band = np.full((line_h * len(wrapped) + 10, w, 3), 24, dtype=np.uint8)
    for i, text in enumerate(wrapped):
        cv2.putText(band, text, (8, line_h * (i + 1)), font, scale, (255, 255, 255), 1, cv2.LINE_AA)
    return np.vstack([rgb, band])


def replay(folder: str | Path, out: str | Path, fps: float = 1.0) -> Path:
    """Write the episode's frames with goal, instruction and outcome captioned as MP4 (.mp4) or GIF."""
    from racer_real.dataset.store import load_rgb_png

    folder, out = Path(folder), Path(out)
    events = read_events(folder)
    end = next((e for e in events if e["type"] == "end"), None)
    frames = []
    for e in events:
        if e["type"] != "step" or "rgb" not in e.get("images", {}):
            continue
        motion = e.get("motion") or {}
        lines = [f"step {e['index'] + 1}  goal: {e['goal']}",
                 f"{'OPERATOR' if e.get('operator_instruction') else 'instruction'}: {e['instruction']}",
                 f"motion: {motion.get('status', e.get('refused', '-'))} (step {e['timings_ms'].get('step_ms', 0):.0f} ms)"]
        frames.append(caption_frame(load_rgb_png(folder / e["images"]["rgb"]), lines))
    if not frames:
        raise DatasetError(f"{folder} has no logged step images to replay")
    final = next((e for e in events if e["type"] == "final" and "rgb" in e.get("images", {})), None)
    if end is not None:
        outcome = f"outcome: {end.get('outcome')}  success: {end.get('success')}  motions: {end.get('steps')}"
        last = load_rgb_png(folder / final["images"]["rgb"]) if final else frames[-1]
        frames.append(caption_frame(last, [f"goal: {final['goal'] if final else ''}", outcome]))
    size = max(f.shape[0] for f in frames)
    frames = [np.vstack([f, np.zeros((size - f.shape[0], f.shape[1], 3), np.uint8)]) for f in frames]
    out.parent.mkdir(parents=True, exist_ok=True)
    if out.suffix.lower() == ".mp4":
        import cv2

        writer = cv2.VideoWriter(str(out), cv2.VideoWriter_fourcc(*"mp4v"), fps, (frames[0].shape[1], size))
        if not writer.isOpened():
            raise DatasetError(f"OpenCV cannot write MP4 to {out}; write a .gif instead")
        for f in frames:
            writer.write(f[:, :, ::-1])
        writer.release()
    else:
        import imageio.v3 as iio

        iio.imwrite(out, np.stack(frames), duration=1000.0 / fps, loop=0)
    return out
