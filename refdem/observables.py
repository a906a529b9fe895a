"""Named observables with units: what an experiment returns."""
from __future__ import annotations

from collections.abc import Mapping


class Observables(Mapping):
    """A read-only mapping name -> value (SI; degrees where the name ends in ``_deg``).

    ``units[name]`` gives the unit, ``info`` how the values were obtained (backend, time step,
    steps, wall time …), ``result`` the backend's raw :class:`~refdem.SimulationResult`.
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

    def table(self) -> str:
        """Aligned text table of name, value and unit."""
        w = max(len(k) for k in self._values) if self._values else 0
        return "\n".join(f"{k:<{w}}  {v:>14.6g}  {self.units[k]}" if isinstance(v, (int, float))
                         else f"{k:<{w}}  {v!s:>14}  {self.units[k]}" for k, v in self._values.items())

    def __repr__(self) -> str:
        return f"Observables({self._values!r})"
