"""The run store: one SQLite file (WAL mode) holding every run, shared by all campaigns.

A run is identified by its key (``exp.key(backend, seed)``): a run that belongs to two campaigns
is one row and is computed once.  Its life: ``pending`` (known, not computed) -> ``running``
(dispatched to a worker by the coordinator named in ``owner``) -> ``done`` (observables and
provenance written in the one transaction that completes it) or ``failed`` (the error and the
traceback kept; computed again only on request).  Only the coordinating process writes; workers
return their results to it.

Large arrays (a run's final particle state) optionally go to compressed ``.npz`` files in the
folder ``<store>.arrays/`` beside the database, their sha256 in the row (:mod:`.arrays`).
"""
from __future__ import annotations

import json
import os
import socket
import sqlite3
import uuid
from contextlib import contextmanager
from pathlib import Path

from refdem.campaign import arrays as arrays_io
from refdem.campaign.errors import StoreCorruptError, StoreKeyFormatError
from refdem.campaign.provenance import utc_now

DEFAULT_STORE = "refdem-runs.sqlite"
FORMAT = "refdem-run-store"
SCHEMA_VERSION = 1
#: the format of run keys (``Experiment.key``): 1 hashed floats at full precision, 2 rounds them
#: to 10 significant digits first (:func:`refdem.serialize.content_key` says why)
KEY_VERSION = 2
STATES = ("pending", "running", "done", "failed")
SQLITE_MAGIC = b"SQLite format 3\x00"

SCHEMA = f"""
CREATE TABLE meta (name TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE runs (
    key TEXT PRIMARY KEY,             -- exp.key(backend, seed): what determines the result
    experiment TEXT NOT NULL,         -- class name
    arguments TEXT NOT NULL,          -- JSON of exp.to_dict()
    modules TEXT NOT NULL,            -- JSON list of modules a worker imports first
    backend TEXT NOT NULL,
    seed INTEGER NOT NULL,
    save_state INTEGER NOT NULL DEFAULT 0,
    state TEXT NOT NULL CHECK (state IN {STATES}),
    owner TEXT,                       -- host:pid of the coordinator running it
    attempts INTEGER NOT NULL DEFAULT 0,
    crashes INTEGER NOT NULL DEFAULT 0,  -- times its worker process died under it
    observables TEXT,                 -- JSON of obs.to_dict()
    provenance TEXT,                  -- JSON: host, times, software versions
    error TEXT,
    traceback TEXT,
    arrays_file TEXT,
    arrays_sha256 TEXT,
    created TEXT NOT NULL,
    updated TEXT NOT NULL
);
CREATE INDEX runs_state ON runs (state);
CREATE TABLE campaigns (
    name TEXT PRIMARY KEY,
    spec TEXT NOT NULL,
    spec_sha256 TEXT NOT NULL,
    created TEXT NOT NULL
);
CREATE TABLE campaign_runs (
    campaign TEXT NOT NULL REFERENCES campaigns (name),
    key TEXT NOT NULL REFERENCES runs (key),
    point TEXT NOT NULL,              -- JSON: the factor levels and seed of this run
    PRIMARY KEY (campaign, key)
);
"""


def _dumps(obj) -> str:
    # NaN stays NaN (an observable may be undefined, e.g. a tangential restitution at v_t = 0)
    return json.dumps(obj, sort_keys=True, allow_nan=True)


def _write_schema(db) -> None:
    """The tables and the meta rows of a new store, inside the caller's write transaction."""
    for stmt in SCHEMA.split(";"):
        if stmt.strip():
            db.execute(stmt)
    db.executemany("INSERT INTO meta VALUES (?, ?)",
                   [("format", FORMAT), ("schema_version", str(SCHEMA_VERSION)),
                    ("key_version", str(KEY_VERSION)), ("created", utc_now())])


def this_owner() -> str:
    return f"{socket.gethostname()}:{os.getpid()}"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


class RunStore:
    """The SQLite run store at ``path`` (created when missing).

    Opening checks that the file is a refdem run store and passes SQLite's ``quick_check``;
    a damaged file raises :class:`StoreCorruptError` with the path and what is wrong.
    """

    def __init__(self, path=DEFAULT_STORE, *, check: bool = True, durable: bool = True) -> None:
        self.path = Path(path)
        self.arrays_dir = self.path.with_name(self.path.name + ".arrays")
        existed = self.path.exists()
        if not existed:   # a new store (in a folder not made yet: ``--store results/runs.sqlite``)
            self.path.parent.mkdir(parents=True, exist_ok=True)
            existed = self._create_whole()   # True: a whole store is there now (ours or another's)
        if existed:
            self._check_header()
        try:
            self.db = sqlite3.connect(self.path, isolation_level=None, timeout=30.0)
            self.db.row_factory = sqlite3.Row
            self.db.execute("PRAGMA journal_mode=WAL")
            # FULL: a completed run survives a power cut, not only a crash (one fsync per run).
            # durable=False (NORMAL: still safe against a crash of the process, SQLite's WAL
            # guarantee) is for runs cheaper than an fsync, e.g. the closed-form stand-ins
            self._sync = "FULL" if durable else "NORMAL"
            self.db.execute(f"PRAGMA synchronous={self._sync}")
            self.db.execute("PRAGMA foreign_keys=ON")
            # A new store is made whole under another name and linked into place
            # (_create_whole), so no other process sees it half made.  Where the file system
            # has no hard links it is made here instead: the schema in one write transaction,
            # and whether the database holds any table asked again inside it, so that an
            # opener that finds the file between its first page (the WAL pragma above writes
            # it) and that commit waits for the lock, then finds the schema made or makes it.
            # (Refusing such a file as "not a refdem run store" failed a CI run once, when a
            # test opened a store its subprocess was creating.)  So an SQLite file with no
            # table at all, which holds nothing, becomes a run store; one with tables but no
            # refdem meta is still refused by the check below.
            tables = "SELECT count(*) FROM sqlite_master"
            if not self.db.execute(tables).fetchone()[0]:   # (the lock only when it looks empty)
                with self.transaction():
                    if not self.db.execute(tables).fetchone()[0]:
                        _write_schema(self.db)
                        existed = False
            if existed and check:
                self._check_contents()
        except BaseException as e:
            # a refused store is left closed: an open connection would keep it locked
            if getattr(self, "db", None) is not None:
                self.db.close()
            if not isinstance(e, sqlite3.DatabaseError):
                raise
            raise StoreCorruptError(f"{self.path} is damaged or is not a refdem run store: {e} "
                                    "(restore it from a copy, or pass another --store)") from e

    # -- opening ------------------------------------------------------------------------------
    def _create_whole(self) -> bool:
        """Make the new store under a private name, schema and all, and hard-link it to
        :attr:`path` — an atomic step: another process finds no file, or the whole store.
        Returns True when a whole store is at :attr:`path` (this one, or another process's
        linked first, which is then opened), False when the file system refuses hard links
        (the caller then makes the store in place)."""
        tmp = self.path.with_name(f".{self.path.name}.{os.getpid()}.{uuid.uuid4().hex[:8]}.new")
        try:
            con = sqlite3.connect(tmp, isolation_level=None)
            try:
                con.execute("PRAGMA journal_mode=WAL")
                con.execute("BEGIN IMMEDIATE")
                _write_schema(con)
                con.execute("COMMIT")
            finally:
                con.close()   # the last connection: its WAL is checkpointed into the file
            try:
                os.link(tmp, self.path)
            except FileExistsError:
                return True           # another process made it first: open theirs
            except OSError:
                return False          # no hard links here: made in place by the caller
            return True
        finally:
            for leftover in (tmp, tmp.with_name(tmp.name + "-wal"), tmp.with_name(tmp.name + "-shm")):
                leftover.unlink(missing_ok=True)

    def _check_header(self) -> None:
        with open(self.path, "rb") as fh:
            head = fh.read(len(SQLITE_MAGIC))
        if head != SQLITE_MAGIC:
            what = "an empty file" if not head else "not an SQLite database"
            raise StoreCorruptError(f"{self.path} is {what}, not a refdem run store (truncated or "
                                    "overwritten?); restore it, or pass another --store")

    def _check_contents(self) -> None:
        bad = [r[0] for r in self.db.execute("PRAGMA quick_check")]
        if bad != ["ok"]:
            raise StoreCorruptError(f"{self.path} fails SQLite's integrity check: {'; '.join(bad[:5])}")
        try:
            meta = dict(self.db.execute("SELECT name, value FROM meta").fetchall())
        except sqlite3.OperationalError:
            meta = {}
        if meta.get("format") != FORMAT:
            raise StoreCorruptError(f"{self.path} is an SQLite database but not a refdem run store")
        if int(meta.get("schema_version", -1)) != SCHEMA_VERSION:
            raise StoreCorruptError(f"{self.path} has store schema {meta.get('schema_version')}; "
                                    f"this refdem reads schema {SCHEMA_VERSION}")
        if meta.get("key_version", "1") != str(KEY_VERSION):
            raise StoreKeyFormatError(
                f"{self.path} holds run keys of format {meta.get('key_version', '1')}; this refdem "
                f"computes format {KEY_VERSION}, so none of its runs would be found.  Rewrite the keys "
                f"(nothing is recomputed): python scripts/rekey_store.py {self.path}")

    def close(self) -> None:
        self.db.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    @contextmanager
    def transaction(self):
        """One write transaction (taken at once, so two writers never interleave)."""
        self.db.execute("BEGIN IMMEDIATE")
        try:
            yield self.db
        except BaseException:
            self.db.execute("ROLLBACK")
            raise
        self.db.execute("COMMIT")

    # -- writing (the coordinator only) -------------------------------------------------------
    def add_runs(self, runs) -> int:
        """Insert the runs (dicts with key, arguments, modules, backend, seed, save_state) that
        the store does not hold yet; returns how many were new."""
        now = utc_now()
        with self.transaction() as db:
            before = db.total_changes
            db.executemany(
                "INSERT OR IGNORE INTO runs (key, experiment, arguments, modules, backend, seed, "
                "save_state, state, created, updated) VALUES (?, ?, ?, ?, ?, ?, ?, 'pending', ?, ?)",
                [(r["key"], r["arguments"]["experiment"], _dumps(r["arguments"]),
                  _dumps(list(r.get("modules", ()))), r["backend"], int(r["seed"]),
                  int(bool(r.get("save_state"))), now, now) for r in runs])
            # a run stored without its state that a new campaign wants saved is computed again
            db.executemany("UPDATE runs SET save_state = 1, state = 'pending', updated = ? "
                           "WHERE key = ? AND save_state = 0 AND state = 'done'",
                           [(now, r["key"]) for r in runs if r.get("save_state")])
            return db.total_changes - before

    def check_campaign(self, name: str, spec_sha256: str) -> bool:
        """True when campaign ``name`` is in the store already (with this spec); a name already
        taken by another spec raises ValueError."""
        row = self.db.execute("SELECT spec_sha256 FROM campaigns WHERE name = ?", (name,)).fetchone()
        if row is not None and row[0] != spec_sha256:
            raise ValueError(f"the store already holds a campaign {name!r} with another spec; "
                             "give this one another name (its runs are shared where identical)")
        return row is not None

    def register_campaign(self, name: str, spec_text: str, spec_sha256: str, points) -> None:
        """Record campaign ``name`` and its runs (``points``: (key, point dict) pairs).  A name
        already in the store must come with the same spec."""
        known = self.check_campaign(name, spec_sha256)
        with self.transaction() as db:
            if not known:
                db.execute("INSERT INTO campaigns VALUES (?, ?, ?, ?)",
                           (name, spec_text, spec_sha256, utc_now()))
            db.executemany("INSERT OR IGNORE INTO campaign_runs VALUES (?, ?, ?)",
                           [(name, k, _dumps(p)) for k, p in points])

    def reset_stale(self) -> int:
        """Return to pending the runs left ``running`` by a coordinator of this host that no
        longer exists (killed without a chance to clean up); returns how many."""
        host = socket.gethostname()
        stale = []
        for key, owner in self.db.execute("SELECT key, owner FROM runs WHERE state = 'running'"):
            h, _, pid = (owner or ":").rpartition(":")
            if h == host and pid.isdigit() and not _pid_alive(int(pid)):
                stale.append(key)
            elif not owner:
                stale.append(key)
        self.release(stale)
        return len(stale)

    def claim(self, keys, owner: str) -> None:
        """Mark ``keys`` running under ``owner``.  Not synced to disk at once: a claim lost in a
        power cut only means the run is pending, which it then is (the next durable commit
        syncs it anyway); this halves the store's cost per run."""
        now = utc_now()
        self.db.execute("PRAGMA synchronous=NORMAL")
        try:
            with self.transaction() as db:
                db.executemany("UPDATE runs SET state = 'running', owner = ?, attempts = attempts + 1, "
                               "updated = ? WHERE key = ?", [(owner, now, k) for k in keys])
        finally:
            self.db.execute(f"PRAGMA synchronous={self._sync}")

    def release(self, keys) -> None:
        """Back to pending (the coordinator stopped before these finished)."""
        now = utc_now()
        with self.transaction() as db:
            db.executemany("UPDATE runs SET state = 'pending', owner = NULL, updated = ? "
                           "WHERE key = ? AND state = 'running'", [(now, k) for k in keys])

    def complete(self, key: str, observables: dict, provenance: dict, arrays: bytes | None = None) -> None:
        """Record a finished run in one transaction (its arrays file, if any, written first)."""
        fname = sha = None
        if arrays is not None:
            fname, sha = arrays_io.write(self.arrays_dir, key, arrays)
        with self.transaction() as db:
            db.execute("UPDATE runs SET state = 'done', owner = NULL, observables = ?, provenance = ?, "
                       "error = NULL, traceback = NULL, arrays_file = ?, arrays_sha256 = ?, updated = ? "
                       "WHERE key = ?", (_dumps(observables), _dumps(provenance), fname, sha,
                                         utc_now(), key))

    def fail(self, key: str, error: str, traceback: str = "", provenance: dict | None = None,
             crashed: bool = False) -> None:
        with self.transaction() as db:
            db.execute("UPDATE runs SET state = 'failed', owner = NULL, error = ?, traceback = ?, "
                       "provenance = ?, crashes = crashes + ?, updated = ? WHERE key = ?",
                       (error, traceback, _dumps(provenance or {}), int(crashed), utc_now(), key))

    def crashed(self, key: str, error: str, max_crashes: int) -> bool:
        """The worker running ``key`` died: count it; the run goes back to pending, or to failed
        once its worker has died ``max_crashes`` times (a run that kills its worker every time).
        Returns True when the run failed for good."""
        n = self.db.execute("SELECT crashes FROM runs WHERE key = ?", (key,)).fetchone()[0] + 1
        if n >= max_crashes:
            self.fail(key, f"{error} ({n} times; not retried)", crashed=True)
            return True
        with self.transaction() as db:
            db.execute("UPDATE runs SET state = 'pending', owner = NULL, crashes = ?, error = ?, "
                       "updated = ? WHERE key = ?", (n, error, utc_now(), key))
        return False

    # -- reading ------------------------------------------------------------------------------
    def states(self, keys) -> dict:
        out = {}
        keys = list(keys)
        for i in range(0, len(keys), 500):
            chunk = keys[i:i + 500]
            q = f"SELECT key, state FROM runs WHERE key IN ({','.join('?' * len(chunk))})"
            out.update(dict(self.db.execute(q, chunk).fetchall()))
        return out

    def get(self, key: str) -> dict:
        row = self.db.execute("SELECT * FROM runs WHERE key = ?", (key,)).fetchone()
        if row is None:
            raise KeyError(f"no run with key {key!r} in {self.path}")
        return self._decode(row)

    @staticmethod
    def _decode(row) -> dict:
        d = dict(row)
        for k in ("arguments", "modules", "observables", "provenance"):
            if d.get(k) is not None:
                d[k] = json.loads(d[k])
        return d

    def arrays(self, key: str) -> dict:
        """The stored arrays of run ``key`` (checked against the sha256 in its row)."""
        row = self.get(key)
        if not row["arrays_file"]:
            raise KeyError(f"run {key[:12]}… has no stored arrays (run its campaign with save_state = true)")
        return arrays_io.read(self.arrays_dir / row["arrays_file"], row["arrays_sha256"])

    def campaigns(self) -> list[str]:
        return [r[0] for r in self.db.execute("SELECT name FROM campaigns ORDER BY created")]

    def campaign_keys(self, campaign: str) -> list[str]:
        if self.db.execute("SELECT 1 FROM campaigns WHERE name = ?", (campaign,)).fetchone() is None:
            raise KeyError(f"no campaign {campaign!r} in {self.path}; there are: {self.campaigns()}")
        return [r[0] for r in self.db.execute("SELECT key FROM campaign_runs WHERE campaign = ?",
                                              (campaign,))]

    def counts(self, campaign: str | None = None) -> dict:
        """Number of runs in each state (of one campaign, or of the whole store)."""
        if campaign is None:
            rows = self.db.execute("SELECT state, COUNT(*) FROM runs GROUP BY state")
        else:
            self.campaign_keys(campaign)
            rows = self.db.execute("SELECT r.state, COUNT(*) FROM runs r JOIN campaign_runs c "
                                   "ON r.key = c.key WHERE c.campaign = ? GROUP BY r.state", (campaign,))
        out = dict.fromkeys(STATES, 0)
        out.update(dict(rows.fetchall()))
        return out

    def rows(self, campaign: str | None = None, state: str | None = None) -> list[dict]:
        """Decoded rows (with the campaign's ``point`` when ``campaign`` is given)."""
        if campaign is None:
            q, args = "SELECT *, NULL AS point FROM runs", []
        else:
            self.campaign_keys(campaign)
            q = ("SELECT r.*, c.point AS point FROM runs r JOIN campaign_runs c ON r.key = c.key "
                 "WHERE c.campaign = ?")
            args = [campaign]
        if state is not None:
            q += " AND r.state = ?" if campaign else " WHERE state = ?"
            args.append(state)
        out = []
        for row in self.db.execute(q + " ORDER BY created, key", args):
            d = self._decode(row)
            d["point"] = json.loads(d["point"]) if d.get("point") else {}
            out.append(d)
        return out

    def results(self, campaign: str | None = None, state: str | None = "done"):
        """A pandas DataFrame, one row per run: key, state, experiment, backend, seed, the
        campaign's factor levels, every argument (nested ones as ``a.b`` columns), every
        observable (units in ``df.attrs["units"]``), the run's wall time and host, and its error."""
        from refdem.campaign.frame import results_frame

        return results_frame(self.rows(campaign, state))
