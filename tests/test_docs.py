"""The measured tables of docs/*.md are the benchmarks' JSON, rendered by scripts/bench/docpages.py."""
import json
import shutil
from pathlib import Path

import pytest

from clitools import load_script

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


@pytest.fixture(scope="module")
def docpages():
    return load_script(ROOT / "scripts" / "bench" / "docpages.py")


def _blocks(docpages):
    return [(page.name, m) for page in sorted(DOCS.glob("*.md")) for m in docpages.BLOCK.finditer(page.read_text())]


def test_every_block_has_its_json_and_a_renderer(docpages):
    blocks = _blocks(docpages)
    expected = {"points", "integration", "speed", "stipple", "stipple-summary", "task", "zoo", "place", "mask-default",
                "mask-bars", "mask-photos", "mask-matched", "mask-speed", "mask-learned", "palette-quality",
                "palette-ramp", "palette-speed", "palette-tried", "palette-flat",
                "palette-viewing"}
    assert {m["name"] for _, m in blocks} >= expected
    for page, m in blocks:
        assert (DOCS / m["src"]).exists(), f"{page}: {m['name']} reads a missing {m['src']}"
        assert m["name"] in docpages.RENDERERS, f"{page}: no renderer for {m['name']}"


def test_docs_pages_match_their_json(docpages):
    stale = docpages.refresh(DOCS, check=True)
    assert not stale, f"pages differ from their JSON, run python scripts/bench/docpages.py: {stale}"


def test_a_new_measurement_rewrites_its_table(docpages, tmp_path):
    """Change a number in a copy of the speed JSON: its block follows, the prose around it does not change."""
    for name in ("benchmarks.md", "bench_speed.json"):
        shutil.copy(DOCS / name, tmp_path / name)
    data = json.loads((tmp_path / "bench_speed.json").read_text())
    data["ours"]["1e6"]["wall_s"] = 4.321
    (tmp_path / "bench_speed.json").write_text(json.dumps(data))
    before = (tmp_path / "benchmarks.md").read_text()
    assert docpages.refresh(tmp_path, check=True) == ["benchmarks.md: speed"]
    assert (tmp_path / "benchmarks.md").read_text() == before  # --check writes nothing
    assert docpages.refresh(tmp_path) == ["benchmarks.md: speed"]
    after = (tmp_path / "benchmarks.md").read_text()
    assert "| now | 10⁶ | 4.32 |" in after and "| now | 10⁶ | 5.73 |" not in after
    head = before.split("<!-- generated: speed")[0]
    assert after.startswith(head) and docpages.refresh(tmp_path, check=True) == []
