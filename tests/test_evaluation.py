"""evaluation.py: the 702 start-goal combinations, the Table 1 summary, and an end-to-end
check of the paper's main claims on a 100,000-step model."""

from __future__ import annotations

import functools
import math

import numpy as np
import pytest

import surereach as sr
from surereach import evaluation
from surereach.arms import obstacles_array
from surereach.arms.kinematics import arm_hits
from surereach.control import REASONS, run_batch
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET

KEYS = {"mode", "goal", "sets", "trials_per_set", "reached", "qop", "mean_steps", "median_steps",
        "std_steps", "reasons", "fallbacks", "mean_final_distance"}


@functools.lru_cache(maxsize=None)
def model_20k():
    return sr.learn(steps=20_000, seed=0, progress=False)


@functools.lru_cache(maxsize=None)
def model_100k():
    """The paper's setting: 100,000 babbling steps at the default parameters (learned once)."""
    return sr.learn(steps=100_000, seed=0, progress=False)


# --------------------------------------------------------------------------------------
# start-goal sets
# --------------------------------------------------------------------------------------


def check_set(arm, starts, goals, min_separation=0.4, obstacles=()):
    n = evaluation.N_POSTURES
    assert n == 27
    assert starts.shape == goals.shape == (n * (n - 1), arm.n_joints) == (702, arm.n_joints)
    P = np.unique(np.concatenate([starts, goals]), axis=0)
    assert P.shape[0] == n                                    # 27 distinct postures
    assert np.all(P >= arm.joint_limits[:, 0]) and np.all(P <= arm.joint_limits[:, 1])
    pairs = {(tuple(s), tuple(g)) for s, g in zip(starts, goals)}
    assert len(pairs) == 702                                  # every ordered pair once
    assert all(s != g for s, g in pairs)
    counts_s = np.unique(starts, axis=0, return_counts=True)[1]
    counts_g = np.unique(goals, axis=0, return_counts=True)[1]
    assert np.all(counts_s == n - 1) and np.all(counts_g == n - 1)
    H = arm.hand(P)
    D = np.linalg.norm(H[:, None] - H[None, :], axis=-1)
    assert D[~np.eye(n, dtype=bool)].min() >= min_separation
    if len(obstacles):
        rects = obstacles_array(obstacles)
        assert not any(arm_hits(arm.forward(p), arm.base, rects) for p in P)


@pytest.mark.parametrize("seed", [0, 1, 17])
def test_start_goal_set_is_27_postures_and_their_702_ordered_pairs(seed):
    arm = sr.PlanarArm()
    starts, goals = sr.start_goal_set(arm, seed)
    check_set(arm, starts, goals)


def test_start_goal_set_is_deterministic_per_seed_and_differs_across_seeds():
    arm = sr.PlanarArm()
    a = sr.start_goal_set(arm, 3)
    b = sr.start_goal_set(arm, 3)
    c = sr.start_goal_set(arm, 4)
    np.testing.assert_array_equal(a[0], b[0])
    np.testing.assert_array_equal(a[1], b[1])
    assert not np.array_equal(np.unique(a[0], axis=0), np.unique(c[0], axis=0))
    assert not set(map(tuple, a[0])) & set(map(tuple, c[0]))


def test_start_goal_set_other_arms_separation_and_obstacles():
    arm2 = sr.PlanarArm(lengths=(1.0, 0.5), joint_limits=(-2.0, 2.0))
    s, g = sr.start_goal_set(arm2, 0, min_separation=0.2)
    check_set(arm2, s, g, min_separation=0.2)
    arm = sr.PlanarArm()
    s, g = sr.start_goal_set(arm, 5, min_separation=0.5)
    check_set(arm, s, g, min_separation=0.5)
    s, g = sr.start_goal_set(arm, 5, obstacles=FIG3_OBSTACLES)
    check_set(arm, s, g, obstacles=FIG3_OBSTACLES)


def test_start_goal_set_that_cannot_be_drawn_says_why():
    arm = sr.PlanarArm()
    with pytest.raises(sr.SurereachError, match="min_separation"):
        sr.start_goal_set(arm, 0, min_separation=3.0)
    # an obstacle over the base touches every posture: lowering min_separation cannot help,
    # so the message must name the obstacle(s) as the cause
    with pytest.raises(sr.SurereachError, match="(?i)obstacle"):
        sr.start_goal_set(arm, 0, obstacles=[(-0.1, -0.1, 0.1, 0.1)])



@pytest.mark.parametrize("arm", [sr.PlanarArm(), sr.PlanarArm([0.5, 0.4], [(-3.0, 3.0), (-3.2, 3.2)], 0.1, 0.0)])
def test_start_goal_candidates_are_drawn_as_one_at_a_time(arm):
    """The candidates come in batches but are the postures (and points) of drawing one at a
    time from the same generator, all n of them, in order."""
    one = np.random.default_rng(4)
    want = np.array([arm.random_postures(1, one)[0] for _ in range(600)])
    got = list(evaluation._candidates(arm, np.random.default_rng(4), 600))
    np.testing.assert_array_equal(np.concatenate([q for q, _ in got]), want)
    np.testing.assert_array_equal(np.concatenate([pts for _, pts in got]), arm.forward(want))


STRIP = [(-4, -4, 4, -0.2), (-4, 0.2, 4, 4), (-4, -4, -0.2, 4)]     # the arm fits in a strip: 0.7% of postures


@pytest.mark.parametrize("lengths, limits, sep, obstacles", [
    ((1.0, 0.8, 0.6), None, 0.4, ()), ((1.0, 0.8, 0.6), None, 0.4, FIG3_OBSTACLES),
    ((1.0, 0.8, 0.6), None, 0.4, STRIP), ((0.5, 0.4), [(-3.0, 3.0), (-3.2, 3.2)], 0.3, ()),
    ((0.5, 0.4), [(-3.0, 3.0), (-3.2, 3.2)], 0.12, ()), ((1.0, 0.8, 0.6), None, -1.0, STRIP)])
def test_start_goal_set_is_its_plain_twins(lengths, limits, sep, obstacles):
    """The same postures as one candidate at a time (reference.start_goal_postures), or the
    same refusal with the same counts: for a free arm, obstacles, an arm with almost no room
    (the refusal after thousands of attempts) and a too large separation."""
    import reference
    arm = sr.PlanarArm(lengths, limits) if limits else sr.PlanarArm()
    for seed in range(3):
        want = reference.start_goal_postures(arm.lengths, arm.joint_limits, seed, sep, list(obstacles))
        try:
            starts, _ = sr.start_goal_set(arm, seed, sep, obstacles)
        except sr.SurereachError as e:
            assert isinstance(want, str) and str(e).startswith(want), (str(e), want)
            continue
        assert not isinstance(want, str), want
        np.testing.assert_array_equal(starts[::26], want)


# --------------------------------------------------------------------------------------
# evaluate
# --------------------------------------------------------------------------------------


def check_result(r, mode, goal, sets):
    assert set(r) == KEYS
    assert r["mode"] == mode and r["goal"] == goal and r["sets"] == sets
    assert r["trials_per_set"] == 702
    assert 0 <= r["reached"] <= 702
    assert set(r["reasons"]) == set(REASONS)
    assert sum(r["reasons"].values()) == pytest.approx(702)
    assert r["reasons"]["reached"] == r["reached"]
    assert 0 <= r["fallbacks"] <= 702
    if r["reached"] > 0:
        assert r["qop"] > 0
        assert r["median_steps"] >= 1 and r["mean_steps"] >= 1 and r["std_steps"] >= 0
    assert r["mean_final_distance"] >= 0


@pytest.mark.parametrize("mode", sr.MODES)
def test_evaluate_returns_the_documented_summary(mode):
    model = model_20k()
    r = sr.evaluate(model, mode)
    check_result(r, mode, "location", 1)
    assert r["reasons"]["collision"] == 0                     # no obstacles, no collisions
    if mode in ("1ACT", "ALLACT"):
        assert r["fallbacks"] == 0                           # only STD/NNEM fall back


def test_evaluate_equals_the_batch_it_summarises():
    """evaluate's numbers are the run_batch results on start_goal_set, summarised as
    Table 1 says: metrics over successful trials only."""
    model = model_20k()
    params = sr.ReachParams(tolerance=0.15)
    r = sr.evaluate(model, "STD", seed=6, params=params)
    starts, goal_postures = sr.start_goal_set(model.arm, 6)
    b = run_batch(model, starts, model.arm.hand(goal_postures), "location", "STD", (), params, seed=6)
    ok = b["reason"] == 0
    assert r["reached"] == ok.sum()
    assert r["qop"] == pytest.approx(np.mean(b["path"][ok] / b["straight"][ok]))
    assert r["mean_steps"] == pytest.approx(np.mean(b["steps"][ok]))
    assert r["median_steps"] == pytest.approx(np.median(b["steps"][ok]))
    assert r["std_steps"] == pytest.approx(np.std(b["steps"][ok]))
    assert r["fallbacks"] == b["fallback"].sum()
    assert r["mean_final_distance"] == pytest.approx(np.mean(b["final_distance"]))
    for code, name in enumerate(REASONS):
        assert r["reasons"][name] == np.sum(b["reason"] == code)
    # straight-line distances are the start hand to the target hand
    np.testing.assert_allclose(b["straight"], np.linalg.norm(model.arm.hand(starts) - model.arm.hand(goal_postures),
                                                             axis=1), rtol=1e-12)
    assert np.all(b["straight"] >= 0.4)
    # successful trials end within tolerance, the others do not
    assert np.all(b["final_distance"][ok] <= 0.15 + 1e-9)
    assert np.all(b["final_distance"][~ok] > 0.15 - 1e-9)
    # the hand path is at least the distance it closed (triangle inequality)
    assert np.all(b["path"] >= b["straight"] - b["final_distance"] - 1e-9)


def test_evaluate_is_deterministic_and_depends_on_the_seed():
    model = model_20k()
    a = sr.evaluate(model, "STD", seed=2)
    b = sr.evaluate(model, "STD", seed=2)
    c = sr.evaluate(model, "STD", seed=3)
    assert a == b
    assert a != c


def test_evaluate_several_sets_averages_per_set():
    model = model_20k()
    r2 = sr.evaluate(model, "STD", sets=2, seed=4)
    check_result(r2, "STD", "location", 2)
    r4 = sr.evaluate(model, "STD", sets=1, seed=4)
    r5 = sr.evaluate(model, "STD", sets=1, seed=5)
    assert r2["reached"] == pytest.approx((r4["reached"] + r5["reached"]) / 2)
    for name in REASONS:
        assert r2["reasons"][name] == pytest.approx((r4["reasons"][name] + r5["reasons"][name]) / 2)
    n4, n5 = r4["reached"], r5["reached"]
    assert r2["mean_steps"] == pytest.approx((r4["mean_steps"] * n4 + r5["mean_steps"] * n5) / (n4 + n5))


def test_evaluate_posture_goals_and_obstacles():
    model = model_20k()
    r = sr.evaluate(model, "STD", goal="posture")
    check_result(r, "STD", "posture", 1)
    assert r["fallbacks"] == 0
    r = sr.evaluate(model, "STD", obstacles=FIG3_OBSTACLES)
    check_result(r, "STD", "location", 1)
    free = sr.evaluate(model, "STD")
    assert r != free


def test_evaluate_all_is_every_mode_on_the_same_sets():
    model = model_20k()
    allr = sr.evaluate_all(model, seed=1)
    assert list(allr) == list(sr.MODES)
    for m in sr.MODES:
        assert allr[m] == sr.evaluate(model, m, seed=1)


@pytest.mark.parametrize("kw, message", [
    (dict(mode="BEST"), "mode must be one of"),
    (dict(goal="elbow"), "goal must be"),
    (dict(sets=0), "sets must be a positive integer"),
    (dict(sets=1.5), "sets must be a positive integer"),
    (dict(sets=True), "sets must be a positive integer"),
    (dict(seed=-1), "seed must be a non-negative integer"),
    (dict(seed="0"), "seed must be a non-negative integer"),
    (dict(params=0.2), "ReachParams"),
])
def test_evaluate_bad_input(kw, message):
    with pytest.raises(sr.SurereachError, match=message):
        sr.evaluate(model_20k(), **kw)


def test_paper_table1_is_the_paper():
    t = sr.PAPER_TABLE1
    assert list(t) == list(sr.MODES)
    assert t["STD"]["reached"] == 676.7 and t["1ACT"]["qop"] == 4.09 and t["ALLACT"]["std_steps"] == 336.8
    assert t["NNEM"]["median_steps"] == 38.3


# --------------------------------------------------------------------------------------
# end to end: the paper's main claims at its defaults (100,000 steps, seed 0)
# --------------------------------------------------------------------------------------


@pytest.mark.slow
def test_end_to_end_location_goals_std_beats_1act():
    model = model_100k()
    std = sr.evaluate(model, "STD", seed=0)
    one = sr.evaluate(model, "1ACT", seed=0)
    check_result(std, "STD", "location", 1)
    check_result(one, "1ACT", "location", 1)
    assert std["reached"] >= 0.8 * 702, std
    assert one["reached"] < std["reached"], (one, std)
    assert math.isfinite(std["qop"]) and std["qop"] >= 1.0


@pytest.mark.slow
def test_end_to_end_posture_goals_node_motor():
    model = model_100k()
    r = sr.evaluate(model, "STD", goal="posture", seed=0, params=sr.ReachParams(motor="node"))
    check_result(r, "STD", "posture", 1)
    assert r["reached"] >= 0.99 * 702, r


def test_results_stored_before_a_reason_existed_count_it_zero():
    from surereach.evaluation import reason_names, summarize_runs
    metrics = {"reached": 600.0, "qop": 2.5, "mean_steps": 40.0, "median_steps": 30.0, "std_steps": 9.0,
               "fallbacks": 1.0}
    new = {"STD": metrics | {"reasons": {k: 1.0 for k in sr.REASONS}}}
    old = {"STD": metrics | {"reasons": {k: 1.0 for k in sr.REASONS if k != "infeasible"}}}
    assert reason_names([new["STD"], old["STD"]]) == list(sr.REASONS)
    s = summarize_runs([new, old])["STD"]
    assert s["reason:infeasible"]["mean"] == 0.5 and s["reason:reached"]["mean"] == 1.0
