"""The reader of the published tables in ``validation_data/``: the paper's, which refdoe's
reproduction recomputes, and every other table, which refdem reads through
:mod:`refdem.validation_data` (one implementation; refdoe imports nothing of refdem, so it
stays usable alone).

Layout: ``validation_data/<group>/<name>.csv`` with a sidecar
``validation_data/<group>/<name>.meta.json`` holding at least ``source`` (full citation),
``table`` (which table/figure/section of the source), ``units`` (column -> unit string) and
``notes``.  A table is named ``"<group>/<name>"``, e.g. ``"paper/table5"`` or
``"chung_ooi_2011/test1"``.

The folder is found from the environment variable ``REFDEM_VALIDATION_DATA`` or, failing
that, by walking up from this file (the repository checkout, installed editable).
"""
from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

_REQUIRED_META = ("source", "table", "units", "notes")


@dataclass(frozen=True)
class Table:
    """A published table: its data and where it comes from."""

    name: str
    data: pd.DataFrame
    meta: dict

    @property
    def source(self) -> str:
        return self.meta["source"]

    @property
    def units(self) -> dict:
        return self.meta["units"]


def data_dir() -> Path:
    """The ``validation_data`` folder in use."""
    env = os.environ.get("REFDEM_VALIDATION_DATA")
    if env:
        p = Path(env)
        if not p.is_dir():
            raise FileNotFoundError(f"REFDEM_VALIDATION_DATA={env!r} is not a folder")
        return p
    for parent in Path(__file__).resolve().parents:
        cand = parent / "validation_data"
        if cand.is_dir():
            return cand
    raise FileNotFoundError(
        "validation_data/ not found: install the repository editable (pip install -e) "
        "or set REFDEM_VALIDATION_DATA to the folder"
    )


def list_tables() -> list[str]:
    """Names of every table in ``validation_data`` ("group/name")."""
    root = data_dir()
    return sorted(str(p.relative_to(root).with_suffix("")).replace(os.sep, "/")
                  for p in root.rglob("*.csv"))


def load_table(name: str, dtype=None) -> Table:
    """Load ``validation_data/<name>.csv`` and its metadata; raise if metadata is missing.

    ``dtype=str`` keeps every cell as printed (trailing zeros, "<0.0001"), which is what
    a comparison against a published rounding needs.
    """
    root = data_dir()
    csv = root / f"{name}.csv"
    meta_path = root / f"{name}.meta.json"
    if not csv.is_file():
        raise KeyError(f"no table {name!r}; known tables: {', '.join(list_tables())}")
    if not meta_path.is_file():
        raise FileNotFoundError(f"table {name!r} has no metadata file {meta_path.name}")
    meta = json.loads(meta_path.read_text())
    missing = [k for k in _REQUIRED_META if k not in meta]
    if missing:
        raise ValueError(f"metadata of {name!r} lacks {missing}")
    return Table(name=name, data=pd.read_csv(csv, comment="#", dtype=dtype,
                                                  keep_default_na=dtype is None),
                 meta=meta)
