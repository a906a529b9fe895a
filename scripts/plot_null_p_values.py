"""docs/diagnosis/p_values.png: the negative controls' lack-of-fit p-values against the uniform.

    python scripts/plot_null_p_values.py [--out docs/diagnosis/p_values.png]

One line per design, from the shipped rows (docs/diagnosis/): the stand-ins' 60 draws with the
model's seeds fixed and drawn per draw, and per draw judged at three fresh seeds; the DEM
lifted cylinder's 20 draws fixed and per draw, and per draw judged at nine fresh seeds.  Drawn
by :func:`refdem.diagnosis.plots.p_value_ecdf` (the 95 % DKW band of each sample size).
"""
from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from refdem.diagnosis.plots import p_value_ecdf

DOCS = Path(__file__).resolve().parents[1] / "docs" / "diagnosis"


def _null(path, column="p0", case="negative control"):
    d = pd.read_csv(DOCS / path)
    return d[d.case == case][column] if "case" in d else d[column]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default=str(DOCS / "p_values.png"))
    a = ap.parse_args(argv)
    lc = "negative control, lifted cylinder"
    samples = {
        "stand-ins, model seeds fixed": _null("study_standin/runs.csv"),
        "stand-ins, per draw": _null("study_standin_per_draw/runs.csv"),
        "stand-ins, per draw, at 3 fresh seeds": _null("study_standin_per_draw/runs.csv", "p0_fresh"),
        "DEM lifted cylinder, fixed": _null("study_dem/runs.csv", case=lc),
        "DEM lifted cylinder, per draw": _null("study_dem_per_draw/runs.csv", case=lc),
        "DEM lifted cylinder, per draw, at 9 fresh seeds":
            _null("study_dem_fresh/per_draw_seeds_nine_fresh.csv", "p_fresh"),
    }
    p_value_ecdf(samples, a.out, title="lack-of-fit p-values of the negative controls")
    print(a.out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
