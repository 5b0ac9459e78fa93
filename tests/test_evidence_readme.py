"""The README's result tables are bench/evidence.json rendered (bench/evidence_tables.py): no flying here."""
from __future__ import annotations

import json

import pytest

from bench.evidence_tables import EVIDENCE_PATH, README_PATH, readme_blocks, render_all, rewrite_readme

SECTIONS = ("control", "position", "dem", "speed")


@pytest.fixture(scope="module")
def evidence() -> dict:
    return json.loads(EVIDENCE_PATH.read_text(encoding="utf-8"))


def test_every_readme_block_is_the_evidence_rendered(evidence):
    rendered = render_all(evidence)
    blocks = readme_blocks(README_PATH.read_text(encoding="utf-8"))
    for name in SECTIONS:
        assert name in blocks, f"README.md has no <!-- evidence:{name} --> block"
        assert name in rendered, f"bench/evidence.json has no {name} section"
        assert blocks[name] == rendered[name], (f"README.md's {name} table is not bench/evidence.json's: "
                                                f"python -m bench.evidence --render-only")


def test_the_committed_evidence_is_a_full_run(evidence):
    for name in SECTIONS:
        assert not evidence[name].get("quick"), f"bench/evidence.json's {name} is a --quick smoke run"
    for name in ("control", "position"):
        assert len(evidence[name]["seeds"]) >= 8


def test_rewrite_touches_the_blocks_only(tmp_path):
    readme = tmp_path / "README.md"
    prose = "# Title\n\nSome prose.\n\n"
    readme.write_text(prose + "<!-- evidence:speed -->\nold table\n<!-- /evidence:speed -->\n\nmore prose\n"
                      "<!-- evidence:other -->\nkept\n<!-- /evidence:other -->\n")
    assert rewrite_readme(readme, {"speed": "| a | b |", "control": "x"}) == ["speed"]
    text = readme.read_text()
    assert text.startswith(prose) and "| a | b |" in text and "old table" not in text and "kept" in text
    assert readme_blocks(text) == {"speed": "| a | b |", "other": "kept"}
    assert rewrite_readme(readme, {"speed": "| a | b |"}) == []  # already equal: nothing to write
