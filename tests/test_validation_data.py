"""refdem's loader of validation_data/ (moved from refdoe, issue 15 item 7), and the paper's
values in refdem.paper against the tables transcribed from the paper."""
import json

import pytest

from refdem import paper
from refdem.validation_data import data_dir, list_tables, load_table


def test_every_table_loads_with_its_metadata():
    names = list_tables()
    assert {"paper/table5", "paper/reported_values", "paper/test_setup"} <= set(names)
    assert any(n.startswith("chung_ooi_2011/") for n in names)
    for name in names:
        t = load_table(name)
        assert not t.data.empty, name
        for k in ("source", "table", "units", "notes"):
            assert t.meta[k], (name, k)
        assert json.loads((data_dir() / f"{name}.meta.json").read_text()) == t.meta


def test_bad_names_and_folders_say_what_is_valid(monkeypatch, tmp_path):
    with pytest.raises(KeyError, match="paper/table5"):
        load_table("paper/no_such_table")
    monkeypatch.setenv("REFDEM_VALIDATION_DATA", str(tmp_path / "missing"))
    with pytest.raises(FileNotFoundError, match="not a folder"):
        data_dir()
    (tmp_path / "g").mkdir()
    (tmp_path / "g" / "t.csv").write_text("a\n1\n")
    monkeypatch.setenv("REFDEM_VALIDATION_DATA", str(tmp_path))
    with pytest.raises(FileNotFoundError, match="no metadata"):
        load_table("g/t")


def _reported(quantity_start: str, table="paper/reported_values") -> float:
    d = load_table(table, dtype=str).data
    row = d[d["quantity"].str.startswith(quantity_start)]
    assert len(row) == 1, quantity_start
    return float(row["value"].iloc[0].replace(",", ""))


def test_the_papers_values_are_the_transcribed_ones():
    """refdem.paper defines each value once; here each is compared with the table transcribed
    from the paper (validation_data/paper), so a typo in either shows."""
    assert paper.SOIL_SOIL_STATIC_FRICTION == _reported("optimum soil–soil static friction")
    assert paper.SOIL_SOIL_ROLLING_FRICTION == _reported("optimum soil–soil rolling friction")
    assert paper.SOIL_STEEL_ROLLING_FRICTION == _reported("optimum soil–steel rolling friction")
    setup = "paper/test_setup"
    assert paper.OUTLET_DIAMETER == _reported("funnel outlet inner diameter", setup) / 1e3
    assert paper.DISC_DIAMETER == _reported("cylindrical sump diameter", setup) / 1e3
    assert paper.DROP_HEIGHT == _reported("distance funnel outlet to sump", setup) / 1e3
    assert paper.DT_FRACTION == _reported("fixed time step", setup) / 100
    for d_mm, rate in paper.GENERATION_RATES.items():
        assert rate == _reported(f"generation rate {d_mm:g} mm", setup)
