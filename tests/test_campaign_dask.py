"""The Dask executor on a LocalCluster, a few cheap runs (issue 10 items 3, 8)."""
from __future__ import annotations

import pytest

import campaign_standin  # noqa: F401 - registers Parabola
from refdem.campaign import RunStore, Spec, dask_available, run_campaign

ok, why = dask_available()
pytestmark = pytest.mark.skipif(not ok, reason=why)


def test_dask_local_cluster_runs_and_matches_serial(tmp_path):
    d = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"], "seeds": 2,
         "fixed": {"a": 3.0, "noise": 0.1}, "factors": {"x": [0.0, 1.0, 2.0]}}
    with RunStore(tmp_path / "dask.sqlite") as store:
        rep = run_campaign(Spec.from_dict(d, "d"), store, "dask", workers=2, progress=False)
        assert (rep.computed, rep.failed) == (6, 0)
        on_dask = store.results("d").set_index("key")
    with RunStore(tmp_path / "serial.sqlite") as store:
        run_campaign(Spec.from_dict(d, "d"), store, "serial", progress=False)
        serial = store.results("d").set_index("key")
    assert sorted(on_dask.index) == sorted(serial.index)
    assert (on_dask.loc[serial.index, "y_noisy"] == serial["y_noisy"]).all()
    # each run ran in a worker process of the cluster, at one thread
    assert set(on_dask["host"]) == set(serial["host"])
    with RunStore(tmp_path / "dask.sqlite") as store:
        prov = store.get(on_dask.index[0])["provenance"]
    assert prov["threads_env"] == {"OMP_NUM_THREADS": "1", "NUMBA_NUM_THREADS": "1"}


def test_dask_executor_on_a_running_scheduler(tmp_path):
    """``--scheduler tcp://HOST:PORT``: the executor joins a cluster it did not start."""
    from dask.distributed import LocalCluster

    d = {"experiment": "Parabola", "backend": "numpy", "modules": ["campaign_standin"], "seeds": 3,
         "fixed": {"a": 1.0, "x": 2.0}}
    with LocalCluster(n_workers=1, threads_per_worker=2, processes=True,
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://")
        with RunStore(tmp_path / "runs.sqlite") as store:
            rep = run_campaign(Spec.from_dict(d, "remote"), store, "dask",
                               scheduler=cluster.scheduler_address, progress=False)
            assert (rep.computed, rep.failed, rep.overhead["workers"]) == (3, 0, 2)
            assert (store.results("remote")["y"] == 4.0).all()
