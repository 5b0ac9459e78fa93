"""survey --seeds: the relative (plane-removed) vertical error, verdicts, the processing advice, pairing."""
from __future__ import annotations

import json

import numpy as np
import pytest

from app.cli.main import main
from app.survey.advice import processing_advice
from app.survey.dem import plane_removed_rmse
from app.survey.config import SurveyConfig
from app.survey.fly import fly_survey
from app.survey.seeds import verdict


def test_relative_error_removes_offset_and_tilt_only():
    rng = np.random.default_rng(1)
    pts = np.column_stack([rng.uniform(-200, 200, 300), rng.uniform(-150, 150, 300), np.zeros(300)])
    plane = 0.8 + 0.002 * pts[:, 0] - 0.003 * pts[:, 1]
    assert plane_removed_rmse(pts, plane) == pytest.approx(0.0, abs=1e-12)
    noise = rng.normal(0.0, 0.05, 300)
    assert plane_removed_rmse(pts, plane + noise) == pytest.approx(np.sqrt(np.mean(noise ** 2)), rel=0.02)
    dome = 1e-5 * (pts[:, 0] ** 2 + pts[:, 1] ** 2)  # curvature is shape: it stays
    assert plane_removed_rmse(pts, plane + dome) > 0.5 * np.std(dome)
    with_gaps = plane + noise
    with_gaps[::3] = np.nan
    assert plane_removed_rmse(pts, with_gaps) == pytest.approx(np.sqrt(np.mean(noise[np.isfinite(with_gaps)] ** 2)),
                                                               rel=0.05)
    assert plane_removed_rmse(pts[:3], plane[:3]) is None


@pytest.mark.parametrize("ci,n,expected", [([5.0, 10.0], 8, "better"), ([-10.0, -5.0], 8, "worse"),
                                           ([-1.0, 3.0], 8, "not shown"), ([5.0, 10.0], 3, "too few seeds")])
def test_verdict_reads_the_interval(ci, n, expected):
    assert verdict({"ci95_pct": ci, "n": n, "undefined": 0}) == expected


def _case(gnss, camera, off, on, ci):
    stats = {"n": 12, "undefined": 0, "wins": 9, "losses": 3, "ci95_pct": ci, "median_improvement_pct": 20.0,
             "baseline": {"median": off}, "treatment": {"median": on}}
    return {"gnss": gnss, "mount": "fixed", "camera": camera, "nav_sigma_m": 1.0 if gnss == "standard" else 0.02,
            "comparison": {"dem_vertical_rmse_m": stats, "dem_vertical_plane_removed_rmse_m": dict(stats)}}


def test_advice_picks_the_camera_model_the_evidence_supports():
    evidence = {"cases": [_case("standard", "self-calibrated", 1.0, 1.1, [-40.0, 20.0]),
                          _case("standard", "fixed", 0.35, 0.30, [10.0, 20.0]),
                          _case("rtk", "self-calibrated", 0.2, 0.25, [-30.0, -10.0]),
                          _case("rtk", "fixed", 0.30, 0.28, [2.0, 9.0])]}
    std = processing_advice(1.0, "fixed", evidence)
    assert std["supported"] and std["camera"] == "fixed" and "0.300 m" in std["why"][0]
    assert any("improves it" in line for line in std["why"])
    rtk = processing_advice(0.02, "fixed", evidence)
    assert rtk["gnss"] == "rtk" and rtk["camera"] == "self-calibrated"  # its compensated median is the lowest
    assert any("makes it worse" in line for line in rtk["why"])
    gimbal = processing_advice(1.0, "gimbal", evidence)
    assert not gimbal["supported"] and "--mount gimbal" in gimbal["why"][0]
    assert not processing_advice(1.0, "fixed", None)["supported"]


def test_a_flight_assessed_again_is_the_same_run():
    config = SurveyConfig(area_north_m=160.0, area_east_m=120.0, pipeline="direct", seed=2, check_points=40)
    first = fly_survey(config, True)
    again = fly_survey(config, True, mission=first.mission)
    drop = {"wall_seconds", "real_time_factor"}
    assert {k: v for k, v in again.fields.items() if k not in drop} == \
        {k: v for k, v in first.fields.items() if k not in drop}
    assert first.fields["dem_vertical_plane_removed_rmse_m"] <= first.fields["dem_vertical_rmse_m"]


@pytest.mark.slow
def test_survey_seeds_pairs_the_single_seed_runs(capsys):
    small = ["survey", "--pipeline", "direct", "--area", "160x120", "--check-points", "40"]
    assert main([*small, "--seed", "3", "--seeds", "2", "--workers", "2", "--json"]) == 0
    doc = json.loads(capsys.readouterr().out)
    assert doc["seeds"] == [3, 4] and doc["advice"]["gnss"] == "standard"
    (case,) = doc["cases"]
    a = case["comparison"]["dem_vertical_rmse_m"]
    assert a["n"] == 2 and case["verdict"]["dem_vertical_rmse_m"] == "too few seeds"
    assert main([*small, "--seed", "4", "--json"]) == 0
    alone = {r["compensation"]: r for r in json.loads(capsys.readouterr().out)["runs"]}
    assert a["baseline"]["values"][1] == alone[False]["dem_vertical_rmse_m"]
    assert a["treatment"]["values"][1] == alone[True]["dem_vertical_rmse_m"]
    rel = case["comparison"]["dem_vertical_plane_removed_rmse_m"]
    assert rel["treatment"]["values"][1] == alone[True]["dem_vertical_plane_removed_rmse_m"]
    assert main([*small, "--seeds", "2", "--workers", "1"]) == 0
    text = capsys.readouterr().out
    assert "absolute vertical RMSE" in text and "relative vertical RMSE" in text and "evidence supports" in text


def test_survey_seed_options_are_checked(capsys):
    for argv in (["--seeds", "0"], ["--seeds", "x"], ["--compare-camera-models"]):
        try:
            rc = main(["survey", *argv])
        except SystemExit as exc:
            rc = exc.code
        err = capsys.readouterr().err
        assert rc == 2 and len(err.strip().splitlines()) == 1
