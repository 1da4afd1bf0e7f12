"""Motor babbling: the kernels against their twins, limits, smoothness, random streams; goal babbling
and curiosity."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import reference as ref
import surereach as sr
from surereach import PlanarArm
from surereach.exploration import babbler
from surereach.exploration.curiosity import CuriosityBabbler
from surereach.exploration.goal import (DAMPING, LIMIT_WEIGHT, GoalBabbler, GoalConfig, GoalModel, Snapshot, Streams,
                                        goal_babble)
from surereach.exploration.random import Babbler, babble
from surereach.params import Params, param
from surereach.validation import Interval
from surereach.tgng import TGNG


def _random(arm, amplitude, redraw, seed):
    """A random babbler of that command amplitude and redraw probability."""
    return Babbler(arm, sr.LearningParams(babble_amplitude=amplitude, babble_redraw=redraw), seed)


def test_babble_kernel_equals_reference(rng):
    for n in (1, 3, 5):
        lo = rng.uniform(-3, -0.2, n)
        hi = rng.uniform(0.2, 3, n)
        max_step = rng.uniform(0.02, 0.2, n)
        T = 3000
        u = rng.random(T)
        new = rng.uniform(-0.3, 0.3, (T, n))          # often beyond max_step: clipped
        noise = rng.normal(0, 0.02, (T, n))
        q0 = rng.uniform(lo, hi)
        c0 = rng.uniform(-0.3, 0.3, n)
        P_ref, C_ref, q_ref, c_ref = ref.babble(q0, c0, u, new, noise, 0.3, lo, hi, max_step)
        q, c = q0.copy(), c0.copy()
        P, C = np.empty((T, n)), np.empty((T, n))
        babble(q, c, u, new, noise, 0.3, lo, hi, max_step, P, C)
        assert np.array_equal(P, P_ref)
        assert np.array_equal(C, C_ref)
        assert np.array_equal(q, q_ref) and np.array_equal(c, c_ref)


def test_babbler_equals_step_by_step_reference():
    arm = PlanarArm([1.0, 0.7, 0.4, 0.3], joint_limits=(-2.0, 2.5), max_step=[0.1, 0.05, 0.1, 0.2], noise=0.01)
    b = _random(arm, 0.15, 0.25, 42)
    P, C = b.run(2000)
    r = ref.RefBabbler(arm.lengths, arm.joint_limits, arm.max_step, arm.noise, 0.15, 0.25, 42)
    steps = [r.step() for _ in range(2000)]
    assert np.array_equal(P, np.array([s[0] for s in steps]))
    assert np.array_equal(C, np.array([s[1] for s in steps]))


def test_chunking_does_not_change_the_babbling():
    arm = PlanarArm()
    whole = _random(arm, 0.1, 0.2, 3).run(5000)
    b = _random(arm, 0.1, 0.2, 3)
    parts = [b.run(k) for k in (1, 999, 2500, 0, 1500)]
    assert np.array_equal(whole[0], np.vstack([p[0] for p in parts]))
    assert np.array_equal(whole[1], np.vstack([p[1] for p in parts]))


def test_state_roundtrip_continues_identically():
    arm = PlanarArm()
    a = _random(arm, 0.1, 0.2, 9)
    a.run(1234)
    state = {k: v.copy() for k, v in a.state().items()}
    expect = a.run(777)
    b = _random(arm, 0.1, 0.2, 123)       # another seed: the state must override it
    b.set_state(state)
    got = b.run(777)
    assert np.array_equal(got[0], expect[0]) and np.array_equal(got[1], expect[1])


def test_seeds():
    arm = PlanarArm()
    a = _random(arm, 0.1, 0.2, 0).run(500)[0]
    assert np.array_equal(a, _random(arm, 0.1, 0.2, 0).run(500)[0])
    assert not np.array_equal(a, _random(arm, 0.1, 0.2, 1).run(500)[0])


def test_starts_at_the_centre_of_the_joint_ranges():
    arm = PlanarArm([1.0, 1.0], joint_limits=[(-1.0, 2.0), (0.5, 1.5)])
    assert np.array_equal(_random(arm, 0.1, 0.2, 0).posture, [0.5, 1.0])


def test_commands_are_held_and_redrawn_at_the_given_rate():
    arm = PlanarArm(noise=0.0)
    T = 20000
    P, C = _random(arm, 0.05, 0.2, 5).run(T)        # amplitude < max_step: never clipped
    changes = np.any(C[1:] != C[:-1], axis=1).mean()
    assert abs(changes - 0.2) < 5 * np.sqrt(0.2 * 0.8 / T)
    assert np.all(np.abs(C) <= 0.05)
    # noise-free and away from the limits the posture moves by exactly the command
    dq = np.diff(P, axis=0)
    inside = np.all(np.abs(P[1:]) < 2.9, axis=1) & np.all(np.abs(P[:-1]) < 2.9, axis=1)
    assert np.allclose(dq[inside], C[1:][inside], atol=1e-12)


def test_babbling_explores_the_joint_space():
    arm = PlanarArm()
    P, _ = _random(arm, 0.1, 0.2, 0).run(20000)
    assert np.all(P.max(axis=0) - P.min(axis=0) > 3.0)


@st.composite
def babbling_setups(draw):
    n = draw(st.integers(1, 6))
    lo = draw(st.lists(st.floats(-3.0, -0.01), min_size=n, max_size=n))
    hi = draw(st.lists(st.floats(0.01, 3.0), min_size=n, max_size=n))
    step = draw(st.lists(st.floats(0.005, 0.5), min_size=n, max_size=n))
    noise = draw(st.sampled_from([0.0, 0.005, 0.2]))
    arm = PlanarArm([1.0] * n, list(zip(lo, hi)), step, noise)
    amplitude = draw(st.floats(0.001, 2.0))
    redraw = draw(st.floats(0.01, 1.0))
    seed = draw(st.integers(0, 2**32))
    return arm, amplitude, redraw, seed


@given(babbling_setups())
def test_babbling_respects_limits_and_max_step(setup):
    arm, amplitude, redraw, seed = setup
    b = _random(arm, amplitude, redraw, seed)
    q0 = b.posture.copy()
    P, C = b.run(400)
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    assert np.all(P >= lo) and np.all(P <= hi)
    dq = np.diff(np.vstack([q0, P]), axis=0)
    assert np.all(np.abs(dq) <= arm.max_step + 1e-12)
    assert np.all(np.abs(C) <= arm.max_step)
    assert np.all(np.abs(C) <= amplitude)


# -- goal babbling and curiosity ---------------------------------------------------------


def _snapshot(rng, n_nodes, nj, n_targets):
    nodes = rng.uniform(-2.5, 2.5, (n_nodes, nj))
    mean_q = nodes + rng.normal(0, 0.05, nodes.shape)
    hand_x = rng.uniform(-1.5, 1.5, (n_nodes, 2))
    hand_jac = rng.normal(0, 1.0, (n_nodes, 2, nj))
    known = rng.random(n_nodes) < 0.9
    targets = rng.uniform(-1.5, 1.5, (n_targets, 2))
    w = rng.random(n_targets)
    cum = np.cumsum(w / max(w.sum(), 1e-300))
    if n_targets:
        cum[-1] = 1.0
    return nodes, mean_q, hand_x, hand_jac, known, targets, cum


def test_goal_babble_kernel_equals_reference(rng):
    for nj, n_nodes, n_targets in ((3, 200, 30), (5, 400, 1), (2, 0, 5), (3, 50, 0)):
        arm = PlanarArm([0.8] * nj, joint_limits=(-2.5, 2.5), max_step=0.09, noise=0.01)
        nodes, mean_q, hand_x, hand_jac, known, targets, cum = _snapshot(rng, n_nodes, nj, n_targets)
        q_lo, q_hi = rng.uniform(-2.6, -1.0, nj), rng.uniform(1.0, 2.6, nj)     # the learned ranges
        step = arm.max_step * rng.uniform(0.4, 0.9, nj)     # the learned steps: not the arm's
        net = TGNG.from_arrays({"nodes": nodes, "src": np.zeros(0, np.int32), "dst": np.zeros(0, np.int32),
                                "code": np.zeros((0, nj)), "count": np.zeros(0, np.int64), "prev": np.array(-1)},
                               nj, 0.4, 0.0, arm.joint_limits, nj)
        T = 300
        u, new = rng.random(T), rng.uniform(-0.3, 0.3, (T, nj))
        noise, target_u = rng.normal(0, 0.01, (T, nj)), rng.random((T, 3))
        q0, c0 = rng.uniform(-2, 2, nj), rng.uniform(-0.3, 0.3, nj)
        hint0 = int(np.argmin(((nodes - q0) ** 2).sum(axis=1))) if n_nodes else 0
        lo, hi = arm.joint_limits[:, 0].copy(), arm.joint_limits[:, 1].copy()
        want = ref.goal_babble(q0, c0, u, new, noise, target_u, 0.2, lo, hi, arm.max_step, arm.lengths, nodes,
                               mean_q, hand_x, hand_jac, known, q_lo, q_hi, step, targets, cum, np.zeros(5), hint0, 0.1,
                               0.3, 0.4, DAMPING, LIMIT_WEIGHT)
        q, c, path, hint = q0.copy(), c0.copy(), np.zeros(5), np.array([hint0])
        P, C, E = np.empty((T, nj)), np.empty((T, nj)), np.empty(T)
        goal_babble(q, c, Streams(u, new, noise, target_u), 0.2, arm.spec()._replace(noise=0.0),
                    GoalModel(net.node_index(), mean_q, hand_x, hand_jac, known, q_lo, q_hi, step, targets, cum),
                    GoalConfig(0.1, 0.3, 0.4), path, hint, P, C, E)
        assert np.allclose(P, want[0], atol=1e-9) and np.allclose(C, want[1], atol=1e-9)
        assert np.allclose(E, want[2], atol=1e-9, equal_nan=True)
        assert np.allclose(q, want[3], atol=1e-9) and np.array_equal(c, want[4])
        assert np.allclose(path, want[5], atol=1e-9) and hint[0] == want[6]
        if n_nodes and n_targets:
            assert path[4] == 1.0 and np.isfinite(E).mean() > 0.5


def _goal_params(**kw):
    return sr.LearningParams(exploration=kw.pop("exploration", "goal"), explore_every=500, **kw)


def test_babbler_factory_and_random_babbling_unchanged():
    arm = PlanarArm()
    p = sr.LearningParams()
    assert type(babbler(arm, p, 0)) is Babbler
    assert type(babbler(arm, _goal_params(), 0)) is GoalBabbler
    assert type(babbler(arm, _goal_params(exploration="curiosity"), 0)) is CuriosityBabbler
    # before any snapshot the goal babbler moves exactly as random babbling does
    P0, C0 = Babbler(arm, p, 4).run(700)
    P1, C1 = babbler(arm, _goal_params(), 4).run(700)
    assert np.array_equal(P0, P1) and np.array_equal(C0, C1)


def test_goal_babbling_follows_its_goals():
    """With no exploratory share the hand stays near the moving goal, with only the random
    share it does not; a goal babbler whose steps went the wrong way (a mutant), that ignored
    its goals or pressed into its joint limits would not follow."""
    arm = PlanarArm(noise=0.0)

    def distances(explore_noise):
        model = sr.BodyModel(arm, _goal_params(explore_noise=explore_noise), seed=2).learn_more(20_000)
        b = model._babbler
        b.refresh(model)
        dist = []
        for _ in range(200):
            b.run(10)
            dist.append(np.linalg.norm(arm.hand(b.posture) - b.path[:2]))
        return np.array(dist), model, b

    follow, model, b = distances(0.0)
    wander, _, _ = distances(1.0)
    # (it loses the goal where a joint limit keeps the hand from it: behind the shoulder's range)
    assert np.median(follow) < 0.3 * np.median(wander) and np.mean(follow < 0.05) > 0.3 > np.mean(wander < 0.05)
    # the goals lie within goal_expand of the learned hand locations
    gap = np.linalg.norm(model.location_net.nodes - b.path[2:4], axis=1).min()
    assert gap <= model.params.goal_expand + 1e-12


@pytest.mark.parametrize("exploration", ["goal", "curiosity"])
def test_goal_babbling_is_chunk_thread_and_save_invariant(exploration, tmp_path):
    p = _goal_params(exploration=exploration)
    whole = sr.BodyModel(params=p, seed=5).learn_more(2600, threads=1)
    parts = sr.BodyModel(params=p, seed=5).learn_more(500, threads=2).learn_more(1300).learn_more(800)
    assert whole.fingerprint() == parts.fingerprint()
    # the explorer took over from random babbling at its first snapshot
    randomly = sr.BodyModel(params=sr.LearningParams(), seed=5).learn_more(2600)
    assert np.array_equal(randomly.posture_net.nodes[:3], whole.posture_net.nodes[:3])
    assert randomly.posture_net.n_nodes != whole.posture_net.n_nodes
    half = sr.BodyModel(params=p, seed=5).learn_more(1234)
    path = half.save(tmp_path / "half.npz")
    again = sr.BodyModel.load(path).learn_more(2600 - 1234)
    assert again.fingerprint() == whole.fingerprint()
    other = sr.BodyModel(params=p, seed=6).learn_more(2600)
    assert other.fingerprint() != whole.fingerprint()


def test_curiosity_prefers_regions_whose_error_falls():
    arm = PlanarArm()
    b = CuriosityBabbler(arm, _goal_params(exploration="curiosity", curiosity_mix=0.2), 0)
    targets = np.array([[0.5, 0.0], [1.0, 0.0], [0.0, 1.0], [0.0, 0.5]])
    b.region = {"sum": np.zeros(3), "count": np.zeros(3), "fast": np.array([0.1, 0.3, 0.2]),
                "slow": np.array([0.1, 0.5, 0.2])}
    b._set_snapshot(Snapshot(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2, 3)),
                             np.zeros(0, bool), np.zeros((3, 2)), np.zeros(3), targets))
    w = np.diff(np.concatenate([[0.0], b._cum]))
    # region 1 learns (error 0.5 -> 0.3); regions 0, 2 do not; region 3 was never visited
    assert np.isclose(w.sum(), 1.0)
    assert w[1] > 0.4 and w[3] > 0.4 and np.isclose(w[0], 0.05) and np.isclose(w[2], 0.05)
    # a region known but without errors yet (fast NaN) promises as much as the best one too
    b.region = {"sum": np.zeros(4), "count": np.zeros(4), "fast": np.array([0.1, 0.3, 0.2, np.nan]),
                "slow": np.array([0.1, 0.5, 0.2, np.nan])}
    b._set_snapshot(Snapshot(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 2)), np.zeros((0, 2, 3)),
                             np.zeros(0, bool), np.zeros((3, 2)), np.zeros(3), np.vstack([targets, [[0.7, 0.7]]])))
    w = np.diff(np.concatenate([[0.0], b._cum]))
    assert np.isclose(w[3], w[1]) and np.isclose(w[4], w[1]) and w[1] > 0.25 and np.isclose(w[0], 0.04)
    # falling errors recorded step by step move a region's fast mean below its slow one
    b.region = {k: np.zeros(0) for k in ("sum", "count", "fast", "slow")}
    b._errors = np.array([0.4, 0.4, np.nan, 0.2])
    b.record(np.array([2, 2, 0, 1]))
    b._update_regions()
    assert np.isclose(b.region["fast"][2], 0.4) and np.isnan(b.region["fast"][0])
    b._errors = np.array([0.1])
    b.record(np.array([2]))
    b._update_regions()
    assert b.region["slow"][2] - b.region["fast"][2] > 0.2


def test_curiosity_draws_its_targets_by_the_progress_it_measured():
    """After a few snapshots the regions visited have running error means, and the targets
    are drawn by their progress, not uniformly (goal babbling's)."""
    m = sr.BodyModel(params=_goal_params(exploration="curiosity"), seed=4).learn_more(3000)
    b = m._babbler
    assert np.isfinite(b.region["fast"]).sum() > 5
    w = np.diff(np.concatenate([[0.0], b._cum]))
    assert w.max() > 2 * w.min()
    goal = sr.BodyModel(params=_goal_params(), seed=4).learn_more(3000)
    uniform = np.diff(np.concatenate([[0.0], goal._babbler._cum]))
    assert np.allclose(uniform, uniform[0]) and goal.fingerprint() != m.fingerprint()


def test_the_explorer_moves_within_the_step_it_learned_and_old_states_keep_the_arms():
    """The snapshot carries the forward model's learned step (what the explorer's inverse step
    is scaled to); a state saved before it existed loads with the arm's, which it was using."""
    arm = PlanarArm(max_step=0.5)       # beyond every babbling command: the learned step is smaller
    model = sr.BodyModel(arm, _goal_params(), seed=3).learn_more(1500)
    b = model._babbler
    assert np.all(b.snapshot.step > 0.2) and np.all(b.snapshot.step <= model.forward.step)
    assert np.all(b.snapshot.step < arm.max_step)
    # the explorer's commands stay within it: no joint ever moves faster than random babbling did
    model.learn_more(4000)
    assert np.all(model.forward.step <= model.params.babble_amplitude)
    state = b.state()
    del state["snapshot/step"]
    old = GoalBabbler(model.arm, model.params, 3)
    old.set_state(state)
    np.testing.assert_array_equal(old.snapshot.step, model.arm.max_step)
    state["snapshot/step"] = np.zeros(2)
    with pytest.raises(sr.SurereachError, match="invalid"):
        GoalBabbler(model.arm, model.params, 3).set_state(state)


# -- a strategy plugged in from outside the package --------------------------------------

@dataclass(frozen=True)
class SlowParams(Params):
    """The slow strategy's own parameter."""

    slow: float = param(0.5, Interval(0.0, 1.0, "right"))
    """The share of the babbling amplitude it commands."""


class SlowBabbler(Babbler):
    """Random babbling at a share of the amplitude."""

    def __init__(self, arm, params, seed):
        super().__init__(arm, params.replace(babble_amplitude=params.babble_amplitude * params.slow), seed)


@pytest.fixture
def slow_strategy():
    from surereach import exploration
    exploration.register(exploration.Strategy("slow", SlowBabbler, SlowParams, "random babbling, slower"))
    yield
    del exploration.REGISTRY["slow"]      # other tests count the registered strategies


def test_a_strategy_registered_from_outside_learns_with_its_own_parameters(slow_strategy, tmp_path):
    p = sr.LearningParams(exploration="slow", slow=0.25)
    m = sr.BodyModel(params=p, seed=1).learn_more(2000)
    same = sr.BodyModel(params=sr.LearningParams(babble_amplitude=0.34 * 0.25), seed=1).learn_more(2000)
    np.testing.assert_array_equal(m.posture_net.nodes, same.posture_net.nodes)
    again = sr.BodyModel.load(m.save(tmp_path / "slow.npz"))
    assert again.params == p and again.learn_more(500).fingerprint() == m.learn_more(500).fingerprint()
    with pytest.raises(sr.SurereachError, match="the slow strategy does not read goal_speed"):
        sr.LearningParams(exploration="slow", goal_speed=0.1)
    with pytest.raises(sr.SurereachError, match="the random strategy does not read slow: it is a parameter of the slow"):
        sr.LearningParams(slow=0.5)


def test_a_strategy_must_declare_its_parameters_as_a_params_dataclass():
    from surereach import exploration
    with pytest.raises(sr.SurereachError, match="its params must be a frozen dataclass"):
        exploration.register(exploration.Strategy("loose", SlowBabbler, dict))
    with pytest.raises(sr.SurereachError, match="may not redefine the shared field"):
        @dataclass(frozen=True)
        class Clash(Params):
            theta_p: float = param(0.3, Interval(0.0, 1.0))
        exploration.register(exploration.Strategy("clash", SlowBabbler, Clash))
    assert "loose" not in exploration.names() and "clash" not in exploration.names()
