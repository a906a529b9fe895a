"""The paper reproduction runs, writes well-formed outputs, and the cells it checks agree with
an independent recomputation from the paper's tables (plain numpy / statsmodels in this file)."""
from pathlib import Path

import pandas as pd
import pytest
import statsmodels.formula.api as smf

from refdoe.checks import COLUMNS
from refdoe.reproduce import reproduce_paper


@pytest.fixture(scope="module")
def out(tmp_path_factory):
    d = tmp_path_factory.mktemp("repro")
    report = reproduce_paper(d)
    return d, report


def test_outputs_exist(out):
    d, report = out
    assert report == d / "report.md" and report.is_file()
    text = report.read_text(encoding="utf-8")
    assert text.startswith("# ")
    import re
    figs = re.findall(r"!\[[^\]]*\]\(([^)]+)\)", text)
    assert len(figs) >= 3
    for f in figs:
        data = (d / f).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_checks_csv_structure(out):
    d, _ = out
    c = pd.read_csv(d / "checks.csv", dtype={"published": str, "row": str})
    assert list(c.columns) == COLUMNS
    assert len(c) > 50
    assert set(c["status"]) <= {"match", "mismatch"}
    assert c["published"].notna().all() and c["table"].notna().all()
    for t in ["table4", "table6", "table7", "eq16", "s3.3.1", "s3.3.3_errors"]:
        assert (c["table"] == t).any(), t
    assert not c.duplicated(["table", "row", "column"]).any()


# ---- a few cells recomputed here, independently of refdoe (plain numpy / statsmodels) ----
# The paper's own tables are read with pandas directly; the rounding rule is the one the
# report states (a printed number stands for anything within half a unit of its last digit).
PAPER = Path(__file__).resolve().parents[2] / "validation_data" / "paper"


def _half_unit(printed: str) -> float:
    return 0.5 * 10.0 ** -len(printed.partition(".")[2])


def _table4_contributions() -> dict:
    """Table 4 from Table 3 (Plackett–Burman): effect_j = mean(y | +1) − mean(y | −1) over the
    12 factorial runs, SS_j = N effect_j² / 4 (N = 12), contribution = SS_j / total SS of all
    13 runs (centre point included) × 100 %."""
    t = pd.read_csv(PAPER / "table3.csv")
    cols = list("ABCDEF")
    fact = t[(t[cols + ["V1", "V2", "V3", "V4", "V5"]] != 0).any(axis=1)]
    out = {}
    for size in ["0.75mm", "2mm", "4mm", "6mm", "8mm", "10mm"]:
        y, y_all = fact[f"angle_{size}"].to_numpy(), t[f"angle_{size}"].to_numpy()
        total = ((y_all - y_all.mean()) ** 2).sum()
        for c in cols:
            x = fact[c].to_numpy()
            effect = y[x > 0].mean() - y[x < 0].mean()
            out[(c, f"contribution_pct_{size}")] = len(y) * effect**2 / 4 / total * 100
    return out


def _eq16_fit():
    """Eq. 16: the full quadratic in the actual B, C, F (centre = Table 5 level 4, half-range =
    the Table 5 step) fitted by OLS to the printed OD of Table 6."""
    t = pd.read_csv(PAPER / "table6.csv")
    d = pd.DataFrame({"B": 1.25 + 0.35 * t["B"], "C": 0.37 + 0.12 * t["C"],
                      "F": 0.29 + 0.08 * t["F"], "OD": t["OD"]})
    return smf.ols("OD ~ B + C + F + B:C + B:F + C:F + I(B**2) + I(C**2) + I(F**2)", d).fit()


def _row(c, table, row, column):
    hit = c[(c["table"] == table) & (c["row"] == row) & (c["column"] == column)]
    assert len(hit) == 1, (table, row, column)
    return hit.iloc[0]


def _check_cell(r, independent):
    # refdoe and the plain recomputation agree to the 12 significant digits checks.csv is
    # written with: measured 3.8e-12 relative (table4), 2.1e-12 (eq16), 3.6e-12 (table7 Model).
    assert r["computed"] == pytest.approx(independent, rel=5e-11), r.to_dict()
    expected = "match" if abs(independent - float(r["published"])) <= _half_unit(r["published"]) \
        else "mismatch"
    assert r["status"] == expected, r.to_dict()


def test_table4_cells_against_an_independent_recomputation(out):
    d, _ = out
    c = pd.read_csv(d / "checks.csv", dtype={"published": str, "row": str})
    mine = _table4_contributions()
    for (param, column), value in mine.items():
        _check_cell(_row(c, "table4", param, column), value)
    # the recomputation finds real disagreements, e.g. A at 10 mm: printed 0.28, recomputed 0.53
    assert abs(mine[("A", "contribution_pct_10mm")] - 0.28) > 0.2
    assert _row(c, "table4", "A", "contribution_pct_10mm")["status"] == "mismatch"


def test_eq16_and_table7_model_against_an_independent_fit(out):
    d, _ = out
    c = pd.read_csv(d / "checks.csv", dtype={"published": str, "row": str})
    fit = _eq16_fit()
    names = {"Intercept": "Intercept", "B": "B", "C": "C", "F": "F", "BC": "B:C", "BF": "B:F",
             "CF": "C:F", "B^2": "I(B ** 2)", "C^2": "I(C ** 2)", "F^2": "I(F ** 2)"}
    eq16 = c[c["table"] == "eq16"]
    assert len(eq16) == len(names)
    for _, r in eq16.iterrows():
        term = r["row"].split(" (printed")[0]
        _check_cell(r, fit.params[names[term]])
    _check_cell(_row(c, "table7", "Model", "f_value"), fit.fvalue)          # printed 204.79
    # Table 7 prints the model mean square (0.1355) in the quadratic_sum column and vice versa
    _check_cell(_row(c, "table7", "Model", "mean_square"), fit.ess / fit.df_model)


def test_report_names_every_mismatch_table(out):
    d, report = out
    c = pd.read_csv(d / "checks.csv", dtype={"published": str, "row": str})
    text = report.read_text(encoding="utf-8")
    for t in c.loc[c["status"] == "mismatch", "table"].unique():
        assert f"| {t} |" in text


def test_cli_calls_the_reproduction(tmp_path):
    cli = pytest.importorskip("refdem.app.cli")
    assert cli.main(["reproduce-paper", "--out", str(tmp_path)]) == 0
    assert (tmp_path / "checks.csv").is_file() and (tmp_path / "report.md").is_file()
