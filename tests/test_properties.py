"""Invariants checked on many generated cases (hypothesis; the "ci" profile keeps this under
30 s, HYPOTHESIS_PROFILE=thorough runs many more)."""

import math
import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from sim.impact import Body2D, kinetic_energy, solve_forward
from sim.scenario import ScenarioError, load_scenario, parse_scenario
from sim.world import World, initial_velocity, Motion

from conftest import SCENARIOS, car, run_single, scenario_dict

settings.register_profile("ci", max_examples=40, deadline=None, derandomize=True, database=None,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", max_examples=2000, deadline=None)
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "ci"))

finite = dict(allow_nan=False, allow_infinity=False)
mass = st.floats(500.0, 4000.0)
inertia = st.floats(300.0, 8000.0)
coord = st.floats(-5.0, 5.0, **finite)
speed = st.floats(-30.0, 30.0, **finite)
yaw = st.floats(-5.0, 5.0, **finite)
angle = st.floats(0.0, 2 * math.pi)


def momenta(a, va, b, vb):
    """Linear momentum and angular momentum about the origin of both cars."""
    p = a.mass * np.array(va[:2]) + b.mass * np.array(vb[:2])
    ang = sum(bd.mass * (bd.cg[0] * v[1] - bd.cg[1] * v[0]) + bd.inertia * v[2] for bd, v in ((a, va), (b, vb)))
    return p, ang


def assert_conserved(a, va, b, vb, post_a, post_b):
    p0, l0 = momenta(a, va, b, vb)
    p1, l1 = momenta(a, post_a, b, post_b)
    scale = a.mass * 30 + b.mass * 30
    assert np.allclose(p0, p1, atol=1e-9 * scale)
    assert l1 == pytest.approx(l0, abs=1e-9 * scale * 10)


@given(mass, inertia, mass, inertia, coord, coord, coord, coord, speed, speed, yaw, speed, speed, yaw,
       coord, coord, angle, st.floats(0.0, 1.0), st.floats(-1.0, 1.0), st.floats(0.0, 1.0))
def test_every_impulse_conserves_momenta_stays_in_its_friction_cone_and_gains_no_energy(
        ma, ia, mb, ib, xa, ya, xb, yb, vax, vay, wa, vbx, vby, wb, kx, ky, nang, e_n, e_t, mu_c):
    a, b = Body2D(ma, ia, (xa, ya)), Body2D(mb, ib, (xb, yb))
    va, vb = (vax, vay, wa), (vbx, vby, wb)
    n = (math.cos(nang), math.sin(nang))
    for friction in (math.inf, mu_c):
        r = solve_forward(a, va, b, vb, (kx, ky), n, e_n, e_t, friction)
        assert_conserved(a, va, b, vb, r.post_a, r.post_b)
        before = kinetic_energy(a, va) + kinetic_energy(b, vb)
        # no impulse gains energy, whatever the restitution pair and the geometry
        assert r.energy_dissipated_j >= -1e-9 * max(1.0, before)
        if r.u_pre[1] < 0.0:  # closing: the impulse pushes the cars apart, within the cone
            p_n = -(r.impulse[0] * n[0] + r.impulse[1] * n[1])
            p_t = abs(r.impulse[0] * n[1] - r.impulse[1] * n[0])
            assert p_n >= -1e-9 * max(1.0, abs(p_n))
            assert p_t <= friction * p_n + 1e-9 * max(1.0, p_n)


WORLDS = {}


def jari_world(name):
    if name not in WORLDS:
        WORLDS[name] = World(load_scenario(os.path.join(SCENARIOS, f"jari_{name}.toml")))
    return WORLDS[name]


locks = st.tuples(st.booleans(), st.booleans(), st.booleans(), st.booleans())


@settings(max_examples=25)
@given(st.sampled_from(["t1", "t3", "t4", "t5"]), st.floats(5.0, 90.0), st.floats(5.0, 90.0), locks, locks,
       st.floats(0.0, 0.3), st.floats(-1.0, 0.0), st.floats(-15.0, 15.0), st.floats(-1.0, 1.0))
def test_the_world_never_produces_nan_or_infinity(name, sa, sb, la, lb, e_n, e_t, slip, w):
    world = jari_world(name)
    scn = world.scenario
    motions = (Motion(sa, scn.vehicles[0].impact.heading_deg + slip, w), Motion(sb))
    vel = tuple(initial_velocity(v, m) for v, m in zip(scn.vehicles, motions))
    tr = world.run(vel, (la, lb), (e_n, e_t), (e_n, e_t))
    assert np.all(np.isfinite(tr.states)) and np.all(np.isfinite(tr.t)) and np.all(np.isfinite(tr.wheel_forces))
    for e in tr.impacts:
        assert all(math.isfinite(x) for x in e.impulse) and math.isfinite(e.energy_dissipated_j)


@settings(max_examples=30)
@given(st.floats(0.3, 1.2), st.floats(0.5, 40.0), st.floats(-30.0, 30.0), st.floats(-3.0, 3.0),
       st.one_of(st.none(), st.floats(0.4, 0.8)), st.floats(0.9, 1.6))
def test_a_locked_car_on_a_grippy_road_comes_to_rest(mu, v, slip, w, h, k):
    t, states, at_rest = run_single(car(cg_height=h, yaw_radius_of_gyration=k), v, travel_deg=slip, yaw_rate=w,
                                    mu=mu, steps=int(30.0 / 0.004))
    assert at_rest and t[-1] < 30.0
    assert np.all(states[-1, 3:] == 0.0)


def _damage(draw_path, value):
    d = scenario_dict()
    node = d
    for key in draw_path[:-1]:
        node = node[key]
    node[draw_path[-1]] = value
    return d


PATHS = [("road", "friction"), ("vehicle", 0, "mass"), ("vehicle", 1, "width"), ("vehicle", 0, "impact", "x"),
         ("vehicle", 1, "rest", "heading"), ("impact", "restitution_normal"), ("vehicle", 0, "wheels_locked"),
         ("tolerance",), ("vehicle", 1, "front_overhang"), ("vehicle", 0, "id")]
values = st.one_of(st.none(), st.booleans(), st.integers(-10**6, 10**6), st.floats(allow_nan=True), st.text(max_size=5),
                   st.lists(st.floats(-2, 2), max_size=3), st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


@given(st.sampled_from(PATHS), values)
def test_any_damaged_scenario_is_refused_in_one_line_or_read_whole(path, value):
    d = _damage(path, value)
    if value is None:  # a key removed
        node = d
        for key in path[:-1]:
            node = node[key]
        node.pop(path[-1], None)
    try:
        scn = parse_scenario(d, "damaged.toml")
    except ScenarioError as e:
        assert str(e).startswith("damaged.toml: ") and "\n" not in str(e)
        return
    assert len(scn.vehicles) == 2 and all(math.isfinite(v.mass) for v in scn.vehicles)


# ------------------------------------------------------------------ uncertainty inputs (format v1.1)

from sim.inputs import draw, varied_inputs, with_values  # noqa: E402


@given(lo=st.floats(0.1, 1.2), width=st.floats(0.01, 0.3), mean=st.floats(800.0, 3000.0),
       sd=st.floats(1.0, 500.0), seed=st.integers(0, 2**32 - 1), index=st.integers(0, 10**6))
def test_a_drawn_sample_stays_in_its_ranges_and_lands_in_the_scenario(lo, width, mean, sd, seed, index):
    d = scenario_dict()
    d["road"]["friction"] = [lo, lo + width]
    d["vehicle"][0]["mass"] = {"mean": mean, "sd": sd}
    d["impact"]["restitution_normal"] = {"mean": 0.05, "sd": 0.2}
    scn = parse_scenario(d, "drawn.toml")
    inputs = varied_inputs(scn)
    values = draw(inputs, seed, index)
    assert values == draw(inputs, seed, index)
    assert lo <= values["road.friction"] <= lo + width
    assert 100.0 <= values["A.mass"] <= 60000.0
    assert 0.0 <= values["impact.restitution_normal"] <= 1.0
    s = with_values(scn, values)
    assert s.road.friction == values["road.friction"] and s.vehicles[0].mass == values["A.mass"]
    assert s.vehicles[1].rest.x == values["B.rest.x"] and s.vehicles[1].mass == values["B.mass"]
    assert s.impact.restitution_normal.value == values["impact.restitution_normal"]
    # what is not drawn stays as it was
    assert s.vehicles[0].wheelbase == scn.vehicles[0].wheelbase and s.tolerance == scn.tolerance
