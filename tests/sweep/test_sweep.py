"""`gustguard sweep`: its cases reproduce `gustguard fly`, the aggregation over real runs, the
divergent (h, c) corner counted as diverged, PID robustness beside the RMS, one JSON object,
the pictures, clear refusals of bad options. Short flights (6 s: 1 s measured after the 5 s
settling), 1–3 seeds."""
from __future__ import annotations

import json
import subprocess
import sys

import pytest

from app.control.margins import dhgo_limit_c
from app.control.params import default_gains, study_gains
from app.control.margins_report import margins_report, sim_plant_view
from app.sweep.aggregate import aggregate
from app.sweep.grid import SweepOptions, case_grid
from app.sweep.robustness import pid_robustness
from app.sweep.runner import _fly_chunk, chunks, fly_local, share_order, sweep_runs
from sim.plant_mismatch import PlantMismatch

PNG_MAGIC = b"\x89PNG\r\n\x1a\n"
CASE_KEYS = {"wind_speed_m_s", "gust_m_s", "turbulence", "h", "c", "compensation", "seeds", "attitude_rms_deg",
             "position_rms_m", "diverged"}


def gustguard(*args, timeout=600):
    return subprocess.run([sys.executable, "-m", "app.cli.main", *args], capture_output=True, text=True, timeout=timeout)


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    """One small sweep through the command line: --json on stdout, --out to a folder, --progress on."""
    out = tmp_path_factory.mktemp("sweep")
    r = gustguard("sweep", "--wind-speed", "3", "--gust", "2", "--turbulence", "dryden", "--seeds", "1",
                  "--h", "30", "--c", "1", "--compensation", "off,on", "--rate-ki", "30,150", "--duration", "6",
                  "--workers", "2", "--out", str(out), "--json", "--progress")
    assert r.returncode == 0, r.stderr
    return r, out


@pytest.mark.slow
def test_json_is_one_object_with_the_contract(swept):
    r, _ = swept
    doc = json.loads(r.stdout)  # the whole stdout is one object: the progress bar is on stderr only
    assert "runs" in r.stderr and "sweep [" in r.stderr
    assert set(doc) == {"config", "vehicle_steps", "wall_seconds", "cases"}
    assert doc["vehicle_steps"] == 3 * 6 * 1000  # two PID cases (rate_ki 30, 150) and one DHGO case, 1 seed
    assert [(c["compensation"], c["gains"]["rate_ki"]) for c in doc["cases"]] == [("off", 30.0), ("off", 150.0),
                                                                                 ("on", 30.0)]
    for case in doc["cases"]:
        assert CASE_KEYS <= set(case)
        assert set(case["attitude_rms_deg"]) == {"median", "p90"} == set(case["position_rms_m"])
    pid, _, dhgo = doc["cases"]
    assert pid["h"] is None and dhgo["h"] == 30.0 and dhgo["c"] == 1.0
    # margins.py: the compensated loop's airframe delay margin is far smaller (its input model is not delayed)
    assert pid["robustness"]["delay_margin_ms"] > 3 * dhgo["robustness"]["delay_margin_ms"] > 0
    assert pid["robustness"]["step_overshoot_pct"] is not None and dhgo["robustness"]["step_overshoot_pct"] is None


@pytest.mark.slow
def test_a_sweep_case_reproduces_fly_for_the_same_seed(swept):
    doc = json.loads(swept[0].stdout)
    fly = gustguard("fly", "--wind-speed", "3", "--gust", "2", "--turbulence", "dryden", "--seed", "0",
                    "--h", "30", "--c", "1", "--compensation", "both", "--duration", "6", "--json")
    assert fly.returncode == 0, fly.stderr
    pid_run, dhgo_run = json.loads(fly.stdout)["runs"]
    pid_case, dhgo_case = doc["cases"][0], doc["cases"][2]  # default rate_ki 30 is the fly baseline
    for case, run in ((pid_case, pid_run), (dhgo_case, dhgo_run)):
        # one seed: median and p90 are that seed's run, to the last bit
        assert case["attitude_rms_deg"] == {"median": run["attitude_rms_deg"], "p90": run["attitude_rms_deg"]}
        assert case["position_rms_m"] == {"median": run["position_rms_m"], "p90": run["position_rms_m"]}
        assert case["diverged"] == 0
    # and the stronger integrator really flew: another number than the default baseline
    assert doc["cases"][1]["attitude_rms_deg"]["median"] != pid_case["attitude_rms_deg"]["median"]


@pytest.mark.slow
def test_out_writes_the_json_and_the_pictures(swept):
    r, out = swept
    assert json.loads((out / "sweep.json").read_text())["cases"] == json.loads(r.stdout)["cases"]
    for name in ("envelope.png", "stability_map.png", "pid_robustness.png"):  # two PID gain sets: robustness too
        data = (out / name).read_bytes()
        assert data[:8] == PNG_MAGIC and len(data) > 10_000, name


def test_divergent_corner_is_counted_and_aggregation_is_right_on_real_runs():
    h = 30.0
    assert 1.0 < dhgo_limit_c(h) < 3.0  # the describing function's limit (~2.1): c = 3 is past it, c = 1 inside
    options = SweepOptions(wind_speeds_m_s=(2.0,), gusts_m_s=(2.0,), turbulences=("sines",), seeds=3, hs=(h,),
                           cs=(1.0, 3.0), compensations=("on",), duration_s=6.0)
    plan = sweep_runs(options)
    results = fly_local(plan.runs, workers=2)
    assert len(results) == 6
    inside, outside = aggregate(plan.cases, results, plan.seeds)
    assert (inside["c"], outside["c"]) == (1.0, 3.0)
    assert inside["diverged"] == 0
    assert outside["diverged"] == 3  # every seed: the observer diverged and the firmware fell back
    assert all(any("observer diverged" in a for a in r["alerts"]) for r in results[3:])
    for case, runs in ((inside, results[:3]), (outside, results[3:])):
        att = sorted(r["attitude_rms_deg"] for r in runs)
        assert case["attitude_rms_deg"]["median"] == att[1]  # three seeds: the middle one
        assert case["attitude_rms_deg"]["p90"] == pytest.approx(att[1] + 0.8 * (att[2] - att[1]), rel=1e-12)
        assert att[0] < att[2]  # the seeds differ (else the percentiles test nothing)
    # after the fallback the PID flies on: worse than compensation that held
    assert outside["attitude_rms_deg"]["median"] > inside["attitude_rms_deg"]["median"]


def test_runs_sharing_seed_and_wind_fly_together_and_come_back_in_grid_order():
    options = SweepOptions(wind_speeds_m_s=(2.0, 4.0), gusts_m_s=(2.0,), turbulences=("sines",), seeds=2,
                           hs=(30.0, 60.0), cs=(1.0,), duration_s=5.5)
    plan = sweep_runs(options)  # (PID + 2 DHGO) × 2 winds = 6 cases, case-major, × 2 seeds
    order, keys = share_order(plan.runs)
    assert sorted(order) == list(range(12))
    flown = [plan.runs[i][0] for i in order]
    assert [c.seed for c in flown] == [0] * 6 + [1] * 6  # seed by seed,
    assert [c.wind_speed_m_s for c in flown] == [2.0] * 3 + [4.0] * 3 + [2.0] * 3 + [4.0] * 3  # wind by wind
    assert len(set(map(str, keys))) == 4
    got = fly_local(plan.runs, workers=1)
    alone = [_fly_chunk([run])[0] for run in plan.runs]
    for r in got + alone:
        r.pop("wall_seconds")
    assert got == alone  # in the grid's order, the same numbers
    assert len({r["attitude_rms_deg"] for r in got}) == 12


def test_a_threads_next_chunk_of_a_seed_reads_the_noise_its_last_chunk_drew():
    """What _fly_chunk drew stays for the next chunk of the thread (a pool worker flies chunk after
    chunk of one seed, wind after wind): the seed's noise rows are drawn once, each wind once, and the
    numbers are those of chunks flown each in a thread of its own."""
    import threading

    from app.sweep import runner

    options = SweepOptions(wind_speeds_m_s=(2.0, 4.0), gusts_m_s=(2.0,), turbulences=("sines",), seeds=1,
                           hs=(30.0,), cs=(1.0,), duration_s=5.5)
    order, _ = share_order(sweep_runs(options).runs)
    runs = [sweep_runs(options).runs[i] for i in order]  # 2 winds × (PID, DHGO): two chunks of one seed
    first, second = runs[:2], runs[2:]
    assert first[0][0].seed == second[0][0].seed and first[0][0].wind_speed_m_s != second[0][0].wind_speed_m_s

    def in_a_thread(chunks_to_fly):
        out = {}

        def work():
            out["results"] = [_fly_chunk(c) for c in chunks_to_fly]
            out["drawn"] = dict(runner._drawn_here().drawn)

        t = threading.Thread(target=work)
        t.start()
        t.join()
        return out

    together = in_a_thread([first, second])
    assert together["drawn"] == {"noise": 1, "wind": 2}
    apart = [in_a_thread([c]) for c in (first, second)]
    assert [a["drawn"] for a in apart] == [{"noise": 1, "wind": 1}] * 2
    for r in [r for chunk in together["results"] for r in chunk] + [r for a in apart for r in a["results"][0]]:
        r.pop("wall_seconds")
    assert together["results"] == [a["results"][0] for a in apart]


def test_chunks_end_between_groups_of_runs_that_share_inputs():
    keys = list("aabbbbccddddddddddddde")  # 22 runs, one worker: chunks of 3
    runs = list(range(len(keys)))
    assert [len(c) for _, c in chunks(runs, 1)] == [3] * 7 + [1]
    got = chunks(runs, 1, keys)
    assert [i for _, c in got for i in c] == runs and [i for i, _ in got] == [c[0] for _, c in got]
    # a group starts within the size: end before it; else run on to the group's end if that is within twice
    # the size (bbbb, and the last 4 of the 13 d); a longer group in pieces of the size
    assert ["".join(keys[i] for i in c) for _, c in got] == ["aa", "bbbb", "cc", "ddd", "ddd", "ddd", "dddd", "e"]


def test_a_small_sweep_is_not_cut_below_the_lanes_or_between_workers_unevenly():
    """16 runs of one seed and wind: one chunk on one worker (four lane groups, one draw), two of 8 on
    two; a big grid keeps about CHUNKS_PER_WORKER chunks a worker."""
    from app.headless.fly import FlyConfig
    from app.sweep.runner import _planned

    one_draw = [(FlyConfig(duration_s=6.0, seed=0, h=10.0 + h), True, False) for h in range(16)]
    assert [len(c) for _, c in _planned(one_draw, 1)] == [16]
    assert [len(c) for _, c in _planned(one_draw, 2)] == [8, 8]
    assert [len(c) for _, c in chunks(list(range(384)), 2, None, 16)] == [24] * 16
    assert [len(c) for _, c in chunks(list(range(10)), 4, None, 16)] == [3, 3, 3, 1]


def test_pid_robustness_shrinks_as_the_integrator_grows():
    plant = PlantMismatch()
    rob = [pid_robustness((("att_kp", 6.0), ("rate_kd", 20.0), ("rate_ki", ki)), plant, 1000.0)
           for ki in (30.0, 150.0, 300.0)]
    margins = [r["delay_margin_ms"] for r in rob]
    assert margins[0] > margins[1] > margins[2] > 0  # a stronger integrator buys attitude with robustness
    assert rob[2]["step_overshoot_pct"] > rob[0]["step_overshoot_pct"]
    # the margin is margins.py's own number, not a second computation
    g = study_gains(default_gains(), {"rate_ki": 150.0, "rate_kd": 20.0})
    ref = margins_report(g, "dhgo", False, sim_plant_view(plant))["worst_roll_pitch"]["delay_margin_s"]
    assert rob[1]["delay_margin_ms"] == pytest.approx(1e3 * ref)


def test_slow_motors_make_a_step_overshoot_and_an_unstable_gain_set_is_flagged():
    slow = PlantMismatch(motor_tau_s=0.08)
    calm = pid_robustness((("att_kp", 6.0), ("rate_kd", 20.0), ("rate_ki", 30.0)), PlantMismatch(), 1000.0)
    lagged = pid_robustness((("att_kp", 6.0), ("rate_kd", 20.0), ("rate_ki", 30.0)), slow, 1000.0)
    assert lagged["step_overshoot_pct"] > calm["step_overshoot_pct"]
    assert lagged["delay_margin_ms"] < calm["delay_margin_ms"]
    unstable = pid_robustness((("att_kp", 12.0), ("rate_kd", 20.0), ("rate_ki", 1500.0)), slow, 1000.0)
    assert not unstable["stable"]
    assert unstable["step_overshoot_pct"] > 100.0  # the rate and integrator clamps bound it: a limit cycle


def test_grid_reductions():
    options = SweepOptions(wind_speeds_m_s=(0.0, 5.0), turbulences=("sines",), seeds=1, hs=(10.0, 30.0),
                           cs=(0.5, 1.0, 2.0), rate_kis=(30.0, 300.0), att_kps=(6.0, 9.0))
    cases = case_grid(options)
    pid = [c for c in cases if c.compensation == "off"]
    comp = [c for c in cases if c.compensation == "on"]
    assert len(pid) == 2 * 2 * 2  # winds × att_kp × rate_ki; h and c do not act on the PID
    assert len(comp) == 2 * 2 * 6  # winds × att_kp × (h, c); rate_ki does not act on compensation
    assert {c.h for c in pid} == {None}
    assert len(set(cases)) == len(cases)


@pytest.mark.parametrize("args,reason", [
    (["--wind-speed", "3,x"], "--wind-speed"),
    (["--wind-speed", "30"], "above the limit"),
    (["--wind-speed", "2,,4"], "comma-separated"),
    (["--turbulence", "sines,hurricane"], "hurricane"),
    (["--compensation", "both"], "compensation"),
    (["--seeds", "0"], "--seeds"),
    (["--c", "20"], "obs_c"),
    (["--h", "0"], "obs_h"),
    (["--rate-ki", "-1"], "rate_ki"),
    (["--att-kp", "500"], "att_kp"),
    (["--duration", "5"], "--duration"),
    (["--workers", "0"], "--workers"),
    (["--h", "30,30"], "repeated"),
    (["--plant-motor-tau-ms", "9999"], "plant"),
])
def test_bad_options_are_one_line_and_exit_2(args, reason, capsys):
    from app.cli.main import main

    try:  # in this process (the parser and the option checks are what is tested; one import)
        code = main(["sweep", *args, "--json"])
    except SystemExit as exc:
        code = exc.code
    out, err = capsys.readouterr()
    assert code == 2, (code, err)
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert reason in err and "Traceback" not in err


@pytest.mark.slow
def test_bad_option_from_the_real_command():
    r = gustguard("sweep", "--c", "0.5,20", "--json", timeout=300)
    assert r.returncode == 2 and r.stdout == ""
    assert r.stderr.strip().splitlines() == [r.stderr.strip()] and "obs_c: 20 is beyond" in r.stderr
