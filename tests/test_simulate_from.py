"""``simulate --from RESULT.json``: a reconstruction's answer run again, with single values
overridden, and damaged or foreign result files refused in one line."""

import json
import os

import pytest

from crashrecon.cli import main

from conftest import SCENARIOS

T3 = os.path.join(SCENARIOS, "jari_t3.toml")
T1 = os.path.join(SCENARIOS, "jari_t1.toml")


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    d = tmp_path_factory.mktemp("from")
    out = d / "r.json"
    # the impact centre fitted too, so that --from must carry it over for the runs to agree
    assert main(["reconstruct", T3, "--wheels", "A=rear", "--wheels", "B=locked", "--fit-impact-centre",
                 "--max-evaluations", "40", "--quiet", "--json", str(out)]) == 0
    return out, json.loads(out.read_text())


def test_the_answer_run_again_reaches_the_same_rest_poses(result, tmp_path, capsys):
    path, doc = result
    assert "centre_m.first" in doc["unknowns"]
    capsys.readouterr()
    assert main(["simulate", T3, "--from", str(path), "--json", str(tmp_path / "s.json")]) == 0
    text = capsys.readouterr().out
    assert f"from {path} (forward result" in text and "first impact centre" in text
    sim = json.loads((tmp_path / "s.json").read_text())
    for vid, v in doc["vehicles"].items():
        for k in ("x", "y", "heading_deg"):
            assert sim["vehicles"][vid]["rest"][k] == pytest.approx(v["rest"][k], abs=1e-9)
        assert sim["vehicles"][vid]["wheels_locked"] == v["wheels_locked"]
    assert sim["impacts"][0]["center"] == pytest.approx(doc["impacts"][0]["center"], abs=1e-9)
    assert sim["assumptions"]["from_result"]["overridden"] == []


def test_a_flag_overrides_one_value_and_the_rest_stays_the_answer(result, tmp_path):
    path, doc = result
    a = doc["vehicles"]["A"]["pre_impact_speed_kmh"]
    assert main(["simulate", T3, "--from", str(path), "--speed", f"A={a + 10:.3f}", "--wheels", "B=free",
                 "--json", str(tmp_path / "s.json")]) == 0
    sim = json.loads((tmp_path / "s.json").read_text())
    assert sim["vehicles"]["A"]["pre_impact_speed_kmh"] == pytest.approx(a + 10, abs=1e-3)
    assert sim["vehicles"]["B"]["pre_impact_speed_kmh"] == pytest.approx(doc["vehicles"]["B"]["pre_impact_speed_kmh"])
    assert sim["vehicles"]["B"]["wheels_locked"] == [False] * 4
    assert sim["vehicles"]["A"]["wheels_locked"] == doc["vehicles"]["A"]["wheels_locked"]
    assert sim["assumptions"]["from_result"]["overridden"] == ["--speed A", "--wheels B"]
    # a faster car A ends elsewhere: the override is used, not the result's speed
    assert sim["vehicles"]["A"]["rest"]["x"] != pytest.approx(doc["vehicles"]["A"]["rest"]["x"], abs=1e-3)


@pytest.mark.parametrize("damage, field", [
    (lambda d: d.update(scenario="JARI T1"), "scenario"),
    (lambda d: d.pop("method"), "method"),
    (lambda d: d["fitted"]["speed_kmh"].update(B="fast"), "fitted.speed_kmh.B"),
    (lambda d: (d.pop("fitted"), d["vehicles"]["B"].update(pre_impact_speed_kmh=-3)), "vehicles.B.pre_impact_speed_kmh"),
    (lambda d: d["fitted"].update(first_impact_centre_m=[0.0]), "fitted.first_impact_centre_m"),
    (lambda d: d["vehicles"]["A"].update(wheels_locked=[1, 1]), "vehicles.A.wheels_locked"),
    (lambda d: d["assumptions"]["restitution"]["first"].update(e_n=1e300), "assumptions.restitution.first.e_n"),
    (lambda d: d.update(format="other"), "format"),
])
def test_a_damaged_or_foreign_result_is_refused_in_one_line(result, tmp_path, capsys, damage, field):
    path, doc = result
    bad = json.loads(json.dumps(doc))
    damage(bad)
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(bad))
    out = tmp_path / "s.json"
    capsys.readouterr()
    assert main(["simulate", T3, "--from", str(p), "--json", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"--from {p}: {field}" in err[0]
    assert not out.exists()


def test_a_result_of_another_scenario_is_refused(result, capsys):
    path, _ = result
    assert main(["simulate", T1, "--from", str(path)]) == 2
    assert "not of 'JARI T1'" in capsys.readouterr().err


@pytest.mark.parametrize("method", ["momentum", "staged"])
def test_every_methods_answer_runs_again_to_its_rest_poses(method, tmp_path):
    r, s = tmp_path / "r.json", tmp_path / "s.json"
    assert main(["reconstruct", T3, "--method", method, "--wheels", "A=locked", "--wheels", "B=locked",
                 "--quiet", "--json", str(r)]) == 0
    assert main(["simulate", T3, "--from", str(r), "--json", str(s)]) == 0
    a, b = json.loads(r.read_text()), json.loads(s.read_text())
    for vid in a["vehicles"]:
        assert b["vehicles"][vid]["rest"] == pytest.approx(a["vehicles"][vid]["rest"], abs=1e-9)
