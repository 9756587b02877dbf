"""The collision's own unknowns with priors: impact-pose offsets and the direction of travel,
their penalty, the scenario's [priors], and a synthetic case with moved impact poses."""

import dataclasses
import json
import os

import numpy as np
import pytest

from crashrecon.cli import main
from crashrecon.report import reconstruction_dict
from search.evidence import evaluate
from search.forward import Problem, SearchOptions, reconstruct_forward
from sim.first_impact import SimulationError
from sim.priors import Priors
from sim.scenario import ScenarioError, load_scenario, parse_scenario
from sim.world import WHEEL_PRESETS, World

from conftest import SCENARIOS, scenario_dict
from test_search import made_by_simulator

T3 = os.path.join(SCENARIOS, "jari_t3.toml")
LOCKED = WHEEL_PRESETS["locked"]


def test_priors_default_and_from_the_file():
    assert parse_scenario(scenario_dict()).priors == Priors()
    d = scenario_dict()
    d["priors"] = {"pose_sd_m": 0.2, "travel_sd_deg": 5.0}
    p = parse_scenario(d, "s.toml").priors
    assert (p.pose_sd_m, p.travel_sd_deg, p.pose_heading_sd_deg) == (0.2, 5.0, 2.0) and "s.toml" in p.source
    d["priors"] = {"pose_sd_m": -1.0}
    with pytest.raises(ScenarioError, match=r"priors\.pose_sd_m"):
        parse_scenario(d, "s.toml")
    d["priors"] = {"pose_sd": 0.1}
    with pytest.raises(ScenarioError, match="pose_sd"):
        parse_scenario(d, "s.toml")


def test_the_objective_adds_the_squared_offsets_in_sds():
    scn = load_scenario(T3)
    p = Problem(World(scn), (LOCKED, LOCKED), SearchOptions(fit_poses=True, fit_sideslip=True))
    x = p.x0({"A": 45.0, "B": 18.0})
    vals = {"pose_dx_m.B": 0.1, "pose_dheading_deg.B": -4.0, "sideslip_deg.A": 1.5, "pose_dy_m.A": -0.05}
    for k, v in vals.items():
        x[p.names.index(k)] = v
    expect = 1.0 + 4.0 + 0.25 + 0.25  # 0.1/0.1, 4/2, 1.5/3, 0.05/0.1
    assert p.prior_penalty(x) == pytest.approx(expect)
    fit, tr = p.fit(x)
    # the same motion scored without the priors, in the world of the moved poses
    moved = scn.moved_impact_poses({"A": (0.0, -0.05, 0.0), "B": (0.1, 0.0, -4.0)})
    plain = evaluate(moved, tr)
    assert fit.objective == pytest.approx(plain.objective + expect) and fit.prior_penalty == pytest.approx(expect)
    # the simulation started from the moved poses
    b = moved.vehicles[1].impact
    assert tr.states[0, 1, 0] == pytest.approx(b.x) and np.degrees(tr.states[0, 1, 2]) == pytest.approx(b.heading_deg)


def test_poses_that_no_longer_touch_are_no_collision_not_an_error():
    scn = load_scenario(T3)
    p = Problem(World(scn), (LOCKED, LOCKED), SearchOptions(fit_poses=True))
    x = p.x0({"A": 45.0, "B": 18.0})
    a, b = scn.vehicles[0].impact, scn.vehicles[1].impact
    d = np.array([a.x - b.x, a.y - b.y])
    d = 0.4 * d / np.abs(d).max()  # as far apart as the bounds allow (4 sd in x and y)
    x[p.names.index("pose_dx_m.A")], x[p.names.index("pose_dy_m.A")] = d
    x[p.names.index("pose_dx_m.B")], x[p.names.index("pose_dy_m.B")] = -d
    with pytest.raises(SimulationError, match="do not touch"):
        World(scn.moved_impact_poses(p.pose_offsets(x)))
    fit, tr = p.fit(x)
    assert tr is None and not fit.collision and not fit.inside and fit.objective > 1e6


def test_moved_poses_are_fitted_and_reported():
    # evidence simulated from impact poses moved by 0.1 m / 1.5 deg; the scenario keeps the
    # nominal ones: with the poses as unknowns the search does at least as well as without them
    base = load_scenario(T3)
    shifted = base.moved_impact_poses({"B": (0.10, -0.05, 1.5)})
    scn_s, _ = made_by_simulator(shifted, {"A": 45.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.2, -0.3))
    scn = dataclasses.replace(scn_s, vehicles=tuple(dataclasses.replace(v, impact=b.impact)
                                                    for v, b in zip(scn_s.vehicles, base.vehicles)))
    plain = reconstruct_forward(scn, SearchOptions(max_evaluations=300))
    posed = reconstruct_forward(scn, SearchOptions(fit_poses=True, max_evaluations=600))
    assert posed.fit.objective - posed.fit.prior_penalty <= plain.fit.objective + 1e-9
    assert any("impact pose moved by" in n for n in posed.notes)
    assert any("the priors add" in n for n in posed.notes)
    vals = dict(posed.fitted_values)
    assert all(abs(vals[f"pose_dx_m.{v}"]) <= 0.4 + 1e-12 for v in "AB")  # inside 4 sd
    # the result document carries the unrounded offsets and the priors used
    doc = reconstruction_dict(posed)
    assert doc["fitted"]["values"]["pose_dx_m.B"] == vals["pose_dx_m.B"]
    assert doc["assumptions"]["priors"]["pose_sd_m"] == 0.1


def test_the_command_line_fits_poses_and_says_the_priors(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["reconstruct", T3, "--wheels", "A=locked", "--wheels", "B=locked", "--fit-poses",
                 "--max-evaluations", "40", "--quiet", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert ("priors (default): speeds uniform 0.5-200 km/h; direction of travel off the heading sd 3 deg; "
            "impact poses sd 0.1 m, 2 deg;") in text
    assert "impact pose moved by" in text
    doc = json.loads(out.read_text())
    assert main(["simulate", T3, "--from", str(out), "--json", str(tmp_path / "s.json")]) == 0
    sim = json.loads((tmp_path / "s.json").read_text())
    for vid in "AB":
        assert sim["vehicles"][vid]["rest"] == pytest.approx(doc["vehicles"][vid]["rest"], abs=1e-9)
    assert main(["reconstruct", T3, "--method", "momentum", "--fit-poses", "--quiet"]) == 2


def test_body_ends_are_unknowns_inside_the_axles_and_the_marks():
    # T5's marks lie 2.1 m ahead of the CGs, 2 cm behind the assumed bumpers: a bumper may move
    # out, but in only as far as the mark (the marked side reaches there)
    scn = load_scenario(os.path.join(SCENARIOS, "jari_t5.toml"))
    p = Problem(World(scn), (LOCKED, LOCKED), SearchOptions(fit_body=True))
    b = dict(zip(p.names, p.bounds))
    for v in scn.vehicles:
        assert b[f"body_front_m.{v.id}"] == pytest.approx((v.second_impact_mark.offset - v.front_x, 0.4))
        # the rear: 4 prior sds either way, the rear axle 0.3 m inside the bumper at least
        lo, hi = b[f"body_rear_m.{v.id}"]
        assert (lo, hi) == pytest.approx((max(-0.4, v.rear_x + v.cg_to_rear_axle + 0.3), 0.4))
    x = p.x0({"A": 45.0, "B": 45.0})
    x[p.names.index("body_front_m.B")], x[p.names.index("body_rear_m.B")] = 0.05, -0.2
    assert p.prior_penalty(x) == pytest.approx(0.25 + 4.0)
    fit, tr = p.fit(x)
    vb = p.world_at(x).scenario.vehicles[1]
    assert vb.front_x == pytest.approx(scn.vehicles[1].front_x + 0.05)
    assert vb.rear_x == pytest.approx(scn.vehicles[1].rear_x + 0.2)
    assert tr.original_outlines[1][:, 0].max() == pytest.approx(vb.front_x)  # the run used that body
    assert vb.wheel_positions() == pytest.approx(scn.vehicles[1].wheel_positions())
    assert fit.prior_penalty == pytest.approx(4.25)


def test_the_command_line_fits_the_body_ends_and_runs_them_again(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["reconstruct", T3, "--wheels", "A=locked", "--wheels", "B=locked", "--fit-body",
                 "--max-evaluations", "40", "--quiet", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "body ends sd 0.1 m" in text and "front bumper" in text
    doc = json.loads(out.read_text())
    assert "body_front_m.B" in doc["unknowns"] and doc["assumptions"]["fit_body"] is True
    assert main(["simulate", T3, "--from", str(out), "--json", str(tmp_path / "s.json")]) == 0
    assert "bumpers moved out by" in capsys.readouterr().out
    sim = json.loads((tmp_path / "s.json").read_text())
    for vid in "AB":
        assert sim["vehicles"][vid]["rest"] == pytest.approx(doc["vehicles"][vid]["rest"], abs=1e-9)
    assert main(["reconstruct", T3, "--method", "momentum", "--fit-body", "--quiet"]) == 2
