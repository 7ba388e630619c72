"""A map's folder: its chunks, each checked before it is trusted, and the lock that lets
one job at a time write there.

A chunk file (``DIR/chunks/chunk_NNNNNN.npz``) holds the chunk's arrays and a
``digest``: SHA-256 over the job's description, the chunk's number and every array
(name, dtype, shape, bytes). :func:`read_chunk` loads a chunk only if it is a whole
``.npz`` with every array, the digest matches what it holds and its poses are the
chunk's, so a truncated, partly written, edited or foreign file is never merged as a
result; the message names the file. Files are written to a temporary name and renamed,
so an interrupted write leaves no chunk behind.

``DIR/lock`` holds the process id of the job writing to ``DIR``; a second job on the
same folder is refused while that process lives, and a lock left by a process that died
is taken over.
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import os
import zipfile
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any, cast

import numpy as np

from ..exceptions import InvalidValueError

ARRAYS = ("pose", "success", "q", "position_error", "orientation_error", "manipulability")
"""The arrays of a chunk, in the order the digest reads them."""


def chunk_path(out: Path, index: int) -> Path:
    return out / "chunks" / f"chunk_{index:06d}.npz"


def digest(description: Mapping[str, Any], index: int, arrays: Mapping[str, np.ndarray]) -> str:
    """The SHA-256 (hex) of a chunk: the job, the chunk's number and its arrays."""
    h = hashlib.sha256(json.dumps(dict(description), sort_keys=True).encode())
    h.update(f"chunk {index}".encode())
    for name in ARRAYS:
        a = np.ascontiguousarray(arrays[name])
        h.update(f"{name} {a.dtype.str} {a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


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
    if not np.array_equal(data["pose"], poses):
        raise InvalidValueError(f"{path}: holds poses other than chunk {index}'s")
    return data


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
    """Hold ``out/lock`` (creating ``out``) while the block runs.

    Raises:
        InvalidValueError: a living process holds the lock (another job on ``out``).
    """
    out.mkdir(parents=True, exist_ok=True)
    path = out / "lock"
    for _ in range(2):
        try:
            fd = os.open(path, os.O_CREAT | os.O_EXCL | os.O_WRONLY)
        except FileExistsError:
            holder = _holder(path)
            if holder is not None and _alive(holder):
                raise InvalidValueError(
                    f"{out} is being written by another job (process {holder}); wait for "
                    f"it to end, or remove {path} if that process is not one"
                ) from None
            path.unlink(missing_ok=True)  # left by a process that died: take it over
            continue
        with os.fdopen(fd, "w") as f:
            f.write(str(os.getpid()))
        break
    else:
        raise InvalidValueError(f"{path}: could not take the lock")
    try:
        yield
    finally:
        path.unlink(missing_ok=True)


def _holder(path: Path) -> int | None:
    try:
        return int(path.read_text().strip())
    except (OSError, ValueError):
        return None  # unreadable or half written: no living holder is known


def _alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    if os.name == "nt":  # os.kill(pid, 0) is not a probe there: assume it lives
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's process
        return True
    return True
