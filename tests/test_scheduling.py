"""The suite's own scheduling (tests/conftest.py): what one test module registers stays in it,
and under pytest-xdist the files run as whole units in the planned order."""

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
    named = {*conftest.FIRST, conftest.LAST, *conftest.SAME_WORKER, *conftest.SAME_WORKER.values()}
    assert not {n for n in named if not (TESTS / n).is_file()}


class _Item:
    def __init__(self, nodeid, group=None):
        self.nodeid, self.marks = nodeid, [pytest.mark.xdist_group(group).mark] if group else []

    def get_closest_marker(self, name):
        return next((m for m in self.marks if m.name == name), None)

    def add_marker(self, mark):
        self.marks.append(mark.mark)


@pytest.mark.parametrize("argv, grouped", [((), True), (("--dist", "load"), False)])
def test_files_are_sorted_and_grouped_unless_a_dist_is_given(argv, grouped):
    names = ["test_arm.py", conftest.LAST, *conftest.SAME_WORKER, "test_tgng.py", *reversed(conftest.FIRST)]
    items = [_Item(f"tests/{n}::test_x", "site" if n == conftest.LAST else None) for n in names]
    config = SimpleNamespace(workerinput={"mainargv": argv}, option=SimpleNamespace(loadgroup=True))
    conftest.pytest_collection_modifyitems(config, items)
    files = [i.nodeid.split("/")[1].split("::")[0] for i in items]
    planned = [conftest.SAME_WORKER.get(f, f) for f in files[:-3]]     # a joined file runs with its partner
    assert planned == sorted(planned, key=conftest.FIRST.index) and set(planned) == set(conftest.FIRST)
    assert files[-1] == conftest.LAST
    assert set(files[-3:-1]) == {"test_arm.py", "test_tgng.py"}
    groups = {f: [m.args[0] for m in i.marks] for f, i in zip(files, items)}
    assert groups[conftest.LAST] == ["site"]
    for f in files[:-1]:
        assert groups[f] == ([conftest.SAME_WORKER.get(f, f)] if grouped else [])

