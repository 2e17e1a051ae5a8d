"""Pushing an episode store to the policy server's machine: chunked, sha256-checked, resumable.

The robot side packs the store into a deterministic tar (sorted names, zeroed times and owners),
so packing it again after a crash gives the same bytes and the same sha256, which is the upload
id. The server appends chunks to ``WORKDIR/uploads/<sha256>.part`` only at its current length
and only when the chunk's own sha256 matches, so after a dropped connection, a restarted
client or a restarted server, `upload_begin` tells the client where to go on. On commit the
whole archive's sha256 is checked and the store is unpacked (tarfile's "data" filter: no
absolute paths, links out of the folder or device files) into ``WORKDIR/stores/`` atomically.
"""

from __future__ import annotations

import hashlib
import logging
import os
import re
import shutil
import tarfile
import time
from pathlib import Path
from typing import Callable

from racer_real.errors import DatasetError
from racer_real.serving.errors import ServerRejectedError, ServerUnavailableError
from racer_real.serving.fields import ErrorCode, RequestError

logger = logging.getLogger(__name__)

_SHA = re.compile(r"^[0-9a-f]{64}$")
_NAME = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$")


def pack_store(store: str | Path, archive: str | Path) -> tuple[str, int]:
    """Deterministic tar of `store` at `archive`; returns (sha256 hex, size in bytes)."""
    store = Path(store)
    if not (store / "store.json").is_file():
        raise DatasetError(f"{store} is not an episode store (no store.json); pass the store folder")

    def clean(info: tarfile.TarInfo) -> tarfile.TarInfo:
        info.mtime, info.uid, info.gid, info.uname, info.gname = 0, 0, 0, "", ""
        return info

    with tarfile.open(archive, "w", format=tarfile.PAX_FORMAT) as tar:
        for path in sorted(p for p in store.rglob("*") if p.is_file() and not p.name.startswith(".tmp")):
            if any(part.startswith(".tmp") for part in path.relative_to(store).parts):
                continue  # an episode still being written is not part of the store
            tar.add(path, arcname=str(path.relative_to(store)), recursive=False, filter=clean)
    return file_sha256(archive), Path(archive).stat().st_size


def file_sha256(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


class UploadReceiver:
    """Server side: partial uploads under ``root/uploads``, unpacked stores under ``root/stores``."""

    def __init__(self, root: str | Path, max_upload_bytes: int = 64 << 30):
        self.root = Path(root)
        self.uploads, self.stores = self.root / "uploads", self.root / "stores"
        self.uploads.mkdir(parents=True, exist_ok=True)
        self.stores.mkdir(parents=True, exist_ok=True)
        self.max_upload_bytes = max_upload_bytes
        self._open: dict[str, dict] = {}  # sha -> {size, name, hash (running sha256 of the part file)}

    def _part(self, sha: str) -> Path:
        return self.uploads / f"{sha}.part"

    def store_path(self, sha: str) -> Path:
        return self.stores / sha[:16]

    def begin(self, sha: str, size: int, name: str, rid: str) -> dict:
        if not _SHA.match(sha):
            raise RequestError(ErrorCode.BAD_FIELD, "sha256 must be 64 lowercase hex digits", "sha256", rid)
        if not _NAME.match(name):
            raise RequestError(ErrorCode.BAD_FIELD, "name must be 1-64 letters, digits, '_', '.', '-'", "name", rid)
        if not 0 < size <= self.max_upload_bytes:
            raise RequestError(ErrorCode.OVERSIZED, f"size must be 1..{self.max_upload_bytes} bytes", "size", rid)
        if self.store_path(sha).is_dir():
            return {"upload": sha, "received": size, "complete": True, "store": str(self.store_path(sha))}
        part = self._part(sha)
        state = self._open.get(sha)
        if state is None:  # a new upload, or one left by a dropped client or an earlier server run
            running = hashlib.sha256()
            if part.exists():
                with open(part, "rb") as f:
                    for block in iter(lambda: f.read(1 << 20), b""):
                        running.update(block)
            state = self._open[sha] = {"size": size, "name": name, "hash": running}
        elif state["size"] != size:
            raise RequestError(ErrorCode.CONFLICT, f"upload {sha[:12]} was begun with size {state['size']}", "size", rid)
        received = part.stat().st_size if part.exists() else 0
        return {"upload": sha, "received": received, "complete": False}

    def chunk(self, sha: str, offset: int, chunk_sha: str, data: memoryview, rid: str) -> dict:
        state = self._open.get(sha)
        if state is None:
            raise RequestError(ErrorCode.NOT_FOUND, "no such upload on this server run: send upload_begin first",
                               "upload", rid)
        part = self._part(sha)
        received = part.stat().st_size if part.exists() else 0
        if offset != received:
            err = RequestError(ErrorCode.BAD_OFFSET, f"chunk at {offset}, the server has {received} bytes", "offset", rid)
            err.expected_offset = received
            raise err
        if received + len(data) > state["size"]:
            raise RequestError(ErrorCode.OVERSIZED, "chunk runs past the declared size", "data", rid)
        if hashlib.sha256(data).hexdigest() != chunk_sha:
            raise RequestError(ErrorCode.BAD_CHECKSUM, "chunk sha256 mismatch (corrupted in transit): resend it",
                               "chunk_sha256", rid)
        with open(part, "ab") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        state["hash"].update(data)
        return {"upload": sha, "received": received + len(data)}

    def commit(self, sha: str, rid: str) -> dict:
        target = self.store_path(sha)
        if target.is_dir():
            return {"upload": sha, "store": str(target)}
        state = self._open.get(sha)
        part = self._part(sha)
        if state is None or not part.exists() or part.stat().st_size != state["size"]:
            raise RequestError(ErrorCode.CONFLICT, "the upload is not complete: send the missing chunks", "upload", rid)
        if state["hash"].hexdigest() != sha:
            part.unlink()
            del self._open[sha]
            raise RequestError(ErrorCode.BAD_CHECKSUM, "the archive's sha256 does not match: it was discarded, "
                               "upload it again", "upload", rid)
        tmp = self.stores / f".tmp-{sha[:16]}-{os.getpid()}"
        shutil.rmtree(tmp, ignore_errors=True)
        with tarfile.open(part) as tar:
            tar.extractall(tmp, filter="data")  # refuses absolute paths, links out of tmp, devices
        if not (tmp / "store.json").is_file():
            shutil.rmtree(tmp)
            raise RequestError(ErrorCode.BAD_FIELD, "the archive holds no store.json: not an episode store", "upload", rid)
        os.rename(tmp, target)
        part.unlink()
        del self._open[sha]
        logger.info("upload %s (%s) unpacked to %s", sha[:12], state["name"], target)
        return {"upload": sha, "store": str(target)}


def push_store(client, store: str | Path, workdir: str | Path, chunk_bytes: int = 1 << 20,
               max_retries: int = 20, retry_pause_s: float = 1.0,
               progress: Callable[[int, int], None] | None = None) -> dict:
    """Upload an episode store through `client` (a `PolicyClient`); returns the server's store path.

    A dropped connection or a restarted server is retried up to `max_retries` times, resuming at
    the server's offset. `workdir` holds the packed archive; `progress(sent, total)` after each chunk.
    """
    store = Path(store)
    workdir = Path(workdir)
    workdir.mkdir(parents=True, exist_ok=True)
    archive = workdir / f"{store.name}.tar"
    sha, size = pack_store(store, archive)
    name = re.sub(r"[^A-Za-z0-9_.-]", "_", store.name)[:64] or "store"
    retries, sent_bytes = 0, 0
    with open(archive, "rb") as f:
        while True:
            try:
                state = client.call("upload_begin", {"sha256": sha, "size": size, "name": name})
                offset = int(state["received"])
                max_chunk = min(chunk_bytes, int(state.get("max_chunk_bytes", chunk_bytes)))
                while offset < size and not state.get("complete"):
                    f.seek(offset)
                    data = f.read(max_chunk)
                    reply = client.call("upload_chunk", {"upload": sha, "offset": offset,
                                                         "chunk_sha256": hashlib.sha256(data).hexdigest()}, (data,))
                    offset = int(reply["received"])
                    sent_bytes += len(data)
                    if progress is not None:
                        progress(offset, size)
                result = client.call("upload_commit", {"upload": sha}, timeout_s=max(client.timeout_s, 120.0))
                break
            except (ServerUnavailableError, ServerRejectedError) as e:
                if isinstance(e, ServerRejectedError) and e.code not in ("bad_offset", "bad_checksum", "not_found"):
                    raise
                retries += 1
                if retries > max_retries:
                    raise
                logger.warning("upload interrupted (%s); resuming in %.1f s", e, retry_pause_s)
                time.sleep(retry_pause_s)
    archive.unlink()
    return {"upload": sha, "size": size, "bytes_sent": sent_bytes, "retries": retries, "store": result["store"]}
