"""Bad input: one line naming the file and the field, exit status 2, nothing written."""

import json
import os
import subprocess
import sys

import pytest

from crashrecon.cli import main

from conftest import ROOT, SCENARIOS, scenario_dict, to_toml


def run(tmp_path, capsys, text, *extra):
    scn = tmp_path / "case.toml"
    scn.write_text(text)
    out = tmp_path / "out.json"
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(out), *extra])
    err = capsys.readouterr().err
    return rc, err, out


def mutate(fn):
    d = scenario_dict()
    fn(d)
    return to_toml(d)


CASES = {
    "missing field": (lambda d: d["vehicle"][0].pop("mass"), "vehicle[0] (A).mass: missing"),
    "wrong type": (lambda d: d["vehicle"][0].update(mass="heavy"), "vehicle[0] (A).mass: must be a number"),
    "negative mass": (lambda d: d["vehicle"][1].update(mass=-5.0), "vehicle[1] (B).mass: must lie in [100, 60000]"),
    "tiny mass": (lambda d: d["vehicle"][1].update(mass=1e-300), "vehicle[1] (B).mass: must lie in [100, 60000]"),
    "huge mass": (lambda d: d["vehicle"][0].update(mass=1e300), "vehicle[0] (A).mass: must lie in"),
    "friction zero": (lambda d: d["road"].update(friction=0.0), "road.friction: must lie in [0.05, 1.5]"),
    "friction too high": (lambda d: d["road"].update(friction=1.7), "road.friction: must lie in [0.05, 1.5]"),
    "cg height 100 m": (lambda d: d["vehicle"][0].update(cg_height=100.0), "vehicle[0] (A).cg_height: must lie in"),
    "heading 1e308": (lambda d: d["vehicle"][0]["impact"].update(heading=1e308), "vehicle[0] (A).impact.heading: must lie in"),
    "mark far off the body": (lambda d: d["vehicle"][0].update(second_impact_mark={"side": "left", "offset": 1e9}),
                              "vehicle[0] (A).second_impact_mark.offset: must lie in"),
    "mark beyond the bumper": (lambda d: d["vehicle"][0].update(second_impact_mark={"side": "left", "offset": 2.5}),
                               "a left-side mark must lie between the bumpers"),
    "same impact pose": (lambda d: d["vehicle"][1].update(impact=dict(d["vehicle"][0]["impact"])),
                         "overlap by"),
    "deep overlap": (lambda d: d["vehicle"][1]["impact"].update(x=1.0), "overlap by"),
    "point far away": (lambda d: (d["vehicle"][1]["impact"].update(x=100.0), d["impact"].update(point=[50.0, 0.0])),
                       "do not touch"),
    "point off the bodies": (lambda d: d["impact"].update(point=[30.0, 0.0]), "impact.point"),
    "short wheelbase": (lambda d: d["vehicle"][0].update(wheelbase=1.0), "vehicle[0] (A).wheelbase: must be longer"),
    "unknown key": (lambda d: d["vehicle"][0].update(colour="red"), "vehicle[0].colour: unknown key"),
    "unknown top key": (lambda d: d.update(weather="rain"), "weather: unknown key"),
    "restitution range": (lambda d: d["impact"].update(restitution_normal=[0.3, 0.1]), "impact.restitution_normal"),
    "bad lock states": (lambda d: d["vehicle"][1].update(wheels_locked=[True, False]), "vehicle[1] (B).wheels_locked"),
    "one vehicle": (lambda d: d["vehicle"].pop(), "vehicle: exactly two"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_bad_scenario_field(tmp_path, capsys, name):
    fn, expected = CASES[name]
    rc, err, out = run(tmp_path, capsys, mutate(fn))
    assert rc == 2
    assert err.count("\n") == 1 and "Traceback" not in err
    assert "case.toml" in err and expected in err
    assert not out.exists()


def test_malformed_toml(tmp_path, capsys):
    rc, err, out = run(tmp_path, capsys, "name = 'x'\n[road\nfriction = 0.7\n")
    assert rc == 2 and "case.toml: malformed TOML" in err and err.count("\n") == 1
    assert not out.exists()


def test_missing_file(tmp_path, capsys):
    rc = main(["simulate", str(tmp_path / "nope.toml"), "--speed", "A=1", "--speed", "B=1"])
    assert rc == 2 and "nope.toml: file not found" in capsys.readouterr().err


def test_unknown_wheel_states_need_the_flag(tmp_path, capsys):
    text = mutate(lambda d: d["vehicle"][0].update(wheels_locked="unknown"))
    rc, err, out = run(tmp_path, capsys, text)
    assert rc == 2 and 'wheels_locked: "unknown"' in err and "--wheels A=" in err and not out.exists()
    rc, err, out = run(tmp_path, capsys, text, "--wheels", "A=front")
    assert rc == 0 and out.exists()


@pytest.mark.parametrize("args,expected", [
    (["--speed", "A=50"], "--speed: give every car's"),
    (["--speed", "A=fast", "--speed", "B=1"], "'fast' is not a number"),
    (["--speed", "A=-3", "--speed", "B=1"], "must lie in [0, 300] km/h"),
    (["--speed", "A=1e300", "--speed", "B=1"], "must lie in [0, 300] km/h"),
    (["--speed", "A=50", "--speed", "B=20", "--yaw-rate", "A=1e308"], "--yaw-rate 'A=1e308': must lie in"),
    (["--speed", "A=50", "--speed", "B=20", "--speed", "A=40"], "vehicle A given twice"),
    (["--speed", "A=50", "--speed", "B=20", "--dt", "0"], "--dt 0: must lie in"),
    (["--speed", "A=50", "--speed", "B=20", "--dt", "nan"], "--dt nan: must lie in"),
    (["--speed", "C=3", "--speed", "A=1", "--speed", "B=1"], "no vehicle 'C'"),
    (["--speed", "A=50", "--speed", "B=20", "--wheels", "A=sideways"], "wheel state 'sideways'"),
    (["--speed", "A=50", "--speed", "B=20", "--restitution", "2,0"], "e_n must lie in [0, 1]"),
])
def test_bad_command_line_values(tmp_path, capsys, args, expected):
    scn = tmp_path / "ok.toml"
    scn.write_text(to_toml(scenario_dict()))
    out = tmp_path / "out.json"
    rc = main(["simulate", str(scn), *args, "--json", str(out)])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err and err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("args,expected", [
    (["--mixture-rounds", "9"], "--mixture-rounds 9: give 0 to 8"),
    (["--mixture-rounds", "-1"], "--mixture-rounds -1: give 0 to 8"),
    (["--method", "momentum", "--marks-rescue"], "--marks-rescue: only the forward search has it"),
    (["--method", "staged", "--mixture-rounds", "1"], "--mixture-rounds: only the forward search has it"),
])
def test_bad_search_strategy_flags(tmp_path, capsys, args, expected):
    out = tmp_path / "out.json"
    rc = main(["reconstruct", os.path.join(SCENARIOS, "jari_t1.toml"), *args, "--json", str(out), "--quiet"])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err and err.count("\n") == 1 and not out.exists()


@pytest.mark.parametrize("flags,on", [([], True), (["--marks-rescue"], True), (["--no-marks-rescue"], False)])
def test_the_marks_rescue_is_on_unless_turned_off(tmp_path, capsys, flags, on):
    out = tmp_path / "r.json"
    rc = main(["reconstruct", os.path.join(SCENARIOS, "jari_t1.toml"), "--wheels", "A=locked", "--wheels", "B=locked",
               "--max-evaluations", "20", *flags, "--quiet", "--json", str(out)])
    assert rc == 0 and json.loads(out.read_text())["assumptions"]["marks_rescue"] is on


def test_valid_scenario_writes_the_json_contract(tmp_path, capsys):
    rc, err, out = run(tmp_path, capsys, to_toml(scenario_dict()))
    assert rc == 0
    d = json.loads(out.read_text())
    assert d["scenario"] == "test" and d["impacts"][0]["index"] == 1 and d["impacts"][0]["time_s"] == 0.0
    for vid in ("A", "B"):
        v = d["vehicles"][vid]
        assert set(v["rest"]) == {"x", "y", "heading_deg"} and set(v["measured_rest"]) == {"x", "y", "heading_deg"}
        assert {"x", "y", "heading_deg"} <= set(v["rest_error"])
    assert set(d["impacts"][0]["delta_v_kmh"]) == {"A", "B"} and "energy_dissipated_j" in d["impacts"][0]


def test_console_script_prints_no_traceback(tmp_path):
    scn = tmp_path / "bad.toml"
    scn.write_text("name = 'x'\n")
    r = subprocess.run([sys.executable, "-m", "crashrecon.cli", "simulate", str(scn), "--speed", "A=1"],
                       capture_output=True, text=True, cwd=ROOT)
    assert r.returncode == 2 and "Traceback" not in r.stderr and "bad.toml: road: missing" in r.stderr


@pytest.mark.parametrize("content,expected", [
    ('{"format": "crashrecon-result", "version": 7}', "version 7"),
    ("garbage", "not JSON"),
])
def test_render_of_a_bad_result_file(tmp_path, capsys, content, expected):
    bad = tmp_path / "bad.json"
    bad.write_text(content)
    png = tmp_path / "x.png"
    rc = main(["render", str(bad), "--png", str(png)])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err and err.count("\n") == 1 and not png.exists()


def test_bad_media_settings_are_refused_before_any_work(tmp_path, capsys):
    scn = tmp_path / "ok.toml"
    scn.write_text(to_toml(scenario_dict()))
    out = tmp_path / "out.json"
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(out),
               "--gif", str(tmp_path / "a.gif"), "--fps", "0"])
    assert rc == 2 and "--fps 0" in capsys.readouterr().err and not out.exists()
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(out),
               "--gif", str(tmp_path / "a.png")])
    assert rc == 2 and "must end in .gif" in capsys.readouterr().err and not out.exists()


def test_random_damage_to_a_scenario_gives_a_scenario_error_or_a_valid_scenario():
    # every field of the document, replaced by values of every wrong kind: the loader either
    # accepts the result or raises ScenarioError naming the file; nothing else escapes
    import random

    from sim.scenario import ScenarioError, parse_scenario

    rng = random.Random(7)
    junk = [None, "x", -1.0, 0.0, 1e9, float("nan"), True, [], [1, 2, 3], {"a": 1}, "unknown", [True] * 4]

    def paths(d, prefix=()):
        if isinstance(d, dict):
            for k, v in d.items():
                yield prefix + (k,)
                yield from paths(v, prefix + (k,))
        elif isinstance(d, list):
            for i, v in enumerate(d):
                yield prefix + (i,)
                yield from paths(v, prefix + (i,))

    base = scenario_dict()
    all_paths = list(paths(base))
    for _ in range(400):
        d = scenario_dict()
        p = rng.choice(all_paths)
        target = d
        for k in p[:-1]:
            target = target[k]
        value = rng.choice(junk)
        if value is None:
            del target[p[-1]]
        else:
            target[p[-1]] = value
        try:
            parse_scenario(d, "fuzz.toml")
        except ScenarioError as e:
            assert str(e).startswith("fuzz.toml: ") and "\n" not in str(e)


def _ok_scenario(tmp_path):
    scn = tmp_path / "ok.toml"
    scn.write_text(to_toml(scenario_dict()))
    return scn


@pytest.mark.parametrize("flags,expected", [
    (lambda d: ["--json", "/proc/x.json"], "cannot write in /proc"),
    (lambda d: ["--json", str(d / ("x" * 300 + ".json"))], "longer than 255 bytes"),
    (lambda d: ["--json", str(d)], "is a folder"),
    (lambda d: ["--json", str(d / "same.gif"), "--gif", str(d / "same.gif")], "one output per file"),
    (lambda d: ["--json", str(d / "ok.toml")], "is an input of this command"),
    (lambda d: ["--json", str(d / "ok.json"), "--gif", "/proc/x.gif"], "cannot write in /proc"),
    (lambda d: ["--gif", str(d / "a.gif"), "--fps", "120", "--speed-factor", "50"], "lower --fps or --speed-factor"),
])
def test_outputs_are_checked_before_any_work(tmp_path, capsys, flags, expected):
    scn = _ok_scenario(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", *flags(tmp_path)])
    err = capsys.readouterr().err
    assert rc == 2 and expected in err and err.count("\n") == 1 and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == before  # nothing written, the input intact
    assert (tmp_path / "ok.toml").read_text() == to_toml(scenario_dict())


def test_abbreviated_flags_are_refused(tmp_path, capsys):
    scn = _ok_scenario(tmp_path)
    with pytest.raises(SystemExit) as e:
        main(["reconstruct", str(scn), "--speed", "2"])
    assert e.value.code == 2


def test_an_output_that_fails_late_leaves_nothing(tmp_path, capsys, monkeypatch):
    # the JSON is staged first, then the plate fails: neither may be left behind
    import render

    def broken(*a, **k):
        raise render.RenderError("plate: disk full")
    monkeypatch.setattr(render, "write_plate", broken)
    scn = _ok_scenario(tmp_path)
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(tmp_path / "r.json"),
               "--png", str(tmp_path / "r.png")])
    assert rc == 2 and "disk full" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml"]


def test_an_interrupt_leaves_nothing_and_exits_130(tmp_path, capsys, monkeypatch):
    import crashrecon.report as rep

    def interrupted(*a, **k):
        raise KeyboardInterrupt
    monkeypatch.setattr(rep, "simulation_dict", interrupted)
    scn = _ok_scenario(tmp_path)
    rc = main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(tmp_path / "r.json")])
    err = capsys.readouterr().err
    assert rc == 130 and "interrupted" in err and "Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml"]


def test_sigterm_exits_143_and_leaves_no_temporary_file(tmp_path):
    import shutil
    import signal
    # JARI T1 with its lock states inferred takes tens of seconds: the signal lands in the search,
    # sent once the command says the search has begun (its imports may take seconds under load)
    scn = tmp_path / "t1.toml"
    shutil.copy(os.path.join(ROOT, "scenarios", "jari_t1.toml"), scn)
    proc = subprocess.Popen([sys.executable, "-m", "crashrecon.cli", "reconstruct", str(scn), "--quiet",
                             "--json", str(tmp_path / "r.json"), "--png", str(tmp_path / "r.png")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    try:
        for line in proc.stdout:
            if b"reconstruction in this process" in line:
                break
        proc.send_signal(signal.SIGTERM)
        _, err = proc.communicate(timeout=120)  # a command still running this long after the signal ignored it
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode == 143 and b"Traceback" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t1.toml"]


def test_a_closed_pipe_is_quiet_and_the_files_are_still_written(tmp_path):
    scn = _ok_scenario(tmp_path)
    cmd = (f"{sys.executable} -m crashrecon.cli simulate {scn} --speed A=50 --speed B=20 "
           f"--json {tmp_path / 'r.json'} | head -1")
    res = subprocess.run(["bash", "-c", cmd], capture_output=True, cwd=ROOT)
    assert res.stdout.count(b"\n") == 1 and b"Error" not in res.stderr and b"Traceback" not in res.stderr
    assert (tmp_path / "r.json").exists()


def test_render_refuses_a_result_that_lasts_for_ever(tmp_path, capsys):
    scn = _ok_scenario(tmp_path)
    res = tmp_path / "r.json"
    assert main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", "--json", str(res)]) == 0
    d = json.loads(res.read_text())
    d["trajectory"]["t"][-1] = 1e9
    res.write_text(json.dumps(d))
    capsys.readouterr()
    for flag, name in (("--png", "p.png"), ("--gif", "a.gif")):
        rc = main(["render", str(res), flag, str(tmp_path / name)])
        err = capsys.readouterr().err
        assert rc == 2 and "1e+09 s" in err and err.count("\n") == 1
        assert not (tmp_path / name).exists()


# ---------------------------------------------------------------- issue 19: the second round


def _simulate(scn, *extra):
    return main(["simulate", str(scn), "--speed", "A=50", "--speed", "B=20", *extra])


@pytest.mark.parametrize("make", ["fifo", "device", "link to a device"])
def test_an_output_that_is_not_a_regular_file_is_refused_and_kept(tmp_path, capsys, make):
    scn = _ok_scenario(tmp_path)
    target = tmp_path / "out.json"
    if make == "fifo":
        os.mkfifo(target)
    elif make == "device":
        target = "/dev/null"
    else:
        target.symlink_to("/dev/null")
    rc = _simulate(scn, "--json", str(target))
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "not a regular file" in err and str(target) in err
    if make == "fifo":
        assert os.path.exists(target) and not os.path.isfile(target)
    assert os.path.exists("/dev/null") and not os.path.isfile("/dev/null")


def test_a_device_as_scenario_is_refused_without_reading_it(tmp_path, capsys):
    rc = _simulate("/dev/zero")
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "/dev/zero: is a device" in err


def test_an_endless_pipe_as_scenario_is_read_only_up_to_a_cap(tmp_path):
    # process substitution hands the command a pipe; one that never ends must not be read for ever
    cmd = f"{sys.executable} -m crashrecon.cli simulate <(cat /dev/zero) --speed A=1 --speed B=1"
    res = subprocess.run(["bash", "-c", cmd], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert res.returncode == 2 and res.stderr.count("\n") == 1 and "larger than 1 MiB" in res.stderr


def test_a_scenario_with_a_byte_order_mark_is_read(tmp_path, capsys):
    scn = tmp_path / "bom.toml"
    scn.write_bytes(b"\xef\xbb\xbf" + to_toml(scenario_dict()).encode())
    assert _simulate(scn, "--json", str(tmp_path / "r.json")) == 0
    assert json.loads((tmp_path / "r.json").read_text())["scenario"] == "test"


def test_a_value_nested_thousands_deep_is_one_line(tmp_path, capsys):
    scn = tmp_path / "deep.toml"
    scn.write_text(to_toml(scenario_dict()).replace('name = "test"', "name = " + "[" * 5000 + "]" * 5000))
    rc = _simulate(scn, "--json", str(tmp_path / "r.json"))
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "deep.toml: malformed TOML: values nested too deeply" in err
    assert not (tmp_path / "r.json").exists()


def test_render_reads_a_result_with_a_byte_order_mark_and_refuses_a_device(tmp_path, capsys):
    scn = _ok_scenario(tmp_path)
    res = tmp_path / "r.json"
    assert _simulate(scn, "--json", str(res)) == 0
    res.write_bytes(b"\xef\xbb\xbf" + res.read_bytes())
    assert main(["render", str(res), "--png", str(tmp_path / "p.png")]) == 0
    capsys.readouterr()
    rc = main(["render", "/dev/zero", "--png", str(tmp_path / "q.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "/dev/zero: is a device" in err


@pytest.mark.parametrize("field,value", [("mass", 100.0), ("mass", 60000.0), ("yaw_radius_of_gyration", 0.3),
                                         ("length", 25.0)])
def test_the_ends_of_a_printed_range_are_accepted(field, value):
    from sim.scenario import parse_scenario

    d = scenario_dict()
    d["vehicle"][0][field] = value
    if field == "length":
        d["vehicle"][0]["width"] = 2.5
    assert getattr(parse_scenario(d, "ends.toml").vehicles[0], field) == value


def test_validate_refuses_a_negative_seed_before_any_work(tmp_path, capsys):
    import shutil
    import time

    scn = tmp_path / "t3.toml"
    shutil.copy(os.path.join(ROOT, "scenarios", "jari_t3.toml"), scn)
    start = time.monotonic()
    rc = main(["validate", str(scn), "--uncertainty", "2", "--seed", "-1", "--quiet",
               "--json", str(tmp_path / "v.json"), "--markdown", str(tmp_path / "v.md")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "--seed -1: must be 0 or more" in err
    assert time.monotonic() - start < 5.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t3.toml"]


@pytest.mark.parametrize("vid", ["A=1", "car A", "A\nB", "-A", "", "x" * 33, "é"])
def test_a_vehicle_id_the_command_line_cannot_address_is_refused(vid):
    from sim.scenario import ScenarioError, parse_scenario

    d = scenario_dict()
    d["vehicle"][0]["id"] = vid
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, "ids.toml")
    assert str(e.value).startswith("ids.toml: vehicle[0].id: must") and "\n" not in str(e.value)


@pytest.mark.parametrize("name", ["\u001b[2Jcleared", "two\nlines", "tab\there", "bidi\u202eevil"])
def test_a_name_with_control_characters_is_refused_and_not_echoed(name):
    from sim.scenario import ScenarioError, parse_scenario

    d = scenario_dict()
    d["name"] = name
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, "name.toml")
    msg = str(e.value)
    assert msg.startswith("name.toml: name: must not hold control characters") and msg.isprintable()


def test_ids_and_names_a_user_would_write_are_accepted():
    from sim.scenario import parse_scenario

    d = scenario_dict()
    d["name"] = "Kreuzung B27 / L1100, 3. März — Fahrzeug 1 gegen 2"
    d["vehicle"][0]["id"], d["vehicle"][1]["id"] = "car_1", "VW-Golf.2"
    scn = parse_scenario(d, "ok.toml")
    assert scn.ids == ("car_1", "VW-Golf.2") and scn.name.startswith("Kreuzung")


@pytest.mark.parametrize("dist,ok", [({"mean": 1113.0, "sd": 1e9}, False), ({"mean": 150.0, "sd": 1e5}, False),
                                     ({"mean": 1113.0, "sd": 50.0}, True), ({"mean": 100.0, "sd": 50.0}, True)])
def test_a_normal_mostly_outside_its_range_is_refused(dist, ok):
    from sim.scenario import ScenarioError, parse_scenario

    d = scenario_dict()
    d["vehicle"][0]["mass"] = dist
    if ok:
        assert parse_scenario(d, "d.toml").vehicles[0].mass == dist["mean"]
        return
    with pytest.raises(ScenarioError) as e:
        parse_scenario(d, "d.toml")
    assert "d.toml: vehicle[0] (A).mass: a normal of mean" in str(e.value) and "outside [100, 60000]" in str(e.value)


# the signal used to be lost now and then in the full suite: its handler ran inside a finalizer
# (seen: importlib's module-lock weakref callback), where Python drops the exception it raises;
# crashrecon.interrupts delivers it again (tests/test_interrupts.py has the mechanism alone)
@pytest.mark.parametrize("command,sig", [("uncertainty", "SIGINT"), ("uncertainty", "SIGTERM"),
                                         ("validate", "SIGINT"), ("reconstruct", "SIGINT")])
def test_a_signal_to_the_process_group_during_a_dask_run_is_one_line(tmp_path, command, sig):
    # a terminal's Ctrl-C reaches every process of the group, the Dask workers too; the signal is
    # sent as soon as the command says its cluster is up: the answer must not depend on when
    import shutil
    import signal

    scn = tmp_path / "t3.toml"
    shutil.copy(os.path.join(ROOT, "scenarios", "jari_t3.toml"), scn)
    out = tmp_path / "r.json"
    extra = {"uncertainty": ["--method", "inputs", "--samples", "100000", "--json", str(out)],
             "validate": ["--uncertainty", "100000", "--method", "forward", "--json", str(out), "--markdown",
                          str(tmp_path / "r.md")],
             "reconstruct": ["--json", str(out)]}[command]
    ready = b"on Dask" if command == "reconstruct" else b"engine: Dask"
    # Ctrl-C as a terminal delivers it: a suite started in the background (``cmd &`` without job
    # control) runs with SIGINT ignored, and an ignored signal stays ignored in the child
    proc = subprocess.Popen([sys.executable, "-m", "crashrecon.cli", command, str(scn), "--workers", "2", "--quiet",
                             *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT,
                            start_new_session=True, preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    try:
        for line in proc.stdout:
            if ready in line:
                break
        os.killpg(proc.pid, getattr(signal, sig))
        _, err = proc.communicate(timeout=120)  # a command still running this long after the signal ignored it
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == (130 if sig == "SIGINT" else 143)
    assert err.decode().count("\n") == 1 and b"nothing written" in err, err.decode()[-2000:]
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t3.toml"]


def test_the_local_workers_log_dask_only_when_critical():
    # a worker that a signal to the process group ends, or that outlives the scheduler by a
    # heartbeat, logs the lost connection (INFO or ERROR, with tracebacks) on the command's stderr
    # unless its Dask loggers are at CRITICAL
    import logging

    from crashrecon.engine import Engine

    # a logger pickles by name: on the worker it is the worker's own
    with Engine(workers=1) as eng:
        enabled = eng.map(logging.Logger.isEnabledFor, logging.getLogger("distributed.worker"),
                          [logging.INFO, logging.ERROR, logging.CRITICAL])
    assert enabled == [False, False, True]


def test_losing_the_dask_scheduler_is_one_line_naming_it(tmp_path):
    import shutil
    import signal
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    dask = os.path.join(os.path.dirname(sys.executable), "dask")
    quiet = dict(stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    scheduler = subprocess.Popen([dask, "scheduler", "--host", "127.0.0.1", "--port", str(port), "--no-dashboard"],
                                 **quiet)
    worker = subprocess.Popen([dask, "worker", address, "--nthreads", "1", "--no-dashboard"], **quiet)
    scn = tmp_path / "t3.toml"
    shutil.copy(os.path.join(ROOT, "scenarios", "jari_t3.toml"), scn)
    # lock states given: the nominal reconstruction before the samples takes seconds, not the
    # minutes of inferring them (on a loaded machine those outlasted the wait below)
    proc = subprocess.Popen([sys.executable, "-m", "crashrecon.cli", "uncertainty", str(scn), "--method", "inputs", "--samples", "100000",
                             "--wheels", "A=front", "--wheels", "B=locked",
                             "--scheduler", address, "--quiet", "--json", str(tmp_path / "u.json")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=ROOT)
    try:
        for line in proc.stdout:
            if b"engine: Dask" in line:  # connected: the scheduler is lost from here on
                break
        os.killpg(scheduler.pid, signal.SIGKILL)
        _, err = proc.communicate(timeout=120)  # a command still running this long after the signal ignored it  # a guard against a hang, not a measure: no run takes that long
    finally:
        for p in (proc, scheduler, worker):
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGKILL) if p is not proc else p.kill()
    err = err.decode()
    assert proc.returncode == 2 and err.count("\n") == 1, err[-2000:]
    assert f"lost the Dask scheduler at {address}" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t3.toml"]


def _result_file(tmp_path, capsys):
    res = tmp_path / "r.json"
    assert _simulate(_ok_scenario(tmp_path), "--json", str(res)) == 0
    capsys.readouterr()
    return res, json.loads(res.read_text())


@pytest.mark.parametrize("damage", [
    lambda d: d["trajectory"]["states"][-1][0].__setitem__(0, 1e300),
    lambda d: d["trajectory"]["states"][0][1].__setitem__(4, -1e12),
    lambda d: d["trajectory"]["original_outlines"][0][0].__setitem__(1, 1e300),
    lambda d: d["trajectory"]["wheel_positions"][1][2].__setitem__(0, 5e6),
])
def test_a_result_with_impossible_numbers_is_a_damaged_file(tmp_path, capsys, damage):
    res, d = _result_file(tmp_path, capsys)
    damage(d)
    res.write_text(json.dumps(d))
    rc = main(["render", str(res), "--png", str(tmp_path / "p.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "r.json: damaged trajectory" in err
    assert not (tmp_path / "p.png").exists()


def _study_doc():
    from search.uncertainty import FORMAT

    row = {"median": 40.0, "p05": 38.0, "p95": 42.0, "mean": 40.0, "sd": 1.0}
    return {"format": FORMAT, "scenario": "s", "samples": 4, "seed": 1, "converged_samples": 2,
            "vehicles": {vid: {"speed_kmh": dict(row), "nominal_speed_kmh": 40.0, "measured_speed_kmh": None}
                         for vid in ("A", "B")},
            "sensitivity": {"A": [{"input": "road.friction", "rank_correlation": 0.5}], "B": []},
            "sample_results": [{"modes": [{"inside": True, "speeds_kmh": [40.0, 41.0]}]}] * 2}


@pytest.mark.parametrize("damage", [
    lambda d: d["vehicles"]["A"]["speed_kmh"].__setitem__("median", "x"),
    lambda d: d["vehicles"]["B"].__setitem__("nominal_speed_kmh", [1, 2]),
    lambda d: d["sensitivity"]["A"][0].__setitem__("rank_correlation", "strong"),
    lambda d: d.__setitem__("vehicles", {}),
    lambda d: d["sample_results"][0].__setitem__("modes", 7),
])
def test_render_of_a_damaged_study_is_one_line(tmp_path, capsys, damage):
    d = _study_doc()
    png = tmp_path / "ok.png"
    (tmp_path / "s.json").write_text(json.dumps(d))
    assert main(["render", str(tmp_path / "s.json"), "--png", str(png)]) == 0 and png.exists()
    damage(d)
    (tmp_path / "s.json").write_text(json.dumps(d))
    capsys.readouterr()
    rc = main(["render", str(tmp_path / "s.json"), "--png", str(tmp_path / "bad.png")])
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and "s.json: damaged result file" in err
    assert not (tmp_path / "bad.png").exists()


def test_random_damage_to_a_result_file_renders_or_is_one_line(tmp_path, capsys):
    # every leaf of a result file replaced by a value of a wrong kind, a hundred times
    import random

    res, base = _result_file(tmp_path, capsys)
    rng = random.Random(19)
    junk = ["x", -1.0, 1e300, -1e300, None, True, [], {}, [1.0, 2.0, 3.0], 0]

    def leaves(d, prefix=()):
        if isinstance(d, dict):
            keys = list(d)
        else:  # the ends of a long list of samples stand for all of it
            keys = list(range(len(d))) if len(d) < 8 else [0, 1, -2, -1]
        for k in keys:
            v = d[k]
            if isinstance(v, (dict, list)) and v:
                yield from leaves(v, prefix + (k,))
            else:
                yield prefix + (k,)

    paths = list(leaves(base))
    for n in range(100):
        d = json.loads(json.dumps(base))
        p = rng.choice(paths)
        target = d
        for k in p[:-1]:
            target = target[k]
        target[p[-1]] = rng.choice(junk)
        res.write_text(json.dumps(d))
        png = tmp_path / f"p{n}.png"
        rc = main(["render", str(res), "--png", str(png)])
        err = capsys.readouterr().err
        assert (rc == 0 and png.exists()) or (rc == 2 and err.count("\n") == 1 and not png.exists()), (p, err)


def test_the_frame_cap_is_judged_on_the_real_duration(tmp_path, capsys):
    scn = _ok_scenario(tmp_path)
    gif = tmp_path / "slow.gif"
    # 30 s of motion at 250 frames a second would be 7500 frames; this crash lasts a few seconds
    rc = _simulate(scn, "--json", str(tmp_path / "r.json"), "--gif", str(gif), "--speed-factor", "10", "--fps", "25")
    d = json.loads((tmp_path / "r.json").read_text())
    duration = d["trajectory"]["t"][-1]
    assert duration * 250 < 3000 and rc == 0 and gif.exists()
    capsys.readouterr()
    rc = _simulate(scn, "--gif", str(tmp_path / "long.gif"), "--speed-factor", "50", "--fps", "120")
    err = capsys.readouterr().err
    assert rc == 2 and err.count("\n") == 1 and f"--gif {tmp_path / 'long.gif'}: " in err and "s of motion" in err
    assert not (tmp_path / "long.gif").exists()


def test_a_full_disk_names_the_users_path_not_a_temporary_file(tmp_path):
    import resource

    scn = _ok_scenario(tmp_path)

    def small_files():  # what a full disk does to a write, without filling one
        resource.setrlimit(resource.RLIMIT_FSIZE, (20_000, 20_000))

    out = tmp_path / "r.json"
    cmd = [sys.executable, "-m", "crashrecon.cli", "simulate", str(scn), "--speed", "A=50", "--speed", "B=20"]
    # compiled code is cached on first use, in files larger than the limit: that run goes first
    subprocess.run(cmd, capture_output=True, cwd=ROOT, check=True)
    res = subprocess.run(cmd + ["--json", str(out), "--png", str(tmp_path / "r.png")],
                         capture_output=True, text=True, cwd=ROOT, preexec_fn=small_files)
    assert res.returncode == 2 and res.stderr.count("\n") == 1, res.stderr[-2000:]
    assert f"{out}: cannot write: File too large" in res.stderr and ".part" not in res.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["ok.toml"]


def test_the_search_options_not_as_by_default_are_named():
    from crashrecon.commands.common import not_as_by_default

    assert not_as_by_default({"fit_poses": False, "marks_rescue": True, "mixture_rounds": 0}) == []
    assert not_as_by_default({"fit_poses": True, "marks_rescue": False, "mixture_rounds": 2}) == \
        ["poses", "no marks rescue", "mixture rounds 2"]
