"""Provenance of a run: where, when and with what software it was computed.

Stored beside the run's key, never in it: two runs with the same key are the same computation
whatever machine did them, and the provenance says which machine did this one.
"""
from __future__ import annotations

import functools
import os
import platform
import socket
import subprocess
import sys
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path


def utc_now() -> str:
    """ISO 8601 UTC time with microseconds."""
    return datetime.now(timezone.utc).isoformat(timespec="microseconds")


def _dist_version(name: str) -> str | None:
    try:
        return metadata.version(name)
    except metadata.PackageNotFoundError:
        return None


@functools.lru_cache(maxsize=1)
def git_commit() -> str | None:
    """The commit of the refdem source tree (with ``+dirty`` when it has local changes), or None
    when refdem is not running from a git checkout."""
    import refdem

    src = Path(refdem.__file__).resolve().parent
    try:
        head = subprocess.run(["git", "-C", str(src), "rev-parse", "HEAD"], capture_output=True,
                              text=True, timeout=10)
        if head.returncode != 0:
            return None
        dirty = subprocess.run(["git", "-C", str(src), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
        return head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        return None


@functools.lru_cache(maxsize=1)
def liggghts_version() -> str | None:
    """The first line of ``liggghts -h`` (name, version, build), or None without LIGGGHTS."""
    import shutil

    exe = shutil.which("liggghts")
    if exe is None:
        return None
    import tempfile

    try:
        # -log none and a scratch folder: LIGGGHTS writes log.liggghts into its working folder
        with tempfile.TemporaryDirectory() as scratch:
            out = subprocess.run([exe, "-log", "none", "-h"], capture_output=True, text=True,
                                 timeout=10, stdin=subprocess.DEVNULL, cwd=scratch)
    except (OSError, subprocess.SubprocessError):
        return None
    first = out.stdout.strip().splitlines()[:1]
    return first[0] if first else None


@functools.lru_cache(maxsize=1)
def software() -> dict:
    """Versions of everything that can change a result, cached per process."""
    import numpy

    import refdem

    return {
        "refdem": refdem.__version__,
        "refdem_git": git_commit(),
        "python": platform.python_version(),
        "numpy": numpy.__version__,
        "numba": _dist_version("numba"),
        "refdem_numba": _dist_version("refdem-numba") or _dist_version("refdem_numba"),
        "liggghts": liggghts_version(),
        "platform": platform.platform(),
    }


def provenance(start: str, end: str, wall_time: float) -> dict:
    """The provenance record of one run that started at ``start`` and ended at ``end`` (UTC ISO
    times) and took ``wall_time`` seconds (measured with a monotonic clock)."""
    return {"host": socket.gethostname(), "pid": os.getpid(), "start": start, "end": end,
            "wall_time": wall_time, "argv0": Path(sys.argv[0]).name, **software()}
