"""How the modules depend on each other."""

import subprocess
import sys

from conftest import ROOT


def test_scenario_reader_does_not_import_the_study_inputs():
    # sim.inputs builds on sim.scenario; the reader must stand without it
    code = "import sys, sim.scenario; print('sim.inputs' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"
