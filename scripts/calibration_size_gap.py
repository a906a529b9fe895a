"""The 10 mm − 6 mm funnel-angle gap of the shipped DEM calibration, measured three ways.

    python scripts/calibration_size_gap.py [docs/calibrate_dem/runs.sqlite]

Eq. 1 takes the pile height as max(z + r), so the top grain's radius adds about atan(2r/D)
to the angle, more at 10 mm than at 6 mm.  Every funnel run in the store keeps `pile_height`
and the fitted flank angle `angle_fit_deg`, so each stage's runs can be measured again
without that radius, atan((H - r)/(D/2)), and by the flank fit, without computing a run.
Prints the mean per stage and size (docs/calibrate.md, "Is it the measurement").
"""
from __future__ import annotations

import json
import math
import sqlite3
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def measures(store: Path) -> dict:
    """(stage, particle diameter) -> array of (Eq. 1, without the top radius, flank fit) in °."""
    # read-only and immutable: opening the WAL store normally would rewrite the tracked file
    con = sqlite3.connect(f"file:{store}?mode=ro&immutable=1", uri=True)
    rows = con.execute("SELECT r.arguments, r.observables, c.campaign FROM runs r "
                       "JOIN campaign_runs c ON c.key = r.key WHERE r.state = 'done'").fetchall()
    con.close()
    out = defaultdict(list)
    for args, obs, campaign in rows:
        a, v = json.loads(args), json.loads(obs)["values"]
        d, half = a["particle_diameter"], a["disc_diameter"] / 2
        fit = v["angle_fit_deg"]
        out[(campaign.split("/")[1], d)].append((
            math.degrees(math.atan(v["pile_height"] / half)),
            math.degrees(math.atan((v["pile_height"] - d / 2) / half)),
            fit if isinstance(fit, float) else math.nan))    # a fit with too few bins is stored as NaN
    return {k: np.array(x) for k, x in out.items()}


def main(store: Path) -> None:
    m = measures(store)
    print("| stage | runs per size | size | Eq. 1, max(z + r) | without the top grain's radius | fitted flank |")
    print("|---|---|---|---|---|---|")
    for stage in sorted({s for s, _ in m}):
        if (stage, 0.01) not in m or (stage, 0.006) not in m:
            continue
        big, small = np.nanmean(m[(stage, 0.01)], 0), np.nanmean(m[(stage, 0.006)], 0)
        n = f"{len(m[(stage, 0.01)])} / {len(m[(stage, 0.006)])}"
        for label, row in (("10 mm", big), ("6 mm", small), ("10 − 6 mm", big - small)):
            print(f"| {stage} | {n} | {label} | " + " | ".join(f"{x:.2f}°" for x in row) + " |")


if __name__ == "__main__":
    main(Path(sys.argv[1]) if len(sys.argv) > 1 else ROOT / "docs" / "calibrate_dem" / "runs.sqlite")
