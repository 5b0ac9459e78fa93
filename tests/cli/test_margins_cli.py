"""`gustguard margins` (table / JSON) and the margins each `gustguard fly --json` run reports."""
import json

import pytest

from app.cli.main import main


def _json(capsys, *args):
    assert main(list(args)) == 0
    return json.loads(capsys.readouterr().out)


def test_margins_json_for_both_controllers(capsys):
    doc = _json(capsys, "margins", "--json")
    pid, dhgo = doc["runs"]
    assert (pid["compensation"], dhgo["compensation"]) == (False, True)
    for run in doc["runs"]:
        assert set(run["margins"]) >= {"roll", "pitch", "yaw", "worst_roll_pitch"}
        assert run["margins"]["roll"]["stable"] and run["margins"]["roll"]["phase_margin_deg"] > 30
    # the PID has one path through the plant: its airframe delay margin is the classic PM/ωc
    r = pid["margins"]["roll"]
    assert r["delay_margin_s"] == pytest.approx(r["loop_delay_margin_s"], rel=1e-3)
    # the paper's DHGO (h 30) buys its rejection with delay margin: its input model is not delayed with the
    # airframe; the default (the lag-learning DHGO at h 14) keeps as much as the PID at the same gains
    paper = _json(capsys, "margins", "--json", "--observer", "dhgo", "--h", "30", "--compensation", "on")
    assert paper["runs"][0]["margins"]["roll"]["delay_margin_s"] < 0.5 * r["delay_margin_s"]
    assert dhgo["observer"] == "dhgo-lag" and dhgo["margins"]["roll"]["delay_margin_s"] >= 0.025


def test_gains_and_plant_move_the_margins_as_the_loop_says(capsys):
    base = _json(capsys, "margins", "--json", "--compensation", "off")["runs"][0]["margins"]["roll"]
    strong = _json(capsys, "margins", "--json", "--compensation", "off", "--gain", "rate_ki=300")
    assert strong["runs"][0]["margins"]["roll"]["phase_margin_deg"] < base["phase_margin_deg"] - 10
    assert strong["config"]["gains"]["rate_ki"] == 300.0
    slow = _json(capsys, "margins", "--json", "--compensation", "on", "--plant-motor-tau-ms", "50",
                 "--observer", "dhgo", "--h", "30")
    assert not slow["runs"][0]["margins"]["roll"]["stable"]  # the paper's DHGO on 50 ms motors
    learnt = _json(capsys, "margins", "--json", "--compensation", "on", "--plant-motor-tau-ms", "50",
                   "--observer", "dhgo-lag")
    assert learnt["runs"][0]["margins"]["roll"]["stable"]
    nominal = _json(capsys, "margins", "--json", "--plant-model", "nominal", "--compensation", "on",
                    "--observer", "dhgo")
    # against its own model (20 ms, its inertia) the DHGO loop is the PD loop: more margin than on the sim
    sim = _json(capsys, "margins", "--json", "--compensation", "on", "--observer", "dhgo")
    assert nominal["runs"][0]["margins"]["roll"]["delay_margin_s"] > sim["runs"][0]["margins"]["roll"]["delay_margin_s"]


def test_margins_table(capsys):
    assert main(["margins", "--observer", "eso", "--h", "20"]) == 0
    out = capsys.readouterr().out
    assert "observer eso h=20" in out and out.count(" roll ") == 2 and "lag limit ms" in out


@pytest.mark.parametrize("args,needle", [
    (["--gain", "rate_ki=9000"], "rate_ki"),
    (["--gain", "nosuch=1"], "--gain"),
    (["--h", "0"], "obs_h"),
    (["--plant-thrust-gain", "5"], "--plant-thrust-gain"),
    (["--plant-model", "nominal", "--plant-motor-tau-ms", "40"], "--plant-model nominal"),
])
def test_bad_margins_options_are_one_line_errors(args, needle, capsys):
    try:
        rc = main(["margins", *args])
    except SystemExit as exc:  # argparse's own refusals
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and needle in err, err


def test_fly_json_reports_each_runs_margins_on_the_plant_as_flown(capsys):
    doc = _json(capsys, "fly", "--json", "--duration", "6", "--compensation", "both", "--plant-motor-tau-ms", "50",
                "--observer", "dhgo", "--h", "30")
    off, on = doc["runs"]
    assert off["margins"]["roll"]["stable"] and not on["margins"]["roll"]["stable"]
    assert on["attitude_rms_deg"] > 2 * off["attitude_rms_deg"]  # and indeed it wobbles
    assert doc["config"]["plant"]["motor_tau_s"] == 0.05


def test_fly_table_shows_each_runs_delay_margin(capsys):
    assert main(["fly", "--duration", "6", "--compensation", "off", "--plant-sensor-delay-ms", "10"]) == 0
    out = capsys.readouterr().out
    assert "delay margin ms" in out and "plant sensor-delay-ms 10" in out
    row = next(line for line in out.splitlines() if "off (PID)" in line)
    # the default PID's 28.5 ms on the nominal airframe (margins --compensation off), less the 10 ms already in it
    assert float(row.split()[-1]) == pytest.approx(18.5, abs=0.5)
