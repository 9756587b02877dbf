"""A pre-impact speed below zero is no answer, whichever method finds it."""

from conftest import scenario_dict

from search import reconstruct
from sim.scenario import parse_scenario


def _head_on_evidence():
    # B comes to rest ahead of where the rear-end impact left it but A ends behind its impact
    # pose: momentum can only balance this with B driving backwards into A
    d = scenario_dict()
    d["vehicle"][0]["rest"].update(x=-8.0, y=0.0)
    d["vehicle"][1]["rest"].update(x=1.0, y=0.0)
    return parse_scenario(d, "backwards.toml")


def test_momentum_with_a_car_moving_backwards_is_implausible_and_says_why():
    r = reconstruct(_head_on_evidence(), "momentum")
    assert r.speeds_kmh["B"] < 0.0
    assert r.verdict == "implausible"
    said = [n for n in r.notes if n.startswith("a speed below zero is no answer")]
    assert len(said) == 1 and "B at -" in said[0]
    assert not any("far off the heading or spinning" in n for n in r.notes)
