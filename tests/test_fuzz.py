"""Fuzzing learning and reaching (issue 7, part 3).

Hypothesis draws arms (1 to 7 segments, lengths 0.1 to 2, random joint limits, steps
and noise), LearningParams within their valid ranges, ReachParams with small step caps,
start postures and goals inside and outside the limits, targets inside and outside the
workspace, and obstacles (some degenerate, some over the base or the start). Whatever
it draws:

- learning and reaching raise nothing but SurereachError, and they raise it exactly
  when the input is invalid (a target outside the workspace, a posture outside the
  limits, a degenerate obstacle, an obstacle over the start posture);
- every trajectory is physical: each joint changes by at most max_step per step, stays
  within its limits, and no recorded posture touches an obstacle;
- every mapping weight stays in [0, 1]; every motor code is a command the arm can execute;
- a saved model loads with the same fingerprint and goes on learning identically.

Restrictions, each for a reason:
- Nearest-node search (nearest.grid_nearest) is slow far from every learned node when the
  grid is fine for its dimension (7 joints, 659 posture nodes: 40-80 ms per query
  against about 30 us for a brute-force scan, and 702 trials with a step cap of 20 take
  95-110 s; 3 joints at theta_p = 0.05: 35-50 ms per query; 4 joints at theta_p = 0.12
  with NNEM: one 702-trial evaluation of 20 steps per trial took 250 s). So reaching
  starts and goals are learned posture nodes unless the arm has at most 4 joints and
  theta_p >= 0.3 (near_postures), and the 702-trial evaluation is fuzzed with arms of
  2 or 3 joints and theta_p >= 0.3.
- lam / trace_cutoff are drawn so that a trace holds at most about 700 nodes (cost
  grows with it); the rest of their range gets a few learning steps in
  test_learning_with_extreme_traces.
- The reaching tests learn models worth reaching with (learning_params(extreme=False)):
  with eps near 1, a huge theta, a tiny babbling amplitude or a weight floor above
  alpha, the model has one node or no weight, and every reach ends at its first step.

Example counts follow the Hypothesis profile (tests/conftest.py); each test's count is
printed at the end of the run ("fuzz examples run: ...", shrinking replays included;
`--hypothesis-show-statistics` splits them by phase).
"""

from __future__ import annotations

import math
import os
import tempfile
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, Phase, event, example, given, note, settings
from hypothesis import strategies as st

import surereach as sr
from surereach.arms import obstacles_array
from surereach.arms.kinematics import arm_hits
from surereach.exploration.random import Babbler
from surereach.body import BodyModel
from surereach.params import MAX_TRACE

EXAMPLES = Counter()
# No "explain" phase: it reruns a failing example hundreds of times (minutes here).
PHASES = (Phase.explicit, Phase.reuse, Phase.generate, Phase.target, Phase.shrink)
HEALTH = [HealthCheck.too_slow, HealthCheck.data_too_large]
ALL = settings(phases=PHASES, suppress_health_check=HEALTH)


@pytest.fixture(scope="module", autouse=True)
def report_example_counts(request):
    yield
    line = "fuzz examples run: " + ", ".join(f"{k} {v}" for k, v in sorted(EXAMPLES.items()))
    tr = request.config.pluginmanager.get_plugin("terminalreporter")
    capman = request.config.pluginmanager.get_plugin("capturemanager")
    if tr is None or capman is None:  # pragma: no cover
        print(line)
        return
    with capman.global_and_fixture_disabled():
        tr.write_line("")
        tr.write_line(line)


# --------------------------------------------------------------------------------------
# strategies
# --------------------------------------------------------------------------------------

@st.composite
def arms(draw, min_joints: int = 1, max_joints: int = 7, min_width: float = 0.05,
         min_length: float = 0.1, min_step: float = 0.01) -> sr.PlanarArm:
    n = draw(st.integers(min_joints, max_joints))
    lengths = draw(st.lists(st.floats(min_length, 2.0), min_size=n, max_size=n))
    limits = []
    for _ in range(n):
        lo = draw(st.floats(-math.pi, 1.0))
        width = draw(st.floats(min_width, 2 * math.pi))
        limits.append((lo, lo + width))
    max_step = draw(st.floats(min_step, 0.3) | st.lists(st.floats(min_step, 0.3), min_size=n, max_size=n))
    noise = draw(st.sampled_from([0.0, 0.005]) | st.floats(0.0, 0.05))
    return sr.PlanarArm(lengths, limits, max_step, noise)


def unit_open(lo_open=True, hi_open=False):
    """A float in (0, 1] (or [0, 1), ...), Hypothesis' boundary values included."""
    return st.floats(0.0, 1.0, exclude_min=lo_open, exclude_max=hi_open)


@st.composite
def learning_params(draw, extreme: bool = True, min_theta_p: float = 0.02) -> sr.LearningParams:
    """Valid LearningParams. lam and trace_cutoff are drawn so that a trace holds at most
    about 700 nodes (learning cost and memory grow with it; the rest of their range is
    fuzzed by test_learning_with_extreme_traces); max_weights up to 300.

    extreme=False (for the reaching tests, which fuzz reaching) draws models worth
    reaching with: theta_p <= 0.6, theta_l <= 0.5, a babbling amplitude of 0.05 to 0.5 (with
    a huge theta or a tiny amplitude the arm learns one node and no edge; so it does with
    eps near 1, as the winner follows the arm), eps <= 0.3, alpha >= 0.01 and
    weight_floor <= 0.01 (else every weight is dropped: no goal ever activates)."""
    if extreme:
        theta_p, theta_l = st.floats(min_theta_p, 3.0), st.floats(0.01, 1.0)
        amplitude = st.floats(1e-4, 10.0) | st.just(10.0)
        alpha, floor = unit_open(), st.floats(0.0, 1.0, exclude_max=True) | st.just(1e-3)
        eps = unit_open(False, False)
    else:
        theta_p, theta_l = st.floats(min_theta_p, max(0.6, min_theta_p)), st.floats(0.02, 0.5)
        amplitude = st.floats(0.05, 0.5)
        alpha, floor = st.floats(0.01, 1.0), st.floats(0.0, 0.01)
        eps = st.floats(0.0, 0.3)
    lam = draw(st.floats(0.02, 1.0))
    cutoff = draw(st.floats(1e-6, 1.0, exclude_max=True))
    cutoff = max(cutoff, (1.0 - lam) ** 700) if lam < 1.0 else cutoff
    return sr.LearningParams(
        theta_p=draw(theta_p), theta_l=draw(theta_l),
        eps_p=draw(eps), eps_l=draw(eps),
        alpha=draw(alpha), lam=lam, alpha_decay=draw(unit_open()),
        decay_count=draw(st.sampled_from(["trace", "updates"])),
        location_activity=draw(st.sampled_from(["winner", "trace"])),
        trace_cutoff=cutoff, weight_floor=draw(floor),
        max_weights=draw(st.integers(1, 300)),
        babble_amplitude=draw(amplitude),
        babble_redraw=draw(unit_open()),
    )


@st.composite
def reach_params(draw, max_step_cap: int) -> sr.ReachParams:
    steps = draw(st.integers(0, 10))
    approach = dict(controller="approach", approach_steps=steps) if steps else {}
    return sr.ReachParams(**approach,
        tau=draw(st.floats(0.0, 0.5) | unit_open(False, False)), xi=draw(st.floats(0.0, 5.0)), gamma=draw(unit_open(True, True)),
        tolerance=draw(st.floats(1e-3, 0.4)), posture_tolerance=draw(st.floats(1e-3, 0.4)),
        stop_rule=draw(st.sampled_from(["global", "local"])), extra_transitions=draw(st.integers(0, 5)),
        transition=draw(st.sampled_from(["distance", "nnem"])), motor=draw(st.sampled_from(["code", "node"])),
        inhibition=draw(unit_open(False, False)), smoothing=draw(unit_open(False, True)),
        max_edge_steps=draw(st.integers(1, 30)),
        step_cap=draw(st.integers(1, max_step_cap)), obstacle_margin=draw(st.floats(0.0, 0.5)),
        obstacle_rule=draw(st.sampled_from(["points", "segments"])),
    )


MODES = st.sampled_from(list(sr.MODES) + ["std", "nnem"])


def beyond_limits(arm: sr.PlanarArm):
    """Postures with one joint a little (5 % of its range) outside its limits."""
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    n = arm.n_joints

    def make(t):
        f, j, side = np.array(t[0]), t[1], t[2]
        f[j] = side
        return lo + f * (hi - lo)
    return st.tuples(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n), st.integers(0, n - 1),
                     st.sampled_from([-0.05, 1.05])).map(make)


def postures(arm: sr.PlanarArm, near=None):
    """Postures within the limits (bounds included: uniform, or one of the postures
    `near`), and one in ten outside them."""
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    n = arm.n_joints
    inside = st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n).map(
        lambda f: np.clip(lo + np.array(f) * (hi - lo), lo, hi))
    if near is not None:
        inside = st.sampled_from([np.array(q) for q in near])
    return st.integers(0, 9).flatmap(lambda k: beyond_limits(arm) if k == 0 else inside)


def targets(arm: sr.PlanarArm, near=None):
    """Hand targets inside the workspace (anywhere, or the hand of one of the postures
    `near`) and, one in six, outside (up to 1.3 x the reach)."""
    r_in = st.floats(0.0, 1.0) | st.just(1.0)
    r_out = st.floats(1.0, 1.3) | st.sampled_from([1.0 + 1e-12, 1.0 + 1e-6])
    r = st.integers(0, 5).flatmap(lambda k: r_out if k == 0 else r_in)
    polar = st.tuples(r, st.floats(-math.pi, math.pi)).map(
        lambda ra: np.array([ra[0] * arm.reach * math.cos(ra[1]), ra[0] * arm.reach * math.sin(ra[1])]))
    if near is None:
        return polar
    return polar | st.sampled_from(list(arm.hand(np.array(near))))


def obstacles(arm: sr.PlanarArm):
    """0 to 2 rectangles (x0, y0, x1, y1) of sides up to half the reach, anywhere around
    the workspace; one in eight degenerate (a side <= 0)."""
    R = arm.reach
    side = st.floats(1e-6, 0.5 * R)
    bad_side = st.floats(-0.3 * R, 0.0)
    sides = st.integers(0, 15).flatmap(lambda k: st.tuples(bad_side, side) if k == 0 else
                                       st.tuples(side, bad_side) if k == 1 else st.tuples(side, side))
    rect = st.tuples(st.floats(-1.2 * R, 1.2 * R), st.floats(-1.2 * R, 1.2 * R), sides).map(
        lambda t: (t[0], t[1], t[0] + t[2][0], t[1] + t[2][1]))
    return st.lists(rect, max_size=2)


# --------------------------------------------------------------------------------------
# checks
# --------------------------------------------------------------------------------------

def degenerate(obs) -> bool:
    return any(not (x0 < x1 and y0 < y1) for x0, y0, x1, y1 in obs)


def outside_limits(arm, q) -> bool:
    return bool(np.any(q < arm.joint_limits[:, 0]) or np.any(q > arm.joint_limits[:, 1]))


def covers(arm, q, obs) -> bool:
    return bool(obs) and bool(arm_hits(arm.forward(q), arm.base, obstacles_array(obs)))


def inside(point, obs) -> bool:
    """Whether a (non-degenerate) obstacle covers a location target: reach refuses it."""
    return any(x0 <= point[0] <= x1 and y0 <= point[1] <= y1 for x0, y0, x1, y1 in obs)


def check_weights(model: BodyModel) -> None:
    """Every mapping weight in [0, 1] (and finite); at most max_weights per posture node."""
    n_p = model.posture_net.n_nodes
    for name, m in model.mappings.items():
        W = m.dense(model.location_nets[name].n_nodes)
        assert W.shape == (n_p, model.location_nets[name].n_nodes)
        assert np.all(np.isfinite(W)), name
        assert W.min(initial=0.0) >= 0.0 and W.max(initial=0.0) <= 1.0, (name, W.min(), W.max())
        assert np.all(m.n_used[:n_p] <= model.params.max_weights)


def check_networks(model: BodyModel) -> None:
    """Nodes inside their spaces; every motor code a command within the maximum step."""
    arm = model.arm
    P = model.posture_net.nodes
    assert np.all(np.isfinite(P))
    assert np.all(P >= arm.joint_limits[:, 0] - 1e-12) and np.all(P <= arm.joint_limits[:, 1] + 1e-12)
    for name, net in model.location_nets.items():
        X = net.nodes
        assert np.all(np.isfinite(X)) and np.all(np.abs(X) <= arm.reach + 1e-9), name
    for net in (model.posture_net, *model.location_nets.values()):
        codes = net.motor_codes
        assert np.all(np.abs(codes) <= arm.max_step + 1e-12)


def check_trajectory(arm, traj, start, obs, params, goal=None, goal_kind="location") -> None:
    P = traj.postures
    nj = arm.n_joints
    assert traj.reason in sr.REASONS
    assert traj.success == (traj.reason == "reached")
    assert P.shape == (traj.steps + 1, nj)
    assert traj.steps <= params.step_cap
    assert np.array_equal(P[0], start)
    assert np.all(np.isfinite(P))
    # physical: joint changes within the maximum step, postures within the limits
    assert np.all(np.abs(np.diff(P, axis=0)) <= arm.max_step + 1e-12), np.abs(np.diff(P, axis=0)).max()
    assert np.all(P >= arm.joint_limits[:, 0]) and np.all(P <= arm.joint_limits[:, 1])
    # no recorded posture touches an obstacle
    if obs:
        rects = obstacles_array(obs)
        pts = arm.forward(P)
        touching = [s for s in range(len(P)) if arm_hits(pts[s], np.zeros(2), rects)]
        assert not touching, f"postures {touching[:5]} touch an obstacle"
    np.testing.assert_allclose(traj.hands, arm.hand(P), atol=1e-12)
    if traj.success and goal_kind == "location":
        assert np.hypot(*(traj.hands[-1] - goal)) <= params.tolerance + 1e-9
    assert math.isfinite(traj.path_length) and traj.path_length >= 0.0


def expect(call, invalid: bool):
    """call() raises SurereachError if the input is invalid, and nothing at all otherwise."""
    if invalid:
        try:
            call()
        except sr.SurereachError:
            EXAMPLES["reaches refused (invalid input)"] += 1
            return None
        raise AssertionError("invalid input was accepted")
    result = call()
    EXAMPLES["reaches run"] += 1
    EXAMPLES["reaches run: steps moved"] += result.steps
    EXAMPLES["reaches run: moved at all"] += result.steps > 0
    event(f"reason: {result.reason}")
    return result


# --------------------------------------------------------------------------------------
# learning
# --------------------------------------------------------------------------------------

@ALL
@given(arm=arms(), params=learning_params(), steps=st.integers(200, 3000), seed=st.integers(0, 2 ** 32))
def test_learning(arm, params, steps, seed):
    EXAMPLES["test_learning"] += 1
    note(f"arm={arm!r} params={params!r}")
    model = sr.learn(arm, steps, params, seed=seed, progress=False)
    assert model.steps == steps
    assert model.posture_net.n_nodes >= 1 and model.location_net.n_nodes >= 1
    check_weights(model)
    check_networks(model)
    # babbling is physical too
    P, C = Babbler(arm, params, seed).run(min(steps, 500))
    q0 = arm.joint_limits.mean(axis=1)
    assert np.all(np.abs(np.diff(np.vstack([q0, P]), axis=0)) <= arm.max_step + 1e-12)
    assert np.all(P >= arm.joint_limits[:, 0]) and np.all(P <= arm.joint_limits[:, 1])
    assert np.all(np.abs(C) <= arm.max_step)
    # save / load roundtrip, then identical continued learning
    with tempfile.TemporaryDirectory() as d:
        path = model.save(Path(d) / "m.npz")
        assert os.listdir(d) == ["m.npz"]                      # no stray temporary file
        back = BodyModel.load(path)
    assert back.fingerprint() == model.fingerprint()
    assert back.learn_more(100).fingerprint() == model.learn_more(100).fingerprint()
    check_weights(back)


@ALL
@given(lam=st.floats(0.0, 1e-2, exclude_min=True), cutoff=st.floats(0.0, 1.0, exclude_min=True, exclude_max=True),
       steps=st.integers(1, 50))
@example(lam=1e-300, cutoff=1e-2, steps=10)
@example(lam=1e-12, cutoff=1e-2, steps=10)
def test_learning_with_extreme_traces(lam, cutoff, steps):
    """The rest of lam's and trace_cutoff's range, a few steps each: the parameters are
    refused exactly when the trace would hold more than MAX_TRACE nodes (a winner's activity
    1 decays by 1 - lam per step until it falls below trace_cutoff), else learning works."""
    EXAMPLES["test_learning_with_extreme_traces"] += 1
    decay = math.log1p(-lam)
    too_long = decay == 0.0 or math.log(cutoff) / decay > MAX_TRACE - 1
    try:
        params = sr.LearningParams(lam=lam, trace_cutoff=cutoff)
        model = sr.learn(steps=steps, params=params, progress=False)
    except sr.SurereachError as exc:
        event("refused: SurereachError")
        assert too_long and "trace" in str(exc), (lam, cutoff, str(exc))
        return
    assert not too_long, (lam, cutoff)
    check_weights(model)


# --------------------------------------------------------------------------------------
# reaching
# --------------------------------------------------------------------------------------

def step_cap_for(arm) -> int:
    return 40 if arm.n_joints <= 4 else 12


def near_postures(arm, model):
    """Where start and goal postures come from: anywhere within the limits for arms of
    up to 4 joints with theta_p >= 0.3, else learned posture nodes (a nearest-node search
    far from every learned node costs up to about a second per query; see the module
    docstring)."""
    if arm.n_joints <= 4 and model.params.theta_p >= 0.3:
        return None
    return list(model.posture_net.nodes[:64])


@ALL
@given(data=st.data(), arm=arms(min_width=1.5, min_step=0.03), lparams=learning_params(extreme=False),
       steps=st.integers(500, 5000), seed=st.integers(0, 2 ** 32))
def test_reaching(data, arm, lparams, steps, seed):
    EXAMPLES["test_reaching"] += 1
    model = sr.learn(arm, steps, lparams, seed=seed, progress=False)
    note(f"arm={arm!r} learning={lparams!r}")
    near = near_postures(arm, model)
    node_list = list(model.posture_net.nodes[:64])
    nodes = st.sampled_from(node_list)
    for k in range(6):
        params = data.draw(reach_params(step_cap_for(arm)), label=f"params{k}")
        mode = data.draw(MODES, label=f"mode{k}")
        obs = data.draw(obstacles(arm), label=f"obstacles{k}")
        # a start where the arm has been (a node) or anywhere, sometimes outside the limits
        start = data.draw(nodes | postures(arm, near), label=f"start{k}")
        bad_obstacles = degenerate(obs) or any(not all(map(math.isfinite, o)) for o in obs)
        bad_start = outside_limits(arm, start) or (not bad_obstacles and covers(arm, start, obs))
        noise_seed = data.draw(st.integers(0, 2 ** 32), label=f"seed{k}")
        if data.draw(st.booleans(), label=f"location{k}"):
            target = data.draw(targets(arm, node_list), label=f"target{k}")
            far = bool(np.hypot(*target) > arm.reach + 1e-9 or np.hypot(*target) < arm.inner_reach - 1e-9)
            traj = expect(lambda: model.reach(start, target, mode, obs, params, seed=noise_seed),
                          bad_obstacles or bad_start or far or inside(target, obs))
            if traj is not None:
                check_trajectory(arm, traj, start, obs, params, target, "location")
        else:
            goal = data.draw(nodes | postures(arm, near), label=f"goal{k}")
            traj = expect(lambda: model.reach_posture(start, goal, mode, obs, params, seed=noise_seed),
                          bad_obstacles or bad_start or outside_limits(arm, goal))
            if traj is not None:
                check_trajectory(arm, traj, start, obs, params, goal, "posture")
    check_weights(model)                                      # reaching changes no weight


@ALL
@given(data=st.data(), arm=arms(2, 3, min_width=1.5, min_length=0.4, min_step=0.03),
       lparams=learning_params(extreme=False, min_theta_p=0.3), steps=st.integers(500, 2000),
       seed=st.integers(0, 2 ** 32))
def test_evaluate(data, arm, lparams, steps, seed):
    """The 702-trial evaluation with a small step cap. Its starts and goals are random
    postures, so (see the module docstring) arms of at most 3 joints with theta_p >= 0.3;
    and arms of 2 or 3 joints, segments of at least 0.4 and joint ranges of at least
    1.5 rad, as smaller ones mostly leave no room for 27 postures with hands 0.4 apart."""
    EXAMPLES["test_evaluate"] += 1
    model = sr.learn(arm, steps, lparams, seed=seed, progress=False)
    params = data.draw(reach_params(10), label="params")
    mode = data.draw(MODES, label="mode")
    goal = data.draw(st.sampled_from(["location", "posture"]), label="goal")
    obs = data.draw(st.just([]) | obstacles(arm), label="obstacles")
    note(f"arm={arm!r} learning={lparams!r}")
    try:
        r = sr.evaluate(model, mode, sets=1, seed=seed % 1000, goal=goal, obstacles=obs, params=params)
    except sr.SurereachError as exc:
        # refused: a degenerate obstacle, or no room for the start-goal set: nothing else
        msg = str(exc)
        no_room = (msg.startswith(f"could not draw {sr.evaluation.N_POSTURES} postures with hands")
                   or (bool(obs) and "there is no room for start and goal postures" in msg))
        event("refused: " + ("degenerate obstacle" if degenerate(obs) else "no room for 27 postures"))
        assert (degenerate(obs) and "degenerate" in msg) or (not degenerate(obs) and no_room), msg
        return
    assert not degenerate(obs)
    event(f"evaluated {r['mode']}")
    n = r["trials_per_set"]
    assert n == 702
    assert sum(r["reasons"].values()) == n
    assert 0 <= r["reached"] <= n and r["reached"] == r["reasons"]["reached"]
    if r["reached"]:
        assert 0 <= r["mean_steps"] <= params.step_cap
        assert r["median_steps"] <= params.step_cap and r["std_steps"] >= 0
    assert math.isfinite(r["mean_final_distance"]) and r["mean_final_distance"] >= 0
