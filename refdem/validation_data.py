"""The loader of the repository's published data (``validation_data/``): what refdem's
validation tests, benchmark cases and studies compare against.

Layout: ``validation_data/<group>/<name>.csv`` with a sidecar
``validation_data/<group>/<name>.meta.json`` holding at least ``source`` (full citation),
``table`` (which table/figure/section of the source), ``units`` (column -> unit string) and
``notes``.  A table is named ``"<group>/<name>"``, e.g. ``"paper/table5"`` or
``"chung_ooi_2011/test1"``.

The folder is found from the environment variable ``REFDEM_VALIDATION_DATA`` or, failing
that, by walking up from the loader's file (the repository checkout, installed editable).

One implementation serves both packages: ``refdoe`` (the design-of-experiments package
beside refdem, which must stay usable without refdem) reads the paper's tables it
reproduces with it, and refdem — which depends on refdoe — uses it through this module, so
refdem's code names its own loader and the reading rules exist once.
"""
from __future__ import annotations

from refdoe.data import Table, data_dir, list_tables, load_table

__all__ = ["Table", "data_dir", "list_tables", "load_table"]
