"""Laboratory measurements: what the model is compared against (issue 11 item 1).

A measurement is one observable of one experiment at one set of conditions, given as the mean
of ``n`` replicates with their sample standard deviation.  The tidy table format (one row per
measured point; CSV or a pandas DataFrame)::

    experiment,particle_diameter,cylinder_diameter,rpm,observable,value,std,n,unit
    LiftedCylinder,0.006,0.08,,angle_fit_deg,24.1,0.8,5,deg
    RotatingDrum,0.006,,20,dynamic_angle_deg,52.3,0.6,3,deg

* ``experiment``: a registered experiment class name (:data:`refdem.experiments.EXPERIMENTS`);
* one column per *condition*, named as the experiment's argument, in SI units (m, rpm as the
  experiment takes it, m/s, ...).  An empty cell means "not set for this experiment" — the
  experiment's own default applies — so that one file can mix experiments whose arguments
  differ (above: the drum has no ``cylinder_diameter``);
* ``observable``: a key of the experiment's ``UNITS`` (what it measures), ``unit`` its unit,
  exactly as ``UNITS`` spells it (``deg``, ``m``, ...: no conversion is guessed);
* ``value``: the mean of the replicates; ``std``: their sample standard deviation (ddof = 1);
  ``n``: how many replicates.  With ``n == 1`` the std may be empty (one value of unknown
  spread); with ``n > 1`` it is required.

The arguments that describe the *model* — ``soil_soil``, ``soil_wall``, ``model`` — are not
conditions: they come from the :class:`~refdem.diagnosis.model_spec.ModelSpec` under test.

Validation happens on load and raises a subclass of :class:`MeasurementError` naming the row
(the CSV line) and what is valid.  The conditions of each distinct (experiment, conditions)
are also handed to the experiment's constructor once, so an impossible condition (a negative
diameter, a particle wider than the funnel outlet) fails here, not hours later in a run.
"""
from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from refdem.errors import InvalidParameterError

#: the columns of the tidy format that are not conditions, in the order they are written
RESERVED_COLUMNS = ("experiment", "observable", "value", "std", "n", "unit")
#: the columns every table must have (``std`` may be absent when every row has n == 1)
REQUIRED_COLUMNS = ("experiment", "observable", "value", "n", "unit")
#: experiment arguments set by the model under test, never by a measurement
MODEL_ARGUMENTS = ("soil_soil", "soil_wall", "model")

_DATA = Path(__file__).with_name("data")


# --------------------------------------------------------------------------- errors
class MeasurementError(InvalidParameterError):
    """A measurement table that cannot be used as it is; the message says what is valid."""


class MissingColumnError(MeasurementError):
    """A required column of the tidy format is absent."""


class UnknownExperimentError(MeasurementError):
    """``experiment`` names no registered experiment class."""


class UnknownArgumentError(MeasurementError):
    """A condition column that is not an argument of the row's experiment (or is a model
    argument: ``soil_soil``, ``soil_wall``, ``model``)."""


class InvalidConditionError(MeasurementError):
    """The conditions are arguments of the experiment but the experiment refuses their values."""


class UnknownObservableError(MeasurementError):
    """``observable`` is not a key of the experiment's ``UNITS``."""


class UnitMismatchError(MeasurementError):
    """``unit`` differs from the unit the experiment gives that observable."""


class InvalidValueError(MeasurementError):
    """``value`` is missing or not a finite number."""


class ReplicateCountError(MeasurementError):
    """``n`` is not a whole number ≥ 1."""


class InvalidStdError(MeasurementError):
    """``std`` is negative, not a number, or missing where ``n > 1``."""


class DuplicateMeasurementError(MeasurementError):
    """Two rows measure the same observable of the same experiment at the same conditions."""


# --------------------------------------------------------------------------- points
def _canonical_conditions(conditions) -> tuple:
    """A sorted tuple of (name, value) pairs; numbers as float, so 6e-3 and 0.006 are one."""
    items = conditions.items() if isinstance(conditions, dict) else tuple(conditions)
    out = []
    for name, value in items:
        if isinstance(value, (bool, np.bool_)):
            value = bool(value)
        elif isinstance(value, (int, float, np.integer, np.floating)):
            value = float(value)
        out.append((str(name), value))
    names = [n for n, _ in out]
    if len(set(names)) != len(names):
        raise MeasurementError(f"a condition is given twice: {sorted(names)}")
    return tuple(sorted(out))


# how a condition is written in a label: argument -> (symbol, scale, unit)
_LABELS = {
    "particle_diameter": ("d", 1e3, "mm"), "cylinder_diameter": ("Dc", 1e3, "mm"),
    "disc_diameter": ("D", 1e3, "mm"), "outlet_diameter": ("Do", 1e3, "mm"),
    "drop_height": ("h", 1e3, "mm"), "lift_speed": ("v", 1e3, "mm/s"), "rpm": ("", 1.0, "rpm"),
}


@dataclass(frozen=True)
class Point:
    """A place where the model is evaluated: one observable of one experiment at given
    conditions (experiment arguments, SI).  ``conditions`` may be given as a dict; it is
    held as a sorted tuple of (name, value) pairs so that a point is hashable."""

    experiment: str
    conditions: tuple
    observable: str

    def __post_init__(self) -> None:
        object.__setattr__(self, "conditions", _canonical_conditions(self.conditions))

    def conditions_dict(self) -> dict:
        return dict(self.conditions)

    def as_point(self) -> "Point":
        """The bare :class:`Point` (a :class:`MeasuredPoint` without its value)."""
        return Point(self.experiment, self.conditions, self.observable)

    def run_key(self) -> tuple:
        """(experiment, conditions): the points with one run_key share one DEM run."""
        return (self.experiment, self.conditions)

    def label(self) -> str:
        """Short human text, e.g. ``"LiftedCylinder d=6 mm Dc=80 mm: angle_fit_deg"``."""
        parts = []
        order = list(_LABELS)   # the usual ones first (d before Dc), then the rest by name
        for name, value in sorted(self.conditions, key=lambda c: (order.index(c[0]) if c[0] in order
                                                                  else len(order), c[0])):
            if name in _LABELS and isinstance(value, float):
                sym, scale, unit = _LABELS[name]
                num = f"{value * scale:.4g}"
                parts.append(f"{sym}={num} {unit}" if sym else f"{num} {unit}")
            else:
                parts.append(f"{name}={value:.4g}" if isinstance(value, float) else f"{name}={value}")
        cond = (" " + " ".join(parts)) if parts else ""
        return f"{self.experiment}{cond}: {self.observable}"


@dataclass(frozen=True)
class MeasuredPoint(Point):
    """A :class:`Point` with its measurement: the mean ``value`` of ``n`` replicates, their
    sample standard deviation ``std`` (ddof = 1; nan only when ``n == 1``), and the ``unit``."""

    value: float
    std: float
    n: int
    unit: str

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.std is None:
            object.__setattr__(self, "std", math.nan)   # a single value of unknown spread

    @property
    def variance_of_mean(self) -> float:
        """std²/n, the variance of the measured mean (0 when n == 1 and the std is unknown)."""
        return 0.0 if math.isnan(self.std) else self.std ** 2 / self.n


def tidy_table(points: Iterable[Point]) -> pd.DataFrame:
    """The tidy table of ``points``: experiment, the condition columns (sorted; empty where a
    point's experiment does not set it), observable, value, std, n, unit.  A bare
    :class:`Point` (a measurement still to be taken) gets value, std and n empty and its
    experiment's unit for the observable: filled in, the row reads back as a measurement."""
    from refdem.experiments import EXPERIMENTS

    points = list(points)
    conds = sorted({name for p in points for name, _ in p.conditions})
    rows = []
    for p in points:
        c = p.conditions_dict()
        measured = isinstance(p, MeasuredPoint)
        rows.append({"experiment": p.experiment, **{k: c.get(k, np.nan) for k in conds},
                     "observable": p.observable,
                     "value": p.value if measured else np.nan, "std": p.std if measured else np.nan,
                     "n": p.n if measured else np.nan,
                     "unit": p.unit if measured else EXPERIMENTS[p.experiment].UNITS[p.observable]})
    return pd.DataFrame(rows, columns=["experiment", *conds, "observable", "value", "std", "n", "unit"])


def points_table(table) -> list:
    """The :class:`Point` of each row of a tidy table (a DataFrame or a CSV path) whose
    ``value``, ``std`` and ``n`` may be empty — a ``next_measurements.csv``, or candidate
    tests written by hand for ``--candidates``.  Each row is validated as a measurement is
    (experiment, condition columns, observable, unit), with placeholders where it has no
    numbers."""
    frame = table if isinstance(table, pd.DataFrame) else pd.read_csv(table)
    frame = frame.copy()
    for col, fill in (("value", 0.0), ("std", 1.0), ("n", 2)):
        frame[col] = frame[col].fillna(fill) if col in frame else fill
    return [q.as_point() for q in Measurements.from_frame(frame)]


class Measurements(Sequence):
    """An immutable, validated sequence of :class:`MeasuredPoint`.

    Build it with :meth:`from_csv` / :meth:`from_frame` (the tidy format of the module
    docstring), :meth:`paper` (the paper's funnel measurement), or from points; write it with
    :meth:`to_frame` / :meth:`to_csv`.
    """

    def __init__(self, points: Iterable[MeasuredPoint]) -> None:
        pts = tuple(points)
        for i, p in enumerate(pts):
            if not isinstance(p, MeasuredPoint):
                raise MeasurementError(f"point {i} is a {type(p).__name__}, not a MeasuredPoint")
            _check_point(p, where=f"point {i}")
        self._points = pts
        self._runs = _validate_runs(pts, [f"point {i}" for i in range(len(pts))])

    # ------------------------------------------------------------------ sequence
    @property
    def points(self) -> tuple[MeasuredPoint, ...]:
        return self._points

    def __len__(self) -> int:
        return len(self._points)

    def __iter__(self) -> Iterator[MeasuredPoint]:
        return iter(self._points)

    def __getitem__(self, i):
        if isinstance(i, slice):
            return Measurements(self._points[i])
        return self._points[i]

    __hash__ = None   # compares by content (below); not meant as a dict key

    def __eq__(self, other) -> bool:
        if not isinstance(other, Measurements) or len(other) != len(self):
            return False
        # nan std compares unequal to itself: compare it as "both missing"
        return all(_same_point(a, b) for a, b in zip(self, other))

    def __repr__(self) -> str:
        return f"Measurements({len(self)} points, {len(self.groups())} runs: {sorted(self.experiments)})"

    # ------------------------------------------------------------------ arrays
    @property
    def values(self) -> np.ndarray:
        return np.array([p.value for p in self._points], float)

    @property
    def stds(self) -> np.ndarray:
        return np.array([p.std for p in self._points], float)

    @property
    def ns(self) -> np.ndarray:
        return np.array([p.n for p in self._points], int)

    @property
    def variance_of_mean(self) -> np.ndarray:
        """std²/n per point: the variance of each measured mean.  A single value of unknown
        spread (n == 1, std nan) contributes 0 — its uncertainty is then only the model's
        seed-to-seed part τ²/m of σ² = std²/n + τ²/m; give a std with it (an instrument's
        or a repeatability figure) where one is known."""
        return np.array([p.variance_of_mean for p in self._points], float)

    @property
    def experiments(self) -> set[str]:
        return {p.experiment for p in self._points}

    # ------------------------------------------------------------------ structure
    def groups(self) -> list[tuple[str, dict, list[int]]]:
        """(experiment, conditions, point indices) per DEM run: the points that share one
        experiment and one set of conditions are observables of the same run.  In the order
        of first appearance."""
        order: dict[str, list[int]] = {}
        for i, run in enumerate(self._runs):
            order.setdefault(run, []).append(i)
        return [(self._points[idx[0]].experiment, self._points[idx[0]].conditions_dict(), idx)
                for idx in order.values()]

    def subset(self, experiments=None) -> "Measurements":
        """The points of the named experiments (a name or a collection of names; None: all)."""
        if experiments is None:
            return Measurements(self._points)
        names = {experiments} if isinstance(experiments, str) else set(experiments)
        from refdem.experiments import EXPERIMENTS

        unknown = sorted(names - set(EXPERIMENTS))
        if unknown:
            raise UnknownExperimentError(
                f"subset: unknown experiment {unknown}; registered: {sorted(EXPERIMENTS)}")
        return Measurements(p for p in self._points if p.experiment in names)

    def points_only(self) -> tuple[Point, ...]:
        """The bare points (where the model is evaluated), in order."""
        return tuple(p.as_point() for p in self._points)

    # ------------------------------------------------------------------ tidy tables
    def to_frame(self) -> pd.DataFrame:
        """The tidy table (:func:`tidy_table`)."""
        return tidy_table(self._points)

    def to_csv(self, path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        # repr-exact floats, so a round trip gives the same numbers (and the same run keys)
        self.to_frame().to_csv(path, index=False, float_format=_exact_float)
        return path

    @classmethod
    def from_frame(cls, df: pd.DataFrame, *, first_line: int = 0) -> "Measurements":
        """Validate a tidy DataFrame (see the module docstring).  ``first_line``: the number
        of the first data row in the messages (the CSV's line 2 for :meth:`from_csv`)."""
        if not isinstance(df, pd.DataFrame):
            raise MeasurementError(f"from_frame needs a pandas DataFrame, got {type(df).__name__}")
        missing = [c for c in REQUIRED_COLUMNS if c not in df.columns]
        if missing:
            raise MissingColumnError(
                f"measurement table lacks column(s) {missing}; the tidy format has "
                f"{list(REQUIRED_COLUMNS[:2])} + one column per condition + "
                "['value', 'std', 'n', 'unit'] (std may be left out only if every n is 1)")
        cond_cols = [c for c in df.columns if c not in RESERVED_COLUMNS]
        points, where = [], []
        for i, (_, row) in enumerate(df.iterrows()):
            at = f"row {i + first_line}" if first_line else f"row {i}"
            points.append(_row_to_point(row, cond_cols, at))
            where.append(at)
        out = cls.__new__(cls)
        out._points = tuple(points)
        out._runs = _validate_runs(out._points, where)
        return out

    @classmethod
    def from_csv(cls, path) -> "Measurements":
        """Read a tidy CSV (see the module docstring); rows are named by their CSV line."""
        path = Path(path)
        if not path.is_file():
            raise FileNotFoundError(f"no measurement file {str(path)!r}")
        # names and units as text: a unit column of "1"s must not become the number 1.0
        df = pd.read_csv(path, skipinitialspace=True,
                         dtype={"experiment": str, "observable": str, "unit": str})
        try:
            return cls.from_frame(df, first_line=2)
        except MeasurementError as e:
            raise type(e)(f"{path.name}: {e}") from None

    @classmethod
    def from_replicates(cls, points, replicates) -> "Measurements":
        """Measurements from replicate values: ``replicates`` (m, n_points), row r = replicate r
        of every point (e.g. DEM runs at m seeds: synthetic data for a test).  Each point gets
        the mean, the sample std (ddof = 1; nan when m == 1), n = m and its experiment's unit."""
        from refdem.experiments import EXPERIMENTS

        pts = [p.as_point() if isinstance(p, Point) else p for p in points]
        r = np.asarray(replicates, float)
        if r.ndim != 2 or r.shape[1] != len(pts) or r.shape[0] < 1:
            raise MeasurementError(
                f"from_replicates needs replicates of shape (m ≥ 1, {len(pts)} points), got {r.shape}")
        m = r.shape[0]
        std = r.std(axis=0, ddof=1) if m > 1 else np.full(len(pts), np.nan)
        out = []
        for j, p in enumerate(pts):
            unit = getattr(_experiment_class(p.experiment, f"point {j}"), "UNITS", {}).get(p.observable, "")
            out.append(MeasuredPoint(p.experiment, p.conditions, p.observable, float(r[:, j].mean()),
                                     float(std[j]), m, unit))
        return cls(out)

    @classmethod
    def paper(cls, *, particle_diameter: float = 0.006, replicate_std: float | None = None) -> "Measurements":
        """The paper's measured funnel angle of repose, 36.99° (§2.1 (3), Eq. 1: θ =
        arctan(2H/D), D = the 130 mm sump; the mean of five repeats), shipped as
        ``refdem/diagnosis/data/paper_funnel.csv`` (its source and reading in the sidecar
        ``paper_funnel.meta.json``).

        The paper prints no spread of the five repeats, so the file holds the mean as one
        value of unknown spread (n = 1, std empty).  ``replicate_std`` (deg): an assumed sample
        std of the five — the point then has n = 5 and that std.  The measurement is of the
        sieved field soil; the paper compares it with its monodisperse DEM runs at each of
        0.75–10 mm.  The file evaluates it at ``particle_diameter`` = 6 mm (the size the
        paper's optimum fits best, 0.7 % error after normalisation, §3.3.3); give another
        diameter (m) to evaluate it at another size.
        """
        m = cls.from_csv(_DATA / "paper_funnel.csv")
        p = m[0]
        cond = {**p.conditions_dict(), "particle_diameter": float(particle_diameter)}
        std, n = p.std, p.n
        if replicate_std is not None:
            std, n = float(replicate_std), 5
        return cls([MeasuredPoint(p.experiment, cond, p.observable, p.value, std, n, p.unit)])


# --------------------------------------------------------------------------- validation
def _experiment_class(name, where: str):
    from refdem.experiments import EXPERIMENTS

    if not isinstance(name, str) or name not in EXPERIMENTS:
        raise UnknownExperimentError(
            f"{where}: unknown experiment {name!r}; registered: {sorted(EXPERIMENTS)} "
            "(refdem.experiments.register_experiment adds one)")
    return EXPERIMENTS[name]


def condition_arguments(cls) -> list[str]:
    """The arguments of an experiment class that a measurement may set as conditions."""
    return [f.name for f in dataclasses.fields(cls) if f.init and f.name not in MODEL_ARGUMENTS]


def _check_point(p: MeasuredPoint, where: str) -> None:
    cls = _experiment_class(p.experiment, where)
    valid = condition_arguments(cls)
    for name, _ in p.conditions:
        if name in MODEL_ARGUMENTS:
            raise UnknownArgumentError(
                f"{where}: {name!r} is set by the model under test (ModelSpec), not by a measurement; "
                f"{p.experiment}'s condition arguments: {valid}")
        if name not in valid:
            raise UnknownArgumentError(
                f"{where}: {p.experiment} has no argument {name!r}; its condition arguments: {valid}")
    units = getattr(cls, "UNITS", {})
    if p.observable not in units:
        raise UnknownObservableError(
            f"{where}: {p.experiment} has no observable {p.observable!r}; valid: {sorted(units)}")
    if p.unit != units[p.observable]:
        raise UnitMismatchError(
            f"{where}: {p.experiment}.{p.observable} is in {units[p.observable]!r}, the row says "
            f"{p.unit!r}; convert the value and write unit {units[p.observable]!r}")
    if isinstance(p.value, bool) or not isinstance(p.value, (int, float)) or not math.isfinite(p.value):
        raise InvalidValueError(f"{where}: value must be a finite number, got {p.value!r}")
    if isinstance(p.n, bool) or not isinstance(p.n, (int, np.integer)) or p.n < 1:
        raise ReplicateCountError(
            f"{where}: n (the number of replicates) must be a whole number ≥ 1, got {p.n!r}")
    s = p.std
    if isinstance(s, bool) or not isinstance(s, (int, float)) or math.isinf(s):
        raise InvalidStdError(f"{where}: std must be a finite number ≥ 0 (or empty when n == 1), got {s!r}")
    if math.isnan(s) and p.n > 1:
        raise InvalidStdError(
            f"{where}: std is missing but n = {p.n}: give the sample std of the {p.n} replicates "
            "(an empty std is allowed only for a single value, n = 1)")
    if s < 0:
        raise InvalidStdError(f"{where}: std must be ≥ 0 (a sample standard deviation), got {s}")


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v)) or (isinstance(v, str) and not v.strip())


def _number(v):
    """A numeric cell as float; a text cell that reads as a number as float; other text as is."""
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, float, np.integer, np.floating)):
        return float(v)
    if isinstance(v, str):
        t = v.strip()
        try:
            return float(t)
        except ValueError:
            return t
    return v


def _row_to_point(row, cond_cols, at: str) -> MeasuredPoint:
    exp = row["experiment"]
    exp = exp.strip() if isinstance(exp, str) else exp
    cls = _experiment_class(exp, at)
    valid = condition_arguments(cls)
    conditions = {}
    for c in cond_cols:
        v = row[c]
        if _missing(v):
            continue  # not set for this experiment: its default applies
        if c in MODEL_ARGUMENTS:
            raise UnknownArgumentError(
                f"{at}: column {c!r} is set by the model under test (ModelSpec), not by a measurement; "
                f"{exp}'s condition arguments: {valid}")
        if c not in valid:
            raise UnknownArgumentError(
                f"{at}: {exp} has no argument {c!r} (column {c!r} is set on this row); "
                f"its condition arguments: {valid} — leave the cell empty for a {exp} row")
        conditions[c] = _number(v)
    obs = row["observable"]
    obs = obs.strip() if isinstance(obs, str) else obs
    unit = row["unit"]
    unit = "" if _missing(unit) else str(unit).strip()
    if _missing(row["value"]):
        raise InvalidValueError(f"{at}: value is missing (the mean of the replicates)")
    value = _number(row["value"])
    if not isinstance(value, float):
        raise InvalidValueError(f"{at}: value must be a finite number, got {row['value']!r}")
    n_raw = _number(row["n"]) if not _missing(row["n"]) else None
    if not isinstance(n_raw, float) or not n_raw.is_integer():
        raise ReplicateCountError(
            f"{at}: n (the number of replicates) must be a whole number ≥ 1, got {row['n']!r}")
    std_raw = row["std"] if "std" in row.index else math.nan
    std = math.nan if _missing(std_raw) else _number(std_raw)
    if isinstance(std, str):
        raise InvalidStdError(f"{at}: std must be a number ≥ 0 (or empty when n == 1), got {std!r}")
    p = MeasuredPoint(exp, conditions, obs, value, float(std), int(n_raw), unit)
    _check_point(p, at)
    return p


def _validate_runs(points, where) -> tuple[str, ...]:
    """Per point, the identity of its DEM run: the experiment's resolved arguments (defaults
    filled in), so that a condition given at its default value and the same condition left
    empty are one run.  Each distinct (experiment, conditions) is handed to the experiment's
    constructor once (an impossible condition fails here); two rows measuring one observable
    of one run are a :class:`DuplicateMeasurementError`."""
    from refdem.experiments import EXPERIMENTS
    from refdem.serialize import content_key

    resolved: dict[tuple, str] = {}
    runs = []
    seen: dict[tuple, tuple[str, MeasuredPoint]] = {}
    for p, at in zip(points, where):
        rk = p.run_key()
        if rk not in resolved:
            cls = EXPERIMENTS[p.experiment]
            try:
                exp = cls(**p.conditions_dict())
            except (InvalidParameterError, TypeError, ValueError) as e:
                raise InvalidConditionError(
                    f"{at}: {p.experiment} refuses the conditions {p.conditions_dict()}: {e}") from None
            skip = set(MODEL_ARGUMENTS) | set(getattr(cls, "NOT_IN_KEY", ()))
            resolved[rk] = content_key({"experiment": p.experiment,
                                        "arguments": {k: v for k, v in exp.arguments().items() if k not in skip}})
        run = resolved[rk]
        runs.append(run)
        k = (run, p.observable)
        if k in seen:
            first_at, first = seen[k]
            same = "" if first.conditions == p.conditions else \
                f" (conditions {first.conditions_dict()} and {p.conditions_dict()} are one run: the experiment's defaults fill the rest)"
            raise DuplicateMeasurementError(
                f"{at} repeats {first_at}: {p.label()} is measured twice{same}; give one row per point "
                "(the mean of all replicates, their sample std and their total n)")
        seen[k] = (at, p)
    return tuple(runs)


def _same_point(a: MeasuredPoint, b: MeasuredPoint) -> bool:
    same_std = (math.isnan(a.std) and math.isnan(b.std)) or a.std == b.std
    return (a.experiment, a.conditions, a.observable, a.value, a.n, a.unit) == \
        (b.experiment, b.conditions, b.observable, b.value, b.n, b.unit) and same_std


def _exact_float(x) -> str:  # pandas passes floats one by one with float_format as a callable
    return repr(float(x))


__all__ = ["Point", "MeasuredPoint", "Measurements", "tidy_table", "MeasurementError", "MissingColumnError",
           "UnknownExperimentError", "UnknownArgumentError", "InvalidConditionError",
           "UnknownObservableError", "UnitMismatchError", "InvalidValueError", "ReplicateCountError",
           "InvalidStdError", "DuplicateMeasurementError", "RESERVED_COLUMNS", "MODEL_ARGUMENTS",
           "condition_arguments"]
