"""Named observables with units: what an experiment returns."""
from __future__ import annotations

import math
from collections.abc import Mapping


class Observables(Mapping):
    """A read-only mapping name -> value (SI; degrees where the name ends in ``_deg``).

    ``units[name]`` gives the unit, ``info`` how the values were obtained (backend, time step,
    steps, wall time …), ``result`` the backend's raw :class:`~refdem.SimulationResult`.

    :meth:`to_dict` is plain JSON (``{"values", "units", "info"}``, non-finite floats as in
    :mod:`refdem.serialize`) without the result; :meth:`from_dict` reads it back (``result``
    is then None).
    """

    def __init__(self, values: dict, units: dict, info: dict | None = None, result=None) -> None:
        missing = set(values) - set(units)
        if missing:
            raise ValueError(f"observables without units: {sorted(missing)}")
        self._values = dict(values)
        self.units = {k: units[k] for k in values}
        self.info = dict(info or {})
        self.result = result

    def __getitem__(self, key):
        try:
            return self._values[key]
        except KeyError:
            raise KeyError(f"no observable {key!r}; available: {sorted(self._values)}") from None

    def __iter__(self):
        return iter(self._values)

    def __len__(self) -> int:
        return len(self._values)

    def to_dict(self) -> dict:
        """``{"values": {…}, "units": {…}, "info": {…}}``, plain JSON (no result object)."""
        from refdem.serialize import to_jsonable

        return {"values": to_jsonable(self._values), "units": dict(self.units),
                "info": to_jsonable(self.info)}

    @classmethod
    def from_dict(cls, data: dict) -> "Observables":
        """Rebuild from :meth:`to_dict` (``result`` is None: the raw result is not kept)."""
        from refdem.serialize import from_jsonable

        missing = [k for k in ("values", "units") if k not in data]
        if missing:
            raise ValueError(f"Observables.from_dict: the dict lacks {missing}")
        return cls(from_jsonable(data["values"]), dict(data["units"]),
                   info=_plain(data.get("info", {})))

    def __eq__(self, other) -> bool:
        if not isinstance(other, Observables):
            return NotImplemented
        return self.units == other.units and _same(self._values, other._values) and \
            _same(self.info, other.info)

    __hash__ = None

    def table(self) -> str:
        """Aligned text table of name, value and unit."""
        w = max(len(k) for k in self._values) if self._values else 0
        return "\n".join(f"{k:<{w}}  {v:>14.6g}  {self.units[k]}" if isinstance(v, (int, float))
                         else f"{k:<{w}}  {v!s:>14}  {self.units[k]}" for k, v in self._values.items())

    def __repr__(self) -> str:
        return f"Observables({self._values!r})"


def _plain(info):
    """info back from JSON: non-finite floats restored, described objects left as dicts
    (info["model"], info["experiment"] stay the plain descriptions they were written as)."""
    from refdem.serialize import from_jsonable

    if isinstance(info, dict):
        if info.get("type") == "float" and set(info) == {"type", "value"}:
            return from_jsonable(info)
        return {k: _plain(v) for k, v in info.items()}
    if isinstance(info, list):
        return [_plain(v) for v in info]
    return info


def _same(a, b) -> bool:
    """Equality that counts NaN equal to NaN (a NaN observable is a value, e.g. "no slip")."""
    if isinstance(a, float) and isinstance(b, float):
        return a == b or (math.isnan(a) and math.isnan(b))
    if isinstance(a, dict) and isinstance(b, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, (list, tuple)) and isinstance(b, (list, tuple)):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b
