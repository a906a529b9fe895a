"""Runs as a pandas DataFrame: one row per run, its arguments and observables as columns."""
from __future__ import annotations


def flatten(d: dict, prefix: str = "") -> dict:
    """Nested dicts as ``a.b`` keys (lists stay values)."""
    out = {}
    for k, v in d.items():
        name = f"{prefix}{k}"
        if isinstance(v, dict):
            out.update(flatten(v, name + "."))
        else:
            out[name] = tuple(v) if isinstance(v, list) else v
    return out


def results_frame(rows: list[dict]):
    """The DataFrame of decoded store rows (:meth:`RunStore.rows`).

    Columns: ``key state experiment backend seed``, then the arguments of the experiment
    (flattened), the campaign's factor levels that are not arguments already, the observables
    (prefixed ``obs.`` only where a name clashes with an argument), then ``wall_time host end
    error``.  ``df.attrs["units"]`` maps each observable column to its unit.
    """
    import pandas as pd

    from refdem.serialize import from_jsonable

    records, units = [], {}
    for r in rows:
        rec = {"key": r["key"], "state": r["state"], "experiment": r["experiment"],
               "backend": r["backend"], "seed": r["seed"]}
        args = {k: v for k, v in r["arguments"].items() if k != "experiment"}
        rec.update(flatten(args))
        for k, v in (r.get("point") or {}).items():
            rec.setdefault(k, v)
        obs = r.get("observables") or {}
        values = from_jsonable(obs.get("values") or {})  # NaN etc. are tagged in the JSON
        for name, value in values.items():
            col = name if name not in rec else f"obs.{name}"
            rec[col] = value
            units[col] = (obs.get("units") or {}).get(name, "")
        prov = r.get("provenance") or {}
        rec.update(wall_time=prov.get("wall_time"), host=prov.get("host"), end=prov.get("end"),
                   error=r.get("error"))
        records.append(rec)
    df = pd.DataFrame.from_records(records)
    df.attrs["units"] = units
    return df
