"""The crash-safe on-disk episode store (layout: docs/episode_store.md).

Crash safety rests on three rules:
1. An episode is written into `STORE/.tmp-episode-<pid>-<random>/`, every file fsynced, then the
   folder fsynced and renamed to `episode_NNNNNN` with a rename that refuses an existing target,
   then the store folder fsynced. A reader lists only `episode_*` folders, so a killed writer
   (SIGKILL included) leaves at most a tmp folder that nobody reads.
2. The index is the folder listing; numbering continues from the highest id present, and a
   concurrent writer that took the same id makes the rename fail, so it takes the next one.
3. Changing an existing episode (annotations) writes a new episode.json via temp + rename.
"""

from __future__ import annotations

import ctypes
import dataclasses
import errno
import json
import logging
import os
import re
import shutil
import uuid
from pathlib import Path
from typing import Any, Iterator, Mapping, Sequence

import cv2
import numpy as np

from racer_real.config import atomic_write_text
from racer_real.dataset.schema import (DEPTH_UNIT_M, EPISODE_FORMAT, SCHEMA_VERSION, Episode, EpisodeInfo,
                                       ImageSource, Instructions, Step, check_pose, check_schema_version,
                                       info_from_json, info_to_json, step_from_json, step_to_json)
from racer_real.errors import DatasetError, closest_names

logger = logging.getLogger(__name__)

STORE_FORMAT = "racer_real.episode_store"
STORE_FILE = "store.json"
EPISODE_FILE = "episode.json"
EPISODE_PREFIX = "episode_"
TMP_PREFIX = ".tmp-episode-"
_EPISODE_RE = re.compile(r"^episode_(\d{6,})$")
_PNG_PARAMS = [cv2.IMWRITE_PNG_COMPRESSION, 3]  # lossless either way; 3 is ~2x faster than the default 6


def episode_name(index: int) -> str:
    return f"{EPISODE_PREFIX}{index:06d}"


def _fsync_dir(path: Path) -> None:
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_synced(path: Path, data: bytes) -> None:
    with open(path, "xb") as f:  # "x": a file in a fresh tmp folder is never overwritten
        f.write(data)
        f.flush()
        os.fsync(f.fileno())


def _rename_noreplace(src: Path, dst: Path) -> None:
    """rename(2) that fails with FileExistsError when `dst` exists (Linux renameat2 NOREPLACE)."""
    libc = ctypes.CDLL(None, use_errno=True)
    renameat2 = getattr(libc, "renameat2", None)
    if renameat2 is not None:
        AT_FDCWD, RENAME_NOREPLACE = -100, 1
        if renameat2(AT_FDCWD, os.fsencode(src), AT_FDCWD, os.fsencode(dst), RENAME_NOREPLACE) == 0:
            return
        err = ctypes.get_errno()
        if err == errno.EEXIST:
            raise FileExistsError(errno.EEXIST, "episode exists", str(dst))
        if err not in (errno.EINVAL, errno.ENOSYS):  # EINVAL/ENOSYS: the filesystem lacks the flag
            raise OSError(err, os.strerror(err), str(dst))
    # Fallback: rename(2) onto a non-empty folder fails (ENOTEMPTY) and episode folders are never empty.
    if dst.exists():
        raise FileExistsError(errno.EEXIST, "episode exists", str(dst))
    try:
        os.rename(src, dst)
    except OSError as e:
        if e.errno in (errno.ENOTEMPTY, errno.EEXIST):
            raise FileExistsError(errno.EEXIST, "episode exists", str(dst)) from None
        raise


def encode_rgb_png(rgb: np.ndarray) -> bytes:
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.dtype != np.uint8:
        raise DatasetError(f"rgb must be (H, W, 3) uint8, got {rgb.shape} {rgb.dtype}")
    ok, buf = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR), _PNG_PARAMS)
    assert ok
    return buf.tobytes()


def encode_depth_png(depth_m: np.ndarray) -> bytes:
    """Metres (0 or non-finite = invalid) -> uint16 millimetres; beyond 65.535 m is stored invalid."""
    if depth_m.ndim != 2:
        raise DatasetError(f"depth must be (H, W), got {depth_m.shape}")
    d = depth_m.astype(np.float64)
    mm = np.where(np.isfinite(d) & (d > 0), np.rint(d / DEPTH_UNIT_M), 0.0)
    mm[mm > np.iinfo(np.uint16).max] = 0
    ok, buf = cv2.imencode(".png", mm.astype(np.uint16), _PNG_PARAMS)
    assert ok
    return buf.tobytes()


def _read_png(path: Path) -> np.ndarray:
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if image is None:
        raise DatasetError(f"{path} is missing or not a readable PNG")
    return image


def load_rgb_png(path: Path) -> np.ndarray:
    bgr = _read_png(path)
    if bgr.ndim != 3 or bgr.shape[2] != 3 or bgr.dtype != np.uint8:
        raise DatasetError(f"{path}: expected an 8-bit 3-channel PNG, got {bgr.shape} {bgr.dtype}")
    return cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)


def load_depth_png(path: Path, unit_m: float = DEPTH_UNIT_M) -> np.ndarray:
    mm = _read_png(path)
    if mm.ndim != 2 or mm.dtype != np.uint16:
        raise DatasetError(f"{path}: expected a 16-bit single-channel PNG, got {mm.shape} {mm.dtype}")
    return (mm.astype(np.float64) * unit_m).astype(np.float32)


class EpisodeWriter:
    """Writes one episode into a tmp folder of the store; `commit()` publishes it atomically.

    Use as a context manager: leaving the block without `commit()` discards the episode.
    """

    def __init__(self, store: "EpisodeStore", info: EpisodeInfo):
        self._store = store
        self._info = info
        self._steps: list[dict] = []
        self._tmp = store.root / f"{TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:12]}"
        self._tmp.mkdir()
        self._done = False

    @property
    def num_steps(self) -> int:
        return len(self._steps)

    def add_step(self, step: Step) -> int:
        """Encode and write the step's images now (a long episode never sits in memory)."""
        if self._done:
            raise DatasetError("this episode was already committed or discarded; start a new writer")
        if self._steps and self._steps[-1]["action"] is None:
            raise DatasetError("only the final step may have no action, and a step was added after it")
        i = len(self._steps)
        rgb_file, depth_file = f"{i:04d}_rgb.png", f"{i:04d}_depth.png"
        h, w = step.intrinsics.height_px, step.intrinsics.width_px
        if step.rgb.shape[:2] != (h, w) or step.depth_m.shape != (h, w):
            raise DatasetError(f"step {i}: images {step.rgb.shape[:2]}/{step.depth_m.shape} do not match the "
                               f"intrinsics {w}x{h}")
        record = step_to_json(step, rgb_file, depth_file)  # validates numbers before anything is written
        _write_synced(self._tmp / rgb_file, encode_rgb_png(step.rgb))
        _write_synced(self._tmp / depth_file, encode_depth_png(step.depth_m))
        self._steps.append(record)
        return i

    def commit(self, info: EpisodeInfo | None = None) -> str:
        """Write episode.json, fsync and rename into place; returns the new episode id.
        `info` replaces the episode info given at the start (e.g. with the outcome in `meta`)."""
        if self._done:
            raise DatasetError("this episode was already committed or discarded")
        if not self._steps:
            raise DatasetError("an episode needs at least one step; add steps before commit()")
        document = {"format": EPISODE_FORMAT, "schema_version": SCHEMA_VERSION,
                    "episode": info_to_json(info or self._info), "steps": self._steps}
        _write_synced(self._tmp / EPISODE_FILE, json.dumps(document, indent=1).encode())
        name = self._store._publish(self._tmp)
        self._done = True
        logger.info("committed %s (%d steps)", name, len(self._steps))
        return name

    def discard(self) -> None:
        if not self._done:
            shutil.rmtree(self._tmp, ignore_errors=True)
            self._done = True

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.discard()


class EpisodeStore:
    """A folder of episodes. `EpisodeStore(path, create=True)` makes it when missing."""

    def __init__(self, root: str | os.PathLike, create: bool = False):
        self.root = Path(root)
        marker = self.root / STORE_FILE
        if not marker.is_file():
            if not create:
                raise DatasetError(f"{self.root} is not an episode store (no {STORE_FILE}); record into it first "
                                   "or pass the store folder itself")
            self.root.mkdir(parents=True, exist_ok=True)
            if any(p.name != STORE_FILE for p in self.root.iterdir()):
                raise DatasetError(f"{self.root} exists and holds other files; give an empty or new folder")
            atomic_write_text(marker, json.dumps({"format": STORE_FORMAT, "schema_version": SCHEMA_VERSION}) + "\n")
        try:
            header = json.loads(marker.read_text())
        except json.JSONDecodeError as e:
            raise DatasetError(f"{marker} is not valid JSON ({e}); restore it from a backup") from None
        if header.get("format") != STORE_FORMAT:
            raise DatasetError(f"{marker} is not an episode-store marker (format {header.get('format')!r})")
        check_schema_version(header.get("schema_version"), f"store {self.root}")

    # ---- listing ----------------------------------------------------------------------
    def episode_ids(self) -> list[str]:
        """Completed episodes, oldest first (tmp folders are never listed)."""
        found = [(int(m.group(1)), p.name) for p in self.root.iterdir()
                 if (m := _EPISODE_RE.match(p.name)) and p.is_dir()]
        return [name for _, name in sorted(found)]

    def __len__(self) -> int:
        return len(self.episode_ids())

    def __iter__(self) -> Iterator[Episode]:
        for episode_id in self.episode_ids():
            yield self.load(episode_id)

    def next_index(self) -> int:
        ids = self.episode_ids()
        return int(_EPISODE_RE.match(ids[-1]).group(1)) + 1 if ids else 0

    def tmp_dirs(self) -> list[Path]:
        """Folders of episodes in progress or of writers that died."""
        return sorted(p for p in self.root.iterdir() if p.name.startswith(TMP_PREFIX) and p.is_dir())

    def stale_tmp_dirs(self) -> list[Path]:
        """Tmp folders whose writer process (on this machine) is gone."""
        stale = []
        for p in self.tmp_dirs():
            pid = p.name[len(TMP_PREFIX):].split("-")[0]
            if not pid.isdigit() or not _pid_alive(int(pid)):
                stale.append(p)
        return stale

    def resolve(self, episode: str | int) -> str:
        """'episode_000012', '12' or 12 -> the id; unknown ids raise with the closest names."""
        name = episode_name(int(episode)) if str(episode).isdigit() else str(episode)
        if not (self.root / name / EPISODE_FILE).is_file():
            raise DatasetError(f"no episode {episode!r} in {self.root}; {closest_names(name, self.episode_ids())}")
        return name

    # ---- reading ----------------------------------------------------------------------
    def load_document(self, episode_id: str) -> dict:
        path = self.root / episode_id / EPISODE_FILE
        try:
            document = json.loads(path.read_text())
        except FileNotFoundError:
            raise DatasetError(f"{path} is missing; {closest_names(episode_id, self.episode_ids())}") from None
        except json.JSONDecodeError as e:
            raise DatasetError(f"{path} is not valid JSON ({e})") from None
        if document.get("format") != EPISODE_FORMAT:
            raise DatasetError(f"{path}: format is {document.get('format')!r}, expected {EPISODE_FORMAT!r}")
        check_schema_version(document.get("schema_version"), f"episode {path.parent}")
        return document

    def load(self, episode_id: str | int) -> Episode:
        """The episode with its step images loaded lazily (PNG decode on first access)."""
        episode_id = self.resolve(episode_id)
        folder = self.root / episode_id
        document = self.load_document(episode_id)
        try:
            info = info_from_json(document["episode"])
            steps = tuple(step_from_json(d, _png_images(folder, d)) for d in document["steps"])
        except (KeyError, TypeError, ValueError) as e:
            raise DatasetError(f"{folder / EPISODE_FILE} does not match the schema: {type(e).__name__}: {e}; "
                               "run `python -m racer_real.dataset validate` on the store") from None
        return Episode(info=info, steps=steps, episode_id=episode_id)

    # ---- writing ----------------------------------------------------------------------
    def writer(self, info: EpisodeInfo) -> EpisodeWriter:
        return EpisodeWriter(self, info)

    def _publish(self, tmp: Path) -> str:
        """Fsync a finished tmp folder and rename it to the next free episode id; returns the id."""
        _fsync_dir(tmp)
        index = self.next_index()
        while True:
            target = self.root / episode_name(index)
            try:
                _rename_noreplace(tmp, target)
                break
            except FileExistsError:
                index += 1  # another writer took this id first
        _fsync_dir(self.root)
        return target.name

    def import_episode(self, source: "EpisodeStore", episode_id: str, meta: Mapping[str, Any]) -> str:
        """Copy another store's episode in as it is (its PNGs byte for byte), with `meta` added to
        its episode meta; atomic like a writer's commit. Returns the new id."""
        document = source.load_document(episode_id)
        document["episode"]["meta"] = {**document["episode"].get("meta", {}), **meta}
        tmp = self.root / f"{TMP_PREFIX}{os.getpid()}-{uuid.uuid4().hex[:12]}"
        tmp.mkdir()
        try:
            for path in sorted((source.root / episode_id).iterdir()):
                if path.name != EPISODE_FILE:
                    _write_synced(tmp / path.name, path.read_bytes())
            _write_synced(tmp / EPISODE_FILE, json.dumps(document, indent=1).encode())
            return self._publish(tmp)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise

    def write(self, episode: Episode) -> str:
        with self.writer(episode.info) as w:
            for step in episode.steps:
                w.add_step(step)
            return w.commit()

    def update_annotations(self, episode_id: str, instructions: Mapping[int, Instructions] | Sequence[Instructions],
                           failure_reasons: Mapping[int, str] | None = None,
                           episode_meta: Mapping | None = None) -> None:
        """Replace instruction fields (and optionally failure reasons / merge episode meta) atomically."""
        episode_id = self.resolve(episode_id)
        document = self.load_document(episode_id)
        steps = document["steps"]
        items = instructions.items() if isinstance(instructions, Mapping) else enumerate(instructions)
        for i, labels in items:
            if not 0 <= i < len(steps):
                raise DatasetError(f"{episode_id} has {len(steps)} steps; no step {i} to annotate")
            steps[i]["instructions"] = dataclasses.asdict(labels)
        for i, reason in (failure_reasons or {}).items():
            steps[i]["failure_reason"] = reason
        if episode_meta:
            document["episode"]["meta"] = {**document["episode"].get("meta", {}), **episode_meta}
        atomic_write_text(self.root / episode_id / EPISODE_FILE, json.dumps(document, indent=1))


def _png_images(folder: Path, d: dict) -> ImageSource:
    rgb_path, depth_path, unit = folder / d["rgb"], folder / d["depth"], float(d.get("depth_unit_m", DEPTH_UNIT_M))
    return ImageSource(lambda: (load_rgb_png(rgb_path), load_depth_png(depth_path, unit)))


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def validate_episode(store: EpisodeStore, episode_id: str, check_images: bool = True) -> list[str]:
    """Every problem found in one episode (an empty list when it is valid)."""
    try:
        episode = store.load(episode_id)
    except DatasetError as e:
        return [str(e)]
    problems = []
    if not episode.steps:
        problems.append("the episode has no steps")
    for i, step in enumerate(episode.steps):
        where = f"step {i}"
        if step.action is None and i != len(episode.steps) - 1:
            problems.append(f"{where}: only the final step may have no action")
        problems += [f"{where}: {p}" for p in check_pose(step.X_BaseCamera, "X_BaseCamera")]
        problems += [f"{where}: {p}" for p in check_pose(step.X_BaseEE, "X_BaseEE")]
        if step.joint_positions.shape != (7,):
            problems.append(f"{where}: joint_positions must have 7 values, got {step.joint_positions.shape}")
        if not step.gripper_width_m >= 0:
            problems.append(f"{where}: gripper_width_m must be >= 0, got {step.gripper_width_m}")
        if check_images:
            try:
                rgb, depth = step.images.arrays
            except DatasetError as e:
                problems.append(f"{where}: {e}")
                continue
            size = (step.intrinsics.height_px, step.intrinsics.width_px)
            if rgb.shape[:2] != size or depth.shape != size:
                problems.append(f"{where}: images {rgb.shape[:2]} / {depth.shape} do not match intrinsics {size}")
    return problems
