"""--gain NAME=VALUE and --gains FILE on fly, sweep and survey: applied to the right runs, refused clearly."""
from __future__ import annotations

import json

import pytest

from app.cli.main import main
from app.headless.cli import config_from_args as fly_config
from app.cli.main import build_parser
from app.tune.gains_file import gains_document, read_gains_file, write_gains_file


def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse's refusals
        rc = exc.code
    out = capsys.readouterr()
    return rc, out.out, out.err


def _gains_file(tmp_path, doc, name="g.json"):
    p = tmp_path / name
    p.write_text(json.dumps(doc) if not isinstance(doc, str) else doc)
    return str(p)


def test_a_gains_file_sets_the_pid_runs_and_the_compensated_runs_apart(tmp_path):
    f = _gains_file(tmp_path, gains_document(pid={"rate_ki": 150.0, "pos_kp": 2.0},
                                             compensated={"obs_h": 20.0, "att_kp": 7.0}, observer="eso"))
    args = build_parser().parse_args(["fly", "--gains", f, "--gain", "pos_kd=3"])
    config = fly_config(args)
    pid, comp = config.flight_controller(False), config.flight_controller(True)
    assert pid.gains["rate_ki"] == 150.0 and pid.gains["pos_kp"] == 2.0 and pid.gains["comp_en"] == 0.0
    assert comp.gains["obs_h"] == 20.0 and comp.gains["att_kp"] == 7.0 and comp.gains["rate_ki"] != 150.0
    assert pid.gains["pos_kd"] == comp.gains["pos_kd"] == 3.0  # --gain: every run, over the file
    assert config.observer_for(True) == "eso" and config.observer_for(False) == config.observer != "eso"


def test_fly_with_a_gain_flies_other_numbers(capsys):
    rc, out, _ = _run(["fly", "--duration", "6", "--compensation", "off", "--json"], capsys)
    base = json.loads(out)["runs"][0]
    rc2, out2, _ = _run(["fly", "--duration", "6", "--compensation", "off", "--gain", "rate_ki=120", "--json"], capsys)
    doc = json.loads(out2)
    assert rc == rc2 == 0
    assert doc["config"]["gains"]["every_run"] == [["rate_ki", 120.0]]
    assert doc["runs"][0]["attitude_rms_deg"] != base["attitude_rms_deg"]
    assert doc["runs"][0]["margins"]["worst_roll_pitch"]["delay_margin_s"] != \
        base["margins"]["worst_roll_pitch"]["delay_margin_s"]  # the margins are the flown gains'


def test_sweep_cases_start_from_the_gains(capsys, tmp_path):
    f = _gains_file(tmp_path, gains_document(pid={"rate_ki": 90.0}))
    rc, out, err = _run(["sweep", "--wind-speed", "6", "--turbulence", "sines", "--seeds", "1", "--h", "30", "--c", "1",
                         "--duration", "6", "--workers", "1", "--gains", f, "--gain", "att_kp=7", "--json"], capsys)
    assert rc == 0, err
    cases = {c["compensation"]: c for c in json.loads(out)["cases"]}
    assert cases["off"]["gains"] == {"att_kp": 7.0, "rate_kd": cases["off"]["gains"]["rate_kd"], "rate_ki": 90.0}
    assert cases["on"]["gains"]["att_kp"] == 7.0 and cases["on"]["gains"]["rate_ki"] != 90.0
    # the text table shows the compensated case's delay margin too
    rc, out, _ = _run(["sweep", "--wind-speed", "6", "--turbulence", "sines", "--seeds", "1", "--h", "30", "--c", "1",
                       "--duration", "6", "--workers", "1"], capsys)
    on_row = [line for line in out.splitlines() if "   on " in line][0]
    assert on_row.split()[-1] != "—"


def test_survey_takes_the_gains(capsys):
    rc, out, err = _run(["survey", "--plan-only", "--gain", "att_kp=7", "--json"], capsys)
    assert rc == 0, err
    assert json.loads(out)["config"]["gains"]["every_run"] == [["att_kp", 7.0]]


@pytest.mark.parametrize("command", [["fly", "--duration", "6"], ["sweep", "--seeds", "1", "--duration", "6"],
                                     ["survey", "--plan-only"]])
@pytest.mark.parametrize("bad,why", [
    (["--gain", "nosuch=1"], "expected NAME=VALUE"),
    (["--gain", "rate_ki"], "expected NAME=VALUE"),
    (["--gain", "rate_ki=abc"], "not a number"),
    (["--gain", "comp_en=1"], "expected NAME=VALUE"),
    (["--gain", "rate_ki=9999"], "--gain: rate_ki: 9999 outside"),
    (["--gain", "att_kp=0.5"], "--gain: att_kp: 0.5 outside"),
])
def test_bad_gain_options_exit_2_with_one_line(command, bad, why, capsys):
    rc, out, err = _run([*command, *bad, "--json"], capsys)
    assert rc == 2 and out == ""
    assert len(err.strip().splitlines()) == 1 and why in err


@pytest.mark.parametrize("doc,why", [
    ("{not json", "not JSON"),
    ('[1, 2]', "expected a JSON object"),
    ({"format": "other/9"}, "format"),
    ({"gains": {"nosuch": 1}}, "unknown gain 'nosuch'"),
    ({"pid": {"gains": {"rate_ki": 1e6}}}, "rate_ki"),
    ({"pid": {"gains": {"comp_en": 1}}}, "set per run"),
    ({"compensated": {"observer": "kalman"}}, "unknown 'kalman'"),
    ({"compensated": {"gain": {}}}, "unknown key 'gain'"),
    ({"extra": 1}, "unknown key 'extra'"),
    ({"gains": {"att_kp": "7"}}, "expected a number"),
])
def test_bad_gains_files_exit_2_with_one_line(doc, why, tmp_path, capsys):
    f = _gains_file(tmp_path, doc)
    for command in (["fly", "--duration", "6"], ["survey", "--plan-only"]):
        rc, out, err = _run([*command, "--gains", f, "--json"], capsys)
        assert rc == 2 and out == ""
        assert len(err.strip().splitlines()) == 1 and why in err and f in err


def test_missing_and_unreadable_gains_files(tmp_path, capsys):
    rc, _, err = _run(["fly", "--gains", str(tmp_path / "none.json")], capsys)
    assert rc == 2 and "no such file" in err
    rc, _, err = _run(["fly", "--gains", str(tmp_path)], capsys)  # a directory
    assert rc == 2 and "cannot be read" in err


def test_a_written_gains_file_reads_back(tmp_path):
    doc = gains_document(pid={"rate_ki": 100.0}, compensated={"obs_h": 12.0}, observer="dhgo",
                         tuned_for={"margin_floor_ms": 25.0}, achieved={"pid": {"attitude_rms_deg": 1.0}})
    write_gains_file(tmp_path / "t.json", doc)
    gains, meta = read_gains_file(tmp_path / "t.json")
    assert gains.for_run(False) == {"rate_ki": 100.0} and gains.for_run(True) == {"obs_h": 12.0}
    assert gains.observer == "dhgo" and meta["tuned_for"] == {"margin_floor_ms": 25.0}
