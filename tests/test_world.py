"""The forward simulation as a whole: impacts, second contact, step-size independence."""

import dataclasses
import math
import os

import numpy as np
import pytest

from sim.geometry import to_world
from sim.scenario import load_scenario, parse_scenario
from sim.world import SimConfig, SimulationError, World, initial_velocity, Motion, simulate, WHEEL_PRESETS

from conftest import SCENARIOS, scenario_dict

LOCKED = {"A": WHEEL_PRESETS["locked"], "B": WHEEL_PRESETS["locked"]}


def jari(name):
    return load_scenario(os.path.join(SCENARIOS, f"jari_{name}.toml"))


def test_collinear_centred_rear_end_gives_no_yaw(rear_end):
    tr = simulate(rear_end, {"A": 50.0, "B": 20.0})
    assert len(tr.impacts) >= 1
    assert np.max(np.abs(tr.states[:, :, 5])) < 1e-9
    assert np.max(np.abs(tr.states[:, :, 1])) < 1e-9
    assert all(tr.at_rest)


def test_rear_end_first_impulse_conserves_momentum_and_hits_restitution(rear_end):
    tr = simulate(rear_end, {"A": 50.0, "B": 20.0})
    e = tr.impacts[0]
    ma, mb = rear_end.vehicles[0].mass, rear_end.vehicles[1].mass
    p0 = ma * e.pre["A"][0] + mb * e.pre["B"][0]
    p1 = ma * e.post["A"][0] + mb * e.post["B"][0]
    assert p1 == pytest.approx(p0, rel=1e-12)
    closing = e.pre["A"][0] - e.pre["B"][0]
    parting = e.post["B"][0] - e.post["A"][0]
    assert parting == pytest.approx(0.1 * closing, rel=1e-9)


def test_cars_that_do_not_close_get_no_impulse(rear_end):
    tr = simulate(rear_end, {"A": 10.0, "B": 30.0})
    assert tr.impacts == ()
    assert any("not closing" in n for n in tr.notes)


def test_impact_poses_that_do_not_touch_are_an_error():
    d = scenario_dict()
    d["vehicle"][1]["impact"]["x"] = 9.0
    from sim.world import SimulationError
    with pytest.raises(SimulationError, match="do not touch"):
        World(parse_scenario(d, "apart.toml"))


def test_full_crush_cuts_the_overlap_out_of_both_bodies():
    scn = jari("t1")
    w = World(scn, SimConfig(crush="full"))
    from sim.geometry import area
    for c, v in enumerate(scn.vehicles):
        full = v.length * v.width
        kept = sum(area(p) for p in w.pieces[c])
        assert kept == pytest.approx(full - w.first.overlap_area_m2, rel=1e-9)
    # the default plane of a T-bone lies along the struck car's long axis
    assert w.first.struck == "B" and math.isclose(abs(math.cos(math.radians(w.first.plane_angle_deg))), 1.0)


def second_impact_case(dt=SimConfig().dt_s):
    # JARI T3's poses with A rolling freely: the cars part, and A catches B again. (At the test's
    # speeds with both cars locked, A's crushed front stays in B's crushed side until they
    # part, and nothing strikes a second time.)
    scn = jari("t3")
    return scn, simulate(scn, {"A": 40.0, "B": 40.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["locked"]},
                         restitution=(0.3, 0.0), second_restitution=(0.3, 0.0), config=SimConfig(dt_s=dt))


def test_second_contact_is_detected_in_a_jari_scenario():
    scn, tr = second_impact_case()
    k = tr.impact(2)
    assert k is not None and k.source == "pymunk"
    assert 0.1 < k.time_s < 2.0
    # the contact is where the bodies touch: the centre lies on both (crushed) outlines' boundary
    i = int(np.searchsorted(tr.t, k.time_s))
    for c in range(2):
        s = tr.states[i, c]
        edges = [(poly[j], poly[(j + 1) % len(poly)]) for poly in (to_world(p, s[0], s[1], s[2]) for p in tr.outlines[c])
                 for j in range(len(poly))]
        assert min(_dist_to_segment(np.array(k.center), a, b) for a, b in edges) < 0.05
    # and it is a real impact: closing contact points, energy lost
    assert k.energy_dissipated_j > 0 and not k.energy_gain


def _dist_to_segment(p, a, b):
    t = np.clip((p - a) @ (b - a) / ((b - a) @ (b - a)), 0, 1)
    return float(np.linalg.norm(p - (a + t * (b - a))))


def test_results_do_not_move_with_the_time_step():
    dt = SimConfig().dt_s
    _, coarse = second_impact_case(dt)
    _, fine = second_impact_case(dt / 4)
    # the held contact before the second impact is integrated on half steps: its error, about
    # first order in that (the contact points jump as faces take over), is what remains
    for c in range(2):
        a, b = coarse.rest_pose(c), fine.rest_pose(c)
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.03
        assert abs(a.heading_deg - b.heading_deg) < 1.0
    ka, kb = coarse.impact(2), fine.impact(2)
    assert ka is not None and kb is not None
    assert math.hypot(ka.center[0] - kb.center[0], ka.center[1] - kb.center[1]) < 0.05


def test_the_crash_pulse_model_does_not_move_with_the_time_step():
    # the same second-impact case under the crash pulse (bodies passing through the impact zones):
    # it strikes six times. A damper that took part of a fast point's approach before the strike
    # took a share that shrank with the step (rest poses 8.8 cm apart between dt and dt/4)
    from sim.models import model_config

    scn = jari("t3")
    runs = [simulate(scn, {"A": 40.0, "B": 40.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["locked"]},
                     restitution=(0.3, 0.0), second_restitution=(0.3, 0.0),
                     config=model_config("pulse", SimConfig(dt_s=dt))) for dt in (SimConfig().dt_s, SimConfig().dt_s / 4)]
    assert len(runs[0].impacts) == len(runs[1].impacts) >= 4
    for c in range(2):
        a, b = runs[0].rest_pose(c), runs[1].rest_pose(c)
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.01
        assert abs(a.heading_deg - b.heading_deg) < 0.1
    for ka, kb in zip(runs[0].impacts, runs[1].impacts):
        assert ka.energy_dissipated_j == pytest.approx(kb.energy_dissipated_j, rel=0.01, abs=5.0)


def test_passing_through_ignores_later_contacts():
    scn = jari("t3")
    w = World(scn)
    vel = tuple(initial_velocity(v, Motion(v.measured_speed_kmh)) for v in scn.vehicles)
    tr = w.run(vel, (WHEEL_PRESETS["locked"],) * 2, (0.1, 0.0), (0.1, 0.0), detect=False)
    assert len(tr.impacts) == 1 and tr.impacts[0].contacts == 1


def test_trajectory_round_trips_through_json():
    _, tr = second_impact_case()
    from sim.trajectory import Trajectory
    back = Trajectory.from_dict(tr.to_dict())
    assert np.allclose(back.states, tr.states, atol=1e-6)
    assert [e.index for e in back.impacts] == [e.index for e in tr.impacts]
    assert back.impacts[1].center == pytest.approx(tr.impacts[1].center, abs=1e-4)


def _impact_penetration(world, scn):
    from sim.kernel import penetration
    state = np.array([[v.impact.x, v.impact.y, v.impact.heading_rad, 0, 0, 0] for v in scn.vehicles], float)
    sh = world._shapes
    buf = np.zeros((sh.pieces.shape[1], 8, 2))
    return penetration(state, sh.pieces, sh.npieces, sh.nverts, sh.radius, buf, buf.copy())


@pytest.mark.parametrize("name", ["t1", "t2", "t3", "t4", "t5"])
def test_split_crush_takes_the_overlap_once(name):
    scn = jari(name)
    w = World(scn)  # the default crush
    from sim.geometry import area
    kept = [sum(area(p) for p in w.pieces[c]) for c in range(2)]
    lost = [v.length * v.width - k for v, k in zip(scn.vehicles, kept)]
    # the areas the cars lost add up to the overlap, shared equally at equal stiffness
    assert sum(lost) == pytest.approx(w.first.overlap_area_m2, rel=1e-6)
    assert lost[0] == pytest.approx(lost[1], rel=1e-6)
    assert w.first.crush_lost_m2 == pytest.approx(lost, rel=1e-6)
    # the crushed bodies meet: no interpenetration at the impact pose, and no gap either
    assert abs(_impact_penetration(w, scn)) < 1e-6


def test_split_crush_follows_the_crush_stiffness():
    scn = jari("t4")
    stiff = dataclasses.replace(scn, vehicles=(dataclasses.replace(scn.vehicles[0], crush_stiffness=2.0),
                                               scn.vehicles[1]))
    w = World(stiff)
    a, b = w.first.crush_lost_m2
    # twice as stiff takes half the crush of the other car: a third of the overlap
    assert a == pytest.approx(w.first.overlap_area_m2 / 3, rel=1e-6)
    assert a + b == pytest.approx(w.first.overlap_area_m2, rel=1e-6)
    assert abs(_impact_penetration(w, stiff)) < 1e-6


def test_full_crush_leaves_a_gap_the_split_crush_does_not():
    scn = jari("t1")
    full, split = World(scn, SimConfig(crush="full")), World(scn, SimConfig(crush="split"))

    # the full cut leaves a void where the overlap was: the impact centre is far from car A's
    # remaining outline, while with the split cut it lies close to it
    def dist_to_car(world, c):
        v = scn.vehicles[c]
        pts = [to_world(p, v.impact.x, v.impact.y, v.impact.heading_rad) for p in world.pieces[c]]
        k = np.array(world.first.center)
        return min(_dist_to_segment(k, poly[i], poly[(i + 1) % len(poly)]) for poly in pts for i in range(len(poly)))
    assert dist_to_car(full, 0) > 0.3 and dist_to_car(split, 0) < 0.05


def test_a_second_impact_after_parting_does_not_move_with_the_step():
    # the cars part and strike again: the first touch is bisected to 1 us, so the step does not
    # decide when and where; what remains is the integration's own error on the way there
    runs = [second_impact_case(dt)[1] for dt in (0.004, 0.0008)]
    assert runs[0].impact(2) is not None and runs[0].impact(2).source == "pymunk"
    assert runs[0].impact(2).time_s == pytest.approx(runs[1].impact(2).time_s, abs=0.005)
    assert math.dist(runs[0].impact(2).center, runs[1].impact(2).center) < 0.05


def test_closed_form_finish_of_a_straight_rolling_car_matches_the_integration():
    scn = jari("t1")
    vel = tuple(initial_velocity(v, Motion(40.0)) for v in scn.vehicles)
    wheels = (WHEEL_PRESETS["locked"], WHEEL_PRESETS["free"])
    stepped = World(scn, SimConfig(coast=False, max_time_s=120.0)).run(vel, wheels)  # B rolls for 37 s
    coasted = World(scn, SimConfig(coast=True)).run(vel, wheels)
    assert all(stepped.at_rest) and all(coasted.at_rest)
    assert len(coasted.t) < len(stepped.t) / 2  # most of the roll-out was not stepped
    for c in range(2):
        a, b = stepped.rest_pose(c), coasted.rest_pose(c)
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.01 and abs(a.heading_deg - b.heading_deg) < 0.01
    # the stepped run stops at v_stop (0.01 m/s), 0.07 s before a roll at 0.15 m/s^2 reaches zero
    assert coasted.duration_s == pytest.approx(stepped.duration_s, abs=0.1)
    # the samples written along the coast decelerate uniformly (rolling resistance only)
    i = int(np.argmax(np.diff(coasted.t) > 0.9 * 0.05))
    seg = slice(i + 1, len(coasted.t) - 1)
    speed = np.hypot(coasted.states[seg, 1, 3], coasted.states[seg, 1, 4])
    decel = -np.diff(speed) / np.diff(coasted.t[seg])
    assert np.allclose(decel, decel[0], rtol=1e-6) and decel[0] == pytest.approx(0.015 * 9.80665, rel=0.02)


def test_a_rolling_car_is_followed_to_rest_past_the_step_limit(rear_end):
    # B, rolling freely, is pushed ahead by A (locked) and rolls on for far longer than 30 s
    tr = World(rear_end).run(((50 / 3.6, 0.0, 0.0), (10 / 3.6, 0.0, 0.0)), (WHEEL_PRESETS["locked"], WHEEL_PRESETS["free"]))
    assert all(tr.at_rest) and tr.duration_s > SimConfig().max_time_s


def test_impact_poses_at_first_contact_are_taken_with_their_point_and_plane():
    # poses that touch without overlapping, as impulse tools record the first contact: the
    # centre and the plane must then be given, and no crush is taken
    doc = scenario_dict()
    doc["vehicle"][1]["impact"]["x"] = 4.3  # B's rear exactly at A's front (2.1 + 2.2)
    with pytest.raises(SimulationError, match="do not touch.*impact.point and impact.plane_angle"):
        World(parse_scenario(doc, "first_contact"))
    doc["impact"].update({"point": [2.1, 0.0], "plane_angle": 90.0})
    scn = parse_scenario(doc, "first_contact")
    w = World(scn)
    assert w.first.overlap_area_m2 < 1e-9 and w.first.crush_lost_m2 == pytest.approx((0.0, 0.0), abs=1e-9)
    assert any("first contact" in x for x in w.first.warnings)
    tr = simulate(scn, {"A": 50.0, "B": 20.0})
    e = tr.impact(1)
    assert e is not None and e.center == (2.1, 0.0)
    assert e.achieved_restitution[0] == pytest.approx(scn.restitution("first")[0], abs=1e-9)
    # a point off the bodies is refused
    doc["impact"]["point"] = [2.1, 1.5]
    with pytest.raises(SimulationError, match="impact.point"):
        World(parse_scenario(doc, "first_contact"))
