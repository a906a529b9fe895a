"""Campaign specs: a TOML file naming the experiment, its fixed arguments, the factors and the seeds.

Format (docs/campaigns.md has the full description and an example)::

    name = "impact-grid"          # optional; default: the file's stem
    experiment = "BinaryImpact"   # a class in refdem.experiments.EXPERIMENTS
    backend = "numpy"             # default "auto": the fastest installed backend that can run it
    seeds = 3                     # 3 -> [0, 1, 2]; or a list [0, 7, 11]
    save_state = false            # store each run's final particle state (.npz beside the store)
    modules = []                  # modules to import first (experiments registered by users)

    [fixed]                       # arguments every run gets, as exp.to_dict() writes them
    radius = 0.005

    [factors]                     # a full grid over the listed levels ...
    speed = [0.5, 1.0, 2.0]

    [design]                      # ... or a refdoe design (instead of [factors])
    type = "box_behnken"          # full_factorial, fractional_factorial, plackett_burman,
    center_points = 3             # box_behnken, central_composite; other keys are its options
    [design.factors]              # factor = [low, high]: the actual values of coded -1 and +1
    speed = [0.5, 2.0]

Nested arguments are set with TOML's dotted keys (``properties.friction = [0.2, 0.5]``).
"""
from __future__ import annotations

import copy
import hashlib
import itertools
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path

from refdem.campaign import api
from refdem.campaign.errors import SpecError
from refdem.campaign.task import Task

TOP_KEYS = {"name", "experiment", "backend", "seeds", "save_state", "modules", "fixed", "factors",
            "design", "description"}
DESIGNS = ("full_factorial", "fractional_factorial", "plackett_burman", "box_behnken",
           "central_composite")


def _leaves(d: dict, prefix: str = "") -> dict:
    """Nested tables -> ``a.b`` names of their leaves."""
    out = {}
    for k, v in d.items():
        if isinstance(v, dict):
            out.update(_leaves(v, f"{prefix}{k}."))
        else:
            out[f"{prefix}{k}"] = v
    return out


def set_path(d: dict, dotted: str, value) -> None:
    """``d["a"]["b"] = value`` for ``dotted = "a.b"`` (creating the tables on the way)."""
    *head, last = dotted.split(".")
    for k in head:
        nxt = d.setdefault(k, {})
        if not isinstance(nxt, dict):
            raise SpecError(f"factor {dotted!r}: argument {k!r} is {nxt!r}, not a table")
        d = nxt
    d[last] = value


def _seeds(value) -> list[int]:
    if isinstance(value, bool):
        value = None
    if isinstance(value, int) and value >= 1:
        return list(range(value))
    if isinstance(value, list) and value and all(isinstance(s, int) and not isinstance(s, bool)
                                                 and s >= 0 for s in value):
        if len(set(value)) != len(value):
            raise SpecError(f"seeds repeat: {value}")
        return list(value)
    raise SpecError(f"seeds must be a count >= 1 (seeds = 5 -> 0..4) or a list of distinct "
                    f"integers >= 0, got {value!r}")


def _number(name, v):
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise SpecError(f"design factor {name!r}: low and high must be numbers, got {v!r}")
    return float(v)


@dataclass
class Spec:
    """A parsed campaign spec; :meth:`points` expands its factors, :meth:`tasks` its runs."""

    name: str
    experiment: str
    backend: str = "auto"
    seeds: tuple = (0,)
    save_state: bool = False
    modules: tuple = ()
    fixed: dict = None
    factors: dict = None     # grid: dotted name -> list of levels
    design: dict = None      # design: {"type", "factors": {name: (low, high)}, options...}
    description: str = ""

    @classmethod
    def from_dict(cls, d: dict, default_name: str = "campaign") -> "Spec":
        unknown = set(d) - TOP_KEYS
        if unknown:
            raise SpecError(f"unknown keys in the campaign spec: {sorted(unknown)}; "
                            f"valid: {sorted(TOP_KEYS)}")
        if "experiment" not in d or not isinstance(d["experiment"], str):
            raise SpecError("the spec must name its experiment: experiment = \"BinaryImpact\" "
                            f"(registered: {sorted(api.EXPERIMENTS)})")
        if "factors" in d and "design" in d:
            raise SpecError("give either [factors] (a full grid) or [design] (a refdoe design), not both")
        modules = d.get("modules", [])
        if not isinstance(modules, list) or not all(isinstance(m, str) for m in modules):
            raise SpecError(f"modules must be a list of module names, got {modules!r}")
        fixed = d.get("fixed", {})
        if not isinstance(fixed, dict):
            raise SpecError("[fixed] must be a table of arguments")
        factors = design = None
        if "factors" in d:
            factors = _leaves(d["factors"])
            for k, v in factors.items():
                if not isinstance(v, list) or not v:
                    raise SpecError(f"factor {k!r}: give a non-empty list of levels, got {v!r}")
        if "design" in d:
            design = dict(d["design"])
            kind = design.get("type")
            if kind not in DESIGNS:
                raise SpecError(f"[design] type must be one of {', '.join(DESIGNS)}, got {kind!r}")
            levels = _leaves(design.get("factors", {}))
            if not levels:
                raise SpecError("[design.factors] must name the factors: name = [low, high]")
            for k, v in levels.items():
                if not (isinstance(v, list) and len(v) == 2):
                    raise SpecError(f"design factor {k!r}: give [low, high], got {v!r}")
                lo, hi = _number(k, v[0]), _number(k, v[1])
                if not hi > lo:
                    raise SpecError(f"design factor {k!r}: high ({hi}) must exceed low ({lo})")
                levels[k] = (lo, hi)
            design["factors"] = levels
        save_state = d.get("save_state", False)
        if not isinstance(save_state, bool):
            raise SpecError(f"save_state must be true or false, got {save_state!r}")
        spec = cls(name=str(d.get("name", default_name)), experiment=d["experiment"],
                   backend=str(d.get("backend", "auto")), seeds=tuple(_seeds(d.get("seeds", 1))),
                   save_state=save_state, modules=tuple(modules), fixed=copy.deepcopy(fixed),
                   factors=factors, design=design, description=str(d.get("description", "")))
        api.experiment_class(spec.experiment, spec.modules)  # fails early when unknown
        return spec

    @classmethod
    def load(cls, path) -> "Spec":
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                d = tomllib.load(fh)
        except FileNotFoundError:
            raise SpecError(f"no campaign spec at {path}") from None
        except tomllib.TOMLDecodeError as e:
            raise SpecError(f"{path} is not valid TOML: {e}") from e
        return cls.from_dict(d, default_name=path.stem)

    def canonical(self) -> dict:
        return {"name": self.name, "experiment": self.experiment, "backend": self.backend,
                "seeds": list(self.seeds), "save_state": self.save_state,
                "modules": list(self.modules), "fixed": self.fixed, "factors": self.factors,
                "design": self.design and {**self.design, "factors": {k: list(v) for k, v in
                                                                      self.design["factors"].items()}}}

    def sha256(self) -> str:
        return hashlib.sha256(json.dumps(self.canonical(), sort_keys=True).encode()).hexdigest()

    def points(self) -> list[dict]:
        """The factor settings, one dict (dotted name -> actual value) per design point, in
        standard order (a design's coded levels converted with refdoe's Factor coding,
        x = centre + half_range * coded; Myers, Montgomery & Anderson-Cook 2009, §2.1)."""
        if self.factors is not None:
            names = list(self.factors)
            return [dict(zip(names, combo)) for combo in itertools.product(*self.factors.values())]
        if self.design is None:
            return [{}]
        import refdoe.designs as designs
        from refdoe.factors import Factor

        opts = {k: v for k, v in self.design.items() if k not in ("type", "factors")}
        levels = self.design["factors"]
        names = list(levels)
        fn = getattr(designs, self.design["type"])
        try:
            coded = fn(opts.pop("generators"), names, **opts) if self.design["type"] == \
                "fractional_factorial" else fn(names, **opts)
        except (TypeError, ValueError, KeyError) as e:
            raise SpecError(f"[design] {self.design['type']} with {opts}: {e}") from e
        factors = {n: Factor(n, lo, hi) for n, (lo, hi) in levels.items()}

        def actual(name, c):
            # the levels exactly as the user wrote them at coded -1 and +1 (centre + half-range
            # * c gives 0.1 as 0.09999999999999998, another key than a grid's 0.1)
            lo, hi = levels[name]
            return lo if c == -1.0 else hi if c == 1.0 else float(factors[name].to_actual(c))

        # dummy columns (Plackett–Burman's V1…) are no arguments of the experiment
        return [{n: actual(n, float(row[n])) for n in names} for _, row in coded.iterrows()]

    def experiments(self):
        """(point, experiment) for every design point."""
        out = []
        for point in self.points():
            args = copy.deepcopy(self.fixed)
            for name, value in point.items():
                set_path(args, name, value)
            d = {"experiment": self.experiment, **args}
            try:
                exp = api.from_dict(d, self.modules)
            except SpecError:
                raise
            except Exception as e:
                raise SpecError(f"cannot build {self.experiment} at {point or 'the fixed arguments'}: "
                                f"{type(e).__name__}: {e}") from e
            out.append((point, exp))
        return out

    def tasks(self) -> list[Task]:
        """One task per design point and seed (identical runs — repeated centre points with the
        same seed — have the same key and are computed once)."""
        out = []
        backend = None
        for point, exp in self.experiments():
            if backend is None:
                backend = self.backend if self.backend != "auto" else exp.resolve_backend("auto").name
            args = exp.to_dict()
            for seed in self.seeds:
                out.append(Task(key=exp.key(backend, seed), arguments=args, backend=backend,
                                seed=seed, modules=tuple(dict.fromkeys((*self.modules, api.module_of(exp)))),
                                save_state=self.save_state, point={**point, "seed": seed}))
        return out
