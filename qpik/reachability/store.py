"""A map's folder: its chunks, each checked before it is trusted, and the lock that lets
one job at a time write there.

A chunk file (``DIR/chunks/chunk_NNNNNN.npz``) holds the chunk's arrays and a
``digest``: SHA-256 over the job's description, qpik's version and the scene file (a
resume after an upgrade or an edited scene solves every chunk again), the chunk's number
and every array (name, dtype, shape, bytes). :func:`read_chunk` loads a chunk only if it is a whole
``.npz`` with every array, the digest matches what it holds and its poses are the
chunk's, so a truncated, partly written, edited or foreign file is never merged as a
result; the message names the file. Files are written to a temporary name and renamed,
so an interrupted write leaves no chunk behind.

A job holds the operating system's lock on ``DIR/lock`` while it writes to ``DIR``; a
second job on the same folder is refused while the first runs, and the lock is released
when that process ends, however it ends.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import os
import socket
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from .. import scenes
from ..exceptions import InvalidValueError

ARRAYS = ("pose", "success", "q", "position_error", "orientation_error", "manipulability")
"""The arrays of a chunk, in the order the digest reads them."""


def chunk_path(out: Path, index: int) -> Path:
    return out / "chunks" / f"chunk_{index:06d}.npz"


def digest(description: Mapping[str, Any], index: int, arrays: Mapping[str, np.ndarray]) -> str:
    """The SHA-256 (hex) of a chunk: the job, the code and the scene file that solved it
    (qpik's version, the MJCF's own SHA-256), the chunk's number and its arrays."""
    h = hashlib.sha256(json.dumps(dict(description), sort_keys=True).encode())
    h.update(f"qpik {_version()} scene {_scene_digest(str(description['scene']))}".encode())
    h.update(f"chunk {index}".encode())
    for name in ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name} {a.dtype.str} {a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _version() -> str:
    from .. import __version__

    return __version__


@functools.cache
def _scene_digest(scene: str) -> str:
    return hashlib.sha256(scenes.path(scene).read_bytes()).hexdigest()


def write_chunk(
    out: Path, index: int, result: Mapping[str, np.ndarray], description: Mapping[str, Any]
) -> None:
    """Write chunk ``index`` with its digest, whole or not at all (temporary file, then
    rename)."""
    tmp = out / "chunks" / f".chunk_{index:06d}.{os.getpid()}.npz"
    arrays = {name: np.asarray(result[name]) for name in ARRAYS}
    with open(tmp, "wb") as f:  # a file object: savez adds no suffix
        arrays["digest"] = np.array(digest(description, index, arrays))
        np.savez(f, **cast("dict[str, Any]", arrays))  # the arrays, not savez's allow_pickle
    os.replace(tmp, chunk_path(out, index))


def read_chunk(
    out: Path, index: int, description: Mapping[str, Any], poses: np.ndarray
) -> dict[str, np.ndarray]:
    """Chunk ``index`` of the job ``description``, whose poses are ``poses``, checked.

    Raises:
        InvalidValueError: the file is not a whole chunk of this job (missing,
            truncated, an array missing, a digest that does not match), naming it.
    """
    path = chunk_path(out, index)
    try:
        with np.load(path) as f:
            data = {name: f[name] for name in f.files}
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise InvalidValueError(
            f"{path}: not a whole chunk ({type(exc).__name__}: {exc})"
        ) from None
    missing = [name for name in (*ARRAYS, "digest") if name not in data]
    if missing:
        raise InvalidValueError(f"{path}: not a whole chunk (no {', '.join(missing)})")
    if str(data.pop("digest")) != digest(description, index, data):
        raise InvalidValueError(
            f"{path}: its arrays do not match its digest (changed after it was written, or "
            "written for another job)"
        )
    if not np.array_equal(data["pose"], poses):  # a digest of another chunk's poses
        raise InvalidValueError(f"{path}: holds poses other than chunk {index}'s")
    return {name: data[name] for name in ARRAYS}


def chunk_problem(
    out: Path, index: int, description: Mapping[str, Any], poses: np.ndarray
) -> str | None:
    """Why chunk ``index``'s file cannot be used (:func:`read_chunk`), or None."""
    try:
        read_chunk(out, index, description, poses)
    except InvalidValueError as exc:
        return str(exc)
    return None


@contextlib.contextmanager
def locked(out: Path) -> Iterator[None]:
    """Hold the lock of ``out`` (creating the folder) while the block runs.

    The lock is the operating system's on ``out/lock`` (``flock``; ``msvcrt.locking``
    on Windows), so it is released when the holding process ends, however it ends: a job
    that died leaves nothing to clean up. The file holds the holder's process id and
    host, for the message; it stays after the job (removing it would race a new job).

    Raises:
        InvalidValueError: another process holds the lock (another job on ``out``).
    """
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "lock", "a+") as f:
        if not _lock(f.fileno()):
            f.seek(0)
            holder = f.read().strip() or "a process"
            raise InvalidValueError(
                f"{out} is being written by another job ({holder}); wait for it to end"
            )
        f.seek(0)
        f.truncate()
        f.write(f"process {os.getpid()} on {socket.gethostname()}")
        f.flush()
        yield  # closing the file releases the lock


def _lock(fd: int) -> bool:
    """Take the lock on the open file ``fd`` without waiting: whether it was free."""
    try:
        import fcntl
    except ImportError:  # Windows
        import msvcrt

        try:
            msvcrt.locking(fd, msvcrt.LK_NBLCK, 1)  # type: ignore[attr-defined]
        except OSError:
            return False
        return True
    try:
        fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        return False
    return True
