"""Campaigns: many DEM runs, keyed by content, stored in SQLite, computed once, in parallel.

A *run* is an experiment with its arguments, a backend and a seed; its key is
``exp.key(backend, seed)`` (a hash of everything that determines the result).  A *campaign* is a
spec (:mod:`.spec`, TOML) that expands to runs; :func:`run_campaign` computes the ones the
:class:`RunStore` does not hold yet (:func:`run_tasks`: the same for any list of tasks, of
different experiments too) on an executor (serial, processes, dask) and records each
as it completes.  See docs/campaigns.md.
"""
from refdem.campaign.errors import CampaignStopped, SpecError, StoreCorruptError, StoreKeyFormatError
from refdem.campaign.executors import (DaskExecutor, ProcessExecutor, SerialExecutor,
                                       dask_available, make_executor)
from refdem.campaign.runner import CampaignReport, run_campaign, run_tasks
from refdem.campaign.spec import Spec
from refdem.campaign.store import DEFAULT_STORE, RunStore
from refdem.campaign.task import Task, execute

__all__ = ["CampaignStopped", "SpecError", "StoreCorruptError", "StoreKeyFormatError", "DaskExecutor", "ProcessExecutor",
           "SerialExecutor", "dask_available", "make_executor", "CampaignReport", "run_campaign", "run_tasks",
           "Spec", "DEFAULT_STORE", "RunStore", "Task", "execute"]
