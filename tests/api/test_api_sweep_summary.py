"""GET /api/sweep's summary is parsed once per version of sweep.json (the page polls it), and a
new sweep written over it, or a picture added, shows at once."""
from __future__ import annotations

import json
import os

from app.api.sweep_routes import sweep_summary
from app.sweep.names import PICTURES, SWEEP_JSON


def write(path, cases: int) -> None:
    path.write_text(json.dumps({"cases": [{"diverged": 0, "seeds": 2}] * cases, "config": {"seeds": 2},
                                "vehicle_steps": 10, "wall_seconds": 1.0}))


def test_the_summary_follows_the_file(tmp_path):
    assert sweep_summary(tmp_path)["available"] is False
    write(tmp_path / SWEEP_JSON, 3)
    first = sweep_summary(tmp_path)
    assert first["summary"]["cases"] == 3 and first["pictures"] == []
    first["summary"]["cases"] = 99  # a caller changing its answer does not change the next one
    assert sweep_summary(tmp_path)["summary"]["cases"] == 3
    (tmp_path / PICTURES[0]).write_bytes(b"\x89PNG")
    assert [p["name"] for p in sweep_summary(tmp_path)["pictures"]] == [PICTURES[0]]
    write(tmp_path / SWEEP_JSON, 5)
    st = (tmp_path / SWEEP_JSON).stat()
    os.utime(tmp_path / SWEEP_JSON, ns=(st.st_atime_ns, st.st_mtime_ns + 1_000_000))  # a new version, surely
    assert sweep_summary(tmp_path)["summary"]["cases"] == 5
    (tmp_path / SWEEP_JSON).write_text("{half")
    assert sweep_summary(tmp_path)["available"] is False
