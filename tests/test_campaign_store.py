"""The run store: round trip, idempotent campaigns, failures, damaged files (issue 10 items 2, 8)."""
from __future__ import annotations

import json
import sqlite3

import numpy as np
import pytest

import campaign_standin  # noqa: F401 - registers the stand-in experiment Parabola
from refdem.campaign import RunStore, Spec, StoreCorruptError, StoreKeyFormatError, run_campaign
from refdem.campaign import arrays as arrays_io

SPEC = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"],
        "seeds": 2, "fixed": {"a": 2.0, "b": 0.5}, "factors": {"x": [0.0, 1.0, 2.0]}}


def spec(**over) -> Spec:
    return Spec.from_dict({**SPEC, **over}, default_name="t")


def test_round_trip(tmp_path):
    """What a run returned comes back from the store unchanged, with its provenance."""
    s = spec()
    with RunStore(tmp_path / "runs.sqlite") as store:
        rep = run_campaign(s, store, "serial", progress=False)
        assert (rep.computed, rep.failed) == (6, 0)
    with RunStore(tmp_path / "runs.sqlite") as store:  # reopened: everything was committed
        for t in s.tasks():
            row = store.get(t.key)
            assert row["state"] == "done"
            assert row["arguments"] == t.arguments
            expected = campaign_standin.Parabola(**{k: v for k, v in t.arguments.items()
                                                    if k != "experiment"}).run(seed=t.seed)
            assert row["observables"]["values"] == expected.to_dict()["values"]
            prov = row["provenance"]
            assert prov["refdem"] and prov["python"] and prov["numpy"] and prov["host"]
            assert prov["start"] <= prov["end"] and prov["wall_time"] >= 0
        df = store.results("t")
    assert len(df) == 6 and set(df["seed"]) == {0, 1}
    np.testing.assert_allclose(df["y"], 2.0 * (df["x"] - 0.5) ** 2)
    assert df.attrs["units"]["y"] == "m"


def test_a_new_store_makes_its_folder(tmp_path):
    """``--store results/a/runs.sqlite`` in a folder not made yet: made, not "damaged"."""
    path = tmp_path / "results" / "a" / "runs.sqlite"
    with RunStore(path) as store:
        assert run_campaign(spec(), store, "serial", progress=False).computed == 6
    assert path.is_file()


def test_same_spec_twice_computes_nothing_new(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        first = run_campaign(spec(), store, "serial", progress=False)
        second = run_campaign(spec(), store, "serial", progress=False)
        # a second campaign sharing half its runs computes only the new ones
        third = run_campaign(spec(name="wider", factors={"x": [1.0, 2.0, 3.0]}), store, "serial",
                             progress=False)
        assert (first.computed, second.computed, second.skipped_done) == (6, 0, 6)
        assert (third.computed, third.skipped_done) == (2, 4)
        assert store.counts() == {"pending": 0, "running": 0, "done": 8, "failed": 0}


def test_campaign_name_with_another_spec_is_refused(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        run_campaign(spec(), store, "serial", progress=False)
        with pytest.raises(ValueError, match="another spec"):
            run_campaign(spec(seeds=3), store, "serial", progress=False)
        assert sum(store.counts().values()) == 6   # refused before any row was written


def test_failed_runs_keep_traceback_and_are_retried_only_on_request(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        s = spec(fixed={"a": 1.0, "fail": True}, seeds=1, factors={"x": [1.0]})
        rep = run_campaign(s, store, "serial", progress=False)
        assert rep.failed == 1
        (row,) = store.rows("t", state="failed")
        assert "RuntimeError: Parabola asked to fail" in row["error"]
        assert "Traceback" in row["traceback"] and "campaign_standin.py" in row["traceback"]
        again = run_campaign(s, store, "serial", progress=False)
        assert (again.computed, again.failed, again.skipped_failed) == (0, 0, 1)
        retried = run_campaign(s, store, "serial", progress=False, retry_failed=True)
        assert retried.failed == 1 and store.get(row["key"])["attempts"] == 2


def test_final_state_arrays_round_trip_and_damage_is_detected(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        key = "k" * 64
        store.add_runs([{"key": key, "arguments": {"experiment": "Parabola"}, "backend": "numpy",
                         "seed": 0, "save_state": True}])
        x = np.random.default_rng(1).random((50, 3))
        store.complete(key, {"values": {}, "units": {}, "info": {}}, {"wall_time": 0.0},
                       arrays_io.encode({"x": x, "ids": np.arange(50)}))
        got = store.arrays(key)
        np.testing.assert_array_equal(got["x"], x)
        path = store.arrays_dir / store.get(key)["arrays_file"]
        data = path.read_bytes()
        path.write_bytes(data[: len(data) // 2])  # truncated
        with pytest.raises(StoreCorruptError, match="damaged.*sha256"):
            store.arrays(key)
        path.write_bytes(data[:-1] + bytes([data[-1] ^ 0xFF]))  # one byte altered
        with pytest.raises(StoreCorruptError, match="damaged"):
            store.arrays(key)
        path.unlink()
        with pytest.raises(StoreCorruptError, match="missing"):
            store.arrays(key)


def test_binary_impact_final_state_saved(tmp_path):
    """A real DEM experiment on the numpy backend, its final particle state stored and read back."""
    d = {"experiment": "BinaryImpact", "backend": "numpy", "seeds": 1, "save_state": True,
         "fixed": {"radius": 0.005, "speed": 1.0, "steps_per_contact": 50,
                   "material": {"type": "Material", "name": "glass", "density": 2500.0,
                                "poisson_ratio": 0.25, "youngs_modulus": 1e7}},
         "factors": {"angle_deg": [0.0, 30.0]}}
    with RunStore(tmp_path / "runs.sqlite") as store:
        run_campaign(Spec.from_dict(d, "bi"), store, "serial", progress=False)
        df = store.results("bi")
        assert len(df) == 2 and (df["restitution"] > 0).all()
        for key in df["key"]:
            st = store.arrays(key)
            assert st["x"].shape == (2, 3) and st["radius"].tolist() == [0.005, 0.005]


def _filled_store(path):
    with RunStore(path) as store:
        run_campaign(spec(seeds=20), store, "serial", progress=False)
        store.db.execute("PRAGMA wal_checkpoint(TRUNCATE)")


def test_truncated_database_is_detected(tmp_path):
    path = tmp_path / "runs.sqlite"
    _filled_store(path)
    data = path.read_bytes()
    path.write_bytes(data[: len(data) // 2])
    with pytest.raises(StoreCorruptError, match="damaged|integrity"):
        RunStore(path)
    path.write_bytes(b"")
    with pytest.raises(StoreCorruptError, match="empty file"):
        RunStore(path)


def test_corrupted_database_is_detected(tmp_path):
    path = tmp_path / "runs.sqlite"
    _filled_store(path)
    data = bytearray(path.read_bytes())
    page = 4096
    for i in range(page + 8, len(data), page):  # scramble every page's b-tree header
        data[i:i + 16] = b"\xa5" * 16
    path.write_bytes(bytes(data))
    with pytest.raises(StoreCorruptError, match="damaged|integrity"):
        RunStore(path)
    path.write_bytes(b"not a database at all, just text" * 10)
    with pytest.raises(StoreCorruptError, match="not an SQLite database"):
        RunStore(path)


def test_foreign_sqlite_file_is_refused(tmp_path):
    path = tmp_path / "other.sqlite"
    con = sqlite3.connect(path)
    con.execute("CREATE TABLE t (a)")
    con.commit()
    con.close()
    with pytest.raises(StoreCorruptError, match="not a refdem run store"):
        RunStore(path)


def test_a_store_caught_between_its_first_page_and_its_schema_opens(tmp_path):
    """A store another process is creating: SQLite has written the file's first page (the WAL
    pragma does) but not yet committed the schema.  Opening it then must not refuse it as a
    foreign database; it waits for the creator's lock, or makes the schema itself.  (This race
    failed a CI run once: a test opened the store its subprocess was creating.)"""
    path = tmp_path / "runs.sqlite"
    con = sqlite3.connect(path)
    con.execute("PRAGMA journal_mode=WAL")        # the first page, no table yet
    con.close()
    assert path.read_bytes()[:16] == b"SQLite format 3\x00"
    with RunStore(path) as store:
        meta = dict(store.db.execute("SELECT name, value FROM meta"))
    assert meta["format"] == "refdem-run-store"
    # and a creator holding its write transaction open: the opener waits for it, then reads the
    # schema the creator committed (it does not make a second one)
    path2 = tmp_path / "runs2.sqlite"
    creator = sqlite3.connect(path2, isolation_level=None)
    creator.execute("PRAGMA journal_mode=WAL")
    creator.execute("BEGIN IMMEDIATE")
    import threading
    opened = {}

    def open_it():
        with RunStore(path2) as st:
            opened["created"] = dict(st.db.execute("SELECT name, value FROM meta"))["created"]

    t = threading.Thread(target=open_it)
    t.start()
    t.join(0.5)
    assert t.is_alive(), "the opener did not wait for the creator's write lock"
    from refdem.campaign.store import FORMAT, KEY_VERSION, SCHEMA, SCHEMA_VERSION
    for stmt in SCHEMA.split(";"):
        if stmt.strip():
            creator.execute(stmt)
    creator.executemany("INSERT INTO meta VALUES (?, ?)",
                        [("format", FORMAT), ("schema_version", str(SCHEMA_VERSION)),
                         ("key_version", str(KEY_VERSION)), ("created", "by the creator")])
    creator.execute("COMMIT")
    creator.close()
    t.join(30)
    assert opened["created"] == "by the creator"


def test_a_new_store_appears_whole(tmp_path, monkeypatch):
    """A new store is made under a private name and hard-linked into place, so a process that
    opens it while another creates it finds no file or the whole store — never an empty or
    schema-less file.  Eight threads opening one new store at once all get the same store
    (one "created" row), and no private file is left behind.  Where hard links are refused,
    the store is made in place (the test above covers its race)."""
    import threading

    path = tmp_path / "sub" / "runs.sqlite"
    barrier = threading.Barrier(8)
    created, errors = [], []

    def open_it():
        barrier.wait()
        try:
            with RunStore(path) as st:
                created.append(dict(st.db.execute("SELECT name, value FROM meta"))["created"])
        except Exception as e:          # pragma: no cover - what the test is looking for
            errors.append(e)

    threads = [threading.Thread(target=open_it) for _ in range(8)]
    for t in threads:
        t.start()
    for t in threads:
        t.join(60)
    assert not errors, errors
    assert len(created) == 8 and len(set(created)) == 1
    assert sorted(p.name for p in path.parent.iterdir() if p.name.endswith(".new")) == []

    def no_links(src, dst):
        raise OSError(1, "hard links not supported here")

    monkeypatch.setattr("refdem.campaign.store.os.link", no_links)
    other = tmp_path / "nolinks.sqlite"
    with RunStore(other) as st:
        assert dict(st.db.execute("SELECT name, value FROM meta"))["format"] == "refdem-run-store"
    assert [p.name for p in tmp_path.iterdir() if p.name.endswith(".new")] == []


def test_wal_mode(tmp_path):
    with RunStore(tmp_path / "runs.sqlite") as store:
        assert store.db.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
        meta = dict(store.db.execute("SELECT name, value FROM meta"))
        assert json.loads(meta["schema_version"]) == 1


def test_store_of_an_older_key_format_is_refused_and_rekeyed(tmp_path):
    """A store written before keys were rounded (key format 1: no ``key_version`` in its meta,
    keys that this refdem does not compute) is refused with the command that fixes it; the
    script rewrites the keys from each row's own arguments, and the runs are found again."""
    import subprocess
    import sys
    from pathlib import Path

    path = tmp_path / "runs.sqlite"
    with RunStore(path) as store:
        run_campaign(spec(), store, "serial", progress=False)
        assert dict(store.db.execute("SELECT name, value FROM meta"))["key_version"] == "2"
    con = sqlite3.connect(path)
    con.execute("DELETE FROM meta WHERE name = 'key_version'")
    # a DEM run's observables name its key (info["key"]); the stand-in's do not: given one here
    con.execute("UPDATE runs SET observables = json_set(observables, '$.info.key', 'old-' || key)")
    con.execute("UPDATE runs SET key = 'old-' || key")          # foreign keys are off here
    con.execute("UPDATE campaign_runs SET key = 'old-' || key")
    con.commit()
    con.close()
    with pytest.raises(StoreKeyFormatError, match=r"format 1.*rekey_store\.py"):
        RunStore(path)
    root = Path(__file__).resolve().parents[1]

    def rekey_script():
        out = subprocess.run([sys.executable, str(root / "scripts" / "rekey_store.py"), str(path)],
                             capture_output=True, text=True, cwd=tmp_path,
                             env={**__import__("os").environ, "PYTHONPATH": str(root / "tests")})
        assert out.returncode == 0, out.stderr
        return out.stdout

    assert "6 of 6 keys rewritten" in rekey_script()
    with RunStore(path) as store:
        again = run_campaign(spec(), store, "serial", progress=False)
        assert (again.computed, again.skipped_done) == (0, 6)
        assert sorted(store.campaign_keys("t")) == sorted(t.key for t in spec().tasks())
        # each run's own copy of its key follows it
        rows = store.rows("t")
        assert rows and all(r["observables"]["info"]["key"] == r["key"] for r in rows)
    # a store rekeyed before the script rewrote those copies: mended, its keys untouched
    con = sqlite3.connect(path)
    con.execute("UPDATE runs SET observables = json_set(observables, '$.info.key', 'old-' || key)")
    con.commit()
    con.close()
    assert 'already key format 2; 6 runs\' info["key"] set' in rekey_script()
    with RunStore(path) as store:
        assert all(r["observables"]["info"]["key"] == r["key"] for r in store.rows("t"))
