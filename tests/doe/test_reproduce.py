"""The paper reproduction runs and writes well-formed outputs (structure, not answers)."""
import math

import pandas as pd
import pytest

from refdoe.checks import COLUMNS, compare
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
    # status and difference are what the published rounding rule gives
    for _, r in c.iterrows():
        diff, status = compare(r["published"], r["computed"])
        assert status == r["status"], r.to_dict()
        if not r["published"].startswith("<") and not math.isnan(diff):
            assert r["difference"] == pytest.approx(r["computed"] - float(r["published"]),
                                                    abs=1e-9 * max(1.0, abs(r["computed"])))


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
