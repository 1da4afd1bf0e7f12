"""controllers/: the graph controller and its approach phase step for step as their
NumPy twins (tests/reference.py) decide, in every configuration the parameters allow;
and the controller seam takes a new controller with one registry line."""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np
import pytest

import surereach as sr
import reference as ref
from surereach.controllers import Controller, register
from surereach.params import Params, param
from surereach.validation import Interval
from surereach.simulator import CONTINUE, Reason, at_goal
from surereach.control import trial_seeds
from surereach.evaluation import FIG3_OBSTACLES
from surereach.planning import obstacle_inhibition


@functools.lru_cache(maxsize=None)
def model():
    return sr.learn(steps=15_000, seed=4, progress=False)


@functools.lru_cache(maxsize=None)
def twin_body():
    return ref.RefBody(model())


def trials(n: int, seed: int = 0, obstacles=()):
    """n start postures and goals from the 702-trial set (starts clear of the obstacles)."""
    m = model()
    starts, goal_postures = sr.start_goal_set(m.arm, seed)
    rects = np.asarray(obstacles, float).reshape(-1, 4)
    keep = [i for i in range(len(starts)) if not (len(rects) and m.arm.collides(starts[i], rects))]
    pick = np.random.default_rng(seed).choice(keep, size=n, replace=False)
    return starts[pick], goal_postures[pick]


# mode, ReachParams, an outcome that must occur among the trials (so the setting is exercised)
SETTINGS = {
    "STD": ("STD", {}, "stuck"),
    "1ACT": ("1ACT", {}, "stuck"),
    "ALLACT": ("ALLACT", {}, "stuck"),
    "NNEM": ("NNEM", {}, "step_cap"),
    "local stop rule": ("STD", {"stop_rule": "local"}, "stuck"),
    "extra transitions": ("STD", {"extra_transitions": 3}, "reached"),
    "local rule, one extra transition": ("STD", {"stop_rule": "local", "extra_transitions": 1}, "stuck"),
    "no revisits": ("STD", {"inhibition": 0.0}, "dead_end"),
    "node motor": ("STD", {"motor": "node"}, "stuck"),
    "smoothing": ("STD", {"smoothing": 0.3}, "stuck"),
    "short edges": ("STD", {"max_edge_steps": 2}, "stuck"),
    "aimed distance": ("STD", {"transition_distance": "aim"}, "stuck"),
    "scaled distance": ("STD", {"distance_scale": 0.6}, "stuck"),
    "inhibited once": ("STD", {"inhibition_rule": "once", "inhibition": 0.3}, "stuck"),
    "tight cap": ("STD", {"step_cap": 15}, "step_cap"),
}


def compare(mode, params, goal_kind, starts, goals, obstacles=(), exact=True):
    m, body = model(), twin_body()
    rects = np.asarray(obstacles, float).reshape(-1, 4)
    inhibited = obstacle_inhibition(m, m.planning_graph(), rects, params.tau, params.obstacle_margin,
                                    params.obstacle_rule)
    outcomes = []
    for k, (q0, goal) in enumerate(zip(starts, goals)):
        if goal_kind == "location":
            tr = m.reach(q0, goal, mode, obstacles, params, seed=k)
        else:
            tr = m.reach_posture(q0, goal, mode, obstacles, params, seed=k)
        seed = int(trial_seeds(k, 1)[0])
        postures, reason = ref.ref_reach(body, q0, goal, goal_kind, inhibited, params, mode, rects, seed)
        assert tr.reason == reason, (k, tr.reason, reason)
        assert tr.postures.shape == postures.shape, (k, tr.postures.shape, postures.shape)
        if exact:
            assert np.array_equal(tr.postures, postures), k
        else:
            np.testing.assert_allclose(tr.postures, postures, rtol=0, atol=1e-9)
        outcomes.append(reason)
    return outcomes


@pytest.mark.parametrize("name", list(SETTINGS))
def test_graph_controller_moves_as_its_twin(name):
    mode, kw, expected = SETTINGS[name]
    starts, goal_postures = trials(30)
    goals = model().arm.hand(goal_postures)
    outcomes = compare(mode, sr.ReachParams(**kw), "location", starts, goals)
    assert expected in outcomes, outcomes


def test_graph_controller_reaches_postures_as_its_twin():
    starts, goal_postures = trials(10, seed=1)
    outcomes = compare("STD", sr.ReachParams(), "posture", starts, goal_postures)
    assert outcomes.count("reached") >= 5


def test_graph_controller_avoids_obstacles_as_its_twin():
    starts, goal_postures = trials(12, seed=2, obstacles=FIG3_OBSTACLES)
    goals = model().arm.hand(goal_postures)
    outcomes = compare("STD", sr.ReachParams(), "location", starts, goals, FIG3_OBSTACLES)
    assert set(outcomes) - {"reached"}  # the obstacles stop some trials


@pytest.mark.parametrize("kw", [{"approach_steps": 60}, {"approach_steps": 3, "motor": "node"},
                                {"approach_steps": 5, "smoothing": 0.5}])
def test_approach_phase_moves_as_its_twin(kw):
    """The approach's Jacobian is solved differently in the twin (LAPACK, not Cholesky by
    hand), so postures agree to 1e-9 rather than bit for bit; every decision must agree."""
    starts, goal_postures = trials(12, seed=3)
    goals = model().arm.hand(goal_postures)
    outcomes = compare("STD", sr.ReachParams(controller="approach", **kw), "location", starts, goals, exact=False)
    assert "reached" in outcomes


# -- a third controller, plugged in from outside the package -----------------------------

class ToyConfig(NamedTuple):
    gain: float


@dataclass(frozen=True)
class ToyParams(Params):
    """The toy's own parameter (ReachParams(controller="toy", gain=...))."""

    gain: float = param(0.5, Interval(0.0, 1.0, "right"))
    """The share of the way to its aim it commands per step."""


class ToyState(NamedTuple):
    aim: np.ndarray
    """The posture the toy steps toward: the node with the highest activity."""


def toy_build(model, params, mode, rects):
    return ToyConfig(params.gain), ToyState(np.zeros(model.arm.n_joints))


@nb.njit(cache=True)
def toy_start(q, pts, task, body, cfg, state):
    best = 0
    for p in range(task.act.shape[0]):
        if task.act[p] > task.act[best]:
            best = p
    state.aim[:] = body.index.nodes[best]


@nb.njit(cache=True)
def toy_command(q, pts, task, body, cfg, state, cmd):
    """gain * (aim - q), scaled into the maximum step; stuck once the aim is reached."""
    if at_goal(q, pts, task, -1):
        return Reason.REACHED
    r = 0.0
    for j in range(q.shape[0]):
        cmd[j] = cfg.gain * (state.aim[j] - q[j])
        r = max(r, abs(cmd[j]) / body.arm.max_step[j])
    if r < 1e-3:
        return Reason.STUCK
    if r > 1.0:
        for j in range(q.shape[0]):
            cmd[j] /= r
    return CONTINUE


@nb.njit(cache=True)
def toy_moved(q, qp, pts, task, body, cfg, state):
    pass


register(Controller("toy", ToyConfig, toy_build, toy_start, toy_command, toy_moved, params=ToyParams))


def toy_twin(m, q0, goal, seed, gain=0.5):
    """The toy in plain NumPy in the reference plant: (postures, reason)."""
    body = twin_body()
    a_ext, _ = ref.ref_goal_activation(body, goal, "STD", 0.15, 0.3)
    act = ref.ref_propagate(body, a_ext, np.zeros(len(a_ext), bool), 0.7)
    aim = body.nodes[int(np.argmax(act))]
    rng, q, out = ref.SplitMix(seed), np.array(q0, float), [np.array(q0, float)]
    while True:
        h = ref.forward_one(q, body.lengths)[-1]
        if (h[0] - goal[0]) * (h[0] - goal[0]) + (h[1] - goal[1]) * (h[1] - goal[1]) <= 0.2 * 0.2:
            return np.array(out), "reached"
        cmd = gain * (aim - q)
        r = np.max(np.abs(cmd) / body.max_step)
        if r < 1e-3:
            return np.array(out), "stuck"
        cmd = cmd / r if r > 1.0 else cmd
        noise = np.array([body.noise * rng.normal() for _ in q])
        q = ref.arm_step(q, cmd, noise, body.lo, body.hi, body.max_step)
        out.append(q.copy())
        if len(out) > 2000:
            return np.array(out), "step_cap"


def test_a_registered_controller_runs_through_reach_evaluate_and_the_policy():
    m = model()
    toy = sr.ReachParams(controller="toy")
    starts, goal_postures = trials(8, seed=5)
    goals = m.arm.hand(goal_postures)
    # reach: the toy's kernels in the simulator's plant, step for step as its twin
    for k in range(len(starts)):
        tr = m.reach(starts[k], goals[k], params=toy, seed=k)
        postures, reason = toy_twin(m, starts[k], goals[k], int(trial_seeds(k, 1)[0]))
        assert (tr.reason, tr.postures.shape) == (reason, postures.shape)
        np.testing.assert_array_equal(tr.postures, postures)
    # the batch loop runs the toy too: the same trials, the same ends
    batch = sr.control.run_batch(m, starts, goals, "location", params=toy, seed=3)
    seeds = trial_seeds(3, len(starts))
    for k in range(len(starts)):
        postures, reason = toy_twin(m, starts[k], goals[k], int(seeds[k]))
        assert (sr.REASONS[batch["reason"][k]], batch["steps"][k]) == (reason, len(postures) - 1)
    # evaluate: a different controller, different numbers than the graph controller's
    r_toy, r_graph = sr.evaluate(m, params=toy), sr.evaluate(m)
    assert 0 < r_toy["reached"] < 702 and r_toy["reached"] != r_graph["reached"]
    # the policy: its first action is the toy's first command
    pol = m.policy(params=toy)
    obs = np.concatenate([starts[0], m.arm.hand(starts[0]), goals[0]])
    a = pol(obs)
    body = twin_body()
    act = ref.ref_propagate(body, ref.ref_goal_activation(body, goals[0], "STD", 0.15, 0.3)[0],
                            np.zeros(body.nodes.shape[0], bool), 0.7)
    cmd = 0.5 * (body.nodes[int(np.argmax(act))] - starts[0])
    r = np.max(np.abs(cmd) / body.max_step)
    expected = cmd / max(r, 1.0) / m.arm.max_step
    np.testing.assert_allclose(a, np.clip(expected, -1, 1).astype(np.float32), rtol=1e-6)


def test_a_registered_controller_owns_its_parameters():
    m = model()
    starts, goal_postures = trials(3, seed=7)
    goals = m.arm.hand(goal_postures)
    slow = sr.ReachParams(controller="toy", gain=0.25)
    assert slow.gain == 0.25 and slow.controller_params == ToyParams(gain=0.25)
    for k in range(len(starts)):
        tr = m.reach(starts[k], goals[k], params=slow, seed=k)
        postures, reason = toy_twin(m, starts[k], goals[k], int(trial_seeds(k, 1)[0]), gain=0.25)
        assert tr.reason == reason
        np.testing.assert_array_equal(tr.postures, postures)
    with pytest.raises(sr.SurereachError, match="gain must be in"):
        sr.ReachParams(controller="toy", gain=2.0)
    with pytest.raises(sr.SurereachError, match="the toy controller does not read inhibition: it is a parameter of"):
        sr.ReachParams(controller="toy", inhibition=0.3)
    with pytest.raises(sr.SurereachError, match="the graph controller does not read gain: it is a parameter of the toy"):
        sr.ReachParams(gain=0.3)
    assert [d["name"] for d in sr.ReachParams.describe("toy")][-1] == "gain"


def test_a_controller_without_a_params_dataclass_is_refused():
    class Loose:
        gain = 0.5
    with pytest.raises(sr.SurereachError, match="its params must be a frozen dataclass subclassing"):
        register(Controller("loose", ToyConfig, toy_build, toy_start, toy_command, toy_moved, params=Loose))

    @dataclass(frozen=True)
    class Clashing(Params):
        tolerance: float = param(0.1, Interval(0.0, 1.0))
    with pytest.raises(sr.SurereachError, match="may not redefine the shared field"):
        register(Controller("clash", ToyConfig, toy_build, toy_start, toy_command, toy_moved, params=Clashing))


def test_an_unknown_controller_is_refused_with_the_known_ones():
    with pytest.raises(sr.SurereachError, match="controller must be one of 'graph', 'approach', 'straight'"):
        sr.ReachParams(controller="curved")


def test_a_controller_from_outside_is_cached_apart_from_the_package_loops():
    """Loops compiled for a user's controller are cached in indexes of their own: an entry
    naming a class of the user's module in the package's own loops' index would make that
    index unreadable in every process that cannot import that module (every other user of
    the installation)."""
    import os
    from pathlib import Path

    m = model()
    m.reach(trials(1, seed=6)[0][0], m.arm.hand(trials(1, seed=6)[1][0]), params=sr.ReachParams(controller="toy"))
    toy = sr.controllers.get("toy").loops
    assert toy is not sr.controllers.get("graph").loops and toy is sr.controllers.get("toy").loops
    pkg = Path(sr.__file__).parent
    dirs = [pkg / "__pycache__"]
    if os.environ.get("NUMBA_CACHE_DIR"):
        dirs += list(Path(os.environ["NUMBA_CACHE_DIR"]).glob("surereach_*"))
    indexes = [f for d in dirs for f in d.glob("simulator.*.nbi")]
    own = toy.run_trials.py_func.__qualname__
    assert own.startswith("run_trials__")
    assert not any(b"ToyConfig" in f.read_bytes() for f in indexes if "__" not in f.name)
    assert any(b"ToyConfig" in f.read_bytes() for f in indexes if f.name.startswith(f"simulator.{own}-"))


def test_register_refuses_what_is_not_a_controller():
    with pytest.raises(sr.SurereachError, match="takes a Controller"):
        register("toy")
    with pytest.raises(sr.SurereachError, match="start must be a Numba kernel"):
        register(Controller("plain", ToyConfig, toy_build, toy_start.py_func, toy_command, toy_moved))
    with pytest.raises(sr.SurereachError, match="already belongs to another controller"):
        register(Controller("toy2", ToyConfig, toy_build, toy_start, toy_command, toy_command))
    import dataclasses

    @dataclasses.dataclass
    class DCConfig:
        gain: float
    for config in (DCConfig, tuple, DCConfig(1.0)):
        with pytest.raises(sr.SurereachError, match="config must be a typing.NamedTuple class"):
            register(Controller("dc", config, toy_build, toy_start, toy_command, toy_moved))
    assert not {"plain", "toy2", "dc"} & set(sr.controllers.names())


def test_the_seam_inlines_a_kernel_itself_or_through_a_wrapper_named_as_the_seam():
    """A kernel whose parameters are named as the seam's is inlined as it is; one named
    otherwise (Numba's overloads must match the stub's names) through a wrapper that calls it."""
    from surereach import simulator

    @nb.njit
    def renamed(posture, points, goal, model, config, memory, out):
        return CONTINUE

    class Cfg(NamedTuple):
        x: float

    simulator.KERNELS[Cfg] = (toy_start, renamed, toy_moved)
    try:
        typ = nb.typeof(Cfg(1.0))
        assert simulator._kernel(typ, 0, simulator.controller_start) is toy_start.py_func
        wrapped = simulator._kernel(typ, 1, simulator.controller_command)
        assert wrapped is not renamed.py_func
        import inspect
        assert list(inspect.signature(wrapped).parameters) == list(inspect.signature(
            simulator.controller_command).parameters)
        assert wrapped(*range(7)) == CONTINUE
    finally:
        del simulator.KERNELS[Cfg]
