"""The suite's own scheduling (tests/conftest.py): what one test module registers stays in it,
and under pytest-xdist the files run as whole units in the planned order, after a warm-up."""

from __future__ import annotations

import sys
from pathlib import Path
from types import SimpleNamespace

import pytest

import conftest
import surereach as sr
from surereach import exploration

TESTS = Path(__file__).resolve().parent


def test_registrations_and_imported_examples_are_undone():
    before = (sr.controllers.names(), exploration.names())
    with conftest.registrations_restored():
        sys.path.insert(0, str(TESTS.parent / "examples"))
        try:
            import slow_babbling  # noqa: F401  (registers the "slow" strategy on import)
        finally:
            sys.path.remove(str(TESTS.parent / "examples"))
        assert "slow" in exploration.names()
    assert (sr.controllers.names(), exploration.names()) == before
    assert "slow_babbling" not in sys.modules


def test_every_file_the_plan_names_exists():
    named = {*conftest.FIRST, conftest.SITE, *conftest.TAIL}
    assert not {n for n in named if not (TESTS / n).is_file()}
    assert len(named) == len(conftest.FIRST) + 1 + len(conftest.TAIL)


class _Item:
    def __init__(self, nodeid, group=None):
        self.nodeid, self.marks = nodeid, [pytest.mark.xdist_group(group).mark] if group else []

    def get_closest_marker(self, name):
        return next((m for m in self.marks if m.name == name), None)

    def add_marker(self, mark):
        self.marks.append(mark.mark)


@pytest.mark.parametrize("argv, grouped", [((), True), (("--dist", "load"), False)])
def test_files_are_sorted_and_grouped_unless_a_dist_is_given(argv, grouped):
    tail = list(conftest.TAIL[:2])
    names = [*tail, "test_body.py", conftest.SITE, "test_docs.py", *reversed(conftest.FIRST)]
    items = [_Item(f"tests/{n}::test_x", "site" if n == conftest.SITE else None) for n in names]
    config = SimpleNamespace(workerinput={"mainargv": argv}, option=SimpleNamespace(loadgroup=True))
    conftest.pytest_collection_modifyitems(config, items)
    files = [i.nodeid.split("/")[1].split("::")[0] for i in items]
    n = len(conftest.FIRST)
    assert files[:n] == list(conftest.FIRST)
    assert files[n:] == ["test_body.py", "test_docs.py", conftest.SITE, *tail]
    groups = {f: [m.args[0] for m in i.marks] for f, i in zip(files, items)}
    assert groups[conftest.SITE] == ["site"]
    for f in files:
        if f != conftest.SITE:
            assert groups[f] == ([f] if grouped else [])


@pytest.mark.parametrize("code", conftest.WARM, ids=["graph-and-approach", "straight"])
def test_the_warm_up_runs(code):
    """Under pytest-xdist it runs before the workers start, where a failure only warns."""
    exec(compile(code, "<warm-up>", "exec"), {})


def test_the_suite_runs_without_xdist():
    """The xdist hook is optional: `-p no:xdist` (or no xdist installed) runs the tests serially."""
    import subprocess
    p = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:xdist", "-p", "no:cacheprovider",
                        str(TESTS / "test_params.py")], cwd=TESTS.parent, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stdout[-2000:] + p.stderr[-2000:]
    assert " passed" in p.stdout
