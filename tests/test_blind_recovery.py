"""A case built by the simulator with partial braking and a shifted impact pose: the search,
blind to its speeds and to the shift, recovers the speeds within 2 %, and its answer scores at
least as well as the truth does (a MAP point is never worse than the point that made the case)."""

import dataclasses
import os

import numpy as np
import pytest

from search.forward import SearchOptions, reconstruct_forward
from search.problem import Problem
from sim.scenario import Tolerance, load_scenario
from sim.vehicle import Pose
from sim.world import WHEEL_PRESETS, World

from conftest import SCENARIOS
from test_search import made_by_simulator

TRUTH_KMH = {"A": 50.0, "B": 40.0}
SHIFT = (0.1, -0.05, 2.0)
"""Car A's true impact pose off the one the file gives (m, m, deg): one prior sd in x and heading."""
B_BRAKES = (1.0, 1.0, 0.3, 0.3)
"""Car B's front wheels locked, its rear wheels dragging at 0.3 (a damaged brake line)."""


@pytest.fixture(scope="module")
def case():
    base = load_scenario(os.path.join(SCENARIOS, "jari_t4.toml"))  # oblique: a rear-end fits any wheel state
    a, b = base.vehicles
    moved = dataclasses.replace(a, impact=Pose(a.impact.x + SHIFT[0], a.impact.y + SHIFT[1],
                                               a.impact.heading_deg + SHIFT[2]))
    scn, tr = made_by_simulator(dataclasses.replace(base, vehicles=(moved, b)), TRUTH_KMH,
                                {"A": WHEEL_PRESETS["locked"], "B": B_BRAKES}, (0.2, -0.3))
    # the file keeps the unshifted pose; rest poses surveyed to 5 cm / 1 deg
    va, vb = scn.vehicles
    scn = dataclasses.replace(scn, vehicles=(dataclasses.replace(va, impact=a.impact), vb),
                              tolerance=Tolerance(0.05, 0.05, 1.0))
    return scn


def test_partial_braking_and_a_shifted_impact_pose_are_recovered_blind(case):
    assert all(v.measured_speed_kmh is None for v in case.vehicles)
    r = reconstruct_forward(case, SearchOptions(fit_poses=True, max_evaluations=3000))
    assert r.wheels[1] == B_BRAKES
    for vid, s in TRUTH_KMH.items():
        assert r.speeds_kmh[vid] == pytest.approx(s, rel=0.02)
    assert r.fit.inside and r.verdict == "converged"
    # the truth as a point of the same problem: no misfit, only its priors' penalty
    p = Problem(World(case), r.wheels, SearchOptions(fit_poses=True))
    x = p.x0(TRUTH_KMH)
    for name, value in zip(("pose_dx_m.A", "pose_dy_m.A", "pose_dheading_deg.A"), SHIFT):
        x[p.names.index(name)] = value
    truth_fit, _ = p.fit(np.asarray(x))
    assert truth_fit.inside and truth_fit.objective - truth_fit.prior_penalty < 1e-3
    assert r.fit.objective <= truth_fit.objective + 1e-9
