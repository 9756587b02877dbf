"""The posterior: its priors as distributions, its likelihood against the rest errors it is made
of, its independence from where the likelihood runs, and its calibration on synthetic cases."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest
from scipy.stats import truncnorm

from crashrecon.cli import main
from crashrecon.engine import Engine
from search import SearchOptions
from search.calibration import coverage, draw_case, fixed_restitution, run_case
from search.evidence import Fit
from search.forward import reconstruct_forward
from search.posterior import (Likelihood, SamplerOptions, SerialPool, chi_square, plan_posterior, run_posterior,
                              weighted_quantile)
from search.posterior_summary import summarize_posterior
from search.prior_model import PriorSpec, PriorTransform
from sim.priors import BRAKE_END_SHARE, BRAKE_TAIL_SHARE
from sim.scenario import load_scenario
from sim.world import Motion, World, initial_velocity

from conftest import SCENARIOS

QUICK = SamplerOptions(live_points=20, max_calls=1500, max_modes=1, likelihood="normal")


# ------------------------------------------------------------------ priors


def test_a_truncated_normal_prior_has_scipys_quantiles_and_density():
    s = PriorSpec("sideslip_deg.A", "normal", -5.0, 8.0, 3.0)
    ref = truncnorm(-5.0 / 3.0, 8.0 / 3.0, scale=3.0)
    for u in (0.01, 0.2, 0.5, 0.77, 0.99):
        assert s.transform(u) == pytest.approx(ref.ppf(u), abs=1e-9)
    for x in (-4.0, 0.0, 2.5, 7.9):
        assert s.log_density(x) == pytest.approx(ref.logpdf(x), abs=1e-9)
    assert s.log_density(8.5) == -math.inf


def test_the_brake_prior_puts_its_weights_where_the_model_says():
    # peaks at 0 and 1 are half-normals inside [0, 1] (half of each peak's mass), the tail is
    # uniform: mass 0.45 * 0.5 * 2 + 0.1 = 0.55; the middle 0.3..0.7 holds only tail: 0.1 * 0.4 / 0.55
    s = PriorSpec("brake.A.LF", "brake", 0.0, 1.0)
    draws = np.array([s.transform(u) for u in (np.arange(20000) + 0.5) / 20000])
    total = BRAKE_END_SHARE + BRAKE_TAIL_SHARE
    assert np.mean((draws > 0.3) & (draws < 0.7)) == pytest.approx(BRAKE_TAIL_SHARE * 0.4 / total, abs=2e-3)
    assert np.mean(draws < 0.5) == pytest.approx(0.5, abs=1e-3)
    grid = np.linspace(0.0, 1.0, 20001)
    assert np.trapezoid(np.exp([s.log_density(b) for b in grid]), grid) == pytest.approx(1.0, abs=1e-3)


def test_the_prior_transform_maps_the_unit_cube_onto_the_bounds():
    specs = (PriorSpec("speed_kmh.A", "uniform", 0.5, 200.0), PriorSpec("e_n.first", "uniform", 0.0, 0.3))
    t = PriorTransform(specs)
    assert list(t(np.array([0.0, 1.0]))) == [0.5, 0.3]
    assert t(np.array([0.5, 0.5]))[0] == pytest.approx(100.25)


def test_weighted_quantiles_match_repeated_values():
    x = np.array([1.0, 2.0, 3.0])
    w = np.array([1.0, 2.0, 1.0]) / 4
    assert weighted_quantile(x, w, 0.5) == pytest.approx(np.median([1, 2, 2, 3]))


# ------------------------------------------------------------------ likelihood


@pytest.fixture(scope="module")
def case():
    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    base = dataclasses.replace(base, priors=dataclasses.replace(base.priors, speed_min_kmh=20.0, speed_max_kmh=70.0))
    return draw_case(base, 3, 0)


@pytest.fixture(scope="module")
def case_plan(case):
    nominal = reconstruct_forward(case.scenario, SearchOptions(max_evaluations=300))
    return plan_posterior(nominal, SearchOptions(), 5, QUICK)


def test_the_likelihood_at_the_truth_is_the_rest_noise_in_tolerance_units(case, case_plan):
    scn = case.scenario
    # the same motion, simulated apart from the posterior's code
    world = World(scn)
    vel = tuple(initial_velocity(v, Motion(s)) for v, s in zip(scn.vehicles, case.speeds_kmh))
    tr = world.run(vel, case.wheels, *case.restitution)
    tol = scn.tolerance
    chi2 = 0.0
    for c, v in enumerate(scn.vehicles):
        p = tr.rest_pose(c)
        chi2 += ((v.rest.x - p.x) / tol.x) ** 2 + ((v.rest.y - p.y) / tol.y) ** 2
        chi2 += ((v.rest.heading_deg - p.heading_deg) / tol.heading_deg) ** 2
    # the case has no marks, and a second impact only where its truth has one: the rest errors are all
    truth = {"speed_kmh.A": case.speeds_kmh[0], "speed_kmh.B": case.speeds_kmh[1],
             "e_n.first": case.restitution[0][0], "e_t.first": case.restitution[0][1]}
    if case.restitution[1] is not None:
        truth.update({"e_n.second": case.restitution[1][0], "e_t.second": case.restitution[1][1]})
    x = np.array([truth[n] for n in case_plan.names])
    logl, blob = Likelihood(case_plan, 0)(x)
    assert logl == pytest.approx(-0.5 * chi2, rel=1e-9, abs=1e-9)
    assert blob[1] == pytest.approx(chi2, rel=1e-9, abs=1e-9)


def test_no_collision_has_zero_likelihood():
    scn = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    assert chi_square(scn, Fit(0.0, (0.0,) * 6, None, False, collision=False)) == math.inf


# ------------------------------------------------------------------ where it runs


def test_the_samples_are_the_same_in_process_and_on_one_or_two_workers(case_plan):
    plan = dataclasses.replace(case_plan, sampler=dataclasses.replace(QUICK, max_calls=600))
    local = run_posterior(plan, SerialPool())
    for workers in (1, 2):
        with Engine(workers=workers) as eng:
            remote = run_posterior(plan, eng.pool())
        assert np.array_equal(local.modes[0].samples, remote.modes[0].samples)
        assert local.modes[0].log_evidence == remote.modes[0].log_evidence


def test_modes_run_whole_on_workers_give_the_same_samples(case_plan):
    # a second mode: car A's wheels the other way round
    w = case_plan.modes[0]
    other = (tuple(1.0 - b for b in w[0]), w[1])
    plan = dataclasses.replace(case_plan, modes=(w, other), starts=case_plan.starts * 2, key=case_plan.key + "-2",
                               sampler=dataclasses.replace(QUICK, max_modes=2, max_calls=600))
    local = run_posterior(plan, SerialPool())
    with Engine(workers=2) as eng:
        remote = run_posterior(plan, eng.pool(), mode_map=eng.map)
    for a, b in zip(local.modes, remote.modes):
        assert np.array_equal(a.samples, b.samples) and a.log_evidence == b.log_evidence
    assert np.allclose(local.mode_probabilities.sum(), 1.0)


def test_the_measured_speeds_do_not_reach_the_posterior(case, case_plan):
    blind = dataclasses.replace(case.scenario, vehicles=tuple(dataclasses.replace(v, measured_speed_kmh=None)
                                                              for v in case.scenario.vehicles))
    short = dataclasses.replace(case_plan, sampler=dataclasses.replace(QUICK, max_calls=600))
    plan = dataclasses.replace(short, scenario=blind, key=case_plan.key + "-blind")
    a = run_posterior(short, SerialPool()).modes[0]
    b = run_posterior(plan, SerialPool()).modes[0]
    assert np.array_equal(a.samples, b.samples)


# ------------------------------------------------------------------ calibration (small)


def test_the_posterior_holds_the_true_speeds_of_synthetic_cases_in_narrow_intervals():
    # simulation-based calibration in small: 4 cases drawn from the priors, 8 true speeds; a
    # calibrated 90 % interval misses about one; too narrow misses many, too wide is caught by
    # the width
    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    base = dataclasses.replace(base, priors=dataclasses.replace(base.priors, speed_min_kmh=20.0, speed_max_kmh=70.0))
    base = fixed_restitution(base)
    so = SamplerOptions(live_points=25, max_calls=3000, max_modes=1)
    rows = [run_case(draw_case(base, 1, i), SearchOptions(), so, 1) for i in range(4)]
    share, half_width = coverage(rows)
    assert share >= 6 / 8
    assert half_width < 10.0


# ------------------------------------------------------------------ command line


def test_the_command_writes_a_version_2_posterior_document(tmp_path, capsys):
    path = os.path.join(SCENARIOS, "jari_t3.toml")
    js = tmp_path / "p.json"
    rc = main(["uncertainty", path, "--wheels", "A=1,1,0,0", "--wheels", "B=1,1,1,1", "--live-points", "20",
               "--max-calls", "600", "--modes", "1", "--workers", "1", "--quiet", "--json", str(js)])
    out = capsys.readouterr().out
    assert rc == 0 and "posterior by nested sampling" in out
    doc = json.loads(js.read_text())
    assert doc["format"] == "crashrecon-uncertainty" and doc["version"] == 2 and doc["method"] == "posterior"
    for vid, locked in (("A", [1, 1, 0, 0]), ("B", [1, 1, 1, 1])):
        sp = doc["vehicles"][vid]["speed_kmh"]
        assert sp["p05"] <= sp["median"] <= sp["p95"]
        assert [doc["vehicles"][vid]["wheels"][w]["p_locked"] for w in ("LF", "RF", "LR", "RR")] == locked
    assert len(doc["draws"]["values"]) == 1000 and doc["draws"]["names"][:2] == ["speed_kmh.A", "speed_kmh.B"]
    m = doc["modes"][0]
    assert m["probability"] == 1.0 and math.isfinite(m["log_evidence"]) and m["likelihood_calls"] >= 600
    assert doc["diagnostics"]["likelihood_calls"] == m["likelihood_calls"]
    assert {p["name"] for p in doc["priors"]} >= {"speed_kmh.A", "e_n.first"}
    assert doc["engine"]["workers"] == 1
    assert "1 worker of a local cluster" in out  # said as every other command says it


def test_summary_probabilities_of_locking_follow_the_modes(case_plan):
    post = run_posterior(case_plan, SerialPool())
    s = summarize_posterior(post)
    wheels = case_plan.modes[0]
    for c, vid in enumerate(("A", "B")):
        got = [s["vehicles"][vid]["wheels"][w]["p_locked"] for w in ("LF", "RF", "LR", "RR")]
        assert got == pytest.approx([float(b >= 0.9) for b in wheels[c]])


def test_validate_rows_say_whether_the_interval_holds_the_test_speed(case):
    from crashrecon import validate
    from crashrecon.posterior_study import posterior_dict, run_posterior_study

    nominal = reconstruct_forward(case.scenario, SearchOptions(max_evaluations=300))
    doc = posterior_dict(run_posterior_study(case.scenario, None, 5, nominal=nominal, sampler=QUICK))
    rows = validate.posterior_rows(doc)
    assert [r["measured_speed_kmh"] for r in rows] == list(case.speeds_kmh)
    for r in rows:
        assert r["covered"] == (r["p05_kmh"] <= r["measured_speed_kmh"] <= r["p95_kmh"])
        assert r["half_width_pct"] == pytest.approx(50 * (r["p95_kmh"] - r["p05_kmh"]) / r["measured_speed_kmh"])
    s = validate.posterior_summary(rows)
    assert s["covered"] == sum(r["covered"] for r in rows) and s["cars"] == 2
    assert f"{s['covered']} of 2 cars inside" in validate.posterior_markdown(rows, s)


def test_the_scaled_likelihood_peaks_where_the_scale_is_the_errors_rms():
    from search.posterior import scaled_log_likelihood

    chi2, n = 57.0, 8
    best = math.sqrt(chi2 / n)
    grid = np.linspace(1.0, 6.0, 5001)
    vals = [scaled_log_likelihood(chi2, n, s) for s in grid]
    assert grid[int(np.argmax(vals))] == pytest.approx(best, abs=1e-3)
    assert scaled_log_likelihood(chi2, n, 1.0) == -0.5 * chi2


def test_a_log_uniform_prior_has_its_closed_form():
    s = PriorSpec("misfit_scale", "loguniform", 1.0, 30.0)
    assert s.transform(0.5) == pytest.approx(math.sqrt(30.0))
    grid = np.geomspace(1.0, 30.0, 20001)
    assert np.trapezoid(np.exp([s.log_density(x) for x in grid]), grid) == pytest.approx(1.0, abs=1e-4)


def test_a_scaled_plan_adds_the_scale_as_its_last_unknown(case):
    nominal = reconstruct_forward(case.scenario, SearchOptions(max_evaluations=300))
    plan = plan_posterior(nominal, SearchOptions(), 5, dataclasses.replace(QUICK, likelihood="scaled"))
    assert plan.scaled and plan.names[-1] == "misfit_scale" and plan.specs[-1].kind == "loguniform"
    x = np.array(plan.starts[0])
    logl, blob = Likelihood(plan, 0)(x)
    n = 6  # no marks in a calibration case
    assert logl == pytest.approx(-0.5 * blob[1] / x[-1] ** 2 - n * math.log(x[-1]))


def test_the_assumed_inputs_as_unknowns_leave_the_likelihood_alone_at_their_nominal_values(case, case_plan):
    nominal = reconstruct_forward(case.scenario, SearchOptions(max_evaluations=300))
    plan = plan_posterior(nominal, SearchOptions(), 5, dataclasses.replace(QUICK, with_inputs=True))
    assert plan.inputs == ("road.friction", "A.mass", "B.mass")  # the defaults; rest poses are the likelihood's
    assert plan.specs[plan.names.index("input.road.friction")].kind == "uniform"
    x = np.array(plan.starts[0])
    k = len(plan.problem_names)
    assert Likelihood(plan, 0)(x)[0] == pytest.approx(Likelihood(case_plan, 0)(x[:k])[0], rel=1e-12)
    # a lighter car A, everything else the same, moves the rest poses: the likelihood changes
    y = x.copy()
    y[plan.names.index("input.A.mass")] *= 0.97
    assert Likelihood(plan, 0)(y)[0] != Likelihood(plan, 0)(x)[0]
