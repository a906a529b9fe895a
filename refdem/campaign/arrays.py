"""Large arrays of a run (its final particle state) in compressed ``.npz`` files beside the store.

A file is named by the run's key; its sha256 is kept in the run's row and checked on every read,
so that a truncated or altered file is reported instead of being analysed.
"""
from __future__ import annotations

import hashlib
import io
import os
import zipfile
from pathlib import Path

import numpy as np

from refdem.campaign.errors import StoreCorruptError


def sha256_bytes(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def encode(arrays: dict) -> bytes:
    """``arrays`` (name -> array) as the bytes of a compressed .npz (no pickled objects)."""
    plain = {}
    for k, v in arrays.items():
        a = np.asarray(v)
        # object arrays (per-particle material names, say) would need pickle to load: as text
        plain[k] = a.astype(str) if a.dtype == object else a
    buf = io.BytesIO()
    np.savez_compressed(buf, **plain)
    return buf.getvalue()


def write(directory: Path, key: str, data: bytes) -> tuple[str, str]:
    """Write ``data`` to ``directory/<key>.npz`` atomically (temporary file, fsync, rename);
    returns (file name relative to ``directory``, sha256)."""
    directory.mkdir(parents=True, exist_ok=True)
    name = f"{key}.npz"
    tmp = directory / f".{name}.{os.getpid()}.tmp"
    with open(tmp, "wb") as fh:
        fh.write(data)
        fh.flush()
        os.fsync(fh.fileno())
    os.replace(tmp, directory / name)
    return name, sha256_bytes(data)


def read(path: Path, expected_sha256: str) -> dict:
    """The arrays stored in ``path``, after checking its sha256 against the run's row."""
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise StoreCorruptError(f"the arrays file {path} of this run is missing") from None
    got = sha256_bytes(data)
    if got != expected_sha256:
        raise StoreCorruptError(
            f"the arrays file {path} is damaged: its sha256 is {got}, the store recorded "
            f"{expected_sha256} ({len(data)} bytes on disk; truncated or altered after the run)")
    try:
        with np.load(io.BytesIO(data), allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    except (zipfile.BadZipFile, ValueError, OSError) as e:  # pragma: no cover - hash matched
        raise StoreCorruptError(f"the arrays file {path} cannot be read: {e}") from e
