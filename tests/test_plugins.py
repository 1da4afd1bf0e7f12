"""Plugins: a controller from outside the package (the extending page's worked example,
examples/greedy_controller.py) is known wherever a controller's name is used: in Python, the
CLI (--plugin MODULE, or an installed package's entry point), the experiments' worker
processes and the explorer; `register` says in one line what is wrong with what it is given."""

from __future__ import annotations

import dataclasses
import importlib
import json
import os
import subprocess
import sys
from pathlib import Path
from typing import NamedTuple

import numba as nb
import numpy as np
import pytest

import conftest
import surereach as sr
from surereach.controllers import Controller, register
from surereach.params import Params, param
from surereach.validation import Interval

ROOT = Path(__file__).resolve().parents[1]
EXAMPLES = ROOT / "examples"


def _example(name: str):
    """An example module of examples/, imported as a reader would (examples/ on the path)."""
    sys.path.insert(0, str(EXAMPLES))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(EXAMPLES))


@pytest.fixture(scope="module")
def greedy():
    return _example("greedy_controller")


@pytest.fixture(scope="module")
def model_path(tmp_path_factory):
    path = tmp_path_factory.mktemp("plugins") / "m.npz"
    return sr.learn(steps=6000, seed=3, progress=False).save(path)


def _cli(args, cwd, extra_path=(), env=None):
    e = {**os.environ, **(env or {})}
    e.pop("SUREREACH_PLUGINS", None)
    e["PYTHONPATH"] = os.pathsep.join([*map(str, extra_path), *filter(None, [e.get("PYTHONPATH")])])
    return subprocess.run([sys.executable, "-m", "surereach", *args], cwd=cwd, env=e, capture_output=True, text=True,
                          timeout=600)


def test_the_worked_example_runs_from_python(greedy, model_path):
    """The page's controller: its own parameter, refused elsewhere; it climbs the predicted
    hand distance, so every movement it makes ends nearer the target than it started."""
    m = sr.BodyModel.load(model_path)
    p = sr.ReachParams(controller="greedy", gain=0.5)
    assert p.gain == 0.5 and sr.ReachParams(controller="greedy").gain == 1.0
    with pytest.raises(sr.SurereachError, match="the graph controller does not read gain"):
        sr.ReachParams(gain=0.5)
    with pytest.raises(sr.SurereachError, match="the greedy controller does not read inhibition"):
        sr.ReachParams(controller="greedy", inhibition=0.3)
    starts, goals = sr.start_goal_set(m.arm, 0)
    r = sr.evaluate(m, params=p)
    assert 0 < r["reached"] < 702
    assert r["reasons"]["reached"] > 0 and r["reasons"]["stuck"] > 0
    for k in range(0, 702, 101):
        t = m.reach(starts[k], m.arm.hand(goals[k]), params=p, seed=k)
        assert t.reason in ("reached", "stuck")
        target = m.arm.hand(goals[k])
        assert np.linalg.norm(t.hands[-1] - target) <= np.linalg.norm(t.hands[0] - target) + 0.05


def test_a_plugin_on_the_command_line_reaches_the_commands_and_the_workers(greedy, model_path, tmp_path):
    m = sr.BodyModel.load(model_path)
    want = sr.evaluate(m, "STD", params=sr.ReachParams(controller="greedy", gain=0.8))
    p = _cli(["--plugin", "greedy_controller", "evaluate", str(model_path), "--controller", "greedy", "--gain",
              "0.8", "--json"], tmp_path, [EXAMPLES])
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["STD"]["reached"] == want["reached"]
    # the experiment's Dask workers import it too (the CLI names it in SUREREACH_PLUGINS)
    p = _cli(["--plugin", "greedy_controller", "experiment", "table1", "--controller", "greedy", "--runs", "1",
              "--sets", "1", "--steps", "2000", "--workers", "1", "--db", "r.db", "--out", "out", "--quiet"],
             tmp_path, [EXAMPLES])
    assert p.returncode == 0, p.stderr
    from surereach.experiments import ResultStore
    rows = ResultStore(tmp_path / "r.db", readonly=True).results("table1")
    assert len(rows) == 1 and rows[0]["config"]["reach"]["controller"] == "greedy"
    # without the plugin the name is unknown, said in one line
    p = _cli(["evaluate", str(model_path), "--controller", "greedy"], tmp_path, [EXAMPLES])
    assert p.returncode == 2 and p.stderr.strip().splitlines()[-1].startswith(
        "surereach: error: controller must be one of 'graph', 'approach', 'straight', got 'greedy'")
    p = _cli(["--plugin", "no_such_module", "info", str(model_path)], tmp_path)
    assert p.returncode == 2 and p.stderr.strip() == ("surereach: error: plugin 'no_such_module' cannot be "
                                                      "imported: No module named 'no_such_module'")


def test_the_worked_strategy_learns_and_is_named_on_the_command_line(tmp_path):
    sys.path.insert(0, str(EXAMPLES))
    try:
        importlib.import_module("slow_babbling")
    finally:
        sys.path.remove(str(EXAMPLES))
    p = sr.LearningParams(exploration="slow", slow=0.25)
    slow = sr.BodyModel(params=p, seed=2).learn_more(3000)
    same = sr.BodyModel(params=sr.LearningParams(babble_amplitude=0.34 * 0.25), seed=2).learn_more(3000)
    np.testing.assert_array_equal(slow.posture_net.nodes, same.posture_net.nodes)
    with pytest.raises(sr.SurereachError, match="the random strategy does not read slow"):
        sr.LearningParams(slow=0.5)
    r = _cli(["--plugin", "slow_babbling", "learn", "--steps", "3000", "--exploration", "slow", "--slow", "0.25",
              "--seed", "2", "--out", "s.npz", "--quiet"], tmp_path, [EXAMPLES])
    assert r.returncode == 0, r.stderr
    assert sr.BodyModel.load(tmp_path / "s.npz").fingerprint() == slow.fingerprint()


def test_an_installed_plugin_loads_by_its_entry_point(model_path, tmp_path):
    site = tmp_path / "site"
    dist = site / "greedy_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: greedy-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[surereach.controllers]\ngreedy = greedy_controller\n")
    p = _cli(["evaluate", str(model_path), "--controller", "greedy", "--json"], tmp_path, [site, EXAMPLES])
    assert p.returncode == 0, p.stderr
    assert json.loads(p.stdout)["STD"]["reached"] > 0
    p = _cli(["reach", "--help"], tmp_path, [site, EXAMPLES])
    assert "greedy controller's own" in p.stdout and "--gain" in p.stdout


def test_the_explorer_offers_a_plugin_and_its_parameters(greedy, model_path):
    pytest.importorskip("starlette")
    from surereach.explore import Explorer
    ex = Explorer(sr.BodyModel.load(model_path))
    assert "greedy" in ex.state()["controllers"]
    assert [d["name"] for d in ex.params({"controller": "greedy"})["params"]][-1] == "gain"


class _Cfg(NamedTuple):
    a: float


@dataclasses.dataclass
class _Unfrozen(Params):
    gain: float = param(0.5, Interval(0.0, 1.0))


@nb.njit
def _two(q, pts):
    pass


@pytest.mark.parametrize("change, message", [
    ({"start": _two}, "start must take (q, pts, task, body, cfg, state), got (q, pts)"),
    ({"command": _two}, "command must take (q, pts, task, body, cfg, state, cmd), got (q, pts)"),
    ({"moved": lambda *a: None}, "moved must be a Numba kernel"),
    ({"build": lambda model: None}, "build must take (model, params, mode, rects), got (model)"),
    ({"config": dict}, "its config must be a typing.NamedTuple class"),
    ({"params": dict}, "its params must be a frozen dataclass subclassing surereach.params.Params"),
    ({"shared": ("tau", "gain")}, "shared names unknown field(s) gain"),
    ({"params": _Unfrozen}, "its params must be a frozen dataclass"),
])
def test_register_says_what_is_wrong_in_one_line(change, message):
    from surereach.controllers import graph
    kw = dict(name="broken", config=_Cfg, build=graph.build, start=graph.start, command=graph.command,
              moved=graph.moved)
    kw.update(change)
    with pytest.raises(sr.SurereachError) as info:
        register(Controller(**kw))
    assert message in str(info.value) and "\n" not in str(info.value)
    assert "broken" not in sr.controllers.names()


def test_the_extending_pages_python_runs(tmp_path):
    """Every ```python block of docs/extending.md, run as a reader would, beside the examples."""
    import re
    page = (ROOT / "docs" / "extending.md").read_text()
    blocks = re.findall(r"```python\n(.*?)```", page, re.S)
    assert blocks and "greedy_controller" in blocks[0]
    script = tmp_path / "page.py"
    script.write_text("\n".join(blocks))
    e = {**os.environ, "PYTHONPATH": os.pathsep.join([str(EXAMPLES), *filter(None, [os.environ.get("PYTHONPATH")])])}
    p = subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=e, capture_output=True, text=True, timeout=600)
    assert p.returncode == 0, p.stderr
    assert "'reached'" in p.stdout


TINY = '''
from typing import NamedTuple
import numba as nb
from surereach.controllers import Controller, register
import tiny_helper
from tiny_other import fixed


class TinyConfig(NamedTuple):
    unused: float


def build(model, params, mode, rects):
    return TinyConfig(0.0), TinyConfig(0.0)


@nb.njit
def start(q, pts, task, body, cfg, state):
    pass


@nb.njit
def command(q, pts, task, body, cfg, state, cmd):
    return tiny_helper.reason() + fixed()


@nb.njit
def moved(q, qp, pts, task, body, cfg, state):
    pass


register(Controller("tiny", TinyConfig, build, start, command, moved))
'''
HELPER = '''
import numba as nb


@nb.njit
def reason():
    return {}
'''
OTHER = '''
import numba as nb


@nb.njit
def fixed():
    return 0
'''
RUN_TINY = '''
import sys
import numpy as np
import surereach as sr
from surereach.policy import ReachPolicy
import tiny_plugin

m = sr.BodyModel.load(sys.argv[1])
policy = ReachPolicy(m, params=sr.ReachParams(controller="tiny"))
q = m.posture_net.nodes[0]
policy(np.concatenate([q, m.arm.hand(q), m.arm.hand(m.posture_net.nodes[1])]))
k = sr.controllers.get("tiny").loops.command
print(policy.status, sum(k.stats.cache_hits.values()), sum(k.stats.cache_misses.values()), k.py_func.__qualname__,
      k.stats.cache_path)
'''


def _tiny_files(tmp_path, reason: int):
    (tmp_path / "tiny_plugin.py").write_text(TINY)
    (tmp_path / "tiny_helper.py").write_text(HELPER.format(reason))
    (tmp_path / "tiny_other.py").write_text(OTHER)
    (tmp_path / "run_tiny.py").write_text(RUN_TINY)


def test_kernel_files_follow_the_numba_functions_a_kernel_calls(tmp_path, monkeypatch):
    """A controller's loops are named by the files of its kernels and of every Numba
    function they call, by a name imported or as a module's attribute; not the package's."""
    from surereach import _cache
    _tiny_files(tmp_path, 1)
    monkeypatch.syspath_prepend(str(tmp_path))
    with conftest.registrations_restored():
        tiny = importlib.import_module("tiny_plugin")
        files = _cache._kernel_files([tiny.start, tiny.command, tiny.moved])
        key = _cache.code_key([tiny.start, tiny.command, tiny.moved], tiny.TinyConfig)
    assert files == sorted((tmp_path / f"tiny_{m}.py").resolve() for m in ("plugin", "helper", "other"))
    assert len(key) == 2 and all(len(k) >= 12 and int(k, 16) >= 0 for k in key)
    assert _cache.code_key([tiny.start], tiny.TinyConfig)[0] == key[0]          # the owner: the config class
    assert _cache.code_key([tiny.start], tiny.TinyConfig)[1] != key[1]          # the version: the sources
    assert _cache.code_key([tiny.start, tiny.command, tiny.moved], _Cfg)[0] != key[0]


def test_a_plugins_loops_compile_once_and_again_when_its_sources_change(model_path, tmp_path):
    """The loops of a controller from outside the package are cached on disk: a second
    process loads them; after an edit of a file its kernels call (not even the plugin's
    own file), the next process compiles them anew and moves as the edited code says, and
    the old version's cache files are gone."""
    def run():
        p = subprocess.run([sys.executable, "run_tiny.py", str(model_path)], cwd=tmp_path, capture_output=True,
                           text=True, timeout=600, env={**os.environ, "PYTHONPATH": os.pathsep.join(
                               [str(tmp_path), *filter(None, [os.environ.get("PYTHONPATH")])])})
        assert p.returncode == 0, p.stderr
        status, hits, misses, name, folder = p.stdout.split()
        return (status, int(hits), int(misses)), sorted(Path(folder).glob(f"simulator.{name}-*"))

    _tiny_files(tmp_path, int(sr.simulator.Reason.STUCK))
    assert run()[0] == ("stuck", 0, 1)
    moved, old = run()
    assert moved == ("stuck", 1, 0) and {f.suffix for f in old} == {".nbi", ".nbc"}
    _tiny_files(tmp_path, int(sr.simulator.Reason.DEAD_END))
    moved, new = run()
    assert moved == ("dead_end", 0, 1) and new and new[0].name != old[0].name
    assert not any(f.exists() for f in old)


@pytest.fixture(scope="module")
def elbow():
    return _example("elbow_arm")


def test_a_kind_of_body_from_a_plugin_learns_reaches_and_evaluates_on_the_command_line(elbow, tmp_path):
    """The extending page's body, a class and one register line outside the package, through
    every command: learned with its recommended parameters, described, reached, evaluated;
    without the plugin its model file is refused in one line."""
    plugin = ["--plugin", "elbow_arm"]
    r = _cli([*plugin, "learn", "--arm", "elbow", "--steps", "6000", "--seed", "1", "--out", "e.npz", "--quiet"],
             tmp_path, [EXAMPLES])
    assert r.returncode == 0, r.stderr
    arm = elbow.ElbowArm()
    model = sr.BodyModel.load(tmp_path / "e.npz")
    assert model.arm == arm and model.params == sr.LearningParams.for_arm(arm)
    assert model.fingerprint() == sr.BodyModel(arm, sr.LearningParams.for_arm(arm), seed=1).learn_more(6000).fingerprint()
    r = _cli([*plugin, "info", "e.npz"], tmp_path, [EXAMPLES])
    assert r.returncode == 0 and "arm: elbow arm, upper arm 0.5 m, forearm 0.4 m" in r.stdout, r.stderr
    start, target = [0.3, 0.5, -1.0], arm.hand([-0.8, 0.2, -0.6]).tolist()
    r = _cli([*plugin, "reach", "e.npz", "--start", *map(str, start), "--target", *map(str, target),
              "--controller", "straight", "--json"], tmp_path, [EXAMPLES])
    assert r.returncode == 0, r.stderr
    trajectory = json.loads(r.stdout)
    assert trajectory["success"] and len(trajectory["final_posture"]) == 3
    assert np.linalg.norm(np.subtract(trajectory["final_hand"], target)) <= sr.ReachParams.for_arm(arm).tolerance
    r = _cli([*plugin, "evaluate", "e.npz", "--controller", "straight", "--json"], tmp_path, [EXAMPLES])
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout)["STD"]["reached"] > 600
    r = _cli(["info", "e.npz"], tmp_path)
    assert r.returncode == 2 and "unknown kind of arm 'elbow'" in r.stderr and len(r.stderr.splitlines()) == 1
    site = tmp_path / "site" / "elbow_plugin-0.1.dist-info"     # an installed package's entry point
    site.mkdir(parents=True)
    (site / "METADATA").write_text("Metadata-Version: 2.1\nName: elbow-plugin\nVersion: 0.1\n")
    (site / "entry_points.txt").write_text("[surereach.arms]\nelbow = elbow_arm\n")
    r = _cli(["info", "e.npz"], tmp_path, [site.parent, EXAMPLES])
    assert r.returncode == 0 and "arm: elbow arm" in r.stdout, r.stderr


class _Toy(sr.arms.PlanarArm):
    kind = "toy"


class _NoSpec(sr.arms.Arm):
    kind = "nospec"

    def to_dict(self):
        return {}

    @classmethod
    def from_dict(cls, d):
        return cls()

    point_names = ("hand",)
    reach = 1.0


@pytest.mark.parametrize("args, message", [
    ((int,), "register takes a subclass of surereach.arms.Arm, got int"),
    ((type("Nameless", (sr.arms.PlanarArm,), {"kind": ""}),), "Nameless must name its kind"),
    ((type("Twin", (sr.arms.PlanarArm,), {}),), "arm kind 'planar' is registered already"),
    ((_NoSpec,), "arm kind 'nospec': _NoSpec must define _build_spec"),
    ((_Toy, {"pusher": _Toy}), "arm kind 'toy': 'pusher' names a body of kind 'serial' already"),
    ((_Toy, None, {".urdf": _Toy}), "arm kind 'toy': '.urdf' names a body of kind 'serial' already"),
    ((_Toy, None, {"urdf": _Toy}), "file suffixes start with a dot"),
    ((_Toy, {"toy": 3}), "each name must be a string with a callable"),
])
def test_registering_a_kind_of_body_says_what_is_wrong_in_one_line(args, message):
    before = dict(sr.registry.ARMS)
    with pytest.raises(sr.SurereachError, match=message) as e:
        sr.arms.register(*args)
    assert len(str(e.value).splitlines()) == 1
    assert dict(sr.registry.ARMS) == before
