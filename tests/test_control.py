"""control.py: reaching trajectories are physical, deterministic, consistent with the batch
loop, avoid obstacles, and bad input is answered with a SurereachError."""

from __future__ import annotations

import functools
import json
import math

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import surereach as sr
from surereach.arms import obstacles_array
from surereach.arms.kinematics import arm_hits
from surereach.control import REASONS, reach, reach_posture, run_batch
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET

START = list(FIG3_START)
TARGET = list(FIG3_TARGET)


@functools.lru_cache(maxsize=None)
def model_20k():
    """The default arm after 20,000 babbling steps."""
    return sr.learn(steps=20_000, seed=0, progress=False)


@functools.lru_cache(maxsize=None)
def model_noise_free():
    """An arm without motor noise: every trial is then independent of its seed."""
    return sr.learn(sr.PlanarArm(noise=0.0), steps=20_000, seed=1, progress=False)


@functools.lru_cache(maxsize=None)
def model_2joint():
    return sr.learn(sr.PlanarArm(lengths=(1.0, 0.7), joint_limits=(-2.5, 2.5)), steps=10_000, seed=2,
                    progress=False)


# --------------------------------------------------------------------------------------
# the physical checks every trajectory must pass
# --------------------------------------------------------------------------------------


def collisions(arm, postures, obstacles):
    """Per posture: does a segment meet an obstacle (surereach.arms.kinematics.arm_hits)?"""
    rects = obstacles_array(obstacles)
    pts = arm.forward(postures)
    return np.array([bool(arm_hits(p, np.zeros(2), rects)) for p in pts])


def check_trajectory(model, traj, start, goal, goal_kind, params=None, obstacles=()):
    params = params or sr.ReachParams()
    arm = model.arm
    nj = arm.n_joints
    P, H = traj.postures, traj.hands
    assert isinstance(traj, sr.Trajectory)
    assert traj.reason in REASONS
    assert traj.success == (traj.reason == "reached")
    assert isinstance(traj.steps, int) and 0 <= traj.steps <= params.step_cap
    if traj.reason == "step_cap":
        assert traj.steps == params.step_cap
    assert P.shape == (traj.steps + 1, nj)
    assert H.shape == (traj.steps + 1, 2)
    assert traj.goal_kind == goal_kind
    np.testing.assert_array_equal(P[0], np.asarray(start, float))
    np.testing.assert_allclose(traj.goal, goal)
    # physics: the torque constraint and the joint limits
    if traj.steps:
        assert np.max(np.abs(np.diff(P, axis=0)) - arm.max_step) <= 1e-12
    assert np.all(P >= arm.joint_limits[:, 0]) and np.all(P <= arm.joint_limits[:, 1])
    np.testing.assert_allclose(H, arm.hand(P), rtol=0, atol=1e-12)
    if goal_kind == "location":
        d = np.linalg.norm(H - np.asarray(goal), axis=1)
        if traj.success:
            assert d[-1] <= params.tolerance + 1e-9
        elif traj.reason != "collision":
            assert d[-1] > params.tolerance - 1e-9
        # the trial ends as soon as the hand is within tolerance: never before the end
        assert np.all(d[:-1] > params.tolerance - 1e-9)
        path = float(np.sum(np.linalg.norm(np.diff(H, axis=0), axis=1)))
        straight = float(d[0])
    else:
        d = np.linalg.norm(P - np.asarray(goal), axis=1)
        if traj.success:
            same_node = (model.posture_net.nearest(P[-1])[0] == model.posture_net.nearest(goal)[0])
            assert d[-1] <= params.posture_tolerance + 1e-9 or same_node
        path = float(np.sum(np.linalg.norm(np.diff(P, axis=0), axis=1)))
        straight = float(d[0])
    assert traj.path_length == pytest.approx(path, rel=1e-9, abs=1e-12)
    if straight > 0:
        assert traj.qop == pytest.approx(path / straight, rel=1e-9, abs=1e-12)
    if len(obstacles):
        hit = collisions(arm, P, obstacles)
        # the simulator refuses a movement into an obstacle, so no recorded posture touches one
        assert not hit.any(), f"a recorded posture meets an obstacle: {np.flatnonzero(hit)}"
    else:
        assert traj.reason != "collision"
    d = traj.to_dict()
    json.dumps(d)
    assert d["steps"] == traj.steps and d["reason"] == traj.reason and d["success"] == traj.success


LIMIT = float(sr.PlanarArm().joint_limits[0, 1])
REACH = sr.PlanarArm().reach
postures3 = st.lists(st.floats(-LIMIT, LIMIT), min_size=3, max_size=3)


INNER = sr.PlanarArm().inner_reach


@st.composite
def targets(draw, reach=REACH, inner=INNER):
    """A location target the arm can reach: between its inner ring and its reach."""
    r = draw(st.floats(inner, reach))
    a = draw(st.floats(-math.pi, math.pi))
    return [r * math.cos(a), r * math.sin(a)]


def _covered(target, obstacles) -> bool:
    """Whether an obstacle covers a location target (reach refuses such a target)."""
    return any(x0 <= target[0] <= x1 and y0 <= target[1] <= y1 for x0, y0, x1, y1 in obstacles_array(obstacles))


@st.composite
def reach_params(draw):
    kw = {}
    if draw(st.booleans()):
        kw = dict(stop_rule=draw(st.sampled_from(["global", "local"])),
                  extra_transitions=draw(st.integers(0, 6)),
                  transition=draw(st.sampled_from(["distance", "nnem"])),
                  motor=draw(st.sampled_from(["code", "node"])),
                  tolerance=draw(st.floats(0.05, 0.4)),
                  posture_tolerance=draw(st.floats(0.05, 0.4)),
                  tau=draw(st.floats(0.0, 0.6)),
                  gamma=draw(st.floats(0.3, 0.95)),
                  max_edge_steps=draw(st.integers(1, 30)),
                  step_cap=draw(st.integers(1, 600)),
                  obstacle_margin=draw(st.floats(0.0, 0.3)))
        kw["obstacle_rule"] = draw(st.sampled_from(["points", "segments"]))
        kw["inhibition"] = draw(st.floats(0.0, 1.0))
        kw["smoothing"] = draw(st.floats(0.0, 0.9))
        steps = draw(st.sampled_from([0, 0, 5, 60]))
        if steps:
            kw.update(controller="approach", approach_steps=steps)
    return sr.ReachParams(**kw)


@given(start=postures3, target=targets(), mode=st.sampled_from(sr.MODES), params=reach_params(),
       seed=st.integers(0, 2 ** 32))
def test_location_trajectories_are_physical(start, target, mode, params, seed):
    model = model_20k()
    traj = reach(model, start, target, mode, params=params, seed=seed)
    check_trajectory(model, traj, start, target, "location", params)
    assert traj.mode == mode


@settings(max_examples=30)
@given(start=postures3, goal=postures3, mode=st.sampled_from(sr.MODES), params=reach_params(),
       seed=st.integers(0, 2 ** 32))
def test_posture_trajectories_are_physical(start, goal, mode, params, seed):
    model = model_20k()
    traj = reach_posture(model, start, goal, mode, params=params, seed=seed)
    check_trajectory(model, traj, start, goal, "posture", params)


@settings(max_examples=15)
@given(start=st.lists(st.floats(-2.5, 2.5), min_size=2, max_size=2),
       target=targets(1.7, sr.PlanarArm(lengths=(1.0, 0.7), joint_limits=(-2.5, 2.5)).inner_reach),
       mode=st.sampled_from(sr.MODES), params=reach_params())
def test_two_joint_arm_trajectories_are_physical(start, target, mode, params):
    model = model_2joint()
    traj = reach(model, start, target, mode, params=params)
    check_trajectory(model, traj, start, target, "location", params)


def _obstacle_sets():
    squares = st.builds(lambda cx, cy, s: sr.Obstacle.square(cx, cy, s),
                        st.floats(-1.8, 1.8), st.floats(-1.8, 1.8), st.floats(0.1, 0.6))
    return st.one_of(st.just(FIG3_OBSTACLES), st.lists(squares, min_size=2, max_size=2))


@given(start=postures3, target=targets(), mode=st.sampled_from(sr.MODES), params=reach_params(),
       obstacles=_obstacle_sets(), seed=st.integers(0, 1000))
def test_trajectories_with_obstacles_never_pass_through_them(start, target, mode, params, obstacles, seed):
    model = model_20k()
    assume(not model.arm.collides(start, obstacles))
    assume(not _covered(target, obstacles))        # refused (tests/test_bad_input.py)
    traj = reach(model, start, target, mode, obstacles, params, seed=seed)
    check_trajectory(model, traj, start, target, "location", params, obstacles)
    np.testing.assert_array_equal(traj.obstacles, obstacles_array(obstacles))


@settings(max_examples=20)
@given(start=postures3, goal=postures3, params=reach_params(), seed=st.integers(0, 1000))
def test_posture_trajectories_with_obstacles_never_pass_through_them(start, goal, params, seed):
    model = model_20k()
    assume(not model.arm.collides(start, FIG3_OBSTACLES))
    traj = reach_posture(model, start, goal, obstacles=FIG3_OBSTACLES, params=params, seed=seed)
    check_trajectory(model, traj, start, goal, "posture", params, FIG3_OBSTACLES)


def test_collisions_are_detected_and_end_the_trial():
    """With little inhibition around the obstacles (margin 0, only strong weights, the
    paper's point rule) the arm runs into them sometimes: those trials end with
    "collision", and no posture before the end touches an obstacle."""
    model = model_20k()
    kw = {"obstacle_rule": "points"}
    params = sr.ReachParams(obstacle_margin=0.0, tau=0.6, **kw)
    rng = np.random.default_rng(0)
    reasons = []
    for i in range(150):
        q = model.arm.random_postures(1, rng)[0]
        if model.arm.collides(q, FIG3_OBSTACLES):
            continue
        r, a = rng.uniform(INNER, REACH), rng.uniform(-np.pi, np.pi)
        t = [r * np.cos(a), r * np.sin(a)]
        if _covered(t, FIG3_OBSTACLES):
            continue            # a target an obstacle covers is refused
        traj = reach(model, q, t, obstacles=FIG3_OBSTACLES, params=params, seed=i)
        check_trajectory(model, traj, q, t, "location", params, FIG3_OBSTACLES)
        reasons.append(traj.reason)
    assert "collision" in reasons
    assert "reached" in reasons


def test_obstacles_are_avoided_where_the_free_movement_hits_them():
    """Trials whose free movement passes through the two obstacles: with the obstacles
    known, no posture meets them, the movement is a different one, and some of them
    still reach the target (around the obstacles)."""
    model = model_20k()
    starts, goal_postures = sr.start_goal_set(model.arm, 0, obstacles=FIG3_OBSTACLES)
    hands = model.arm.hand(goal_postures)
    blocked = []
    for k in range(150):
        free = reach(model, starts[k], hands[k], seed=k)
        if not collisions(model.arm, free.postures, FIG3_OBSTACLES).any():
            continue
        t = reach(model, starts[k], hands[k], obstacles=FIG3_OBSTACLES, seed=k)
        check_trajectory(model, t, starts[k], hands[k], "location", None, FIG3_OBSTACLES)
        assert not (t.postures.shape == free.postures.shape and np.array_equal(t.postures, free.postures))
        blocked.append(t.reason)
    assert len(blocked) >= 5
    assert "reached" in blocked


# --------------------------------------------------------------------------------------
# determinism and the batch loop
# --------------------------------------------------------------------------------------


def test_same_seed_same_trajectory_other_seed_other_trajectory():
    model = model_20k()
    for kw in ({}, {"obstacles": FIG3_OBSTACLES}, {"mode": "NNEM"}):
        a = reach(model, START, TARGET, seed=11, **kw)
        b = reach(model, START, TARGET, seed=11, **kw)
        np.testing.assert_array_equal(a.postures, b.postures)
        assert (a.steps, a.reason, a.path_length) == (b.steps, b.reason, b.path_length)
        c = reach(model, START, TARGET, seed=12, **kw)
        assert a.steps > 0
        assert not (c.postures.shape == a.postures.shape and np.array_equal(c.postures, a.postures))
    a = reach_posture(model, START, [0.5, 0.5, 0.5], seed=3)
    b = reach_posture(model, START, [0.5, 0.5, 0.5], seed=3)
    np.testing.assert_array_equal(a.postures, b.postures)


def test_reaching_does_not_change_the_model():
    model = sr.learn(steps=20_000, seed=0, progress=False)
    before = {k: v.copy() for k, v in model._arrays().items()}
    a = reach(model, START, TARGET, obstacles=FIG3_OBSTACLES)
    run_batch(model, np.array([START] * 3), np.array([TARGET] * 3), "location", "ALLACT")
    b = reach(model, START, TARGET, obstacles=FIG3_OBSTACLES)
    np.testing.assert_array_equal(a.postures, b.postures)
    after = model._arrays()
    assert before.keys() == after.keys()
    for k in before:
        np.testing.assert_array_equal(before[k], after[k], err_msg=k)
    # the model learned the same way is reached with the same way as the cached one
    c = reach(model_20k(), START, TARGET, obstacles=FIG3_OBSTACLES)
    np.testing.assert_array_equal(a.postures, c.postures)


def _pairs(model, n, seed):
    starts, goals = sr.start_goal_set(model.arm, seed)
    return starts[:n], goals[:n]


@pytest.mark.parametrize("mode", sr.MODES)
@pytest.mark.parametrize("obstacles", [(), FIG3_OBSTACLES], ids=["free", "obstacles"])
def test_single_reach_equals_trial_0_of_the_batch(mode, obstacles):
    model = model_20k()
    starts, goal_postures = sr.start_goal_set(model.arm, 4, obstacles=obstacles)
    hands = model.arm.hand(goal_postures)
    for seed in (0, 1, 2):
        b = run_batch(model, starts[:5], hands[:5], "location", mode, obstacles, seed=seed)
        t = reach(model, starts[0], hands[0], mode, obstacles, seed=seed)
        assert (int(b["steps"][0]), REASONS[int(b["reason"][0])]) == (t.steps, t.reason)
        assert b["path"][0] == pytest.approx(t.path_length, rel=1e-9)
        assert b["qop"][0] == pytest.approx(t.qop, rel=1e-9)
        assert b["final_distance"][0] == pytest.approx(np.linalg.norm(t.hands[-1] - hands[0]), rel=1e-9, abs=1e-12)
        assert bool(b["fallback"][0]) == t.fallback
    b = run_batch(model, starts[:5], goal_postures[:5], "posture", mode, obstacles, seed=7)
    t = reach_posture(model, starts[0], goal_postures[0], mode, obstacles, seed=7)
    assert (int(b["steps"][0]), REASONS[int(b["reason"][0])]) == (t.steps, t.reason)
    assert b["path"][0] == pytest.approx(t.path_length, rel=1e-9)
    assert b["final_distance"][0] == pytest.approx(np.linalg.norm(t.postures[-1] - goal_postures[0]), rel=1e-9)


@pytest.mark.parametrize("mode, kw", [("STD", {}), ("1ACT", {}), ("ALLACT", {}), ("NNEM", {}),
                                      ("STD", {"controller": "approach", "approach_steps": 30, "motor": "node"}),
                                      ("STD", {"controller": "straight", "tolerance": 0.1})],
                         ids=["STD", "1ACT", "ALLACT", "NNEM", "approach", "straight"])
@pytest.mark.parametrize("obstacles", [(), FIG3_OBSTACLES], ids=["free", "obstacles"])
def test_any_number_of_threads_gives_the_same_trials(mode, kw, obstacles):
    model = model_20k()
    params = sr.ReachParams(**kw)
    starts, goal_postures = sr.start_goal_set(model.arm, 2, obstacles=obstacles)
    _, goal_id = np.unique(goal_postures, axis=0, return_inverse=True)
    starts, goal_postures = starts[goal_id.ravel() < 10], goal_postures[goal_id.ravel() < 10]
    for kind, goals in (("location", model.arm.hand(goal_postures)), ("posture", goal_postures)):
        one = run_batch(model, starts, goals, kind, mode, obstacles, params, seed=3, threads=1)
        assert len(set(map(tuple, goals))) == 10 and np.any(one["reason"] == 0)
        for threads in (2, 5):
            other = run_batch(model, starts, goals, kind, mode, obstacles, params, seed=3, threads=threads)
            for key in one:
                np.testing.assert_array_equal(one[key], other[key], err_msg=f"{kind} {key} threads={threads}")
        with sr.threads(2):
            in_block = run_batch(model, starts, goals, kind, mode, obstacles, params, seed=3)
        np.testing.assert_array_equal(one["path"], in_block["path"])


def test_trials_are_split_only_where_the_goal_changes():
    from surereach.control import _goal_pieces
    goals = np.repeat(np.arange(5.0), [3, 1, 4, 1, 1])[:, None] * np.ones((1, 2))
    order = np.arange(10)
    # 10 trials, 1 thread: a piece needs 10 / 16 trials, so every goal is its own piece, longest first
    assert [p.tolist() for p in _goal_pieces(order, goals, 1)] == [[4, 5, 6, 7], [0, 1, 2], [3], [8], [9]]
    # many small goals are joined, in order, into pieces of at least 32 / (16 * 2) = 1 ... 2 trials
    goals = np.repeat(np.arange(32.0), 1)[:, None] * np.ones((1, 2))
    order = np.arange(32)
    pieces = _goal_pieces(order, goals, 2)
    assert sorted(np.concatenate(pieces).tolist()) == order.tolist() and all(len(p) == 1 for p in pieces)
    order = np.arange(64)
    goals = np.repeat(np.arange(64.0), 1)[:, None] * np.ones((1, 2))
    pieces = _goal_pieces(order, goals, 2)
    assert [p.tolist() for p in pieces] == [[2 * k, 2 * k + 1] for k in range(32)]
    assert _goal_pieces(order[:0], goals[:0], 2)[0].size == 0
    # one piece per thread (small networks): pieces of at least half the trials for 2 threads
    pieces = _goal_pieces(order, goals, 2, per_thread=1)
    assert [len(p) for p in pieces] == [32, 32]


@pytest.mark.parametrize("goal_kind", ["location", "posture"])
def test_noise_free_batch_equals_single_reaches_trial_by_trial(goal_kind):
    """Without motor noise the seed does not matter, so every trial of a batch must equal
    the single reach of the same pair."""
    model = model_noise_free()
    starts, goal_postures = _pairs(model, 40, seed=2)
    goals = model.arm.hand(goal_postures) if goal_kind == "location" else goal_postures
    params = sr.ReachParams(stop_rule="local", extra_transitions=3)
    b = run_batch(model, starts, goals, goal_kind, "STD", (), params, seed=5)
    for k in range(len(starts)):
        if goal_kind == "location":
            t = reach(model, starts[k], goals[k], params=params, seed=k)
            final = np.linalg.norm(t.hands[-1] - goals[k])
        else:
            t = reach_posture(model, starts[k], goals[k], params=params, seed=k)
            final = np.linalg.norm(t.postures[-1] - goals[k])
        assert (int(b["steps"][k]), REASONS[int(b["reason"][k])]) == (t.steps, t.reason), k
        assert b["path"][k] == pytest.approx(t.path_length, rel=1e-9, abs=1e-12)
        assert b["final_distance"][k] == pytest.approx(final, rel=1e-9, abs=1e-12)
    assert (b["reason"] == 0).sum() > 0


def test_noise_free_arm_ignores_the_seed():
    model = model_noise_free()
    a = reach(model, START, TARGET, seed=1)
    b = reach(model, START, TARGET, seed=99)
    np.testing.assert_array_equal(a.postures, b.postures)


# --------------------------------------------------------------------------------------
# goals are reached
# --------------------------------------------------------------------------------------


def test_reach_posture_reaches_most_random_goals():
    model = model_20k()
    rng = np.random.default_rng(2024)
    starts = model.arm.random_postures(10, rng)
    goals = model.arm.random_postures(10, rng)
    ok = 0
    for k in range(10):
        t = reach_posture(model, starts[k], goals[k], seed=k)
        check_trajectory(model, t, starts[k], goals[k], "posture")
        ok += t.success
    assert ok >= 8, f"only {ok} of 10 posture goals reached"


def test_reach_reaches_most_location_goals():
    model = model_20k()
    starts, goal_postures = _pairs(model, 30, seed=9)
    hands = model.arm.hand(goal_postures)
    ok = sum(reach(model, s, h, seed=k).success for k, (s, h) in enumerate(zip(starts, hands)))
    assert ok >= 15, f"only {ok} of 30 location goals reached"


def test_model_methods_are_the_control_functions():
    model = model_20k()
    a = model.reach(START, TARGET, "1ACT", FIG3_OBSTACLES, sr.ReachParams(tolerance=0.1), seed=4)
    b = reach(model, START, TARGET, "1ACT", FIG3_OBSTACLES, sr.ReachParams(tolerance=0.1), seed=4)
    np.testing.assert_array_equal(a.postures, b.postures)
    a = model.reach_posture(START, [0.4, 0.3, -0.2], seed=4)
    b = reach_posture(model, START, [0.4, 0.3, -0.2], seed=4)
    np.testing.assert_array_equal(a.postures, b.postures)


def test_mode_is_case_insensitive():
    model = model_20k()
    a = reach(model, START, TARGET, "allact", seed=2)
    b = reach(model, START, TARGET, "ALLACT", seed=2)
    assert a.mode == "ALLACT"
    np.testing.assert_array_equal(a.postures, b.postures)


def test_step_cap_is_honoured():
    model = model_20k()
    for cap in (1, 3, 17):
        t = reach(model, START, TARGET, params=sr.ReachParams(step_cap=cap))
        assert t.steps <= cap
        assert t.postures.shape == (t.steps + 1, 3)
        if t.steps == cap:
            assert t.reason in ("step_cap", "reached", "collision")


def test_start_at_goal_is_reached_without_moving():
    model = model_20k()
    q = np.array(START)
    t = reach(model, q, model.arm.hand(q))
    assert t.success and t.steps == 0 and t.path_length == 0.0
    assert t.postures.shape == (1, 3)


# --------------------------------------------------------------------------------------
# bad input
# --------------------------------------------------------------------------------------

BAD_LOCATION_CALLS = [
    (dict(target=[3.0, 0.0]), r"outside the workspace"),
    (dict(target=[0.0, -REACH - 0.01]), r"outside the workspace"),
    (dict(target=[np.nan, 0.0]), r"finite"),
    (dict(target=[np.inf, 0.0]), r"finite"),
    (dict(target=[1.0, 0.0, 0.0]), r"two numbers"),
    (dict(target=1.0), r"two numbers"),
    (dict(target=["a", "b"]), r"two numbers"),
    (dict(start=[np.nan, 0.0, 0.0]), r"finite"),
    (dict(start=[0.0, -np.inf, 0.0]), r"finite"),
    (dict(start=[3.2, 0.0, 0.0]), r"outside the joint limits"),
    (dict(start=[0.0, 0.0, -3.0001]), r"outside the joint limits"),
    (dict(start=[0.0, 0.0]), r"3 joint angles"),
    (dict(start=[[0.0, 0.0, 0.0], [0.1, 0.1, 0.1]]), r"one posture"),
    (dict(start=0.5), r"3 joint angles"),
    (dict(mode="FOO"), r"mode must be one of"),
    (dict(mode=None), r"mode must be one of"),
    (dict(obstacles=[(0.0, 0.0, 0.0, 1.0)]), r"degenerate"),
    (dict(obstacles=[(1.0, 1.0, 0.5, 0.5)]), r"degenerate"),
    (dict(obstacles=[(0.0, 0.0, np.nan, 1.0)]), r"finite"),
    (dict(obstacles=[(0.0, 0.0, 1.0)]), r"obstacle"),
    (dict(obstacles=(0.5, 0.5, 0.9, 0.9)), r"obstacle"),
    (dict(obstacles=sr.Obstacle(0.5, 0.5, 0.9, 0.9)), r"obstacle"),
    (dict(params={"tau": 0.1}), r"ReachParams"),
    (dict(params=sr.LearningParams()), r"ReachParams"),
]


@pytest.mark.parametrize("kw, message", BAD_LOCATION_CALLS,
                         ids=[f"{k}={v!r}"[:40] for (d, _) in BAD_LOCATION_CALLS for k, v in d.items()])
def test_bad_input_raises_surereach_error(kw, message):
    model = model_20k()
    args = dict(start=START, target=TARGET, mode="STD", obstacles=(), params=None)
    args.update(kw)
    with pytest.raises(sr.SurereachError, match=message):
        reach(model, args["start"], args["target"], args["mode"], args["obstacles"], args["params"])


def test_obstacle_covering_the_start_posture():
    model = model_20k()
    hand = model.arm.hand(START)
    cover = sr.Obstacle.square(hand[0], hand[1], 0.2)
    with pytest.raises(sr.SurereachError, match="covers the start posture"):
        reach(model, START, TARGET, obstacles=[cover])
    with pytest.raises(sr.SurereachError, match="covers the start posture"):
        reach_posture(model, START, [0.0, 0.0, 0.0], obstacles=[cover])
    # an obstacle over the base covers the first segment
    with pytest.raises(sr.SurereachError, match="covers the start posture"):
        reach(model, START, TARGET, obstacles=[(-0.1, -0.1, 0.1, 0.1)])


@pytest.mark.parametrize("goal, message", [
    ([0.0, 0.0, 3.5], "outside the joint limits"),
    ([0.0, np.nan, 0.0], "finite"),
    ([0.0, 0.0], "3 joint angles"),
    ([[0.0, 0.0, 0.0]], "one posture"),
])
def test_bad_posture_goal(goal, message):
    with pytest.raises(sr.SurereachError, match=message):
        reach_posture(model_20k(), START, goal)


RUN_BATCH_BAD_INPUT = r"""
import numpy as np
import surereach as sr
from surereach.control import run_batch
m = sr.learn(steps=5000, seed=0, progress=False)
S, G = sr.start_goal_set(m.arm, 0)
H = m.arm.hand(G)
cases = {
    "goal_kind typo": lambda: run_batch(m, S[:3], H[:3], "Location"),
    "5 starts, 3 goals": lambda: run_batch(m, S[:5], H[:3], "location"),
    "starts outside the joint limits": lambda: run_batch(m, S[:3] + 5.0, H[:3], "location"),
    "starts with 2 joints": lambda: run_batch(m, S[:3, :2], H[:3], "location"),
    "targets outside the workspace": lambda: run_batch(m, S[:3], H[:3] * 10.0, "location"),
    "NaN targets": lambda: run_batch(m, S[:3], np.full((3, 2), np.nan), "location"),
    "location goals given as postures": lambda: run_batch(m, S[:3], G[:3], "location"),
}
for name, call in cases.items():
    print("case", name, flush=True)
    try:
        call()
        print("result accepted", flush=True)
    except sr.SurereachError as exc:
        print("result SurereachError", exc, flush=True)
    except Exception as exc:
        print("result", type(exc).__name__, exc, flush=True)
"""


def test_run_batch_bad_input_raises_surereach_error():
    """The batch loop must validate what the single reach validates; it reads the arrays
    inside Numba without bounds checks, so the cases run in a subprocess (a crash there
    fails this test instead of the whole suite)."""
    import subprocess
    import sys
    p = subprocess.run([sys.executable, "-c", RUN_BATCH_BAD_INPUT], capture_output=True, text=True, timeout=300)
    lines = [l for l in p.stdout.splitlines() if l.startswith(("case ", "result "))]
    outcome = {}
    for a, b in zip(lines[::2], lines[1::2]):
        outcome[a[5:]] = b[7:]
    assert p.returncode == 0, f"the batch loop crashed (status {p.returncode}) in case {lines[-1:]}"
    bad = {k: v for k, v in outcome.items() if not v.startswith("SurereachError")}
    assert not bad, f"accepted or wrong error: {bad}"


def test_unlearned_model_is_refused():
    with pytest.raises(sr.SurereachError, match="learn"):
        reach(sr.BodyModel(), START, TARGET)


def test_error_messages_name_the_value():
    model = model_20k()
    with pytest.raises(sr.SurereachError) as e:
        reach(model, START, [3.0, 1.0])
    assert "3.0" in str(e.value) and str(REACH) in str(e.value)
    with pytest.raises(sr.SurereachError) as e:
        reach(model, [0.0, 4.0, 0.0], TARGET)
    assert "4.0" in str(e.value) and str(LIMIT) in str(e.value)
    with pytest.raises(sr.SurereachError) as e:
        reach(model, START, TARGET, mode="5ACT")
    assert "5ACT" in str(e.value) and all(m in str(e.value) for m in sr.MODES)
    with pytest.raises(sr.SurereachError) as e:
        reach(model, START, TARGET, params=0.15)
    assert "float" in str(e.value)


# -- the learned controller as a policy -------------------------------------------------

def _run_policy(model, policy, start, target, params, reset=True, constraints=()):
    """Drive the policy step by step with the arm's own step (no noise): postures. It stops when
    the hand is within tolerance and the posture satisfies the constraints (what reach's trial
    loop tests), or when the policy says the movement ended."""
    from surereach.constraints import resolve, satisfied_py
    bounds = resolve(model.arm, constraints, start)[0]
    arm = model.arm
    if reset:
        policy.reset()
    q = np.asarray(start, float)
    P = [q]
    for _ in range(params.step_cap):
        if (np.linalg.norm(arm.hand(q) - target) <= params.tolerance
                and satisfied_py(q, arm.forward(q), bounds)):
            break
        a = policy(np.concatenate([q, arm.hand(q), target]))
        if policy.status is not None:
            break
        assert a.dtype == np.float32 and np.all(np.abs(a) <= 1.0)
        q = arm.step(q, a.astype(float) * arm.max_step)
        P.append(q)
    return np.array(P)


@pytest.mark.parametrize("mode, kw", [("STD", {}), ("NNEM", {}), ("STD", {"motor": "node", "extra_transitions": 3}),
                                      ("1ACT", {"smoothing": 0.4})])
def test_policy_moves_exactly_as_reach(mode, kw):
    model = model_noise_free()
    params = sr.ReachParams(**kw)
    starts, goal_postures = sr.start_goal_set(model.arm, 3)
    targets = model.arm.hand(goal_postures)
    policy = model.policy(mode, params)
    for i in range(0, 702, 35):
        traj = model.reach(starts[i], targets[i], mode, params=params)
        # every other trial relies on the new target alone to make the policy plan anew
        P = _run_policy(model, policy, starts[i], targets[i], params, reset=i % 2 == 0)
        # the action is float32 (the action space), so postures agree to float32 rounding
        np.testing.assert_allclose(P, traj.postures, rtol=0, atol=1e-5)
        if not traj.success and traj.reason != "step_cap":    # the policy has no step cap: the env truncates
            assert policy.status == traj.reason


@pytest.mark.parametrize("controller", ["graph", "straight"])
def test_policy_under_constraints_moves_exactly_as_reach(controller):
    model = model_noise_free()
    params = sr.ReachParams(controller=controller)
    starts, goal_postures = sr.start_goal_set(model.arm, 3)
    targets = model.arm.hand(goal_postures)
    for i in range(0, 702, 70):
        cons = [sr.Frozen(i % 3)] if i % 140 else [sr.JointRange(1, -1.0, 1.0)]
        policy = model.policy(params=params, constraints=cons)
        traj = model.reach(starts[i], targets[i], params=params, constraints=cons)
        P = _run_policy(model, policy, starts[i], targets[i], params, constraints=cons)
        np.testing.assert_allclose(P, traj.postures, rtol=0, atol=1e-5)
        if not traj.success and traj.reason != "step_cap":
            assert policy.status == traj.reason
        if isinstance(cons[0], sr.Frozen):
            assert np.all(P[:, i % 3] == starts[i][i % 3])
        if traj.reason == "infeasible":
            assert policy.status == "infeasible" and len(P) == 1


def test_policy_refuses_a_point_range():
    with pytest.raises(sr.SurereachError, match="hand only"):
        model_20k().policy(constraints=[sr.PointRange("elbow", "y", lo=0.0)])


def test_policy_rejects_bad_observations():
    model = model_20k()
    policy = model.policy()
    with pytest.raises(sr.SurereachError, match="observation must be 7"):
        policy(np.zeros(5))
    with pytest.raises(sr.SurereachError, match="finite"):
        policy(np.full(7, np.nan))


def test_approach_phase_reaches_at_least_as_many_goals():
    """The final approach (learned Jacobian) reaches at least as many goals as the graph
    alone on the same trials, with physical trajectories."""
    model = model_20k()
    starts, goal_postures = sr.start_goal_set(model.arm, 4)
    targets = model.arm.hand(goal_postures)
    plain = sr.ReachParams(motor="node")
    with_approach = sr.ReachParams(controller="approach", motor="node", approach_steps=40)
    a = b = 0
    for i in range(0, 702, 13):
        a += model.reach(starts[i], targets[i], params=plain).success
        t = model.reach(starts[i], targets[i], params=with_approach)
        b += t.success
        check_trajectory(model, t, starts[i], targets[i], "location", with_approach)
    assert b >= a and b > 0.9 * 54


def test_run_trials_takes_a_trial_settings_fields_by_name():
    """Callers pass ``**settings._asdict()``: every field of the bundle must be a parameter of
    the loop, and the loop's other parameters are the trials, the body and controller, the
    results."""
    import inspect
    from surereach import simulator
    names = set(inspect.signature(simulator.run_trials.py_func).parameters)
    fields = set(simulator.TrialSettings._fields)
    assert fields <= names and names - fields == {"trials", "order", "body", "cfg", "state", "out", "record"}


def _turntable():
    """A 2-joint arm in 3-D whose first joint is continuous (it turns without limits)."""
    return sr.arms.SerialArm([[0, 0, 0], [0.5, 0, 0]], np.tile(np.eye(3), (2, 1, 1)), [[0, 0, 1], [0, 0, 1]],
                             [None, (-2.5, 2.5)], [(0, [0.5, 0, 0]), (1, [0.4, 0, 0])], ("elbow", "hand"))


@pytest.fixture(scope="module")
def turntable_model():
    arm = _turntable()
    return sr.BodyModel(arm, sr.LearningParams.for_arm(arm), seed=0).learn_more(30_000)


@pytest.mark.parametrize("controller", ["straight", "graph"])
def test_a_continuous_joint_is_measured_the_short_way_round(turntable_model, controller):
    """A posture goal across +-pi: the path length, the straight distance and the final
    distance count each step the short way (the plant wraps the angle)."""
    m = turntable_model
    params = sr.ReachParams.for_arm(m.arm, controller=controller)
    t = m.reach_posture([3.0, 0.2], [-3.0, 0.2], params=params, seed=1)
    q = t.postures
    steps = np.abs((np.diff(q, axis=0) + np.pi) % (2 * np.pi) - np.pi)
    steps[:, 1] = np.diff(q[:, 1])
    expected = float(np.sum(np.sqrt(np.sum(steps ** 2, axis=1))))
    assert t.path_length == pytest.approx(expected, rel=1e-12, abs=1e-12)
    straight = np.hypot((2 * np.pi - 6.0), 0.0)                   # 0.283 rad the short way, not 6
    if t.steps:
        assert t.qop == pytest.approx(t.path_length / straight, rel=1e-9)


def test_the_straight_controller_turns_a_continuous_joint_the_short_way(turntable_model):
    m = turntable_model
    params = sr.ReachParams.for_arm(m.arm, controller="straight")
    t = m.reach_posture([3.0, 0.2], [-3.0, 0.2], params=params, seed=1)
    assert t.success and t.path_length < 1.0, (t.reason, t.path_length)   # the long way is 6 rad


def test_a_one_sided_range_on_a_continuous_joint_is_searched_within_its_turn():
    from surereach.constraints import reachable
    arm = _turntable()
    target = arm.hand([2.0, 0.5])
    assert reachable(arm, [0.0, 0.0], target, [sr.JointRange(0, lo=1.0)])
    assert not reachable(arm, [0.0, 0.0], target, [sr.JointRange(0, hi=-1.0), sr.JointRange(1, lo=0.9)])
    assert not reachable(arm, [0.0, 0.0], target, [sr.JointRange(0, lo=3.5)])    # beyond the angles it takes
