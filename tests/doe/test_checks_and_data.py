"""Rounding-aware comparison, and the transcribed tables of the paper."""
import json

import numpy as np
import pytest

from refdoe.checks import check, compare, decimals, tolerance
from refdoe.data import data_dir, list_tables, load_table


def test_decimals_and_tolerance():
    assert decimals("0.8450") == 4 and decimals("2") == 0 and decimals("-6.54") == 2
    assert tolerance("14.4") == pytest.approx(0.05)
    assert compare("0.8450", 0.84504)[1] == "match"
    assert compare("0.8450", 0.8456)[1] == "mismatch"
    assert compare("29.52", 29.5176)[1] == "match"
    assert compare("14.90", 14.9082)[1] == "mismatch"
    assert compare("<0.0001", 7e-6)[1] == "match"
    assert compare("<0.0001", 2e-4)[1] == "mismatch"
    assert compare("9", 9.0)[1] == "match" and compare("9", 10.0)[1] == "mismatch"
    c = check("t", "r", "c", "1.22", 1.2193)
    assert c["difference"] == pytest.approx(-0.0007) and c["status"] == "match"


PAPER = ["table1", "table2", "table3", "table4", "table5", "table6", "table7",
         "angle_of_repose", "sieve_fractions", "errors_normalisation", "reported_values", "eq16"]


@pytest.mark.parametrize("name", PAPER)
def test_paper_tables_load_with_metadata(name):
    t = load_table(f"paper/{name}")
    assert not t.data.empty
    for k in ("source", "table", "units", "notes"):
        assert t.meta[k]
    assert "Black Soil" in t.source
    raw = json.loads((data_dir() / "paper" / f"{name}.meta.json").read_text())
    assert raw == t.meta


def test_paper_table_shapes_and_printed_cells():
    assert f"paper/table3" in list_tables()
    t3 = load_table("paper/table3").data
    assert t3.shape == (13, 18)
    fac = t3.drop(columns=[c for c in t3 if c.startswith("angle")] + ["run"]).to_numpy()
    assert (fac[1] == 0).all()                     # run 2 is the centre point
    t6 = load_table("paper/table6", dtype=str).data
    assert t6.shape == (15, 11) and t6.loc[8, "OD"] == "0.512" and t6.loc[14, "angle_4mm"] == "38.055"
    t7 = load_table("paper/table7", dtype=str).data
    assert t7.loc[1, "mean_square"] == "0.8450" and t7.loc[0, "p_value"] == "<0.0001"
    assert t7.loc[10, "f_value"] == ""
    sv = load_table("paper/sieve_fractions").data
    assert len(sv) == 7 and sv["mass_percent"].sum() == pytest.approx(100.7)
    ang = load_table("paper/angle_of_repose").data
    assert ang["value"].tolist() == [36.99, 36.95]


@pytest.mark.parametrize("name", PAPER + ["test_setup"])
def test_units_name_every_column(name):
    t = load_table(f"paper/{name}")
    assert set(t.units) == set(t.data.columns)
    assert isinstance(t.meta["notes"], str) and len(t.meta["notes"]) > 20
