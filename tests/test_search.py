"""Reconstruction: round trips through the simulator, the second-impact estimate, bad input."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest

from crashrecon.cli import main
from search.calibration import simulated_marks
from search.forward import SearchOptions, reconstruct_forward
from search.second_impact import axis_angle, estimate_second_impact
from search.staged import reconstruct_staged
from sim.scenario import Restitution, load_scenario
from sim.vehicle import Pose
from sim.world import WHEEL_PRESETS, simulate

from conftest import SCENARIOS, scenario_dict


def fixed(spec, e_n, e_t):
    return dataclasses.replace(spec, restitution_normal=Restitution(e_n, e_n),
                               restitution_tangential=Restitution(e_t, e_t))


def made_by_simulator(scn, speeds, wheels, e1, e2=None):
    """A scenario whose rest poses (and marks) come from a simulation at the given speeds."""
    scn = dataclasses.replace(scn, impact=fixed(scn.impact, *e1),
                              second_impact=None if e2 is None else fixed(scn.second_impact or scn.impact, *e2))
    vehicles = [dataclasses.replace(v, wheels_locked=wheels[v.id], second_impact_mark=None, measured_speed_kmh=None)
                for v in scn.vehicles]
    scn = dataclasses.replace(scn, vehicles=tuple(vehicles))
    tr = simulate(scn, speeds)
    marks = simulated_marks(tr, vehicles)
    out = []
    for c, v in enumerate(vehicles):
        p = tr.rest_pose(c)
        out.append(dataclasses.replace(v, rest=Pose(p.x, p.y, p.heading_deg), second_impact_mark=marks[c]))
    return dataclasses.replace(scn, vehicles=tuple(out)), tr


LOCKED = WHEEL_PRESETS["locked"]


def check_round_trip(scn, speeds):
    r = reconstruct_forward(scn, SearchOptions(max_evaluations=600))
    for vid, s in speeds.items():
        assert r.speeds_kmh[vid] == pytest.approx(s, abs=0.5)
    assert r.converged and r.fit.inside
    return r


def test_round_trip_rear_end(rear_end):
    speeds = {"A": 55.0, "B": 20.0}
    scn, _ = made_by_simulator(rear_end, speeds, {"A": LOCKED, "B": WHEEL_PRESETS["front"]}, (0.1, 0.0))
    check_round_trip(scn, speeds)


def test_round_trip_with_a_second_impact():
    # JARI T3's poses, car A rolling freely: the cars part and A catches B again
    speeds = {"A": 40.0, "B": 40.0}
    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    scn, tr = made_by_simulator(base, speeds, {"A": WHEEL_PRESETS["free"], "B": LOCKED}, (0.3, 0.0), (0.3, 0.0))
    assert tr.impact(2) is not None
    r = check_round_trip(scn, speeds)
    assert r.trajectory.impact(2) is not None
    assert math.dist(r.trajectory.impact(2).center, tr.impact(2).center) < 0.1


def test_round_trip_oblique_with_rolling_wheels():
    speeds = {"A": 50.0, "B": 40.0}
    base = load_scenario(os.path.join(SCENARIOS, "jari_t4.toml"))
    scn, _ = made_by_simulator(base, speeds, {"A": WHEEL_PRESETS["rear"], "B": LOCKED}, (0.1, -0.3), (0.1, 0.0))
    check_round_trip(scn, speeds)


def test_unknown_wheel_states_are_inferred_and_reported(rear_end):
    speeds = {"A": 50.0, "B": 25.0}
    scn, _ = made_by_simulator(rear_end, speeds, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    scn = dataclasses.replace(scn, vehicles=(dataclasses.replace(scn.vehicles[0], wheels_locked=None), scn.vehicles[1]))
    r = reconstruct_forward(scn, SearchOptions(max_evaluations=400))
    assert r.wheels_inferred == (True, False)
    assert len([t for t in r.wheel_trials if t.stage == "screen"]) == 4
    assert r.wheels[0] == LOCKED and r.speeds_kmh["A"] == pytest.approx(50.0, abs=0.5)


def test_speed_interval_brackets_the_answer(rear_end):
    speeds = {"A": 55.0, "B": 20.0}
    scn, _ = made_by_simulator(rear_end, speeds, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    r = reconstruct_forward(scn, SearchOptions(max_evaluations=400))
    for vid in speeds:
        lo, hi = r.speed_intervals_kmh[vid]
        assert lo < r.speeds_kmh[vid] < hi and hi - lo < 10


def test_search_is_deterministic(rear_end):
    scn, _ = made_by_simulator(rear_end, {"A": 50.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    a = reconstruct_forward(scn, SearchOptions(max_evaluations=300))
    b = reconstruct_forward(scn, SearchOptions(max_evaluations=300))
    assert a.speeds_kmh == b.speeds_kmh and a.evaluations == b.evaluations


def test_staged_method_returns_the_same_result_type(rear_end):
    scn, _ = made_by_simulator(rear_end, {"A": 50.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.2, -0.5))
    r = reconstruct_staged(scn)
    assert r.method == "staged" and set(r.speeds_kmh) == {"A", "B"}
    assert "a_post_first_impact" in r.stages and "f_pre_impact" in r.stages
    # the forward check is a real simulation of the recovered motion
    assert r.trajectory.impact(1) is not None


def test_axis_angle_folds_into_a_quarter_turn():
    assert axis_angle(0.0, 0.0) == 0.0
    assert axis_angle(0.0, math.pi) == pytest.approx(0.0)
    assert axis_angle(0.0, math.pi / 2) == pytest.approx(math.pi / 2)
    assert axis_angle(0.0, -3 * math.pi / 4) == pytest.approx(math.pi / 4)  # the printed form fails here
    assert axis_angle(0.3, 0.3 + 2 * math.pi) == pytest.approx(0.0, abs=1e-12)


def test_second_impact_estimate_finds_where_the_marks_meet():
    from sim.trajectory import Trajectory
    scn = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    ma, mb = scn.vehicles[0].mark_point(), scn.vehicles[1].mark_point()
    # two cars in parallel lanes, B sliding towards A: the marks coincide at t = 1 s
    t = np.linspace(0, 2, 201)
    states = np.zeros((len(t), 2, 6))
    states[:, 0, 0] = 5 * t
    states[:, 1, 0] = 5 * t + (ma[0] - mb[0])
    states[:, 1, 1] = ma[1] - mb[1] + 3.0 * (1 - t) * (t <= 1) + 0.0
    states[:, 1, 1] = np.where(t <= 1, ma[1] - mb[1] + 3.0 * (1 - t), ma[1] - mb[1] - 0.5 * (t - 1))
    tr = Trajectory(("A", "B"), t, states, np.zeros((len(t), 2, 4, 2)), np.zeros((len(t), 2, 4), bool), (),
                    ((), ()), tuple(v.outline() for v in scn.vehicles), tuple(v.wheel_positions() for v in scn.vehicles),
                    ((True,) * 4,) * 2, (True, True), 0.01)
    est = estimate_second_impact(scn, tr)
    assert est.time_s == pytest.approx(1.0, abs=0.011)
    assert est.center == pytest.approx((5.0 + ma[0], ma[1]), abs=0.05)


def write(tmp_path, d):
    from test_cli_errors import to_toml
    p = tmp_path / "s.toml"
    p.write_text(to_toml(d))
    return p


def test_reconstruct_without_rest_poses_is_an_error(tmp_path, capsys):
    d = scenario_dict()
    del d["vehicle"][1]["rest"]
    out = tmp_path / "r.json"
    rc = main(["reconstruct", str(write(tmp_path, d)), "--json", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "vehicle[1] (B).rest: missing" in err and err.count("\n") == 1 and not out.exists()


def test_reconstruct_with_impact_poses_apart_is_an_error(tmp_path, capsys):
    d = scenario_dict()
    d["vehicle"][1]["impact"]["x"] = 12.0
    out = tmp_path / "r.json"
    rc = main(["reconstruct", str(write(tmp_path, d)), "--json", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and "do not touch" in err and not out.exists()


def test_evaluation_limit_returns_best_result_marked_not_converged(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["reconstruct", os.path.join(SCENARIOS, "jari_t1.toml"), "--wheels", "A=locked", "--wheels",
               "B=locked", "--max-evaluations", "10", "--json", str(out), "--quiet"])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["converged"] is False and d["method"] == "forward"
    assert d["evaluations"] < 200
    for vid in ("A", "B"):
        v = d["vehicles"][vid]
        assert v["pre_impact_speed_kmh"] > 0 and v["measured_speed_kmh"] > 0
    assert any("not converged" in n for n in d["notes"])


def test_motions_far_off_the_heading_are_flagged(rear_end):
    from search.evidence import motion_warnings
    from sim.world import Motion
    ok = {"A": Motion(50.0), "B": Motion(20.0, 5.0, 0.1)}
    assert motion_warnings(rear_end, ok, "forward") == []
    bad = {"A": Motion(50.0, 28.0, 0.0), "B": Motion(20.0, None, 0.9)}
    notes = motion_warnings(rear_end, bad, "forward")
    assert len(notes) == 2 and "+28 deg off the heading" in notes[0] and "+0.90 rad/s" in notes[1]


def test_reconstruct_json_extends_the_simulation_contract(tmp_path, capsys):
    out = tmp_path / "r.json"
    rc = main(["reconstruct", os.path.join(SCENARIOS, "jari_t3.toml"), "--wheels", "A=locked", "--wheels",
               "B=locked", "--json", str(out), "--quiet"])
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["method"] == "forward" and isinstance(d["converged"], bool)
    assert d["evaluations"] > 0 and d["wall_time_s"] > 0
    assert [e["index"] for e in d["impacts"]] == list(range(1, len(d["impacts"]) + 1))
    # the best all-locked motion of T3 holds one long contact and strikes no second time
    if len(d["impacts"]) > 1:
        assert d["second_impact"]["time_s"] == d["impacts"][1]["time_s"]
    else:
        assert d["second_impact"] is None and d["impacts"][0]["contact_phase"]["steps"] > 0
    for vid in ("A", "B"):
        v = d["vehicles"][vid]
        assert {"pre_impact_speed_kmh", "measured_speed_kmh", "speed_interval_kmh", "rest", "measured_rest",
                "rest_error", "post_impact_velocities", "pre_impact_velocity"} <= set(v)
        if v["speed_interval_kmh"] is None:  # no motion fits: no interval, and no claim of one
            assert not d["converged"]
        else:
            lo, hi = v["speed_interval_kmh"]
            assert lo <= v["pre_impact_speed_kmh"] <= hi
    assert d["assumptions"]["wheels_locked"]["A"]["source"] == "given"
    # the printed table and the file agree
    text = capsys.readouterr().out
    assert f"{d['vehicles']['A']['pre_impact_speed_kmh']:.1f}" in text


def test_the_lock_state_search_on_dask_workers_gives_the_same_answer(rear_end):
    # wheel states unknown: the screening and the finalists' searches run on the workers
    from crashrecon.engine import Engine

    scn, _ = made_by_simulator(rear_end, {"A": 55.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    scn = dataclasses.replace(scn, vehicles=tuple(dataclasses.replace(v, wheels_locked=None) for v in scn.vehicles))
    opts = SearchOptions(max_evaluations=80, screen_evaluations=20)
    here = reconstruct_forward(scn, opts)
    with Engine(workers=2) as eng:
        there = reconstruct_forward(scn, opts, pool=eng.pool())
        # the same scenario again on the same cluster: its scatter must not reuse a released key
        again = reconstruct_forward(scn, opts, pool=eng.pool())
    assert again.speeds_kmh == there.speeds_kmh and again.evaluations == there.evaluations
    assert len(here.wheel_trials) >= 16 + opts.screen_keep
    assert here.speeds_kmh == there.speeds_kmh and here.fit.objective == there.fit.objective
    assert here.wheels == there.wheels and here.evaluations == there.evaluations
    assert [(t.wheels, t.objective, t.stage) for t in here.wheel_trials] == \
        [(t.wheels, t.objective, t.stage) for t in there.wheel_trials]
    assert here.optimizer_runs == there.optimizer_runs
