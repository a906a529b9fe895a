"""The paper's calibration workflow, run end to end on refdem's own DEM (issue 10 item 5).

The black-soil paper calibrates three contact parameters against one measured funnel angle of
repose (36.99°, §2.1) in four designed stages, per particle size:

1. **screening** — a 12-run Plackett–Burman design (Plackett & Burman 1946) of the six
   parameters of its Table 2 plus five dummy columns, with a centre point (13 runs, its
   Table 3); effects, % contributions and their significance with the dummies' mean square as
   the error (:mod:`refdoe.screening`); the factors significant at ``alpha`` go on;
2. **climb** — the path of steepest ascent (or descent, whichever approaches the target) of the
   first-order model of the screening (Myers, Montgomery & Anderson-Cook, *Response Surface
   Methodology*, 3rd ed., §5.2; :func:`refdoe.steepest.steepest_path`), one level at a time,
   stopping at the first level whose error to the target (Eq. 13, mean over the sizes) is larger
   than the level before; the best level is kept (the paper's Table 5, level 4);
3. **bbd** — a Box–Behnken design (Box & Behnken 1960) centred on the best level, half-ranges =
   the climb's step (the coding the paper's Eq. 16 implies; see :mod:`refdoe.paper.inputs`),
   3 centre points (its Table 6);
4. **surfaces** — per size a full quadratic response surface with its ANOVA
   (:mod:`refdoe.rsm`, :mod:`refdoe.anova`);
5. **od** — the paper's normalisation across sizes, Eqs. 14–15 (:mod:`refdoe.od`), and the
   quadratic model of OD (its Eq. 16, Table 7);
6. **optimum** — the point of the design cube whose predicted angles come nearest the target at
   every size: Derringer–Suich target-is-best desirabilities with each size's observed range as
   limits (the Eq. 15 normalisation, aimed at the target instead of the maximum), geometric mean
   as Eq. 14 (:func:`refdoe.optimize.optimise_desirability`), or least squares;
7. **confirm** — new runs at the optimum (≥ 5 seeds not used before) with their error to the
   target and the surfaces' 95 % prediction interval.

Every run goes through the campaign layer (:mod:`refdem.campaign`): a stage is a campaign of
listed points in the :class:`~refdem.campaign.RunStore`, so a run is computed once, and
calling the workflow again replays every decision from the stored results and computes only
what is missing (``until`` stops after a stage; the next call goes on from there).  Responses
are means over the seeds (the paper's five replicates); repeated design points (the
Box–Behnken centre) get their own seeds, so that they are true replicates.

The configuration (:class:`CalibrationConfig`, TOML) is described in the README's campaign
section; ``examples/calibrate.toml`` is the paper's.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import tomllib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd

from refdem import paper
from refdem.campaign import api
from refdem.campaign.executors import Executor, make_executor
from refdem.campaign.runner import run_campaign
from refdem.campaign.spec import Spec, set_path
from refdem.campaign.task import Task
from refdem.errors import InvalidParameterError

#: the stages, in order; ``until`` names one of them
#: the optimum's coded coordinates are multiples of this (1e-4 of each half-range)
OPTIMUM_GRID = 1e-4
STAGES = ("screening", "climb", "bbd", "surfaces", "od", "optimum", "confirm")

#: at or below this particle size (mm) a run is refused without ``force`` (minutes to hours each)
FORCE_BELOW_MM = 2.0

#: seeds of repeated design points are shifted by this per repeat (independent replicates)
REPEAT_SEED_OFFSET = 1000


class CalibrationError(InvalidParameterError):
    """A calibration cannot go on (bad configuration, a stage without a result); the message
    says what is valid or what to change."""


class CalibrationStopped(KeyboardInterrupt):
    """SIGINT or SIGTERM stopped a stage: its finished runs are in the store, the rest pending;
    the same call again resumes.  ``signal`` is the signal's name."""

    def __init__(self, signal: str, stage: str) -> None:
        super().__init__(f"stopped by {signal} during {stage}: finished runs are kept; run the "
                         "same command again to resume")
        self.signal = signal


# ----------------------------------------------------------------------------- configuration
@dataclass(frozen=True)
class CalibrationFactor:
    """One calibrated parameter: its symbol (the paper's letter), the experiment argument it
    sets (dotted into nested arguments), the screening levels, the value it keeps when it is
    not significant, and its physical range."""

    symbol: str
    argument: str
    low: float
    high: float
    fixed: float | None = None      # None: the screening centre
    min: float = -math.inf
    max: float = math.inf
    description: str = ""

    @property
    def centre(self) -> float:
        return 0.5 * (self.low + self.high)

    @property
    def held(self) -> float:
        """The value when the factor is not varied."""
        return self.centre if self.fixed is None else self.fixed


def _bounds_for(argument: str) -> tuple[float, float]:
    """Physical range of a pair property named by ``argument``: restitution in (0, 1],
    frictions >= 0 (anything else unbounded)."""
    last = argument.rsplit(".", 1)[-1]
    if last == "restitution":
        return 0.01, 1.0
    if "friction" in last or last in ("rolling_damping", "cohesion_energy_density"):
        return 0.0, math.inf
    return -math.inf, math.inf


def paper_factors() -> list[CalibrationFactor]:
    """The paper's Table 2 (screening levels), with the values §3.1 fixes the non-significant
    ones at (:mod:`refdem.paper`)."""
    from refdem.validation_data import load_table

    t2 = load_table("paper/table2").data.set_index("symbol")
    args = {"A": "soil_soil.restitution", "B": "soil_soil.friction",
            "C": "soil_soil.rolling_friction", "D": "soil_wall.restitution",
            "E": "soil_wall.friction", "F": "soil_wall.rolling_friction"}
    fixed = {"A": paper.SOIL_SOIL_RESTITUTION, "D": paper.SOIL_STEEL_RESTITUTION,
             "E": paper.SOIL_STEEL_STATIC_FRICTION}
    out = []
    for s, a in args.items():
        lo, hi = _bounds_for(a)
        out.append(CalibrationFactor(s, a, float(t2.loc[s, "low"]), float(t2.loc[s, "high"]),
                                     fixed.get(s), lo, hi, str(t2.loc[s, "parameter"])))
    return out


_TOP = {"name", "description", "experiment", "backend", "observable", "target_deg", "sizes_mm",
        "size_argument", "seeds", "modules", "fixed", "factors", "screening", "climb", "bbd",
        "optimum", "confirm", "bayes"}
_SECTIONS = {"screening": {"alpha", "rule", "n_runs", "center_points"},
             "climb": {"max_steps", "base", "base_step", "start"},
             "bbd": {"center_points"},
             "optimum": {"method", "starts"},
             "confirm": {"seeds"}}
# [bayes] (--method bayes) is read and checked by refdem.calibration.from_config
_FACTOR_KEYS = {"argument", "low", "high", "fixed", "min", "max", "description"}


def _number(where: str, v) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise CalibrationError(f"{where} must be a finite number, got {v!r}")
    return float(v)


def _seed_list(where: str, v) -> tuple[int, ...]:
    if isinstance(v, int) and not isinstance(v, bool) and v >= 1:
        return tuple(range(1, v + 1))
    if (isinstance(v, list) and v and all(isinstance(s, int) and not isinstance(s, bool) and s >= 0
                                          for s in v) and len(set(v)) == len(v)):
        return tuple(v)
    raise CalibrationError(f"{where} must be a count >= 1 (5 -> seeds 1..5) or a list of distinct "
                           f"integers >= 0, got {v!r}")


def _check_keys(where: str, d: dict, valid: set) -> None:
    if not isinstance(d, dict):
        raise CalibrationError(f"{where} must be a table, got {d!r}")
    unknown = sorted(set(d) - valid)
    if unknown:
        raise CalibrationError(f"unknown keys in {where}: {unknown}; valid: {sorted(valid)}")


@dataclass
class CalibrationConfig:
    """What ``refdem calibrate CONFIG.toml`` reads; every default is the paper's."""

    name: str = "calibration"
    experiment: str = "FunnelRepose"
    backend: str = "auto"
    observable: str = "angle_height_deg"   # Eq. 1, the paper's angle
    target_deg: float = 36.99              # §2.1, the measured angle
    sizes_mm: tuple = (10.0, 6.0)
    size_argument: str = "particle_diameter"
    seeds: tuple = (1, 2, 3, 4, 5)         # the paper's five replicates
    modules: tuple = ()
    fixed: dict = field(default_factory=dict)
    factors: list = field(default_factory=paper_factors)
    alpha: float = 0.05
    rule: str = "any"                      # significant at any size ("all": at every size)
    pb_runs: int = 12
    pb_center_points: int = 1
    # the paper's Table 5 moves B by 0.35 per level (3.5 half-ranges of its screening levels):
    # small steps would need a dozen levels to get from the screening region's ~20° to 37° on
    # this DEM (README: 35.2° at the paper's level 4, B = 1.25).  Levels 0..6 at most; the climb
    # stops one level after the error turns up, so unused levels cost nothing.
    climb_max_steps: int = 6
    climb_base: str | None = "B"
    climb_base_step: float | None = 0.35
    climb_start: dict = field(default_factory=dict)
    bbd_center_points: int = 3
    optimum_method: str = "desirability"
    optimum_starts: int = 40
    confirm_seeds: tuple = (101, 102, 103, 104, 105)
    bayes: dict = field(default_factory=dict)
    description: str = ""

    # -------------------------------------------------------------------- reading
    @classmethod
    def from_dict(cls, d: dict, default_name: str = "calibration") -> "CalibrationConfig":
        _check_keys("the calibration config", d, _TOP)
        for sec, keys in _SECTIONS.items():
            _check_keys(f"[{sec}]", d.get(sec, {}), keys)
        kw: dict = {"name": str(d.get("name", default_name))}
        for k in ("experiment", "backend", "observable", "size_argument", "description"):
            if k in d:
                if not isinstance(d[k], str) or not d[k]:
                    raise CalibrationError(f"{k} must be a non-empty string, got {d[k]!r}")
                kw[k] = d[k]
        if "target_deg" in d:
            kw["target_deg"] = _number("target_deg", d["target_deg"])
        if "sizes_mm" in d:
            s = d["sizes_mm"]
            if not (isinstance(s, list) and s):
                raise CalibrationError(f"sizes_mm must be a non-empty list of sizes in mm, got {s!r}")
            sizes = tuple(_number("sizes_mm", v) for v in s)
            if any(v <= 0 for v in sizes) or len(set(sizes)) != len(sizes):
                raise CalibrationError(f"sizes_mm must be distinct and > 0, got {s!r}")
            kw["sizes_mm"] = sizes
        if "seeds" in d:
            kw["seeds"] = _seed_list("seeds", d["seeds"])
        if "modules" in d:
            m = d["modules"]
            if not (isinstance(m, list) and all(isinstance(x, str) for x in m)):
                raise CalibrationError(f"modules must be a list of module names, got {m!r}")
            kw["modules"] = tuple(m)
        if "fixed" in d:
            if not isinstance(d["fixed"], dict):
                raise CalibrationError("[fixed] must be a table of experiment arguments")
            kw["fixed"] = copy.deepcopy(d["fixed"])
        if "factors" in d:
            kw["factors"] = _factors(d["factors"])
        sc = d.get("screening", {})
        if "alpha" in sc:
            kw["alpha"] = _number("[screening] alpha", sc["alpha"])
        if "rule" in sc:
            kw["rule"] = sc["rule"]
        for key, name in (("n_runs", "pb_runs"), ("center_points", "pb_center_points")):
            if key in sc:
                kw[name] = _int(f"[screening] {key}", sc[key], 0)
        cl = d.get("climb", {})
        if "max_steps" in cl:
            kw["climb_max_steps"] = _int("[climb] max_steps", cl["max_steps"], 1)
        if "base" in cl:
            kw["climb_base"] = str(cl["base"]) if cl["base"] else None   # "": the largest |b|
            if not cl["base"]:
                kw["climb_base_step"] = None
        if "base_step" in cl:
            kw["climb_base_step"] = _number("[climb] base_step", cl["base_step"])
        if "start" in cl:
            _check_keys("[climb] start", cl["start"], {f.symbol for f in kw.get("factors", paper_factors())})
            kw["climb_start"] = {k: _number(f"[climb] start.{k}", v) for k, v in cl["start"].items()}
        if "center_points" in d.get("bbd", {}):
            kw["bbd_center_points"] = _int("[bbd] center_points", d["bbd"]["center_points"], 1)
        op = d.get("optimum", {})
        if "method" in op:
            kw["optimum_method"] = op["method"]
        if "starts" in op:
            kw["optimum_starts"] = _int("[optimum] starts", op["starts"], 1)
        if "seeds" in d.get("confirm", {}):
            kw["confirm_seeds"] = _seed_list("[confirm] seeds", d["confirm"]["seeds"])
        if "bayes" in d:
            if not isinstance(d["bayes"], dict):
                raise CalibrationError("[bayes] must be a table (see --method bayes)")
            kw["bayes"] = dict(d["bayes"])
        if "base" not in cl and "B" not in {f.symbol for f in kw.get("factors", [])} and "factors" in kw:
            # the default base is the paper's B: without a factor B, the largest |b| leads
            kw["climb_base"] = None
            kw.setdefault("climb_base_step", None)
        cfg = cls(**kw)
        cfg.validate()
        return cfg

    @classmethod
    def load(cls, path) -> "CalibrationConfig":
        path = Path(path)
        try:
            with open(path, "rb") as fh:
                d = tomllib.load(fh)
        except FileNotFoundError:
            raise CalibrationError(f"no calibration config at {path}") from None
        except tomllib.TOMLDecodeError as e:
            raise CalibrationError(f"{path} is not valid TOML: {e}") from e
        return cls.from_dict(d, default_name=path.stem)

    def validate(self) -> None:
        """Fail early, naming what is valid."""
        from refdem.campaign.errors import SpecError

        try:
            cls = api.experiment_class(self.experiment, self.modules)
        except SpecError as e:
            raise CalibrationError(str(e)) from None
        if self.observable not in getattr(cls, "UNITS", {}):
            raise CalibrationError(f"observable {self.observable!r} is not one of {self.experiment}'s: "
                                   f"{sorted(cls.UNITS)}")
        import dataclasses

        names = {f.name for f in dataclasses.fields(cls) if f.init}
        if self.size_argument not in names:
            raise CalibrationError(f"size_argument {self.size_argument!r} is no argument of "
                                   f"{self.experiment}; its arguments: {sorted(names)}")
        for f in self.factors:
            top = f.argument.split(".")[0]
            if top not in names:
                raise CalibrationError(f"factor {f.symbol}: argument {f.argument!r} — {self.experiment} "
                                       f"has no argument {top!r}; its arguments: {sorted(names)}")
        bad = sorted(set(self.fixed) - names)
        if bad:
            raise CalibrationError(f"[fixed] names {bad}, not arguments of {self.experiment}: {sorted(names)}")
        if not 0.0 < self.alpha < 1.0:
            raise CalibrationError(f"[screening] alpha must lie in (0, 1), got {self.alpha}")
        if self.rule not in ("any", "all"):
            raise CalibrationError(f"[screening] rule must be 'any' or 'all', got {self.rule!r}")
        k = len(self.factors)
        if self.pb_runs - 1 - k < 1:
            raise CalibrationError(f"[screening] n_runs = {self.pb_runs} leaves no dummy column for "
                                   f"{k} factors (the error estimate): use n_runs >= {4 * ((k + 1) // 4 + 1)}")
        from refdoe.designs import plackett_burman

        try:
            plackett_burman(k, n_runs=self.pb_runs)
        except ValueError as e:
            raise CalibrationError(f"[screening] n_runs = {self.pb_runs}: {e}") from None
        if self.size_argument in self.fixed:
            raise CalibrationError(f"[fixed] must not set {self.size_argument!r}: sizes_mm sets it")
        if self.climb_base is not None and self.climb_base not in {f.symbol for f in self.factors}:
            raise CalibrationError(f"[climb] base {self.climb_base!r} is not a factor symbol: "
                                   f"{[f.symbol for f in self.factors]}")
        if self.optimum_method not in ("desirability", "least_squares"):
            raise CalibrationError(f"[optimum] method must be 'desirability' or 'least_squares', "
                                   f"got {self.optimum_method!r}")
        if len(self.confirm_seeds) < 5:
            raise CalibrationError(f"[confirm] seeds: at least 5 confirmation runs per size (issue 10), "
                                   f"got {list(self.confirm_seeds)}")
        if set(self.confirm_seeds) & set(self.seeds):
            raise CalibrationError("[confirm] seeds must differ from seeds (confirmation runs are new "
                                   f"runs): both hold {sorted(set(self.confirm_seeds) & set(self.seeds))}")

    def sha256(self) -> str:
        d = {k: v for k, v in self.__dict__.items() if k not in ("description",)}
        d["factors"] = [f.__dict__ for f in self.factors]
        return hashlib.sha256(json.dumps(d, sort_keys=True, default=str).encode()).hexdigest()

    def factor(self, symbol: str) -> CalibrationFactor:
        return {f.symbol: f for f in self.factors}[symbol]


def _int(where: str, v, minimum: int) -> int:
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise CalibrationError(f"{where} must be an integer >= {minimum}, got {v!r}")
    return v


def _factors(table) -> list[CalibrationFactor]:
    if not isinstance(table, dict) or not table:
        raise CalibrationError("[factors] must hold one table per factor: [factors.B] argument = "
                               "\"soil_soil.friction\", low = 0.2, high = 0.4")
    out = []
    for sym, t in table.items():
        _check_keys(f"[factors.{sym}]", t, _FACTOR_KEYS)
        if sym.startswith("V") and sym[1:].isdigit():
            raise CalibrationError(f"factor symbol {sym!r} is reserved for the dummy columns V1, V2, ...")
        if "argument" not in t or not isinstance(t["argument"], str):
            raise CalibrationError(f"[factors.{sym}] needs argument = \"<experiment argument>\", "
                                   "e.g. \"soil_soil.friction\"")
        for k in ("low", "high"):
            if k not in t:
                raise CalibrationError(f"[factors.{sym}] needs {k} (the screening level)")
        lo, hi = _number(f"[factors.{sym}] low", t["low"]), _number(f"[factors.{sym}] high", t["high"])
        if not hi > lo:
            raise CalibrationError(f"[factors.{sym}]: high ({hi}) must exceed low ({lo})")
        pmin, pmax = _bounds_for(t["argument"])
        pmin = _number(f"[factors.{sym}] min", t["min"]) if "min" in t else pmin
        pmax = _number(f"[factors.{sym}] max", t["max"]) if "max" in t else pmax
        fixed = _number(f"[factors.{sym}] fixed", t["fixed"]) if "fixed" in t else None
        for name, v in (("low", lo), ("high", hi), ("fixed", fixed)):
            if v is not None and not pmin <= v <= pmax:
                raise CalibrationError(f"[factors.{sym}] {name} = {v} is outside its physical range "
                                       f"[{pmin}, {pmax}] (set min/max to change it)")
        out.append(CalibrationFactor(sym, t["argument"], lo, hi, fixed, pmin, pmax,
                                     str(t.get("description", ""))))
    return out


# ----------------------------------------------------------------------------- cost of small sizes
#: one measured funnel run (README: numba, one core): 4 mm, 12,448 generated, 9.35 s simulated
_REF_RUN = {"d_mm": 4.0, "wall_s": 160.0, "generated": 12_448, "simulated_s": 9.35}


def funnel_cost(d_mm: float) -> dict:
    """Particles and one-core time of a funnel run at ``d_mm``, scaled from one measured run.

    Generated particles scale with :meth:`FunnelRepose.min_particles` (the count before which
    overflow is not tested: a disc layer plus a 40° cone), simulated time = generation at the
    size's rate + the reference run's settling, steps ∝ 1/d (the time step is a fraction of the
    Rayleigh time, ∝ R for one material), cost ∝ particles × steps.  Checked against the
    measured runs: 18 s predicted vs 21 s measured at 10 mm, 37 s vs 24 s at 6 mm — a factor
    1.5 either way.
    """
    from refdem.experiments.funnel import FunnelRepose

    ref = FunnelRepose(_REF_RUN["d_mm"] / 1e3)
    exp = FunnelRepose(d_mm / 1e3)
    n = _REF_RUN["generated"] * exp.min_particles() / ref.min_particles()
    settle = _REF_RUN["simulated_s"] - _REF_RUN["generated"] / ref.rate
    t_sim = n / exp.rate + settle
    wall = (_REF_RUN["wall_s"] * (n / _REF_RUN["generated"]) * (t_sim / _REF_RUN["simulated_s"])
            * (_REF_RUN["d_mm"] / d_mm))
    return {"d_mm": d_mm, "min_particles": exp.min_particles(), "particles": int(round(n)),
            "simulated_s": t_sim, "wall_s": wall}


def _duration(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.0f} min" if s < 7200 else f"{s / 3600:.1f} h"


def check_sizes(cfg: CalibrationConfig, force: bool) -> list[str]:
    """Refuse sizes at or below :data:`FORCE_BELOW_MM` without ``force``; returns the notes
    (particles and estimated time) for every such size."""
    notes = []
    for d in cfg.sizes_mm:
        if d <= FORCE_BELOW_MM:
            c = funnel_cost(d)
            runs = per_size_runs(cfg)
            notes.append(f"{d:g} mm: a funnel run generates about {c['particles']:,} particles (at least "
                         f"{c['min_particles']:,} before overflow is tested) over {c['simulated_s']:.0f} s "
                         f"simulated and takes about {_duration(c['wall_s'])} on one core (scaled from the "
                         f"measured 4 mm run; within a factor 2); the calibration needs about {runs} runs "
                         f"at this size: {_duration(runs * c['wall_s'])} of CPU")
    if notes and not force:
        raise CalibrationError("; ".join(notes) + ". Pass --force to run it.")
    return notes


def per_size_runs(cfg: CalibrationConfig) -> int:
    """Upper bound of the DEM runs per size: screening points, every climb level, a three-factor
    Box–Behnken (its first centre replicate is the climb's best level: shared), confirmation."""
    screening = cfg.pb_runs + cfg.pb_center_points
    climb = cfg.climb_max_steps + 1
    bbd = 12 + cfg.bbd_center_points - 1
    return (screening + climb + bbd) * len(cfg.seeds) + len(cfg.confirm_seeds)


def plan(cfg: CalibrationConfig) -> str:
    """One line: the most DEM runs per size, and (for the funnel) the estimated CPU time."""
    n = per_size_runs(cfg)
    text = f"plan: at most {n} runs per size ({len(cfg.sizes_mm)} size(s))"
    if cfg.experiment == "FunnelRepose":
        text += "; estimated one-core time " + ", ".join(
            f"{size_label(d)} {_duration(n * funnel_cost(d)['wall_s'])}" for d in cfg.sizes_mm) + \
            " (runs already in the store are not computed again)"
    return text


# ----------------------------------------------------------------------------- runs of one stage
@dataclass
class ListedSpec(Spec):
    """A campaign of explicitly listed runs: ``rows`` = (point, seeds, label) with ``point``
    the dotted arguments of one experiment and ``label`` what the stage calls it.  Reuses
    :class:`~refdem.campaign.Spec` for building and keying the experiments."""

    rows: list = None

    def points(self) -> list[dict]:
        return [r[0] for r in self.rows]

    def canonical(self) -> dict:
        return {**super().canonical(), "rows": [[p, list(s), lab] for p, s, lab in self.rows]}

    def tasks(self) -> list[Task]:
        out, backend = [], None
        for (point, seeds, label), (_, exp) in zip(self.rows, self.experiments()):
            if backend is None:
                backend = self.backend if self.backend != "auto" else exp.resolve_backend("auto").name
            args = exp.to_dict()
            mods = tuple(dict.fromkeys((*self.modules, api.module_of(exp))))
            for seed in seeds:
                out.append(Task(key=exp.key(backend, seed), arguments=args, backend=backend, seed=seed,
                                modules=mods, save_state=False,
                                point={**label, **point, "seed": seed}))
        return out


def _clean(v: float) -> float:
    """12 significant digits: the same level computed twice gives the same key."""
    return float(f"{float(v):.12g}")


@dataclass
class StageRuns:
    """The runs of one stage: one row per run (label columns, ``size_mm``, ``seed``, ``key``,
    ``value``) and how many were newly computed."""

    frame: pd.DataFrame
    computed: int
    campaign: str

    def means(self, by: list[str]) -> pd.DataFrame:
        """Mean, std and count of the response over seeds per ``by`` group and size."""
        g = self.frame.groupby(by + ["size_mm"])["value"]
        return g.agg(["mean", "std", "count"]).reset_index()


# ----------------------------------------------------------------------------- stage results
@dataclass
class Screening:
    design: pd.DataFrame                 # coded, factors + dummies, one row per design point
    runs: StageRuns
    y: pd.DataFrame                      # design rows x sizes: mean response
    effects: dict                        # size -> refdoe.screening.effects table
    tests: dict                          # size -> dummy_error_test table
    significant: list                    # symbols chosen, in factor order
    significant_by_size: dict
    stop_reason: str = ""                # why the calibration cannot go on ("" when it can)


@dataclass
class Climb:
    coefficients: pd.Series              # first-order b (coded, mean over sizes)
    descent: bool
    base: str
    path: pd.DataFrame                   # the levels run: step, <sym>_coded, <sym> (actual)
    means: pd.DataFrame                  # steps x sizes
    stds: pd.DataFrame
    errors: pd.DataFrame                 # steps x sizes: Eq. 13 %, plus "mean"
    best: int
    stop_reason: str
    runs: list                           # StageRuns per level
    step: dict                           # symbol -> the step per level, actual units


@dataclass
class BoxBehnken:
    design: pd.DataFrame                 # coded
    factors: list                        # refdoe Factors (centre, half-range)
    y: pd.DataFrame                      # rows x sizes: mean response
    runs: StageRuns
    notes: list


@dataclass
class Surfaces:
    models: dict                         # size label -> ResponseSurface
    anova: dict
    stats: dict


@dataclass
class ODModel:
    od: np.ndarray
    model: object
    anova: pd.DataFrame
    stats: dict


@dataclass
class Optimum:
    method: str
    coded: pd.Series
    actual: dict                         # symbol -> value, every factor (held ones too)
    predictions: pd.DataFrame            # size -> predicted, ci, pi
    desirability: float | None
    alternative: dict                    # the other method's optimum (coded, actual, predicted)
    od_at_optimum: float


@dataclass
class Confirmation:
    runs: StageRuns
    table: pd.DataFrame                  # per size: mean, std, n, error, Eq.13, PI, inside


@dataclass
class Outcome:
    config: CalibrationConfig
    done: list = field(default_factory=list)      # stages completed, in order
    screening: Screening | None = None
    climb: Climb | None = None
    bbd: BoxBehnken | None = None
    surfaces: Surfaces | None = None
    od: ODModel | None = None
    optimum: Optimum | None = None
    confirmation: Confirmation | None = None
    computed: dict = field(default_factory=dict)  # stage -> runs computed in this call
    keys: dict = field(default_factory=dict)      # stage -> distinct run keys it uses
    notes: list = field(default_factory=list)
    stopped: str = ""                             # why the workflow could not go on ("": it did not stop)

    @property
    def computed_total(self) -> int:
        return int(sum(self.computed.values()))

    def runs_used(self) -> dict:
        """Distinct DEM runs per stage, and in all (a run shared by two stages counts once)."""
        out = {s: len(k) for s, k in self.keys.items()}
        out["total"] = len(set().union(*self.keys.values())) if self.keys else 0
        return out


def _floor_note(y: pd.Series, d_mm: float) -> str:
    """Say so when most screening points give one and the same response: a floor of the test
    (the funnel at 8–10 mm with little friction: the spheres roll off the bare disc and the
    "pile" is one layer, whose Eq. 1 angle is atan(2d/D) whatever the parameters)."""
    v = np.round(y.to_numpy(dtype=float), 6)
    values, counts = np.unique(v, return_counts=True)
    k = int(counts.argmax())
    if counts[k] >= max(3, len(v) // 2):
        return (f". At {size_label(d_mm)} {counts[k]} of {len(v)} screening points give the same "
                f"response, {values[k]:g}: the test has a floor there (for the funnel: no pile, one "
                "layer of spheres), so the screening region cannot show the factors' effects")
    return ""


def size_label(d_mm: float) -> str:
    return f"{d_mm:g} mm"


# ----------------------------------------------------------------------------- the workflow
class PaperWorkflow:
    """Runs the stages of the paper's calibration for ``config`` against ``store``."""

    def __init__(self, config: CalibrationConfig, store, executor: Executor | str = "processes", *,
                 workers: int | None = None, scheduler: str | None = None, force: bool = False,
                 retry_failed: bool = False, progress: bool = True, log=print) -> None:
        self.cfg = config
        self.store = store
        self.executor = executor
        self.workers = workers
        self.scheduler = scheduler
        self.force = force
        self.retry_failed = retry_failed
        self.progress = progress
        self.log = log or (lambda *a, **k: None)
        self._notes: list = []
        self._fixed = self._fixed_arguments()

    # -------------------------------------------------------------------- helpers
    def _fixed_arguments(self) -> dict:
        """[fixed] plus, for each nested argument a factor sets, the experiment's default of it
        as data (e.g. the whole ``soil_soil`` PairProperties), so the dotted factor can be set."""
        cfg = self.cfg
        cls = api.experiment_class(cfg.experiment, cfg.modules)
        try:
            default = cls(**{cfg.size_argument: cfg.sizes_mm[0] / 1e3}).to_dict()
        except Exception as e:  # noqa: BLE001 - said plainly, with the experiment's own message
            raise CalibrationError(f"cannot build {cfg.experiment}({cfg.size_argument}="
                                   f"{cfg.sizes_mm[0] / 1e3}): {type(e).__name__}: {e}") from e
        fixed = copy.deepcopy(cfg.fixed)
        for f in cfg.factors:
            top = f.argument.split(".")[0]
            if "." in f.argument and top not in fixed:
                if not isinstance(default.get(top), dict):
                    raise CalibrationError(f"factor {f.symbol}: {cfg.experiment}'s argument {top!r} "
                                           f"is {default.get(top)!r}, not an object with fields")
                fixed[top] = copy.deepcopy(default[top])
        return fixed

    def _point(self, values: dict, d_mm: float) -> dict:
        """Dotted arguments of one run: every factor's value (symbol -> value) and the size."""
        p = {self.cfg.factor(s).argument: _clean(v) for s, v in values.items()}
        p[self.cfg.size_argument] = _clean(d_mm / 1e3)
        return p

    def _run(self, stage: str, rows: list, ex) -> StageRuns:
        """Run ``rows`` = (values by symbol, size mm, seeds, label) as one campaign."""
        cfg = self.cfg
        listed = [(self._point(v, d), tuple(seeds), {**lab, "size_mm": d}) for v, d, seeds, lab in rows]
        spec = ListedSpec(name="tmp", experiment=cfg.experiment, backend=cfg.backend, seeds=cfg.seeds,
                          modules=cfg.modules, fixed=copy.deepcopy(self._fixed), rows=listed)
        h = hashlib.sha256(json.dumps({k: v for k, v in spec.canonical().items() if k != "name"},
                                      sort_keys=True).encode()).hexdigest()[:10]
        spec.name = f"{cfg.name}/{stage}/{h}"
        tasks = spec.tasks()
        report = run_campaign(spec, self.store, ex, retry_failed=self.retry_failed,
                              progress=self.progress)
        if report.stopped_by:
            raise CalibrationStopped(report.stopped_by, stage)
        records, failed = [], []
        for t in tasks:
            row = self.store.get(t.key)
            if row["state"] != "done":
                failed.append(f"{t.point}: {row['state']} {row.get('error') or ''}")
                continue
            from refdem.serialize import from_jsonable

            value = from_jsonable(row["observables"]["values"]).get(cfg.observable)
            if value is None or not math.isfinite(float(value)):
                failed.append(f"{t.point}: {cfg.observable} = {value}")
                continue
            records.append({**{k: v for k, v in t.point.items()}, "key": t.key, "value": float(value)})
        if failed:
            raise CalibrationError(f"{stage}: {len(failed)} run(s) without a usable {cfg.observable} "
                                   f"(campaign {spec.name!r}; see `refdem campaign status --store "
                                   f"{self.store.path} --traceback`, retry with --retry-failed): "
                                   + "; ".join(failed[:5]))
        return StageRuns(pd.DataFrame.from_records(records), report.computed, spec.name)

    def _account(self, out: Outcome, stage: str, runs: StageRuns) -> None:
        out.computed[stage] = out.computed.get(stage, 0) + runs.computed
        out.keys.setdefault(stage, set()).update(runs.frame["key"])

    def _held(self, varied: dict) -> dict:
        """Every factor: the ``varied`` ones at their values, the others held."""
        return {f.symbol: varied.get(f.symbol, f.held) for f in self.cfg.factors}

    # -------------------------------------------------------------------- stages
    def screening(self, out: Outcome, ex) -> Screening:
        from refdoe.designs import add_centre_points, plackett_burman
        from refdoe.factors import Factor
        from refdoe.screening import dummy_error_test, effects

        cfg = self.cfg
        syms = [f.symbol for f in cfg.factors]
        design = add_centre_points(plackett_burman(syms, n_runs=cfg.pb_runs), cfg.pb_center_points)
        coding = {f.symbol: Factor(f.symbol, f.low, f.high) for f in cfg.factors}
        rows = []
        for i, r in design.iterrows():
            values = {s: (cfg.factor(s).low if r[s] == -1 else cfg.factor(s).high if r[s] == 1
                          else float(coding[s].to_actual(r[s]))) for s in syms}
            for d in cfg.sizes_mm:
                rows.append((values, d, cfg.seeds, {"run": int(i)}))
        self.log(f"screening: Plackett–Burman {len(design)} points × {len(cfg.sizes_mm)} size(s) × "
                 f"{len(cfg.seeds)} seeds")
        runs = self._run("screening", rows, ex)
        self._account(out, "screening", runs)
        m = runs.means(["run"])
        y = m.pivot(index="run", columns="size_mm", values="mean").loc[list(design.index), list(cfg.sizes_mm)]
        eff, tests, sig_by = {}, {}, {}
        for d in cfg.sizes_mm:
            e = effects(design, y[d].to_numpy())
            t = dummy_error_test(e)
            eff[d], tests[d] = e, t
            # an effect of exactly 0 is never significant (with a constant response the dummies'
            # mean square is 0 too, and refdoe's F = SS/MS_dummy reads 0/0 as infinite)
            sig_by[d] = [s for s in syms if t.loc[s, "p"] < cfg.alpha and t.loc[s, "effect"] != 0]
        chosen = [s for s in syms if (any if cfg.rule == "any" else all)(s in sig_by[d] for d in cfg.sizes_mm)]
        sc = Screening(design, runs, y, eff, tests, chosen, sig_by)
        if not chosen:
            sc.stop_reason = (f"no factor is significant at alpha = {cfg.alpha} ({cfg.rule} size): p = "
                              + "; ".join(f"{size_label(d)}: " + ", ".join(f"{s} {tests[d].loc[s, 'p']:.3g}"
                                                                          for s in syms) for d in cfg.sizes_mm)
                              + "".join(_floor_note(y[d], d) for d in cfg.sizes_mm)
                              + ". Raise [screening] alpha, add seeds, or move or widen the levels")
            self.log("screening: " + sc.stop_reason)
            return sc
        self.log("screening: significant " + ", ".join(chosen) + " (" + "; ".join(
            f"{size_label(d)}: {', '.join(sig_by[d]) or 'none'}" for d in cfg.sizes_mm) + ")")
        return sc

    def climb(self, out: Outcome, sc: Screening, ex) -> Climb:
        from refdoe.factors import Factor
        from refdoe.paper.climb import relative_error
        from refdoe.steepest import first_order_coefficients, steepest_path

        cfg = self.cfg
        sig = sc.significant
        ybar = sc.y.mean(axis=1).to_numpy()   # the first-order model of the mean over sizes
        b = first_order_coefficients(sc.design[sig], ybar, columns=sig)
        centre = (sc.design[sig] == 0).all(axis=1)
        at_centre = float(ybar[centre.to_numpy()].mean()) if centre.any() else float(ybar.mean())
        descent = at_centre > cfg.target_deg
        facs = [Factor(s, cfg.factor(s).low, cfg.factor(s).high) for s in sig]
        base, base_step = cfg.climb_base, cfg.climb_base_step
        if base is not None and base not in sig:
            out.notes.append(f"climb: the base factor {base} is not significant; the largest |b| "
                             "moves one half-range per level instead")
            base = base_step = None
        start = {s: float(Factor(s, cfg.factor(s).low, cfg.factor(s).high).to_coded(v))
                 for s, v in cfg.climb_start.items() if s in sig}
        path = steepest_path(b, facs, base=base, base_step=base_step,
                             n_steps=cfg.climb_max_steps, descent=descent, start=start)
        self.log(f"climb: steepest {'descent' if descent else 'ascent'} (mean angle {at_centre:.2f}° at "
                 f"the screening centre, target {cfg.target_deg}°), base {path.attrs['base']}, "
                 "step " + ", ".join(f"{s} {path.loc[1, s] - path.loc[0, s]:+.4g}" for s in sig))
        means, stds, errs, runs = {}, {}, {}, []
        stop = f"the error still falls at the last level ({cfg.climb_max_steps}): raise [climb] max_steps"
        for s in range(len(path)):
            values = {k: float(path.loc[s, k]) for k in sig}
            outside = [k for k, v in values.items() if not cfg.factor(k).min <= v <= cfg.factor(k).max]
            if outside:
                stop = (f"level {s} leaves the physical range of " + ", ".join(
                    f"{k} ({values[k]:.4g} not in [{cfg.factor(k).min}, {cfg.factor(k).max}])" for k in outside))
                break
            rows = [(self._held(values), d, cfg.seeds, {"level": s}) for d in cfg.sizes_mm]
            r = self._run("climb", rows, ex)
            self._account(out, "climb", r)
            runs.append(r)
            m = r.means(["level"]).set_index("size_mm")
            means[s] = m["mean"]
            stds[s] = m["std"]
            errs[s] = pd.Series({d: float(relative_error(cfg.target_deg, m.loc[d, "mean"])) for d in cfg.sizes_mm})
            self.log(f"climb level {s}: " + ", ".join(f"{size_label(d)} {m.loc[d, 'mean']:.2f}°"
                                                        for d in cfg.sizes_mm)
                     + f"; error {errs[s].mean():.2f} % (Eq. 13, mean over sizes)")
            if s >= 1 and errs[s].mean() > errs[s - 1].mean():
                stop = f"the error turned up at level {s}"
                break
        if not means:
            raise CalibrationError(f"climb: {stop}; change [climb] start or base_step")
        levels = sorted(means)
        err = pd.DataFrame(errs).T.loc[levels]
        err["mean"] = err.mean(axis=1)
        best = int(err["mean"].idxmin())
        self.log(f"climb: {stop}; best level {best}")
        return Climb(b, descent, path.attrs["base"], path.loc[levels].reset_index(drop=True),
                     pd.DataFrame(means).T.loc[levels], pd.DataFrame(stds).T.loc[levels], err, best,
                     stop, runs, {s: float(path.loc[1, s] - path.loc[0, s]) for s in sig})

    def box_behnken(self, out: Outcome, sc: Screening, cl: Climb, ex) -> BoxBehnken:
        from refdoe.designs import box_behnken, central_composite
        from refdoe.factors import Factor

        cfg = self.cfg
        sig = sc.significant
        notes = []
        facs = []
        for s in sig:
            c = float(cl.path.loc[cl.best, s])
            h = abs(cl.step[s])
            if not (h > 0):
                raise CalibrationError(f"bbd: factor {s} does not move along the climb: no half-range")
            f = cfg.factor(s)
            room = min(c - f.min, f.max - c)
            if room < h:
                if room <= 0:
                    raise CalibrationError(f"bbd: the centre {s} = {c:.4g} lies on its physical bound")
                notes.append(f"{s}: half-range {h:.4g} cut to {room:.4g} to stay within [{f.min}, {f.max}]")
                h = room
            facs.append(Factor.from_centre(s, _clean(c), _clean(h)))
        k = len(sig)
        c_pts = cfg.bbd_center_points
        if k >= 3:
            design = box_behnken(sig, center_points=c_pts)
            kind = "Box–Behnken"
        elif k == 2:
            design = central_composite(sig, face="faced", center_points=c_pts)
            kind = "face-centred central composite (Box–Behnken needs three factors)"
            notes.append(f"two significant factors: {kind}")
        else:
            design = pd.DataFrame({sig[0]: [-1.0, 1.0] + [0.0] * c_pts})
            design = pd.concat([design, pd.DataFrame({sig[0]: [-0.5, 0.5]})], ignore_index=True)
            design.index = pd.RangeIndex(1, len(design) + 1, name="std")
            kind = "five-level one-factor design"
            notes.append(f"one significant factor: {kind}")
        seen: dict = {}
        rows = []
        for i, r in design.iterrows():
            key = tuple(float(r[s]) for s in sig)
            rep = seen.get(key, 0)
            seen[key] = rep + 1
            seeds = tuple(x + REPEAT_SEED_OFFSET * rep for x in cfg.seeds)
            values = {s: float(f.to_actual(r[s])) for s, f in zip(sig, facs)}
            for d in cfg.sizes_mm:
                rows.append((self._held(values), d, seeds, {"run": int(i)}))
        self.log(f"bbd: {kind}, {len(design)} points around level {cl.best}: " + ", ".join(
            f"{f.name} = {f.centre:.4g} ± {f.half_range:.4g}" for f in facs))
        runs = self._run("bbd", rows, ex)
        self._account(out, "bbd", runs)
        m = runs.means(["run"])
        y = m.pivot(index="run", columns="size_mm", values="mean").loc[list(design.index), list(cfg.sizes_mm)]
        return BoxBehnken(design, facs, y, runs, notes)

    def surfaces(self, bb: BoxBehnken) -> Surfaces:
        from refdoe.anova import anova_table, fit_statistics
        from refdoe.rsm import fit_response_surface

        models, an, st = {}, {}, {}
        for d in self.cfg.sizes_mm:
            m = fit_response_surface(bb.design, bb.y[d].to_numpy(), factors=bb.factors, order=2,
                                     response=f"angle {size_label(d)}")
            models[size_label(d)], an[size_label(d)], st[size_label(d)] = m, anova_table(m), fit_statistics(m)
        return Surfaces(models, an, st)

    def od_model(self, bb: BoxBehnken) -> ODModel:
        from refdoe.anova import anova_table, fit_statistics
        from refdoe.od import od_values
        from refdoe.rsm import fit_response_surface

        od = od_values(bb.y[list(self.cfg.sizes_mm)].to_numpy(), scope="column", mean="geometric")
        m = fit_response_surface(bb.design, od, factors=bb.factors, order=2, response="OD")
        return ODModel(od, m, anova_table(m), fit_statistics(m))

    def optimum(self, bb: BoxBehnken, su: Surfaces, odm: ODModel) -> Optimum:
        from refdoe.desirability import target
        from refdoe.optimize import optimise_desirability, optimise_responses

        cfg = self.cfg
        T = cfg.target_deg
        models = su.models
        goals = {s: target(min(float(m.y.min()), T), T, max(float(m.y.max()), T)) for s, m in models.items()}
        # the optimum to 1e-4 of each factor's half-range: the confirmation runs at it, and
        # their keys must be the same on every CPU (refdoe.optimize.optimise_responses, grid)
        ds = optimise_desirability(models, goals, n_starts=cfg.optimum_starts, seed=0, grid=OPTIMUM_GRID)
        ls = optimise_responses(models, lambda p: sum((v - T) ** 2 for v in p.values()),
                                n_starts=cfg.optimum_starts, seed=0, grid=OPTIMUM_GRID)
        chosen, other = (ds, ls) if cfg.optimum_method == "desirability" else (ls, ds)
        actual = self._held({k: float(v) for k, v in chosen.actual.items()})
        preds = chosen.responses.copy()
        outside = [s for s, m in models.items() if not float(m.y.min()) <= T <= float(m.y.max())]
        if outside:
            note = ("optimum: the target lies outside the Box–Behnken runs' range at " + ", ".join(outside)
                    + ": the surfaces cannot reach it inside the design cube")
            self.log(note)
            self._notes.append(note)
        return Optimum(cfg.optimum_method, chosen.coded, actual, preds,
                       ds.desirability if chosen is ds else None,
                       {"method": "least_squares" if chosen is ds else "desirability",
                        "coded": other.coded.to_dict(), "actual": other.actual.to_dict(),
                        "predicted": other.responses["predicted"].to_dict()},
                       float(odm.model.predict(chosen.coded.to_numpy()[None, :])[0]))

    def confirm(self, out: Outcome, opt: Optimum, ex) -> Confirmation:
        from refdoe.paper.climb import relative_error

        cfg = self.cfg
        rows = [(opt.actual, d, cfg.confirm_seeds, {"confirm": 1}) for d in cfg.sizes_mm]
        self.log(f"confirm: {len(cfg.confirm_seeds)} new seeds per size at the optimum " + ", ".join(
            f"{s} = {v:.4g}" for s, v in opt.actual.items()))
        runs = self._run("confirm", rows, ex)
        self._account(out, "confirm", runs)
        m = runs.means(["confirm"]).set_index("size_mm")
        tab = {}
        for d in cfg.sizes_mm:
            p = opt.predictions.loc[size_label(d)]
            mean = float(m.loc[d, "mean"])
            tab[size_label(d)] = {"confirmed mean": mean, "std": float(m.loc[d, "std"]),
                                  "n": int(m.loc[d, "count"]), "predicted": float(p["predicted"]),
                                  "95% PI low": float(p["pi_low"]), "95% PI high": float(p["pi_high"]),
                                  "inside PI": bool(p["pi_low"] <= mean <= p["pi_high"]),
                                  "error (deg)": mean - cfg.target_deg,
                                  "error Eq.13 %": float(relative_error(cfg.target_deg, mean))}
        table = pd.DataFrame.from_dict(tab, orient="index")
        self.log("confirm: " + "; ".join(f"{s} {r['confirmed mean']:.2f} ± {r['std']:.2f}° "
                                          f"(predicted {r['predicted']:.2f}, PI {r['95% PI low']:.2f}–"
                                          f"{r['95% PI high']:.2f})" for s, r in table.iterrows()))
        return Confirmation(runs, table)

    # -------------------------------------------------------------------- all of it
    def run(self, until: str = "confirm") -> Outcome:
        """The stages up to and including ``until``; runs in the store are not computed again."""
        if until not in STAGES:
            raise CalibrationError(f"--until must be one of {', '.join(STAGES)}, got {until!r}")
        out = Outcome(self.cfg)
        out.notes += check_sizes(self.cfg, self.force)
        self.log(plan(self.cfg))
        last = STAGES.index(until)
        from refdem.campaign.executors import check_executor

        if not isinstance(self.executor, Executor):
            check_executor(self.executor, self.workers, self.scheduler)
        owned = not isinstance(self.executor, Executor)
        ex = make_executor(self.executor, self.workers, self.scheduler) if owned else self.executor
        try:
            out.screening = self.screening(out, ex)
            out.done.append("screening")
            if out.screening.stop_reason:
                out.stopped = out.screening.stop_reason
                return out
            if last >= 1:
                out.climb = self.climb(out, out.screening, ex)
                out.done.append("climb")
            if last >= 2:
                out.bbd = self.box_behnken(out, out.screening, out.climb, ex)
                out.notes += out.bbd.notes
                out.done.append("bbd")
            if last >= 3:
                out.surfaces = self.surfaces(out.bbd)
                out.done.append("surfaces")
            if last >= 4:
                out.od = self.od_model(out.bbd)
                out.done.append("od")
            if last >= 5:
                self._notes = out.notes
                out.optimum = self.optimum(out.bbd, out.surfaces, out.od)
                out.done.append("optimum")
            if last >= 6:
                out.confirmation = self.confirm(out, out.optimum, ex)
                out.done.append("confirm")
        finally:
            if owned:
                ex.shutdown()
        return out


def calibrate_paper(config: CalibrationConfig, store, executor="processes", *, until="confirm",
                    **kw) -> Outcome:
    """Run the paper's workflow (see the module docstring); ``kw`` go to :class:`PaperWorkflow`."""
    return PaperWorkflow(config, store, executor, **kw).run(until)
