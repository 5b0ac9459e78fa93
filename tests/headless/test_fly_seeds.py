"""fly --seeds N: seeds S..S+N-1 in parallel processes, each run the same flight as alone, paired statistics."""
from __future__ import annotations

import json

import pytest

from app.cli.main import main


def _run(argv, capsys):
    rc = main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


@pytest.mark.slow
def test_seeds_are_paired_and_each_is_the_single_seed_flight(capsys):
    rc, out, err = _run(["fly", "--duration", "7", "--seed", "5", "--seeds", "3", "--workers", "2", "--json"], capsys)
    assert rc == 0, err
    doc = json.loads(out)
    assert doc["seeds"] == [5, 6, 7]
    base, comp = doc["runs"]
    assert (base["compensation"], comp["compensation"]) == (False, True)
    assert base["margins"]["worst_roll_pitch"]["stable"] and "true_position_rms_m" in base["per_seed"]
    # the flight of seed 6 in the pool is the flight of `fly --seed 6`
    rc, out, _ = _run(["fly", "--duration", "7", "--seed", "6", "--json"], capsys)
    alone = json.loads(out)["runs"]
    assert base["per_seed"]["attitude_rms_deg"][1] == alone[0]["attitude_rms_deg"]
    assert comp["per_seed"]["true_position_rms_m"][1] == alone[1]["true_position_rms_m"]
    (c,) = doc["comparisons"]
    att = c["metrics"]["attitude_rms_deg"]
    assert att["n"] == 3 and att["wins"] + att["losses"] + att["ties"] == 3
    assert att["baseline"]["values"] == base["per_seed"]["attitude_rms_deg"]
    lo, hi = att["ci95_pct"]
    assert lo <= att["median_improvement_pct"] <= hi


def test_seed_table_names_every_metric(capsys):
    rc, out, _ = _run(["fly", "--duration", "6", "--seeds", "2", "--workers", "1"], capsys)
    assert rc == 0
    for label in ("attitude RMS °", "nav position RMS m", "true position RMS m", "wins/losses", "pooled RMS"):
        assert label in out


def test_bad_seed_counts_are_refused(capsys):
    for bad in ("0", "-2", "1.5", "x", "100000"):
        try:
            rc = main(["fly", "--seeds", bad])
        except SystemExit as exc:
            rc = exc.code
        err = capsys.readouterr().err
        assert rc == 2 and "--seeds" in err and len(err.strip().splitlines()) == 1
