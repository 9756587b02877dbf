"""The terminal report says what a reconstructionist needs in words, without -0.00."""

import os
import re

import pytest

from crashrecon import report
from search import SearchOptions, reconstruct
from sim.scenario import load_scenario

from conftest import SCENARIOS


@pytest.mark.parametrize("sim,measured,shown", [(380.2, 353.0, 20.2), (135.0, -225.0, -225.0),
                                                (-10.0, 350.0, 350.0), (200.0, 0.0, 200.0)])
def test_rest_headings_are_shown_in_the_measured_values_turn(sim, measured, shown):
    assert report.same_turn(sim, measured) == pytest.approx(shown)


def test_a_reconstruction_report_names_its_assumptions_objective_and_second_impact_distances():
    scn = load_scenario(os.path.join(SCENARIOS, "jari_t3.toml"))
    locked = (True,) * 4
    r = reconstruct(scn, "forward", SearchOptions(max_evaluations=150), wheels={"A": locked, "B": locked})
    text = "\n".join(report.format_reconstruction(r))
    assert "road: mu 0.65" in text and "step 4 ms" in text
    assert "sum of the squared rest misfits in tolerance units" in text
    assert not re.search(r"-0\.0+(?![0-9])", text)  # no negative zero
    if r.trajectory.impact(2) is not None:
        assert "simulated second-impact centre" in text and "m from the marks" in text
        assert "m from the measured centre (2.27, 1.95)" in text
    for line in text.splitlines():
        if line.startswith("    PDOF"):
            assert "EES" in line
