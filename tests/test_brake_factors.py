"""Partial braking: a wheel's brake factor b gives b x the locked force + (1 - b) x the rolling
one. Checked against closed forms, and through the scenario file and the command line."""

import json
import math
import os

import numpy as np
import pytest

from crashrecon.cli import main, parse_wheels
from sim.scenario import ScenarioError, parse_scenario
from sim.units import G
from sim.vehicle import lock_bits, wheel_state

from conftest import SCENARIOS, car, run_single, scenario_dict

MU, F_ROLL = 0.7, 0.015


@pytest.mark.parametrize("b", [0.25, 0.5, 0.8])
def test_a_straight_stop_with_every_wheel_dragging_takes_the_blended_deceleration(b):
    v0 = 50 / 3.6
    t, s, rested = run_single(car(), v0, mu=MU, f_roll=F_ROLL, locked=(b,) * 4)
    assert rested
    decel = (b * MU + (1 - b) * F_ROLL) * G
    d = math.hypot(s[-1, 0], s[-1, 1])
    assert d == pytest.approx(v0 ** 2 / (2 * decel), rel=0.01)
    # along the way the deceleration is that constant (no yaw, no slip)
    v = np.hypot(s[:20, 3], s[:20, 4])
    assert (v[0] - v[19]) / (t[19] - t[0]) == pytest.approx(decel, rel=1e-3)
    assert abs(s[-1, 1]) < 1e-9 and abs(s[-1, 2]) < 1e-12


def test_the_ends_of_the_range_are_the_locked_and_the_rolling_wheel():
    v0 = 40 / 3.6
    for b, locked in ((1.0, True), (0.0, False)):
        _, s_factor, _ = run_single(car(), v0, mu=MU, locked=(b,) * 4, steps=200)
        _, s_bool, _ = run_single(car(), v0, mu=MU, locked=(locked,) * 4, steps=200)
        assert np.array_equal(s_factor, s_bool)


def test_one_dragging_rear_wheel_yaws_the_car_towards_its_side():
    # a right-rear wheel that drags pulls the right side back: the car turns clockwise (yaw < 0)
    _, s, _ = run_single(car(), 60 / 3.6, mu=MU, locked=(False, False, False, 0.6), steps=50)
    assert s[-1, 5] < -1e-3


def test_wheel_states_and_their_text():
    assert wheel_state(1) is True and wheel_state(0.0) is False and wheel_state(0.3) == 0.3
    for bad in (-0.1, 1.5, float("nan")):
        with pytest.raises(ValueError):
            wheel_state(bad)
    assert lock_bits((True, True, False, False)) == "1100"
    assert lock_bits((1.0, True, 0.3, 0)) == "1,1,0.3,0"
    assert parse_wheels("1,1,0.3,0") == (True, True, 0.3, False)
    assert parse_wheels("1100") == (True, True, False, False)
    for bad in ("1,1,1.3,0", "1,1,x,0", "1,1,0.3"):
        with pytest.raises(ValueError):
            parse_wheels(bad)


def test_a_scenario_gives_brake_factors_and_refuses_impossible_ones():
    d = scenario_dict()
    d["vehicle"][0]["wheels_locked"] = [1.0, 1.0, 0.3, 0.0]
    assert parse_scenario(d).vehicles[0].wheels_locked == (True, True, 0.3, False)
    d["vehicle"][0]["wheels_locked"] = [1.0, 1.0, 1.3, 0.0]
    with pytest.raises(ScenarioError, match=r"wheels_locked.*brake factors in \[0, 1\]"):
        parse_scenario(d)


def test_the_command_line_takes_brake_factors_and_writes_them(tmp_path, capsys):
    scn = os.path.join(SCENARIOS, "jari_t1.toml")
    out = tmp_path / "s.json"
    assert main(["simulate", scn, "--speed", "A=40", "--speed", "B=40", "--wheels", "A=1,1,0.3,0",
                 "--wheels", "B=locked", "--json", str(out)]) == 0
    assert "1,1,0.3,0" in capsys.readouterr().out
    doc = json.loads(out.read_text())
    assert doc["vehicles"]["A"]["wheels_locked"] == [True, True, 0.3, False]
    # the result file reads back (render) with the factors
    assert main(["render", str(out), "--png", str(tmp_path / "p.png")]) == 0


def test_the_brake_prior_favours_locked_and_rolling_wheels():
    from sim.priors import brake_prior_penalty  # noqa: PLC0415
    assert brake_prior_penalty(0.0) == 0.0 and brake_prior_penalty(1.0) == pytest.approx(0.0, abs=1e-12)
    assert brake_prior_penalty(0.5) == pytest.approx(2 * math.log((0.45 / (0.05 * math.sqrt(2 * math.pi)) + 0.1) / 0.1),
                                                     rel=1e-6)
    assert brake_prior_penalty(0.05) < brake_prior_penalty(0.2) and brake_prior_penalty(0.3) == pytest.approx(
        brake_prior_penalty(0.7))


def test_a_problem_with_brake_factors_runs_them_and_adds_their_prior():
    from search.forward import Problem, SearchOptions  # noqa: PLC0415
    from sim.priors import brake_prior_penalty  # noqa: PLC0415
    from sim.scenario import load_scenario  # noqa: PLC0415
    from sim.world import WHEEL_PRESETS, Motion, World, initial_velocity  # noqa: PLC0415
    scn = load_scenario(os.path.join(SCENARIOS, "jari_t4.toml"))
    world = World(scn)
    locked = WHEEL_PRESETS["locked"]
    p = Problem(world, (WHEEL_PRESETS["front"], locked), SearchOptions(), brake_cars=(True, False))
    x = p.x0({"A": 50.0, "B": 40.0})
    assert [x[p.names.index(f"brake.A.{w}")] for w in ("LF", "RF", "LR", "RR")] == [1.0, 1.0, 0.0, 0.0]
    x[p.names.index("brake.A.LR")] = 0.4
    assert p.wheels_at(x) == ((True, True, 0.4, False), locked)
    fit, tr = p.fit(x)
    assert fit.prior_penalty == pytest.approx(brake_prior_penalty(0.4))
    motions, e1, e2 = p.decode(x)
    vel = tuple(initial_velocity(v, motions[v.id]) for v in scn.vehicles)
    same = world.run(vel, ((True, True, 0.4, False), locked), e1, e2)
    assert np.array_equal(tr.states, same.states)


def test_where_no_locked_or_rolling_state_fits_the_brake_factors_are_fitted():
    import dataclasses  # noqa: PLC0415
    from search.forward import SearchOptions, reconstruct_forward  # noqa: PLC0415
    from sim.scenario import Tolerance, load_scenario  # noqa: PLC0415
    from test_search import made_by_simulator  # noqa: PLC0415
    from sim.world import WHEEL_PRESETS  # noqa: PLC0415
    # JARI T4's oblique poses (a collinear rear-end fits any wheel state exactly with its two speeds)
    base = load_scenario(os.path.join(SCENARIOS, "jari_t4.toml"))
    scn, _ = made_by_simulator(base, {"A": 50.0, "B": 40.0},
                               {"A": (0.5, 0.5, 0.5, 0.5), "B": WHEEL_PRESETS["locked"]}, (0.2, -0.3))
    # a tolerance no search meets, so that nothing fits and the brake stage runs
    scn = dataclasses.replace(scn, tolerance=Tolerance(1e-4, 1e-4, 1e-3),
                              vehicles=(dataclasses.replace(scn.vehicles[0], wheels_locked=None), scn.vehicles[1]))
    r = reconstruct_forward(scn, SearchOptions(fit_brakes=True, max_evaluations=80, screen_evaluations=20))
    assert any("brake factors in [0, 1] were fitted" in n for n in r.notes)
    assert any(t.stage == "brakes" for t in r.wheel_trials)
    assert r.fit.objective <= min(t.objective for t in r.wheel_trials if t.stage != "brakes") + 1e-9
    assert any("brake factors fitted" in n for n in r.notes) or all(isinstance(b, bool) for b in r.wheels[0])
