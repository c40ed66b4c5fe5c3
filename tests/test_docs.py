"""The documentation's generated numbers resolve against the result files (the strict docs build runs in .ci/run)."""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parent.parent
DOCS = ROOT / "docs"
RESULTS = ROOT / "benchmarks" / "results"


def _load_hooks():
    sys.path.insert(0, str(DOCS / "_hooks"))
    try:
        spec = importlib.util.spec_from_file_location("fpvjax_docs_hooks", DOCS / "_hooks" / "fpvjax_docs.py")
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(DOCS / "_hooks"))


hooks = _load_hooks()
PAGES = sorted(DOCS.glob("*.md"))


@pytest.mark.parametrize("page", PAGES, ids=[p.stem for p in PAGES])
def test_every_generated_table_and_value_resolves(page):
    text = page.read_text()
    for match in hooks.MARKER.finditer(text):
        assert match.group(1) in hooks.bench_tables.TABLES, (page.name, match.group(1))
        table = hooks.bench_tables.TABLES[match.group(1)](RESULTS)
        assert table.count("\n| ") >= 2  # a header and at least one row
    for match in hooks.VALUE.finditer(text):
        hooks.result_value(*match.groups())  # raises on a missing file or key


def test_tables_quote_the_json_they_are_generated_from():
    td = json.loads((RESULTS / "time_domain.json").read_text())
    table = hooks.bench_tables.time_domain(RESULTS)
    assert f"**{td['targets']['peer_speedup']:.1f}x**" in table
    assert f"{td['forward']['realtime_factor']:.0f}x real time" in table
    cal = json.loads((RESULTS / "calibration.json").read_text())["gradient_vs_nelder_mead"]
    assert f"**{cal['nelder_mead']['evaluations_to_reach']} evaluations**" in hooks.bench_tables.calibration(RESULTS)
    assert hooks.result_value("time_domain", "targets/peer_speedup", ".3f") == f"{td['targets']['peer_speedup']:.3f}"


def test_nav_slots_without_a_page_are_left_out(tmp_path):
    (tmp_path / "here.md").write_text("# here\n")
    nav = [{"Home": "here.md"}, {"Guide": [{"Written": "here.md"}, {"Slot": "not-yet.md"}]}, {"Empty": [{"A": "gone.md"}]},
           {"Examples": []}]
    assert hooks._prune(nav, tmp_path) == [{"Home": "here.md"}, {"Guide": [{"Written": "here.md"}]}, {"Examples": []}]


def test_api_pages_list_what_each_package_re_exports():
    names = hooks.public_names("fpvjax.sim")
    assert {"simulate", "solve", "SolverSettings", "static_equilibrium"} <= set(names)
    import fpvjax.sim

    assert all(hasattr(fpvjax.sim, n) for n in names)
    for page in (DOCS / "api").glob("*.md"):
        package = hooks.API_MARKER.search(page.read_text()).group(1)
        assert package == f"fpvjax.{page.stem}" and hooks.public_names(package), page.name


def test_readme_is_a_short_user_page():
    lines = (ROOT / "README.md").read_text().splitlines()
    assert len(lines) <= 250, len(lines)
