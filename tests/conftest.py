"""Shared fixtures and Hypothesis profiles for the surereach test suite.

Profiles: "default" (local runs), "ci" (fewer examples, derandomized) and "thorough"
(bug hunting, minutes); choose one with the environment variable HYPOTHESIS_PROFILE.
None has a deadline: the first call of a Numba kernel may compile it.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, settings

sys.path.insert(0, str(Path(__file__).resolve().parent))   # `import reference` from any test

settings.register_profile("default", deadline=None, max_examples=60,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("ci", deadline=None, max_examples=25, derandomize=True,
                          suppress_health_check=[HealthCheck.too_slow])
settings.register_profile("thorough", deadline=None, max_examples=2000,
                          suppress_health_check=[HealthCheck.too_slow])
settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "default"))


@pytest.fixture
def rng():
    """A fresh, seeded generator per test."""
    return np.random.default_rng(12345)


@pytest.fixture(scope="session")
def small_model():
    """A body model of the default arm after 3,000 babbling steps (seed 1)."""
    from surereach import learn
    return learn(steps=3_000, seed=1, progress=False)


@pytest.fixture(scope="session")
def model_20k():
    """A body model of the default arm after 20,000 babbling steps (seed 0)."""
    from surereach import learn
    return learn(steps=20_000, seed=0, progress=False)


def pytest_configure(config):
    """Under pytest-xdist without a --dist of one's own, tests marked with one xdist_group
    run in one worker (the site is built once, not once per worker that gets one of its
    tests): the controller schedules by group, each worker names its tests' groups."""
    worker = getattr(config, "workerinput", None)
    if worker is not None:
        if not any(a.startswith("--dist") for a in worker.get("mainargv", ())):
            config.option.loadgroup = True
    elif getattr(config.option, "dist", "no") == "load" and not any(a.startswith("--dist") for a in sys.argv):
        config.option.dist = "loadgroup"


def pytest_collection_modifyitems(config, items):
    """The documentation site's build runs last: its notebooks then find the kernels the other
    tests compiled in Numba's cache instead of compiling them again."""
    items.sort(key=lambda item: item.nodeid.startswith("tests/test_site.py"))
