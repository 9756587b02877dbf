"""Where a later impact dents each car (sim.dent): closed-form crushes of rectangles, and the
dents of a simulated second impact."""

import math
import os
from types import SimpleNamespace

import numpy as np
import pytest

from search.evidence import evaluate
from sim.dent import dents
from sim.outline import perimeter_distance, point_on_outline, project_on_outline
from sim.scenario import load_scenario
from sim.world import WHEEL_PRESETS, SimConfig, World, kernel_shapes, simulate

from conftest import SCENARIOS
from test_search import made_by_simulator

L, W = 4.4, 1.7
F, R, H = 2.1, 2.1 - 4.4, 0.85


def box():
    return np.array([[F, H], [R, H], [R, -H], [F, -H]])


CAR = SimpleNamespace(front_x=F, rear_x=R, width=W)


def shapes():
    return kernel_shapes([[box()], [box()]])


def test_outline_coordinates_walk_the_outline_and_back():
    per = 2 * (L + W)
    for s in (0.0, 1.3, L, L + 0.4, L + W + 2.0, per - 0.1):
        x, y = point_on_outline(F, R, H, s)
        assert project_on_outline(F, R, H, x, y)[0] == pytest.approx(s % per, abs=1e-9)
    assert perimeter_distance(0.1, per - 0.1, per) == pytest.approx(0.2)


def test_a_front_driven_square_into_a_side_dents_its_own_width_and_the_crushed_area():
    # B, at right angles, drives its front into A's left side 0.5 m ahead of A's CG; A at rest;
    # equal masses, no rebound: both leave at half B's speed, so B closes on A at half its speed
    # on average over the pulse, and the crush is as deep as the crushed area over B's width
    u, target = 8.0, 0.17
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                      [0.5, H + F, -math.pi / 2, 0.0, -u, 0.0]])
    post = np.array([[0.0, -u / 2, 0.0], [0.0, -u / 2, 0.0]])
    (a, b), area, pulse = dents(shapes(), state, post, 0.0, (0.5, H), target, (CAR, CAR))
    depth = target / W
    assert area == pytest.approx(target, rel=1e-6)
    assert pulse == pytest.approx(depth / (u / 2), rel=1e-6)
    start, length, centre, point = a
    assert length == pytest.approx(W, abs=1e-6) and point == pytest.approx((0.5, H), abs=1e-6)
    start, length, centre, point = b
    # B's whole front, and as much of each side as went in
    assert length == pytest.approx(W + 2 * depth, abs=1e-6) and point == pytest.approx((F, 0.0), abs=1e-6)


def test_a_sliding_corner_dents_from_the_first_touch_to_where_the_crush_is_taken_up():
    # B's front-right corner touches A's left side at x = 0 with B turned -45 deg, and slides on
    # along A (speed v_t) while its approach (v_n) stops: the crush is a right-angled triangle,
    # as deep as the square root of its area, whose corner has slid v_t T along A
    v_t, v_n, target = 6.0, 2.0, 0.04
    th = math.radians(-45.0)
    cx, cy = F * math.cos(th) + H * math.sin(th), F * math.sin(th) - H * math.cos(th)
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                      [0.0 - cx, H - cy + 1e-9, th, v_t, -v_n, 0.0]])
    post = np.array([[0.0, 0.0, 0.0], [v_t, 0.0, 0.0]])
    (a, b), area, pulse = dents(shapes(), state, post, 0.0, (0.0, H), target, (CAR, CAR))
    depth = math.sqrt(target)
    assert area == pytest.approx(target, rel=1e-6)
    assert pulse == pytest.approx(depth / (v_n / 2), rel=1e-6)
    start, length, centre, point = a
    # along A's left side, s runs backwards from the front-left corner: the touch (x = 0) is the
    # stretch's end, and the crush's leading edge, v_t T + depth ahead of it, its start
    assert start == pytest.approx(F - (v_t * pulse + depth), abs=1e-6)
    assert start + length == pytest.approx(F, abs=1e-6)
    assert point[0] == pytest.approx((v_t * pulse + depth) / 2, abs=1e-6)
    # on B the dent is round its corner, as deep along each edge as the crush reaches
    start, length, centre, point = b
    assert length == pytest.approx(2 * depth * math.sqrt(2), abs=1e-6)
    assert point == pytest.approx((F, -H), abs=1e-6)


def test_a_corner_sliding_off_the_end_takes_up_any_crush_its_deepest_overlap_holds():
    # B's corner slides along A's left side and off its front end: the overlap rises, then falls
    # as the corner passes the end. Any crush up to the deepest overlap is taken up exactly on the
    # way there; a larger one dents only as far as the deepest overlap
    th = math.radians(-45.0)
    cx, cy = F * math.cos(th) + H * math.sin(th), F * math.sin(th) - H * math.cos(th)
    x0 = F - 0.4
    state = np.array([[0.0, 0.0, 0.0, 0.0, 0.0, 0.0],
                      [x0 - cx, H - cy + 1e-9, th, 10.0, -1.0, 0.0]])
    post = np.array([[0.0, 0.0, 0.0], [10.0, 0.0, 0.0]])
    (_, b), peak, _ = dents(shapes(), state, post, 0.0, (x0, H), 1e3, (CAR, CAR))
    assert 0.0 < peak < 1e3
    for share in (0.05, 0.2, 0.45, 0.7, 0.9, 0.99):
        _, area, _ = dents(shapes(), state, post, 0.0, (x0, H), share * peak, (CAR, CAR))
        assert area == pytest.approx(share * peak, rel=1e-6)


@pytest.fixture(scope="module")
def second_impact_case():
    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    return made_by_simulator(base, {"A": 40.0, "B": 40.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["locked"]},
                             (0.3, 0.0), (0.3, 0.0))


def test_a_simulated_second_impact_dents_both_cars_by_the_first_impacts_energy_per_area(second_impact_case):
    scn, tr = second_impact_case
    world = World(scn)
    k1, k2 = tr.impact(1), tr.impact(2)
    assert k2.dents is not None and set(k2.dents) == set(scn.ids)
    want = world.first.overlap_area_m2 * k2.energy_dissipated_j / k1.energy_dissipated_j
    for vid, d in k2.dents.items():
        # the crush the energy asks for, unless the bodies turn out of each other first
        assert 0.0 < d.crush_m2 <= want * (1 + 1e-6) and d.length_m > 0.0
        v = scn.vehicle(vid)
        # the first touch lies on the dent
        s_touch = _touch_coordinate(v, tr, k2, scn.ids.index(vid))
        per = 2 * (v.length + v.width)
        assert (s_touch - d.start_m) % per <= d.length_m + 1e-6
    assert tr.impact(1).dents is None  # the first impact's crush is the evidence itself


def _touch_coordinate(v, tr, k, c):
    st = tr.state_at(k.time_s)[c]
    co, sn = math.cos(st[2]), math.sin(st[2])
    ex, ey = k.center[0] - st[0], k.center[1] - st[1]
    return project_on_outline(v.front_x, v.rear_x, v.width / 2, co * ex + sn * ey, -sn * ex + co * ey)[0]


def test_marks_are_matched_at_the_dent_centre_and_the_what_if_at_the_first_touch(second_impact_case):
    scn, tr = second_impact_case
    fit = evaluate(scn, tr)  # the case's marks are its dents' centres
    assert fit.marks_matched and all(m.error_m < 0.01 and m.dent_length_m > 0 for m in fit.marks)
    touch = simulate(scn, {"A": 40.0, "B": 40.0}, config=SimConfig(dents=False))
    k = touch.impact(2)
    assert k.dents is None and k.time_s == tr.impact(2).time_s  # the same motion
    moved = evaluate(scn, touch)
    assert all(m.dent_length_m is None for m in moved.marks)
    # the first touch is one end of a dent, not its centre: the marks are then that far off
    for c, (m, v) in enumerate(zip(moved.marks, scn.vehicles)):
        d = tr.impact(2).dents[v.id]
        per = 2 * (v.length + v.width)
        assert m.error_m == pytest.approx(perimeter_distance(_touch_coordinate(v, touch, k, c), d.centre_m, per), abs=0.01)
    assert max(m.error_m for m in moved.marks) > 0.05
