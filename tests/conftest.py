"""Shared fixtures and Hypothesis profiles for the surereach test suite.

Profiles: "default" (local runs), "ci" (fewer examples, derandomized) and "thorough"
(bug hunting, minutes); choose one with the environment variable HYPOTHESIS_PROFILE.
None has a deadline: the first call of a Numba kernel may compile it.

Under pytest-xdist (``-n auto``), about half of the suite's time is Numba compiling, so the
scheduling below is about compiling each kernel once: the kernels most files share compile
before the workers start, each file runs in one worker, and the site is built near the end.
"""

from __future__ import annotations

import contextlib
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


@contextlib.contextmanager
def registrations_restored():
    """On leaving, the registries of controllers and exploration strategies hold what they
    held on entering, and the example modules imported inside are forgotten (an example
    registers on import, so a later import must register again)."""
    from surereach import registry
    saved = [(reg, dict(reg)) for reg in (registry.CONTROLLERS, registry.STRATEGIES)]
    modules = set(sys.modules)
    try:
        yield
    finally:
        for reg, entries in saved:
            reg.clear()
            reg.update(entries)
        examples = str(Path(__file__).resolve().parents[1] / "examples")
        for name in set(sys.modules) - modules:
            if (getattr(sys.modules[name], "__file__", None) or "").startswith(examples):
                del sys.modules[name]


@pytest.fixture(autouse=True, scope="module")
def _registrations_stay_in_their_module():
    """What a test module registers is gone after it: files run in any order and worker, so
    none may see another's registrations (an Exploration, say, runs every registered strategy)."""
    with registrations_restored():
        yield


# Files whose tests compile the most kernels of their own (3-D bodies, every controller, a
# plugin controller and a toy one, fresh processes): they start first, so none of them is a run's tail.
FIRST = ("test_body_3d.py", "test_plugins.py", "test_controllers.py", "test_control.py", "test_faults.py",
         "test_experiments.py", "test_cli.py")
SITE = "test_site.py"
# Quick files whose kernels the site's notebooks do not use: they run after the site's build
# is handed out, so the worker not building it has work meanwhile (the build takes about a
# minute, these files about as long together)
TAIL = ("test_calibrate.py", "test_readings.py", "test_tgng.py", "test_cache.py", "test_pinned.py",
        "test_planning.py", "test_arms_serial.py", "test_arm.py", "test_babbling.py", "test_layout.py",
        "test_scheduling.py", "test_mapping.py", "test_inline.py", "test_arms_observed.py", "test_kinematics.py",
        "test_forward.py", "test_params.py", "test_parallel.py")
# The kernels most test files run: learning the default arm, and reaching with the graph
# controller in every mode (obstacles and posture goals included), the approach controller
# and the straight one (two processes of about the same length)
WARM = ("""
import surereach as sr
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
m = sr.learn(steps=2000, seed=0, progress=False)
for mode in sr.MODES:
    sr.evaluate(m, mode, sets=1)
sr.evaluate(m, "STD", sets=1, params=sr.ReachParams(controller="approach"))
m.reach(FIG3_START, FIG3_TARGET, obstacles=FIG3_OBSTACLES)
m.reach_posture(FIG3_START, (0.5, 0.5, 0.5))
""", "from surereach import _warm; _warm.compile_straight()")


def _file(item) -> str:
    return item.nodeid.split("::")[0].rsplit("/", 1)[-1]


def _user_dist(argv) -> bool:
    return any(a.startswith("--dist") for a in argv)


def pytest_configure(config):
    """Under pytest-xdist without a --dist of one's own, the controller hands out whole files
    (an xdist group each; `pytest_collection_modifyitems` names them and sorts them). The
    tests of one file share their kernels, so a file in one worker compiles them once, not
    once per worker, and the site is built once."""
    worker = getattr(config, "workerinput", None)
    if worker is not None:
        if not _user_dist(worker.get("mainargv", ())):
            config.option.loadgroup = True
    elif getattr(config.option, "dist", "no") == "load" and not _user_dist(sys.argv):
        config.option.dist = "loadgroup"
        config.option.loadscopereorder = False       # xdist would reorder the groups by their number of tests


@pytest.hookimpl(optionalhook=True)     # an xdist hook: the suite runs without xdist too (-p no:xdist)
def pytest_xdist_setupnodes(config, specs):
    """Before the workers start, the kernels of WARM compile into Numba's cache, in two
    processes side by side; otherwise the workers compile them at about the same time, each
    for itself (in whichever files come first)."""
    import subprocess
    procs = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                              text=True) for code in WARM]
    for proc in procs:
        try:                # a warm-up only saves time: the tests compile whatever it did not
            err = proc.communicate(timeout=900)[1]
        except subprocess.TimeoutExpired:
            proc.kill()
            continue
        if proc.returncode:
            last = (err.strip().splitlines() or ["no message"])[-1]
            msg = f"tests/conftest.py: a warm-up failed, so the tests compile its kernels: {last}"
            reporter = config.pluginmanager.get_plugin("terminalreporter")
            if reporter is None:
                sys.stderr.write(msg + "\n")
            else:
                reporter.write_line(msg)


def pytest_collection_modifyitems(config, items):
    """The files in FIRST run first, then the others, then the documentation site's build (its
    notebooks then find the kernels the other tests compiled in Numba's cache) and the TAIL
    beside it; under the scheduling of `pytest_configure` each file is an xdist group."""
    def rank(item):
        name = _file(item)
        if name in FIRST:
            return FIRST.index(name)
        return len(FIRST) + (name == SITE) + 2 * (name in TAIL)
    items.sort(key=rank)
    worker = getattr(config, "workerinput", None)
    if worker is not None and config.option.loadgroup and not _user_dist(worker.get("mainargv", ())):
        for item in items:
            if item.get_closest_marker("xdist_group") is None:
                item.add_marker(pytest.mark.xdist_group(_file(item)))
