"""The validation table: rows per car with a measured speed, summary rows, the JSON contract."""

import json

import pytest

from crashrecon.cli import main
from crashrecon.validate import paper_entry, summary

from conftest import scenario_dict
from test_cli_errors import to_toml


def test_validate_writes_rows_and_summary(tmp_path, capsys):
    d = scenario_dict()
    d["vehicle"][0]["measured_speed_kmh"] = 50.0
    d["vehicle"][1]["measured_speed_kmh"] = 20.0
    scn = tmp_path / "rear.toml"
    scn.write_text(to_toml(d))
    nomeas = tmp_path / "nomeas.toml"
    nomeas.write_text(to_toml(scenario_dict()))
    js, md = tmp_path / "v.json", tmp_path / "v.md"
    rc = main(["validate", str(scn), str(nomeas), "--method", "forward", "--json", str(js), "--markdown", str(md),
               "--quiet"])
    assert rc == 0
    doc = json.loads(js.read_text())
    assert [r["vehicle"] for r in doc["rows"]] == ["A", "B"]
    for r in doc["rows"]:
        assert {"scenario", "vehicle", "measured_speed_kmh", "reconstructed_speed_kmh", "converged",
                "second_impact_error_m"} <= set(r)
        assert r["abs_error_kmh"] == pytest.approx(abs(r["reconstructed_speed_kmh"] - r["measured_speed_kmh"]), abs=0.011)
    errs = [r["abs_error_kmh"] for r in doc["rows"]]
    assert doc["summary"]["mean_abs_error_kmh"] == pytest.approx(sum(errs) / 2, abs=0.01)
    assert doc["summary"]["max_abs_error_kmh"] == pytest.approx(max(errs), abs=0.01)
    assert doc["skipped"] == [str(nomeas)]
    text = md.read_text()
    assert "| scenario | car |" in text and "| test | A |" in text and "mean absolute error" in text


def test_summary_counts_within_ten_percent():
    rows = [{"scenario": "s", "vehicle": "A", "abs_error_kmh": 2.0, "rel_error_pct": 5.0, "converged": True,
             "second_impact_error_m": 0.3},
            {"scenario": "s", "vehicle": "B", "abs_error_kmh": 6.0, "rel_error_pct": 20.0, "converged": True,
             "second_impact_error_m": 0.3}]
    s = summary(rows)
    assert s["mean_abs_error_kmh"] == 4.0 and s["max_abs_error_kmh"] == 6.0 and s["within_10_pct"] == 1
    assert s["second_impact_error_m"] == [0.3, 0.3]


def test_paper_numbers_cover_the_second_reading_of_t2():
    assert paper_entry("JARI T2 (Y_su of A read as 4.02)") == paper_entry("JARI T2")
    assert paper_entry("JARI T3")[0] == {"A": 47.0, "B": 21.0}
    assert paper_entry("something else") is None
