"""refdoe: design of experiments and response-surface analysis (usable without refdem).

Modules, one job each:

* :mod:`refdoe.factors` — factors, coded <-> actual levels;
* :mod:`refdoe.designs` — Plackett–Burman, 2-level full/fractional factorial, Box–Behnken,
  central composite; centre points, replicates, randomised run order;
* :mod:`refdoe.screening` — effects, sums of squares, % contributions, dummy-factor tests;
* :mod:`refdoe.steepest` — path of steepest ascent/descent;
* :mod:`refdoe.rsm`, :mod:`refdoe.polynomial`, :mod:`refdoe.anova` — polynomial models on
  statsmodels, coded and actual coefficients, ANOVA with lack of fit, fit statistics;
* :mod:`refdoe.desirability`, :mod:`refdoe.od`, :mod:`refdoe.optimize` — several
  responses: Derringer–Suich, the paper's OD, bounded multi-start optimisation;
* :mod:`refdoe.data` — its reader of the paper's tables in ``validation_data/`` (refdem has
  its own, :mod:`refdem.validation_data`);
* :mod:`refdoe.reproduce` — the reproduction of the black-soil paper from its tables.
"""
from refdoe.data import list_tables, load_table
from refdoe.factors import Factor

__all__ = ["load_table", "list_tables", "Factor"]
