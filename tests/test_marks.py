"""Second-impact marks matched on the bodies: geometry, the fit, and a search that refuses the
motion when the marks are on the wrong side."""

import dataclasses
import math
import os

import numpy as np
import pytest

from search.evidence import evaluate
from search.forward import SearchOptions, reconstruct_forward
from search.marks import match_mark, outline_position, perimeter_m
from sim.geometry import to_world
from sim.scenario import ScenarioError, load_scenario, parse_scenario
from sim.vehicle import Mark
from sim.world import WHEEL_PRESETS

from conftest import SCENARIOS, scenario_dict, to_toml
from test_search import made_by_simulator

LOCKED = WHEEL_PRESETS["locked"]


def car(side="right", offset=1.65):
    base = load_scenario(os.path.join(SCENARIOS, "jari_t1.toml")).vehicles[1]
    return dataclasses.replace(base, second_impact_mark=Mark(side, offset))


def test_outline_position_walks_the_outline_counter_clockwise():
    v = car()
    f, r, h = v.front_x, v.rear_x, v.width / 2
    s, sides, q = outline_position(v, np.array([f, h]))
    assert s == pytest.approx(0.0) and set(sides) == {"left", "front"}
    s, sides, _ = outline_position(v, np.array([0.0, h + 0.4]))  # outside, beside the left side
    assert sides == ("left",) and s == pytest.approx(f)
    s, sides, _ = outline_position(v, np.array([r - 0.2, 0.1]))  # behind the rear
    assert sides == ("rear",) and s == pytest.approx(v.length + h - 0.1)
    s, sides, q = outline_position(v, np.array([1.0, -h + 0.05]))  # inside, near the right side
    assert sides == ("right",) and s == pytest.approx(v.length + v.width + (1.0 - r)) and q[1] == pytest.approx(-h)
    assert perimeter_m(v) == pytest.approx(2 * (v.length + v.width))


def test_a_strike_on_the_other_side_is_as_far_as_the_way_round_the_body():
    v = car("right", 1.65)
    pose = (3.0, -2.0, math.radians(130.0))
    # the mirror point on the left side: round the front is the short way
    left = to_world(np.array([[1.65, v.width / 2]]), *pose)[0]
    m = match_mark(v, tuple(left), pose, 0.3)
    assert not m.matched and m.struck_sides == ("left",)
    assert m.error_m == pytest.approx(2 * (v.front_x - 1.65) + v.width)
    # on the right side, 0.2 m behind the mark, 5 cm off the body: matched, 0.2 m along
    near = to_world(np.array([[1.45, -v.width / 2 - 0.05]]), *pose)[0]
    m = match_mark(v, tuple(near), pose, 0.3)
    assert m.matched and m.struck_sides == ("right",) and m.error_m == pytest.approx(0.2)
    assert m.struck_along_m == pytest.approx(1.45)
    # 0.4 m behind it: the right side, but outside the tolerance
    far = to_world(np.array([[1.25, -v.width / 2]]), *pose)[0]
    assert not match_mark(v, tuple(far), pose, 0.3).matched


def test_a_corner_mark_is_matched_just_round_the_corner():
    v = car("right", v_front := 2.10)
    assert v_front < v.front_x
    pose = (0.0, 0.0, 0.0)
    m = match_mark(v, (v.front_x + 0.02, -v.width / 2 + 0.1), pose, 0.3)
    assert m.struck_sides == ("front",) and m.matched
    assert m.error_m == pytest.approx((v.front_x - 2.10) + 0.1)


@pytest.fixture(scope="module")
def second_impact_case():
    # JARI T3's poses, car A rolling freely: the cars part and A catches B again
    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    scn, tr = made_by_simulator(base, {"A": 40.0, "B": 40.0}, {"A": WHEEL_PRESETS["free"], "B": LOCKED},
                                (0.3, 0.0), (0.3, 0.0))
    assert tr.impact(2) is not None
    return scn, tr


def mirrored(scn):
    flip = {"left": "right", "right": "left"}
    out = []
    for v in scn.vehicles:
        m = v.second_impact_mark
        if m.side in flip:
            m = Mark(flip[m.side], m.offset)
        else:
            m = Mark(m.side, -m.offset)
        out.append(dataclasses.replace(v, second_impact_mark=m))
    return dataclasses.replace(scn, vehicles=tuple(out))


def test_the_true_motion_matches_its_marks_and_fails_the_mirrored_ones(second_impact_case):
    scn, tr = second_impact_case
    fit = evaluate(scn, tr)
    assert fit.inside and fit.marks_matched and all(m.error_m < 0.01 for m in fit.marks)
    bad = evaluate(mirrored(scn), tr)
    assert bad.rest_inside and bad.marks_matched is False and not bad.inside
    assert any(m.error_m > 1.0 for m in bad.marks)


def test_no_second_impact_where_marks_show_one_is_no_fit_and_costs_more_than_any_strike(rear_end):
    scn, tr = made_by_simulator(rear_end, {"A": 50.0, "B": 20.0}, {"A": LOCKED, "B": LOCKED}, (0.1, 0.0))
    assert tr.impact(2) is None
    marked = dataclasses.replace(scn, vehicles=tuple(dataclasses.replace(v, second_impact_mark=Mark("left", 0.0))
                                                     for v in scn.vehicles))
    fit = evaluate(marked, tr)
    assert fit.rest_inside and fit.marks_matched is False and not fit.inside
    worst_strike = sum((0.5 * perimeter_m(v) / scn.tolerance.mark_m) ** 2 for v in marked.vehicles)
    assert fit.objective >= worst_strike
    assert evaluate(scn, tr).inside  # the same motion without marks fits


def test_a_search_refuses_the_true_motion_when_the_marks_are_on_the_wrong_side(second_impact_case):
    scn, _ = second_impact_case
    r = reconstruct_forward(mirrored(scn), SearchOptions(max_evaluations=300))
    assert not r.converged or r.fit.marks_matched
    assert not (r.fit.inside and all(abs(s - 40.0) < 0.5 for s in r.speeds_kmh.values()))
    assert any("mark" in n for n in r.notes) or r.fit.marks_matched


def test_the_mark_tolerance_is_read_from_the_file(tmp_path):
    d = scenario_dict()
    assert parse_scenario(d).tolerance.mark_m == 0.3  # the default
    d.setdefault("tolerance", {})["mark"] = 0.5
    p = tmp_path / "s.toml"
    p.write_text(to_toml(d))
    assert load_scenario(str(p)).tolerance.mark_m == 0.5
    d["tolerance"]["mark"] = -1.0
    with pytest.raises(ScenarioError, match=r"tolerance.*mark"):
        parse_scenario(d)


def test_a_drawn_case_carries_the_marks_its_own_second_impact_left():
    from search.calibration import draw_case  # noqa: PLC0415
    from sim.world import Motion, World, initial_velocity  # noqa: PLC0415

    base = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    case = draw_case(base, 1, 0, marks=True, noise=0.0, second_impact=True)
    scn = case.scenario
    assert all(v.second_impact_mark is not None for v in scn.vehicles)
    vel = tuple(initial_velocity(v, Motion(s)) for v, s in zip(scn.vehicles, case.speeds_kmh))
    tr = World(scn).run(vel, case.wheels, *case.restitution)
    assert tr.impact(2) is not None
    fit = evaluate(scn, tr)
    assert fit.inside and fit.marks_matched and all(m.error_m < 0.01 for m in fit.marks)
    assert evaluate(mirrored(scn), tr).marks_matched is False
    plain = draw_case(base, 1, 0)
    assert all(v.second_impact_mark is None for v in plain.scenario.vehicles)
