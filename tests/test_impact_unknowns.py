"""The first impact's own unknowns: the impulse centre in 2D inside the overlap and the
direction of the impulse off the plane's normal, with their priors, in the simulator, the
search, the posterior and ``simulate --from``."""

import dataclasses
import json
import math
import os

import numpy as np
import pytest

from crashrecon.cli import main
from search.calibration import fixed_restitution
from search.forward import Problem, SearchOptions, reconstruct_forward
from search.posterior import Likelihood, SamplerOptions, plan_posterior
from sim.scenario import load_scenario, parse_scenario
from sim.vehicle import Pose
from sim.world import WHEEL_PRESETS, Motion, World, initial_velocity

from conftest import SCENARIOS, scenario_dict

T1 = os.path.join(SCENARIOS, "jari_t1.toml")
LOCKED = WHEEL_PRESETS["locked"]
BOTH = SearchOptions(fit_impact_centre=True, fit_impact_plane=True, fit_restitution=False)


@pytest.fixture(scope="module")
def t1():
    return fixed_restitution(load_scenario(T1))


def test_centre_and_normal_offsets_have_their_closed_forms(t1):
    fi = World(t1).first
    n, t = np.array(fi.normal), np.array([fi.normal[1], -fi.normal[0]])
    p = np.array(fi.centre_at(0.3, -0.1)) - np.array(fi.center)
    assert p @ t == pytest.approx(0.3, abs=1e-12) and p @ n == pytest.approx(-0.1, abs=1e-12)
    for turn in (-25.0, 0.0, 7.5, 90.0):
        m = np.array(fi.normal_turned(turn))
        assert np.linalg.norm(m) == pytest.approx(1.0, abs=1e-12)
        assert math.degrees(math.atan2(n[0] * m[1] - n[1] * m[0], n @ m)) == pytest.approx(turn, abs=1e-9)
    # the extents are where the overlap ends, across the plane as along it
    ov = np.array(fi.overlap) - np.array(fi.center)
    assert (ov @ n).min() == pytest.approx(fi.normal_extent_m[0]) and (ov @ n).max() == pytest.approx(fi.normal_extent_m[1])
    assert fi.in_overlap(fi.center)
    assert not fi.in_overlap(fi.centre_at(0.0, fi.normal_extent_m[1] + 0.2))


def test_a_turned_impulse_keeps_momentum_and_its_restitution_along_the_turned_normal(t1):
    world = World(t1)
    fi = world.first
    vel = tuple(initial_velocity(v, Motion(40.0)) for v in t1.vehicles)
    normal = fi.normal_turned(15.0)
    tr = world.run(vel, (LOCKED, LOCKED), (0.2, 0.0), None, first_normal=normal)
    e = tr.impacts[0]
    assert e.normal == pytest.approx(normal, abs=1e-12) and e.source == "fitted"
    (va, vb), c = t1.vehicles, np.array(fi.center)
    pa, pb = np.array(e.pre["A"]), np.array(e.pre["B"])
    qa, qb = np.array(e.post["A"]), np.array(e.post["B"])
    # linear momentum, and angular momentum about the centre (the impulse's own point)
    assert va.mass * (qa[:2] - pa[:2]) + vb.mass * (qb[:2] - pb[:2]) == pytest.approx([0.0, 0.0], abs=1e-9)
    ra = c - np.array([va.impact.x, va.impact.y])
    rb = c - np.array([vb.impact.x, vb.impact.y])

    def spin(v, r, s):  # angular momentum about the centre of a car with CG at centre - r
        return v.yaw_inertia * s[2] - v.mass * (r[0] * s[1] - r[1] * s[0])

    assert spin(va, ra, qa) + spin(vb, rb, qb) == pytest.approx(spin(va, ra, pa) + spin(vb, rb, pb), abs=1e-6)

    def approach(sa, sb):  # B's point velocity minus A's at the centre, along the turned normal
        pt = lambda s, r: np.array([s[0] - s[2] * r[1], s[1] + s[2] * r[0]])  # noqa: E731
        return (pt(sb, rb) - pt(sa, ra)) @ np.array(normal)

    assert approach(pa, pb) < 0.0
    assert approach(qa, qb) == pytest.approx(-0.2 * approach(pa, pb), rel=1e-9)


def test_the_priors_and_bounds_of_the_impact_unknowns(t1):
    p = Problem(World(t1), (LOCKED, LOCKED), BOTH)
    assert p.names[2:] == ("centre_m.first", "centre_across_m.first", "plane_deg.first")
    fi = p.world.first
    assert p.bounds[2:] == [fi.plane_extent_m, fi.normal_extent_m, (-40.0, 40.0)]
    x = p.x0({"A": 40.0, "B": 40.0})
    x[4] = 15.0
    assert p.prior_penalty(x) == pytest.approx(1.5 ** 2)  # a normal prior, sd 10 deg; the centre has none
    x[3] = fi.normal_extent_m[1] + 0.2  # beyond the overlap across the plane
    assert not fi.in_overlap(p.centre(x))
    fit, tr = p.fit(x)
    assert tr is None and not fit.collision
    d = scenario_dict()
    d["priors"] = {"plane_sd_deg": 4.0}
    scn = parse_scenario(d, "s.toml")
    q = Problem(World(scn), (LOCKED, LOCKED), dataclasses.replace(BOTH, fit_impact_centre=False))
    assert q.bounds[-1] == (-16.0, 16.0) and "impact plane sd 4 deg" in scn.priors.text()


def _case(t1, turn: float, along: float):
    """T1's poses with rest poses simulated at 40 / 40 km/h, all wheels locked, the first impulse
    acting ``along`` m along the plane and turned ``turn`` deg; no marks."""
    p = Problem(World(t1), (LOCKED, LOCKED), BOTH)
    x = p.x0({"A": 40.0, "B": 40.0})
    x[2], x[4] = along, turn
    tr = p.simulate(x)
    rest = [tr.rest_pose(c) for c in range(2)]
    cars = tuple(dataclasses.replace(v, rest=Pose(q.x, q.y, q.heading_deg), wheels_locked=(True,) * 4,
                                     second_impact_mark=None) for v, q in zip(t1.vehicles, rest))
    scn = dataclasses.replace(t1, vehicles=cars, second_impact=t1.second_impact if tr.impact(2) else None,
                              measured_second_impact=None)
    return scn, x


def test_the_search_fits_a_turned_impulse_at_least_as_well_as_its_truth(t1):
    scn, truth = _case(t1, 12.0, 0.25)
    p = Problem(World(scn), (LOCKED, LOCKED), BOTH)
    at_truth = p.fit(truth)[0]
    assert at_truth.objective == pytest.approx(1.2 ** 2, abs=1e-6)  # the rest poses exact, the prior's share
    x0 = truth.copy()
    x0[4] = 0.0
    assert p.fit(x0)[0].objective > 1.0  # the same centre with the plane's normal: the turn matters here
    r = reconstruct_forward(scn, BOTH, wheels={"A": LOCKED, "B": LOCKED})
    assert r.fit.inside and r.fit.objective <= at_truth.objective
    assert any("fitted impact plane" in n for n in r.notes)


def test_simulate_from_runs_a_fitted_plane_again(t1, tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["reconstruct", T1, "--wheels", "A=locked", "--wheels", "B=locked", "--fit-impact-plane",
                 "--fit-impact-centre", "--max-evaluations", "40", "--quiet", "--json", str(out)]) == 0
    doc = json.loads(out.read_text())
    assert "plane_deg.first" in doc["unknowns"] and len(doc["fitted"]["first_impact_normal"]) == 2
    capsys.readouterr()
    assert main(["simulate", T1, "--from", str(out), "--json", str(tmp_path / "s.json")]) == 0
    assert "first impulse along" in capsys.readouterr().out
    sim = json.loads((tmp_path / "s.json").read_text())
    for vid, v in doc["vehicles"].items():
        for k in ("x", "y", "heading_deg"):
            assert sim["vehicles"][vid]["rest"][k] == pytest.approx(v["rest"][k], abs=1e-9)
    assert main(["reconstruct", T1, "--method", "momentum", "--fit-impact-plane", "--quiet"]) == 2


def test_the_posterior_takes_the_impact_unknowns_with_their_priors(t1):
    scn, truth = _case(t1, 5.0, 0.1)
    nominal = reconstruct_forward(scn, dataclasses.replace(BOTH, max_evaluations=60), wheels={"A": LOCKED, "B": LOCKED})
    plan = plan_posterior(nominal, BOTH, 1, SamplerOptions(max_modes=1, likelihood="normal"))
    specs = dict(zip(plan.names, plan.specs))
    assert specs["plane_deg.first"].kind == "normal" and specs["plane_deg.first"].sd == 10.0
    assert specs["centre_across_m.first"].kind == "uniform"
    like = Likelihood(plan, 0)
    assert like(truth)[0] == pytest.approx(0.0, abs=1e-9)  # the rest poses exact: chi^2 = 0
    out = truth.copy()
    fi = World(scn).first
    out[3] = fi.normal_extent_m[1] + 0.3  # across the plane, beyond the overlap
    assert like(out)[0] == -math.inf
