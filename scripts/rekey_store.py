"""Rewrite every run key of a run store in the current key format; nothing is recomputed.

    python scripts/rekey_store.py STORE [STORE ...]

A run's key is the content hash of what determines it (``Experiment.key``:
:func:`refdem.serialize.content_key`).  Key format 2 writes every float to 10 significant
digits before hashing (refdem/serialize.py says why: a calibration's proposals differ in the
last bits between CPUs, and a replay on another machine then asked for keys its store did not
hold).  A store made with format 1 holds the same runs under the old keys; this script
recomputes each row's key from the row's own ``arguments``, ``modules``, ``backend`` and
``seed`` — the very inputs ``Experiment.key`` reads — checks that no two rows collapse onto
one key, rewrites ``runs.key`` and ``campaign_runs.key`` in one transaction, and records the
format in the store's ``meta`` table.  A finished run's observables carry its key too
(``info["key"]``, written by the run itself); that copy is rewritten with it, so that a run
read from the store names the key it is stored under.  A store already in the current format
has its keys left as they are, and only such stale copies mended (a store rekeyed before
this script rewrote them: their ``info["key"]`` still held the format-1 key).
"""
from __future__ import annotations

import argparse
import json
import sqlite3
import sys
from pathlib import Path

from refdem.campaign import api
from refdem.campaign.store import KEY_VERSION, _dumps
from refdem.errors import InvalidParameterError


def _info_key_fixes(db) -> list[tuple[str, str]]:
    """(observables JSON with ``info["key"]`` set to the row's key, key) for every finished run
    whose observables name another key (encoded as the store encodes them)."""
    out = []
    for key, obs in db.execute("SELECT key, observables FROM runs WHERE observables IS NOT NULL"):
        o = json.loads(obs)
        info = o.get("info")
        if isinstance(info, dict) and "key" in info and info["key"] != key:
            info["key"] = key
            out.append((_dumps(o), key))
    return out


def rekey(path: Path) -> int:
    """Rekey the store at ``path``; returns the number of keys that changed."""
    db = sqlite3.connect(path, isolation_level=None)
    try:
        meta = dict(db.execute("SELECT name, value FROM meta").fetchall())
        current = meta.get("key_version") == str(KEY_VERSION)
        new_of = {}
        if not current:
            for old, args, modules, backend, seed in db.execute(
                    "SELECT key, arguments, modules, backend, seed FROM runs").fetchall():
                exp = api.from_dict(json.loads(args), json.loads(modules))
                new_of[old] = exp.key(backend, int(seed))
            if len(set(new_of.values())) != len(new_of):
                raise InvalidParameterError(f"{path}: two runs differ only beyond 10 significant digits "
                                            "and would share one key; left unchanged")
        changed = sum(old != new for old, new in new_of.items())
        db.execute("BEGIN IMMEDIATE")
        # foreign keys stay off here (the default of a plain connection): runs and
        # campaign_runs are rewritten one after the other inside the transaction
        for old, new in new_of.items():
            if old != new:
                db.execute("UPDATE runs SET key = ? WHERE key = ?", (new, old))
                db.execute("UPDATE campaign_runs SET key = ? WHERE key = ?", (new, old))
        fixes = _info_key_fixes(db)
        db.executemany("UPDATE runs SET observables = ? WHERE key = ?", fixes)
        db.execute("INSERT OR REPLACE INTO meta VALUES ('key_version', ?)", (str(KEY_VERSION),))
        db.execute("COMMIT")
        # everything into the main file: closing the last connection then removes the -wal and
        # -shm files, and a tracked store stays one file (its journal mode is left as it was)
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")
    finally:
        db.close()
    if current:
        print(f"{path}: already key format {KEY_VERSION}"
              + (f"; {len(fixes)} runs' info[\"key\"] set to the key they are stored under" if fixes else ""))
    else:
        print(f"{path}: {changed} of {len(new_of)} keys rewritten (key format {KEY_VERSION})")
    return changed


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("stores", nargs="+", type=Path)
    a = ap.parse_args(argv)
    for p in a.stores:
        rekey(p)
    return 0


if __name__ == "__main__":
    sys.exit(main())
