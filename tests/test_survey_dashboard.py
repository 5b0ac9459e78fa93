"""The survey's dashboard pieces: the background job, the /api/survey router, the viser layer."""
import pytest
from fastapi import FastAPI
from fastapi.testclient import TestClient

from app.survey.dashboard import SurveyLayer, SurveyService, config_from_mapping, survey_router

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
