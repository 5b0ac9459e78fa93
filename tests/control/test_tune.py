"""gustguard tune: a configuration at or above the margin floor, no worse than the default on its set."""
from __future__ import annotations

import json

import pytest

from app.cli.main import main
from app.tune.gains_file import read_gains_file
from app.tune.run import default_candidate, tune
from app.tune.search import Candidate, TuneOptions, candidate_margins, feasible


def _small(**kw) -> TuneOptions:
    base = dict(winds=("sines",), seeds=1, duration_s=8.0, budget_s=25.0, tune=("pid",), workers=1)
    return TuneOptions(**{**base, **kw})


@pytest.mark.slow
def test_pid_tuned_below_the_defaults_margin_is_no_worse_and_keeps_the_floor():
    default_dm = candidate_margins(Candidate(None, ()))["delay_margin_ms"]
    floor = default_dm - 8.0  # the default is feasible: the search starts there
    result = tune(_small(margin_floor_ms=floor))
    pid = result["configs"]["pid"]
    assert pid["feasible"]
    stage = pid["attitude_stage"]
    assert stage["stable"] and stage["delay_margin_ms"] >= floor
    assert stage["attitude_rms_deg"] <= stage["start_attitude_rms_deg"]
    assert pid["tuned"]["delay_margin_ms"] >= floor
    assert pid["tuned"]["position_rms_m"] <= pid["default"]["position_rms_m"] + 1e-12
    assert result["document"]["pid"]["gains"] == pid["gains"]


@pytest.mark.slow
def test_a_floor_above_the_default_is_met_from_a_feasible_start():
    default_dm = candidate_margins(Candidate(None, ()))["delay_margin_ms"]
    options = _small(margin_floor_ms=default_dm + 6.0, budget_s=15.0)
    assert not feasible(default_candidate(None), options)
    pid = tune(options)["configs"]["pid"]
    assert pid["feasible"] and pid["tuned"]["delay_margin_ms"] >= default_dm + 6.0


@pytest.mark.slow
def test_an_unreachable_floor_is_reported_not_searched():
    result = tune(_small(margin_floor_ms=290.0, budget_s=5.0))
    assert result["configs"]["pid"]["feasible"] is False and "pid" not in result["document"]


@pytest.mark.slow
def test_the_cli_writes_a_gains_file_that_fly_reads(tmp_path, capsys):
    out = tmp_path / "tuned.json"
    rc = main(["tune", "--tune", "pid,compensated", "--observers", "eso", "--winds", "dryden", "--seeds", "1",
               "--duration", "7", "--budget-s", "20", "--workers", "1", "--margin-floor-ms", "20", "--out", str(out)])
    printed = capsys.readouterr().out
    assert rc == 0 and "pid" in printed and "eso" in printed and str(out) in printed
    gains, meta = read_gains_file(out)
    assert meta["tuned_for"]["margin_floor_ms"] == 20.0 and meta["tuned_for"]["winds"] == ["dryden"]
    assert meta["achieved"]["pid"]["delay_margin_ms"] >= 20.0
    assert main(["fly", "--duration", "6", "--gains", str(out), "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert [r["margins"]["worst_roll_pitch"]["delay_margin_s"] * 1e3 >= 20.0 for r in doc["runs"]] == [True, True]


@pytest.mark.parametrize("argv,why", [
    (["--margin-floor-ms", "-1"], "0..300"),
    (["--margin-floor-ms", "x"], "milliseconds"),
    (["--winds", "hurricane"], "unknown wind"),
    (["--observers", "kalman"], "unknown observer"),
    (["--tune", "lqr"], "unknown configuration"),
    (["--budget-s", "0"], "1..36000"),
    (["--seeds", "0"], "1..64"),
])
def test_bad_tune_options_exit_2_with_one_line(argv, why, capsys):
    try:
        rc = main(["tune", *argv])
    except SystemExit as exc:
        rc = exc.code
    err = capsys.readouterr().err
    assert rc == 2 and why in err and len(err.strip().splitlines()) == 1
