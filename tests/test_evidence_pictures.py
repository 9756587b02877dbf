"""The evidence on the pictures: the marks and the measured second impact, labels and legend
kept clear of the cars, the pre-impact speeds before the impulse, the method in the title."""

import os

import numpy as np
import pygame
import pytest

from crashrecon.cli import main
from render import load_result
from render.frame import hud_speeds_kmh
from render.plate import legend_rect, render_plate
from render.style import CAR_EDGE_COLOURS, TEXT_COLOUR
from render.view import body_to_world

from conftest import SCENARIOS


@pytest.fixture(scope="module")
def t3_reconstructed(tmp_path_factory):
    d = tmp_path_factory.mktemp("t3")
    scn = os.path.join(SCENARIOS, "jari_t3.toml")
    assert main(["reconstruct", scn, "--wheels", "A=locked", "--wheels", "B=locked", "--max-evaluations", "80",
                 "--quiet", "--json", str(d / "r.json")]) == 0
    return load_result(d / "r.json")


@pytest.fixture(scope="module")
def struck_twice(tmp_path_factory):
    # JARI T3's poses with car A rolling freely: the cars part and strike again
    d = tmp_path_factory.mktemp("t3s")
    scn = os.path.join(SCENARIOS, "jari_t3.toml")
    assert main(["simulate", scn, "--speed", "A=40", "--speed", "B=40", "--wheels", "A=free", "--wheels", "B=locked",
                 "--restitution", "0.3,0", "--second-restitution", "0.3,0", "--quiet", "--json", str(d / "s.json")]) == 0
    return load_result(d / "s.json")


def test_render_keeps_the_method_in_the_title(t3_reconstructed):
    assert t3_reconstructed.title == "JARI T3 (forward reconstruction)"
    assert t3_reconstructed.measured_second_impact == (2.27, 1.95)
    assert set(t3_reconstructed.marks) == {"A", "B"}


def test_the_plate_shows_the_marks_and_the_measured_second_impact(struck_twice):
    d = struck_twice
    k = d.trajectory.impact(2)
    assert k is not None
    surf = render_plate(d.trajectory, measured_rest=d.measured_rest, marks=d.marks,
                        measured_second_impact=d.measured_second_impact)
    from render.plate import HEADER_PX, MARGIN_PX
    from render.view import View
    view = View.fit(d.trajectory, surf.get_size(), margin_px=MARGIN_PX, extra_poses=d.measured_rest,
                    header_px=HEADER_PX)
    img = pygame.surfarray.array3d(surf).swapaxes(0, 1)
    # the cross of the measured centre, in the text colour, at its place
    x, y = (int(round(v)) for v in view.to_px(*d.measured_second_impact))
    patch = img[y - 3:y + 4, x - 3:x + 4].reshape(-1, 3)
    assert any(tuple(p) == TEXT_COLOUR for p in patch)
    # each car's mark, a dot in its edge colour, where the second impact puts it
    state = d.trajectory.state_at(k.time_s)
    for c, vid in enumerate(d.trajectory.ids):
        w = body_to_world(np.array([d.marks[vid]]), *state[c, :3])[0]
        x, y = (int(round(v)) for v in view.to_px(*w))
        assert tuple(img[y, x]) == CAR_EDGE_COLOURS[c]


def test_the_legend_goes_where_no_car_is():
    size = (1200, 900)
    cars = [pygame.Rect(900, 600, 280, 280)]  # something in the bottom-right corner
    r = legend_rect(size, 9, cars)
    assert r.collidelist(cars) < 0
    everywhere = [pygame.Rect(0, 0, *size)]
    assert legend_rect(size, 9, everywhere).w > 0  # no free corner: still placed


def test_the_speed_readout_shows_the_pre_impact_speeds_until_the_impulse(struck_twice):
    tr = struck_twice.trajectory
    first = tr.impact(1)
    speeds, before = hud_speeds_kmh(tr, 0.0, tr.state_at(0.0))
    assert before and speeds[0] == pytest.approx(np.hypot(*first.pre["A"][:2]) * 3.6)
    later, before = hud_speeds_kmh(tr, 0.2, tr.state_at(0.2))
    assert not before and later[0] < speeds[0]
