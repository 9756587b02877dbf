"""Contacts that hold: crushed bodies never pass into each other, a contact that persists pushes
and rubs without rebound, and an impact's own figures stay its impulse's."""

import dataclasses
import math
import os
import re

import numpy as np
import pytest

from sim.contact import contact_forces, new_held
from sim.geometry import area, intersect_convex, to_world
from sim.kernel import penetration
from sim.scenario import load_scenario
from sim.units import ms_to_kmh
from sim.world import WHEEL_PRESETS, SimConfig, World, kernel_shapes, simulate

from conftest import SCENARIOS

TESTS = ["t1", "t2", "t3", "t4", "t5"]


def jari(name):
    return load_scenario(os.path.join(SCENARIOS, f"jari_{name}.toml"))


def at_test_speeds(name, wheels_a, e=(0.10, 0.0), wheels_b="locked"):
    scn = jari(name)
    speeds = {v.id: v.measured_speed_kmh for v in scn.vehicles}
    tr = simulate(scn, speeds, {"A": WHEEL_PRESETS[wheels_a], "B": WHEEL_PRESETS[wheels_b]},
                  restitution=e, second_restitution=e)
    return scn, tr


def depths(tr):
    """Signed penetration of the crushed bodies at every recorded sample (positive: inside)."""
    sh = kernel_shapes([list(p) for p in tr.outlines])
    buf = np.zeros((sh.pieces.shape[1], sh.pieces.shape[2], 2))
    return np.array([penetration(s, sh.pieces, sh.npieces, sh.nverts, sh.radius, buf, buf.copy()) for s in tr.states])


def overlap_m2(tr, s):
    return sum(area(o) for pa in tr.outlines[0] for pb in tr.outlines[1]
               if len(o := intersect_convex(to_world(pa, *s[0, :3]), to_world(pb, *s[1, :3]))) >= 3)


def achieved_normal_restitution(scn, e):
    """From the impact's pre-impact velocities and its velocity changes, at the body points that
    were at its centre (worked out here, not read from the event)."""
    eta = np.array(e.normal)
    cg = [np.array((v.impact.x, v.impact.y)) if e.index == 1 else None for v in scn.vehicles]
    u = []
    for vel in (e.pre, {k: tuple(np.add(e.pre[k], e.velocity_change[k])) for k in e.pre}):
        pts = []
        for c, vid in enumerate(scn.ids):
            r = np.array(e.center) - cg[c]
            vx, vy, w = vel[vid]
            pts.append(np.array([vx - w * r[1], vy + w * r[0]]))
        u.append(pts[1] - pts[0])
    return -float(u[1] @ eta) / float(u[0] @ eta)


def test_all_rolling_t2_never_overlaps_more_than_a_centimetre():
    # the case where car A drove 1.65 m into B and out the other side
    _, tr = at_test_speeds("t2", "free", (0.0, -1.0), "free")
    assert all(tr.at_rest)
    assert depths(tr)[1:].max() < 0.01
    assert max(overlap_m2(tr, s) for s in tr.states[1:]) < 0.03
    ph = tr.impact(1).contact_phase
    assert ph is not None and ph.end_time_s - ph.start_time_s > 1.0  # the cars pushed each other a while


def test_a_free_rolling_car_catching_a_locked_one_rests_against_it_not_inside(rear_end):
    # A rolls freely into B, which is locked: they part, A catches B again and pushes it until
    # both stop
    tr = simulate(rear_end, {"A": 50.0, "B": 20.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["locked"]},
                  restitution=(0.1, 0.0), second_restitution=(0.1, 0.0))
    assert all(tr.at_rest)
    d = depths(tr)
    assert d[1:].max() < 0.01  # never more than a centimetre inside, at any sample
    assert -0.02 < d[-1] < 0.01  # and at rest it is in contact: not inside, not apart
    ph = tr.impacts[-1].contact_phase
    assert ph is not None and ph.energy_dissipated_j > 0.0 and ph.end_time_s > ph.start_time_s + 0.5
    # the push is a force between the cars: momentum passes from A to B, none is made
    m = {v.id: v.mass for v in rear_end.vehicles}
    dp = [m["A"] * ph.velocity_change["A"][k] + m["B"] * ph.velocity_change["B"][k] for k in range(2)]
    assert dp == pytest.approx([0.0, 0.0], abs=1e-6 * m["A"])
    assert ph.velocity_change["A"][0] == pytest.approx(ph.impulse[0] / m["A"], rel=1e-9)
    assert ph.velocity_change["B"][0] > 0.5  # B was pushed along


@pytest.mark.parametrize("e_t", [-1.0, -0.5, 0.0])
@pytest.mark.parametrize("name", TESTS)
def test_the_first_impact_achieves_its_normal_restitution_at_its_centre(name, e_t):
    scn, tr = at_test_speeds(name, "front", (0.10, e_t))
    e = tr.impact(1)
    assert achieved_normal_restitution(scn, e) == pytest.approx(0.10, abs=0.02)
    assert e.achieved_restitution[0] == pytest.approx(achieved_normal_restitution(scn, e), abs=1e-9)
    assert e.energy_dissipated_j > 0.0 and not e.energy_gain
    # the tangential target is met unless the contact slid at its friction limit
    if e.impulse_rule == "restitution" and math.isfinite(e.achieved_restitution[1]):
        assert e.achieved_restitution[1] == pytest.approx(e_t, abs=1e-6)
    p_n = -(e.impulse[0] * e.normal[0] + e.impulse[1] * e.normal[1])
    p_t = abs(e.impulse[0] * e.normal[1] - e.impulse[1] * e.normal[0])
    assert p_t <= SimConfig().contact_friction * p_n + 1e-6


@pytest.mark.parametrize("name", TESTS)
def test_an_impact_conserves_momentum_and_its_contact_phase_does_too(name):
    scn, tr = at_test_speeds(name, "front")
    m = {v.id: v.mass for v in scn.vehicles}
    a, b = scn.ids
    for e in tr.impacts:
        assert e.contacts == 1
        assert e.delta_v_kmh(a) == pytest.approx(ms_to_kmh(np.hypot(*e.impulse) / m[a]), rel=1e-9)
        dp = [m[a] * e.velocity_change[a][k] + m[b] * e.velocity_change[b][k] for k in range(2)]
        assert dp == pytest.approx([0.0, 0.0], abs=1e-6 * np.hypot(*e.impulse))
        ph = e.contact_phase
        if ph is not None:
            dp = [m[a] * ph.velocity_change[a][k] + m[b] * ph.velocity_change[b][k] for k in range(2)]
            assert dp == pytest.approx([0.0, 0.0], abs=1e-6 * max(1.0, np.hypot(*ph.impulse)))
            assert e.time_s <= ph.start_time_s <= ph.end_time_s


def test_contact_forces_are_equal_opposite_bounded_by_friction_and_only_push():
    scn = jari("t3")
    w = World(scn)
    sh = w._shapes
    s = np.array([[v.impact.x, v.impact.y, v.impact.heading_rad, 0.0, 0.0, 0.0] for v in scn.vehicles])
    s[0, 0] += 0.01  # A 1 cm further into B
    s[0, 3:] = (1.0, 0.3, 0.4)  # closing and sliding
    held = new_held(0.5, 20.0, 1.0, 0.01, 0.1)
    buf = np.zeros((sh.pieces.shape[1], sh.pieces.shape[2], 2))
    gf = np.zeros((2, 3))
    n, power = contact_forces(s, w._params.car, sh, held, buf, buf.copy(), np.zeros((32, 5)), gf)
    assert n > 0
    assert gf[0, :2] == pytest.approx(-gf[1, :2], abs=1e-9)
    # angular momentum about the origin: the forces act at one point on both cars
    torque = sum(s[c, 0] * gf[c, 1] - s[c, 1] * gf[c, 0] + gf[c, 2] for c in range(2))
    assert torque == pytest.approx(0.0, abs=1e-6 * np.hypot(*gf[0, :2]))
    # on B the force points from A into B's side (+x here), and friction is within mu
    f_n, f_t = gf[1, 0], abs(gf[1, 1])
    assert f_n > 0.0 and f_t <= 0.5 * f_n + 1e-9
    assert power < 0.0  # closing and sliding: the contact takes energy out
    # apart, nothing
    s[0, 0] -= 0.1
    n, _ = contact_forces(s, w._params.car, sh, held, buf, buf.copy(), np.zeros((32, 5)), gf)
    assert not gf.any()


def test_the_report_gives_the_impulse_and_its_contact_phase_and_no_negative_zero(capsys):
    from crashrecon.cli import main
    path = os.path.join(SCENARIOS, "jari_t3.toml")
    assert main(["simulate", path, "--speed", "A=49.7", "--speed", "B=16.3", "--wheels", "A=locked",
                 "--wheels", "B=locked", "--restitution", "0.1,0", "--second-restitution", "0.1,0"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("impact 1"))
    assert "achieved at its centre e_n 0.10" in lines[i]
    assert any(ln.strip().startswith("then in contact t=0.000-") and "steps held" in ln for ln in lines[i + 1:i + 3])
    assert not re.search(r"-0\.0+(?![0-9])", out)  # no negative zero


def test_pdof_and_ees_of_a_rear_end_and_a_t_bone(rear_end):
    tr = simulate(rear_end, {"A": 50.0, "B": 20.0})
    e = tr.impact(1)
    # the car behind is struck at its front, the one ahead from behind
    assert e.pdof_deg["A"] == pytest.approx(0.0, abs=1e-6)
    assert abs(e.pdof_deg["B"]) == pytest.approx(180.0, abs=1e-6)
    m = {v.id: v.mass for v in rear_end.vehicles}
    energy = sum(0.5 * m[k] * (e.ees_kmh[k] / 3.6) ** 2 for k in m)
    assert energy == pytest.approx(e.energy_dissipated_j, rel=1e-9)
    # JARI T3: A (heading +X) drives into B's left side (B heads +Y, its left is -X): A is
    # struck from ahead, B from its left, counter-clockwise from its nose
    scn, tr = at_test_speeds("t3", "locked")
    e = tr.impact(1)
    assert abs(e.pdof_deg["A"]) < 30.0 and -120.0 < e.pdof_deg["B"] < -60.0
    # equal crush areas at equal stiffness: the energy splits in inverse proportion to mass
    ratio = (e.ees_kmh["A"] / e.ees_kmh["B"]) ** 2
    assert ratio == pytest.approx(scn.vehicles[1].mass / scn.vehicles[0].mass, rel=1e-6)


def test_separating_cars_are_finished_in_closed_form(rear_end):
    # B pulls away from A, both rolling: stepped to rest they need tens of seconds; the closed
    # form must finish them (it used to refuse whenever their paths came within their radii)
    fast = dataclasses.replace(rear_end)
    tr = simulate(fast, {"A": 40.0, "B": 10.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["free"]},
                  restitution=(0.3, 0.0))
    stepped = simulate(fast, {"A": 40.0, "B": 10.0}, {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["free"]},
                       restitution=(0.3, 0.0), config=SimConfig(coast=False, max_time_s=120.0))
    assert all(tr.at_rest) and all(stepped.at_rest)
    assert tr.duration_s > 30.0  # followed past the step limit, not cut at it
    for c in range(2):
        a, b = tr.rest_pose(c), stepped.rest_pose(c)
        assert math.hypot(a.x - b.x, a.y - b.y) < 0.01 and abs(a.heading_deg - b.heading_deg) < 0.01


def test_a_car_spinning_out_from_a_tiny_yaw_rate_is_stepped_not_finished_straight(rear_end):
    # rear wheels locked, fronts rolling: running straight is unstable, and a yaw rate of 5e-4
    # rad/s grows into a spin. Finishing it as straight put it metres and tens of degrees off.
    wheels = (WHEEL_PRESETS["rear"], WHEEL_PRESETS["locked"])
    poses = np.array([[0.0, 0.0, 0.0], [60.0, 0.0, 0.0]])  # B parked far ahead: A runs alone
    vel = ((20.0, 0.0, 5e-4), (0.0, 0.0, 0.0))
    coasted = World(rear_end).run_out(poses, vel, wheels)
    stepped = World(rear_end, SimConfig(coast=False)).run_out(poses, vel, wheels)
    a, b = coasted.rest_pose(0), stepped.rest_pose(0)
    assert abs(b.heading_deg) > 10.0  # it does spin out
    assert math.hypot(a.x - b.x, a.y - b.y) < 0.01 and abs(a.heading_deg - b.heading_deg) < 0.1


def test_the_pass_through_what_if_holds_no_contact_and_lets_the_bodies_overlap():
    # the case above that pushes for over a second when contacts are held: with them off (a
    # what-if), the first impulse alone acts, the bodies pass into each other, and a new impact
    # comes only after they have parted
    scn = jari("t2")
    speeds = {v.id: v.measured_speed_kmh for v in scn.vehicles}
    wheels = {"A": WHEEL_PRESETS["free"], "B": WHEEL_PRESETS["free"]}
    held = simulate(scn, speeds, wheels, restitution=(0.0, -1.0), second_restitution=(0.0, -1.0))
    free = simulate(scn, speeds, wheels, restitution=(0.0, -1.0), second_restitution=(0.0, -1.0),
                    config=SimConfig(hold_contacts=False))
    assert held.impact(1).contact_phase is not None
    assert all(e.contact_phase is None for e in free.impacts)
    assert depths(free)[1:].max() > 0.05  # interpenetration: why it is a what-if and not the model
    # the first impulse is the same; only what follows it differs
    assert free.impact(1).velocity_change == held.impact(1).velocity_change


def _pushing_force(pass_zones, depth):
    """forces_at of one contact point ``depth`` deep, outside every impact zone, the bodies at
    rest: (normal force on the second car, the pair's effective mass at the point)."""
    from sim.contact import POINT_SHARE, forces_at

    held = new_held(0.5, 20.0, 1.0, 0.01, 0.1, pass_zones=pass_zones)  # no zones, no spots
    car = np.array([[1200.0, 1800.0, 0.5, 2.5, 1.5], [1500.0, 2500.0, 0.5, 2.7, 1.5]])
    s = np.zeros((2, 6))
    s[1, 0] = 4.0
    px, py, nx, ny = 2.0, 0.5, 1.0, 0.0
    pts = np.array([[px, py, depth, nx, ny]])
    gf = np.zeros((2, 3))
    forces_at(s, car, held, pts, 1, gf)
    # 1 / m_n = 1/m_a + 1/m_b + (r_a x n)^2 / I_a + (r_b x n)^2 / I_b, worked out here
    inv = 1 / 1200.0 + 1 / 1500.0 + (0.5 * nx - px * ny) ** 2 / 1800.0 + (0.5 * nx - (px - 4.0) * ny) ** 2 / 2500.0
    return gf[1, 0], POINT_SHARE / inv


def test_where_the_bodies_pass_through_a_deep_point_pushes_only_with_a_spring_it_compressed():
    # a point that leaves an impact zone deep inside the other body: its full depth as a spring
    # would push the cars apart with energy no collision stored (the crash pulse model did, up
    # to 44 kJ on the RICSAC tests); where the bodies pass through, the spring is capped
    from sim.contact import PASS_SPRING_M

    omega = 2 * math.pi * 20.0
    f_held, m = _pushing_force(False, 0.2)
    assert f_held == pytest.approx(m * omega ** 2 * 0.2, rel=1e-12)  # held contacts: k d
    f_pass, m = _pushing_force(True, 0.2)
    assert f_pass == pytest.approx(m * omega ** 2 * PASS_SPRING_M, rel=1e-12)
    assert 0.5 * m * omega ** 2 * PASS_SPRING_M ** 2 < 20.0  # what the capped spring can give back, J
    assert _pushing_force(True, 0.001)[0] == pytest.approx(_pushing_force(False, 0.001)[0], rel=1e-12)


def test_the_crash_pulse_model_creates_no_energy_on_a_real_side_impact():
    # RICSAC 2 at 50/50 km/h under the crash pulse model: before the cap the run gained 17.8 kJ
    # after its second impact and was refused
    from sim.models import model_config
    from sim.trajectory import ENERGY_RISE_TOL_J
    from sim.world import energy_rise_j, kinetic_energy_j

    scn = load_scenario(os.path.join(SCENARIOS, "real", "ricsac2.toml"))
    world = World(scn, model_config("pulse"))
    tr = simulate(scn, {v.id: 50.0 for v in scn.vehicles}, config=model_config("pulse"))
    assert len(tr.impacts) >= 2
    assert float(energy_rise_j(kinetic_energy_j(tr.states, world.bodies)).max()) < ENERGY_RISE_TOL_J
    assert not any(e.energy_gain for e in tr.impacts)
