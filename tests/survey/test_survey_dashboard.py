"""The survey's dashboard pieces: the background job, the /api/survey router, the viser layer."""
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.survey.dashboard import SurveyService, config_from_mapping, survey_router
from app.survey.survey_layer import SurveyLayer

TINY = {"area_north_m": 20, "area_east_m": 10, "altitude_m": 40, "check_points": 30, "seed": 2}


@pytest.fixture(scope="module")
def flown():
    service = SurveyService()
    app = FastAPI()
    app.include_router(survey_router(service))
    client = TestClient(app)
    assert client.get("/api/survey").json()["state"] == "idle"
    r = client.post("/api/survey", json=TINY)
    assert r.status_code == 202, r.text
    assert r.json()["state"] == "running"
    busy = client.post("/api/survey", json=TINY)
    assert busy.status_code == 409
    service.wait(180)
    yield service, client
    service.close()


def test_job_result_and_detail(flown):
    _service, client = flown
    st = client.get("/api/survey").json()
    assert st["state"] == "done", st["error"]
    res = st["result"]
    assert res["plan"]["photos"] == 6 and [r["compensation"] for r in res["runs"]] == [False, True]
    assert res["improvement_pct"] is not None and res["config"]["seed"] == 2
    for mode in ("on", "off"):
        d = client.get(f"/api/survey/detail/{mode}").json()
        assert len(d["photos"]) == 6 and len(d["check_points"]) == 30
        assert len(d["photos"][0]["footprint_ned"]) == 4
        assert len(d["track"]["rows"]) > 10 and len(d["track"]["rows"][0]) == len(d["track"]["columns"])
    assert client.get("/api/survey/detail/maybe").status_code == 422


def test_plan_preview_and_refusals(flown):
    _service, client = flown
    r = client.post("/api/survey/plan", json=TINY)
    assert r.status_code == 200
    body = r.json()
    assert body["plan"]["photos"] == 6 and len(body["lines"]) == 2 and len(body["triggers"]) == 6
    for bad in ({"bogus": 1}, {"altitude_m": -1}, {"mount": "tripod"}, {"front_overlap": 2}):
        r = client.post("/api/survey/plan", json=bad)
        assert r.status_code == 422, bad
        assert r.json()["detail"][0]["msg"]
    with pytest.raises(ValueError, match="unknown survey setting"):
        config_from_mapping({"speed": 5})


def test_viser_layer_draws_both_runs(flown):
    viser = pytest.importorskip("viser")
    service, _client = flown
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = SurveyLayer(server)
        assert layer.sync(service) is True
        assert layer.sync(service) is False           # nothing new: no redraw
        assert set(layer._run_nodes) == {"off", "on"}
        assert all(len(nodes) == 3 for nodes in layer._run_nodes.values())   # path, footprints, check points
        layer.show_run("off")
        assert all(h.visible for h in layer._run_nodes["off"])
        assert not any(h.visible for h in layer._run_nodes["on"])
        assert "DEM improvement" in layer.gui_text.content
    finally:
        server.stop()


def test_result_shows_both_pipelines_on_the_same_flights(flown):
    """The sfm job also reports direct georeferencing of the same photos: its numbers are
    those of ``--pipeline direct`` on the same seed (the same flights), not the sfm ones."""
    from app.survey.config import SurveyConfig
    from app.survey.run import run_survey
    _service, client = flown
    res = client.get("/api/survey").json()["result"]
    pl = res["pipelines"]
    by = {r["compensation"]: r for r in res["runs"]}
    for mode, comp in (("off", False), ("on", True)):
        assert pl["sfm"][mode]["dem_vertical_rmse_m"] == by[comp]["dem_vertical_rmse_m"]   # the job's pipeline
        assert pl["sfm"][mode]["dem_relative_vertical_rmse_m"] == by[comp]["dem_relative_vertical_rmse_m"]
    assert pl["sfm"]["improvement_pct"] == pytest.approx(res["improvement_pct"])
    direct = run_survey(SurveyConfig(**TINY, pipeline="direct"))
    dby = {r["compensation"]: r for r in direct["runs"]}
    for mode, comp in (("off", False), ("on", True)):
        for key in ("dem_vertical_rmse_m", "dem_horizontal_rmse_m", "dem_relative_vertical_rmse_m"):
            assert pl["direct"][mode][key] == pytest.approx(dby[comp][key], rel=1e-9), (mode, key)
        assert pl["direct"][mode]["dem_vertical_rmse_m"] != pl["sfm"][mode]["dem_vertical_rmse_m"]
    assert pl["direct"]["improvement_pct"] == pytest.approx(direct["improvement_pct"])


def test_checkpoint_picture_is_a_png_of_both_pipelines(flown):
    import io

    import matplotlib.image as mpimg
    _service, client = flown
    pictures = {}
    for mode in ("on", "off"):
        r = client.get(f"/api/survey/checkpoints.png?run={mode}")
        assert r.status_code == 200 and r.headers["content-type"] == "image/png"
        assert r.content[:8] == b"\x89PNG\r\n\x1a\n"
        img = mpimg.imread(io.BytesIO(r.content), format="png")
        assert img.shape[1] > 1.5 * img.shape[0] > 200          # two map panels side by side
        assert img[..., :3].std() > 0.05                          # drawn, not blank
        pictures[mode] = r.content
    assert pictures["on"] != pictures["off"]                      # each run its own errors
    assert client.get("/api/survey/checkpoints.png?run=maybe").status_code == 422
    assert client.get("/api/survey/checkpoints.png").status_code == 422


def test_checkpoint_picture_is_404_before_a_job_has_finished():
    service = SurveyService()
    app = FastAPI()
    app.include_router(survey_router(service))
    client = TestClient(app)
    r = client.get("/api/survey/checkpoints.png?run=on")
    assert r.status_code == 404 and "no finished survey run" in r.json()["detail"]


def test_viser_layer_draws_the_adjusted_point_cloud(flown):
    viser = pytest.importorskip("viser")
    service, _client = flown
    out = service.output()
    server = viser.ViserServer(host="127.0.0.1", port=0, verbose=False)
    try:
        layer = SurveyLayer(server)
        layer.sync(service)
        assert set(layer._cloud_nodes) == {"off", "on"}
        for mode, h in layer._cloud_nodes.items():
            assert h.name == f"/survey/{mode}/cloud"
            n = len(out["clouds"][mode]["points_ned"])
            assert n > 50 and h.points.shape == (n, 3) and h.colors.shape == (n, 3)
            # the cloud is where the adjustment put the tie points: on the terrain, within a few metres
            assert abs(float(out["clouds"][mode]["vertical_error_m"].mean())) < 5.0
        layer.show_run("on")
        assert layer._cloud_nodes["on"].visible and not layer._cloud_nodes["off"].visible
        layer.gui_cloud.value = False                  # the GUI toggle
        assert layer.cloud_shown is False
        assert not layer._cloud_nodes["on"].visible
        layer.show_run("off")                          # switching runs keeps the toggle
        assert not any(h.visible for h in layer._cloud_nodes.values())
        layer.show_cloud(True)
        assert layer._cloud_nodes["off"].visible and not layer._cloud_nodes["on"].visible
        assert "| sfm |" in layer.gui_text.content and "| direct |" in layer.gui_text.content
    finally:
        server.stop()
