"""The numbers in README.md and REPRODUCTION.md are the results' own: every table the report
builds from results/*.db appears in the committed results/*.md, and every result row the
documents show (a mean ± sd) is, verbatim, a row of those reports or of a committed benchmark
report (benchmarks/*.md)."""

from __future__ import annotations

from pathlib import Path

import pytest

from surereach.experiments import report

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "results"


def _tables(md: str) -> list[str]:
    """Every Markdown table (consecutive lines starting with '|') in md."""
    out, cur = [], []
    for line in md.splitlines() + [""]:
        if line.startswith("|"):
            cur.append(line.rstrip())
        elif cur:
            out.append("\n".join(cur))
            cur = []
    return out


@pytest.fixture(scope="module")
def rebuilt(tmp_path_factory):
    """The report of every committed results database, rebuilt from the databases alone."""
    pytest.importorskip("optuna")
    out = tmp_path_factory.mktemp("report")
    tables = []
    for db in sorted(RESULTS.glob("*.db")):
        md, _ = report(db, out / db.stem)
        tables += _tables(md)
    return out, tables


def test_committed_results_are_the_databases_report(rebuilt):
    out, _ = rebuilt
    for fresh in sorted(out.glob("*/*.md")):
        committed = RESULTS / fresh.name
        assert committed.is_file(), f"results/{fresh.name} is missing: run surereach report"
        assert committed.read_text() == fresh.read_text(), f"results/{fresh.name} differs from its database's report"


@pytest.mark.parametrize("doc", ["README.md", "REPRODUCTION.md"])
def test_result_tables_in_the_documents_come_from_the_databases(rebuilt, doc):
    _, tables = rebuilt
    for bench in sorted((ROOT / "benchmarks").glob("*.md")):
        tables = tables + _tables(bench.read_text())
    lines = {line for t in tables for line in t.splitlines()}
    text = (ROOT / doc).read_text()
    rows = [line for t in _tables(text) for line in t.splitlines() if "±" in line]   # mean ± sd: results
    assert rows, f"{doc} shows no result table"
    for line in rows:
        assert line in lines, f"{doc}: a row in no report of results/*.db or benchmarks/*.md:\n{line}"


def _benchmark(name: str):
    """A script of benchmarks/, imported as a module (sys.path as it was afterwards)."""
    import importlib
    import sys
    saved = list(sys.path)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path[:] = saved


def test_the_straight_report_holds_out_the_seeds_its_controller_was_tuned_on():
    import re
    script = _benchmark("straight_report")
    assert not set(script.REPORT_SEEDS) & set(script.TUNING_SEEDS)
    committed = re.search(r"learning seeds \[([\d, ]+)\]", (ROOT / "benchmarks" / "straight_report.md").read_text())
    assert committed and not {int(s) for s in committed.group(1).split(",")} & set(script.TUNING_SEEDS)


def test_the_readme_says_what_planning_graph_returns(small_model):
    """The README names the types the kernels' NamedTuples come in: they are what the code returns."""
    from surereach.planning import MappingColumns, PlanningGraph, PostureGraph
    text = " ".join((ROOT / "README.md").read_text().split())
    assert "`BodyModel.planning_graph()` (a `PlanningGraph` holding the `PostureGraph` as `.arrays`" in text
    g = small_model.planning_graph()
    assert isinstance(g, PlanningGraph) and isinstance(g.arrays, PostureGraph)
    assert all(isinstance(c, MappingColumns) for c in g.cols.values())


def test_the_first_run_benchmark_times_the_readmes_commands():
    """benchmarks/first_run.py times the demo command the README gives and the test command
    CI runs, as .ci/run reads it (its own awk program, run on the README)."""
    import re
    import subprocess
    demo, test = _benchmark("first_run").readme_commands((ROOT / "README.md").read_text())
    awk = re.search(r"awk '(.+?)' README\.md", (ROOT / ".ci" / "run").read_text()).group(1)
    ci = subprocess.run(["awk", awk, "README.md"], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert test == ci.strip() and "pytest" in test
    assert demo.split(" && ")[-1] == ".venv/bin/surereach demo" and "pip install -q ." in demo
