"""surereach.parallel: the thread count learning and evaluation run with."""

from __future__ import annotations

import pytest

import surereach as sr
from surereach.parallel import available_cpus, resolve_threads


def test_default_is_the_available_cpus_capped_by_the_work():
    assert resolve_threads(None, 10 ** 6) == available_cpus()
    assert resolve_threads(None, 1) == 1


def test_a_block_sets_it_and_an_argument_wins():
    with sr.threads(3):
        assert resolve_threads(None, 10) == 3
        assert resolve_threads(None, 2) == 2
        assert resolve_threads(5, 10) == 5
        with sr.threads(1):
            assert resolve_threads(None, 10) == 1
        assert resolve_threads(None, 10) == 3
    assert resolve_threads(None, 10 ** 6) == available_cpus()


def test_the_experiment_tasks_run_in_one_thread(monkeypatch):
    from surereach.experiments import calibrate, tasks
    seen = []
    monkeypatch.setattr(tasks, "_run_task", lambda spec: seen.append(resolve_threads(None, 10)))
    monkeypatch.setattr(calibrate, "_evaluate_setting", lambda spec: seen.append(resolve_threads(None, 10)))
    tasks.run_task({})
    calibrate.evaluate_setting({})
    assert seen == [1, 1]


@pytest.mark.parametrize("bad", [0, -2, 1.5, "4", True])
def test_bad_thread_counts_are_refused(bad):
    with pytest.raises(sr.SurereachError, match="threads"):
        with sr.threads(bad):
            pass
    with pytest.raises(sr.SurereachError, match="threads"):
        resolve_threads(bad, 4)
