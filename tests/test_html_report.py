"""The report to hand over: one self-contained page whose numbers are the JSON's."""

import json
import os
import re

from crashrecon.cli import main

from conftest import SCENARIOS, Page


def lookup(doc, key):
    node = doc
    for part in key.split("."):
        node = node[int(part)] if isinstance(node, list) else node[part]
    return node


def check_page(page_path, json_path):
    page = Page()
    page.feed(page_path.read_text())
    doc = json.loads(json_path.read_text())
    assert not page.links  # nothing to fetch: it reads offline
    assert any(s.startswith("data:image/png;base64,") for s in page.images)
    assert any(s.startswith("data:image/gif;base64,") for s in page.images)
    assert page.values
    for key, text in page.values.items():
        if key.endswith(("speed_interval_kmh", ".center")) or key == "verdict":
            continue
        if key == "tolerance":
            t = doc["tolerance"]
            assert text.startswith(f"Tolerance: {t['x']:g} m, {t['y']:g} m, {t['heading_deg']:g} deg")
            continue
        if key.endswith("energy_dissipated_kj"):
            want = lookup(doc, key.replace("_kj", "_j")) / 1000.0
        else:
            want = lookup(doc, key)
        if want is None:
            assert text == "-"
            continue
        digits = len(text.split(".")[1]) if "." in text else 0
        assert float(text) == round(want, digits) or abs(float(text) - want) <= 0.5 * 10 ** -digits + 1e-9, key
    # speeds to 0.1 km/h, as in the terminal report
    for vid, v in doc["vehicles"].items():
        assert page.values[f"vehicles.{vid}.pre_impact_speed_kmh"] == f"{v['pre_impact_speed_kmh']:.1f}"
    return page, doc


def test_a_simulation_report_holds_the_jsons_numbers(tmp_path):
    scn = os.path.join(SCENARIOS, "jari_t3.toml")
    rc = main(["simulate", scn, "--speed", "A=49.7", "--speed", "B=16.3", "--wheels", "A=locked", "--wheels",
               "B=locked", "--json", str(tmp_path / "s.json"), "--report", str(tmp_path / "s.html")])
    assert rc == 0
    page, doc = check_page(tmp_path / "s.html", tmp_path / "s.json")
    assert "impacts.0.pdof_deg.A" in page.values and "impacts.0.ees_kmh.B" in page.values
    # render makes the same page from the result file
    assert main(["render", str(tmp_path / "s.json"), "--report", str(tmp_path / "r.html")]) == 0
    check_page(tmp_path / "r.html", tmp_path / "s.json")


def test_a_reconstruction_report_gives_the_verdict_and_intervals(tmp_path):
    scn = os.path.join(SCENARIOS, "jari_t3.toml")
    rc = main(["reconstruct", scn, "--wheels", "A=locked", "--wheels", "B=locked", "--max-evaluations", "60",
               "--quiet", "--json", str(tmp_path / "r.json"), "--report", str(tmp_path / "r.html")])
    assert rc == 0
    page, doc = check_page(tmp_path / "r.html", tmp_path / "r.json")
    assert page.values["verdict"] == doc["verdict"]
    for vid, v in doc["vehicles"].items():
        iv = v["speed_interval_kmh"]
        text = page.values[f"vehicles.{vid}.speed_interval_kmh"]
        assert text == ("-" if not iv else f"{iv[0]:.1f} - {iv[1]:.1f}")
    assert not re.search(r"-0\.0+(?![0-9])", (tmp_path / "r.html").read_text().split("<h2>Pictures")[0])
