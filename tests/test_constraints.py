"""Constraints beside the goal (surereach.constraints) and anticipation (control.reach_sequence)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import surereach as sr
from surereach.constraints import (RANGE_WIDTH, goal_mask, held_inhibition, honoured, protocol_constraints, reachable,
                                   resolve, satisfied, satisfied_py, unconstrained)
from surereach.control import run_batch
from surereach.evaluation import sequence_ceiling
from surereach.errors import SurereachError
from surereach.planning import weigh_goal

ARM = sr.PlanarArm()


# -- the constraint objects ----------------------------------------------------------------

@pytest.mark.parametrize("make, words", [
    (lambda: sr.JointRange(0, 1.0, 0.5), "below hi"),
    (lambda: sr.JointRange(1.5, 0, 1), "joint index"),
    (lambda: sr.JointRange(0, "a", 1), "number"),
    (lambda: sr.PointRange("elbow", "w", 0, 1), "axis"),
    (lambda: sr.Frozen(()), "one or more"),
    (lambda: sr.Frozen(1, band=0.0), "positive"),
])
def test_a_bad_constraint_is_refused_in_words(make, words):
    with pytest.raises(SurereachError, match=words):
        make()


@pytest.mark.parametrize("cons, words", [
    ([sr.JointRange(5, 0, 1)], "does not exist"),
    ([sr.Frozen(3)], "does not exist"),
    ([sr.JointRange(0, 0, 1), sr.JointRange(0, 2, 3)], "do not overlap"),
    ([sr.JointRange(1, 3.0, 4.0)], "outside its limits"),
    ([sr.Frozen(0), sr.JointRange(0, 1.0, 2.0)], "frozen at its start angle"),
    ([sr.PointRange("knee", 1, 0)], "senses the points"),
    ([sr.PointRange("hand", 2, 0)], "does not exist in 2-D"),
    (["elbow up"], "JointRange, PointRange or Frozen"),
])
def test_a_contradiction_or_a_wrong_name_is_refused(cons, words):
    with pytest.raises(SurereachError, match=words):
        resolve(ARM, cons, np.zeros(3))


def test_resolve_intersects_ranges_and_holds_joints():
    b, band = resolve(ARM, [sr.JointRange(1, 0.0, 1.5), sr.JointRange(1, 0.5, None), sr.Frozen([2, 0], band=0.3),
                            sr.PointRange("elbow", "y", lo=0.0)], np.zeros(3))
    assert b.joint_lo[1] == 0.5 and b.joint_hi[1] == 1.5 and np.isinf(b.joint_lo[0])
    assert b.point_lo[0, 1] == 0.0 and np.isinf(b.point_hi[0, 1])
    assert b.held.tolist() == [True, False, True] and band == 0.3 and b.kinematic
    b, _ = resolve(ARM, [sr.Frozen(1)], np.zeros(3))
    assert not b.kinematic


@given(st.lists(st.floats(-3, 3), min_size=3, max_size=3), st.floats(-2, 2), st.floats(0.01, 2),
       st.floats(-2, 2), st.floats(0.01, 2))
def test_the_goal_test_kernel_agrees_with_its_numpy_twin(q, jlo, jw, plo, pw):
    q = np.array(q)
    b, _ = resolve(ARM, [sr.JointRange(1, jlo, jlo + jw), sr.PointRange("elbow", 1, plo, plo + pw)], None)
    pts = ARM.forward(q)
    assert satisfied(q, pts, b) == satisfied_py(q, pts, b)


def test_no_constraint_is_always_satisfied():
    b = unconstrained(3, 3, 2)
    q = np.array([9.0, -9.0, 0.0])
    assert satisfied(q, ARM.forward(q), b) and not b.kinematic and not b.held.any()


@given(st.lists(st.floats(0.0, 1.0), min_size=1, max_size=8), st.lists(st.floats(0.0, 2.0), min_size=8, max_size=8),
       st.integers(0, 255))
def test_weigh_goal_agrees_with_its_numpy_twin(col_w, gw, active):
    n = len(col_w)
    col_p = np.arange(n, dtype=np.int64)[::-1].copy()
    col_w = np.sort(np.array(col_w))[::-1].copy()
    gw = np.array(gw)
    a_ext = np.where([(active >> k) & 1 for k in range(8)], 1.0 + 0.3 * np.arange(8), 0.0)
    a_ext[n:] = 0.0
    want = a_ext.copy()
    want[col_p] *= gw[col_p]
    fell = not (want > 0).any()
    if fell:
        want[col_p] = (col_w * 0.3 + 1.0) * gw[col_p]
    got = a_ext.copy()
    assert weigh_goal(col_p, col_w, gw, 0.3, got) == fell
    np.testing.assert_array_equal(got, want)


# -- the model's planning under constraints -----------------------------------------------

def test_goal_mask_keeps_the_nodes_inside_the_range(small_model):
    b, _ = resolve(small_model.arm, [sr.JointRange(1, 0.5, 1.5)], None)
    nodes = small_model.posture_net.nodes
    np.testing.assert_array_equal(goal_mask(small_model, b), (nodes[:, 1] >= 0.5) & (nodes[:, 1] <= 1.5))


def test_held_inhibition_keeps_the_band_around_the_start_angle(small_model):
    q0 = np.array([0.2, 1.0, -0.5])
    b, _ = resolve(small_model.arm, [sr.Frozen(1, band=0.3)], q0)
    nodes = small_model.posture_net.nodes
    np.testing.assert_array_equal(held_inhibition(small_model, b, q0, 0.3), np.abs(nodes[:, 1] - 1.0) > 0.3)


# -- reaching under constraints ------------------------------------------------------------

@pytest.fixture(scope="module")
def protocol(model_20k):
    starts, goal_postures = sr.start_goal_set(model_20k.arm, 3)
    idx = np.arange(0, 702, 9)
    return model_20k, starts[idx], model_20k.arm.hand(goal_postures[idx])


@pytest.mark.parametrize("controller", ["graph", "approach", "straight"])
def test_a_frozen_joint_never_moves_even_with_motor_noise(protocol, controller):
    m, starts, goals = protocol
    assert m.arm.noise > 0
    p = sr.ReachParams(controller=controller)
    moved = reached = 0
    for k in range(0, len(starts), 2):
        j = k % 3
        t = m.reach(starts[k], goals[k], params=p, seed=k, constraints=[sr.Frozen(j)])
        assert np.all(t.postures[:, j] == starts[k][j]), (k, t.reason)
        moved += t.steps > 0
        reached += t.success
    assert moved >= 5 and reached >= 1


def test_a_nonbinding_constraint_changes_no_trial(protocol):
    """A range wider than the joint's limits takes the constrained path (a plan per trial,
    weighed goal activity) and must give the batch's own numbers."""
    m, starts, goals = protocol
    free = run_batch(m, starts, goals, "location")
    wide = run_batch(m, starts, goals, "location", constraints=[sr.JointRange(0, -10.0, 10.0)])
    for key in free:
        np.testing.assert_array_equal(free[key], wide[key], err_msg=key)


def test_every_reached_final_posture_lies_in_its_range(protocol):
    m, starts, goals = protocol
    rng = np.random.default_rng(0)
    reached = 0
    for k in range(0, len(starts), 4):
        j = int(rng.integers(3))
        centre = float(rng.uniform(*m.arm.joint_limits[j]))
        cons = [sr.JointRange(j, centre - 0.5, centre + 0.5)]
        t = m.reach(starts[k], goals[k], params=sr.ReachParams(controller="straight"), seed=k, constraints=cons)
        if t.success:
            reached += 1
            assert centre - 0.5 <= t.postures[-1, j] <= centre + 0.5
            assert np.linalg.norm(t.hands[-1] - goals[k]) <= 0.2
    assert reached >= 3


def test_the_reach_ends_only_inside_the_range(protocol):
    """Without the range the arm ends outside it; with it, the trial goes on until it is inside."""
    m, starts, goals = protocol
    p = sr.ReachParams(controller="straight")
    for k in range(len(starts)):
        t = m.reach(starts[k], goals[k], params=p, seed=k)
        if not t.success:
            continue
        end = t.postures[-1, 2]
        lo, hi = (end + 0.3, end + 1.3) if end + 1.3 <= m.arm.joint_limits[2, 1] else (end - 1.3, end - 0.3)
        c = m.reach(starts[k], goals[k], params=p, seed=k, constraints=[sr.JointRange(2, lo, hi)])
        if c.success:
            assert lo <= c.postures[-1, 2] <= hi
            return
    pytest.fail("no trial reached with the range")


def test_a_range_no_node_satisfies_is_reported_infeasible(protocol):
    m, starts, goals = protocol
    # an elbow range beyond every node's expected elbow
    cons = [sr.PointRange("elbow", 1, lo=float(m.arm.reach) * 0.99)]
    t = m.reach(starts[0], goals[0], constraints=cons)
    assert t.reason == "infeasible" and t.steps == 0 and not t.success and np.isnan(t.qop)
    b = run_batch(m, starts[:3], goals[:3], "location", constraints=cons)
    assert b["reason"].tolist() == [sr.REASONS.index("infeasible")] * 3


def test_a_posture_goal_that_moves_a_frozen_joint_is_infeasible(protocol):
    m, starts, _ = protocol
    goal = starts[1].copy()
    goal[0] = starts[0][0] + 0.5
    t = m.reach_posture(starts[0], goal, constraints=[sr.Frozen(0)])
    assert t.reason == "infeasible"


def test_reachable_finds_a_witness_or_none():
    q0 = np.zeros(3)
    # the hand of the start itself, any constraint holding the start
    assert reachable(ARM, q0, ARM.hand(q0), [sr.Frozen([0, 1, 2])], 0.01)
    # beyond reach with the shoulder and elbow held straight: the hand moves on a circle about the wrist
    far = ARM.hand(np.array([0.0, 0.0, 1.0]))
    assert reachable(ARM, q0, far, [sr.Frozen([0, 1])], 0.05, 2_000)
    assert not reachable(ARM, q0, np.array([0.0, 0.5]), [sr.Frozen([0, 1])], 0.05, 2_000)



@pytest.mark.parametrize("row", [0, 1, 4096, -1])
def test_reachable_searches_every_point_of_its_grid(row):
    """A witness at a single grid point (any one: the search goes in strided passes) is found;
    a target off every grid point is not."""
    q0 = np.zeros(3)
    lim = ARM.joint_limits
    per = int(np.ceil(100_000 ** 0.5))
    axes = [np.linspace(lim[j, 0], lim[j, 1], per) for j in (1, 2)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 2)
    q = np.array([0.0, *grid[row]])
    assert reachable(ARM, q0, ARM.hand(q), [sr.Frozen(0)], 1e-9)
    assert not reachable(ARM, q0, ARM.hand(q) + 1e-4 * (axes[0][1] - axes[0][0]), [sr.Frozen(0)], 1e-9)


# -- movement sequences --------------------------------------------------------------------

def test_a_sequence_starts_each_movement_where_the_last_ended(protocol):
    m, starts, goals = protocol
    seq = m.reach_sequence(starts[0], goals[1:4], anticipate=True, seed=5)
    assert len(seq) == 3
    for a, b in zip(seq, seq[1:]):
        np.testing.assert_array_equal(a.postures[-1], b.postures[0])


def test_without_anticipation_a_sequence_is_the_greedy_one(protocol):
    m, starts, goals = protocol
    seq = m.reach_sequence(starts[0], goals[1:3], anticipate=False, seed=5)
    first = m.reach(starts[0], goals[1], seed=5)
    second = m.reach(first.postures[-1], goals[2], seed=6)
    np.testing.assert_array_equal(seq[0].postures, first.postures)
    np.testing.assert_array_equal(seq[1].postures, second.postures)


def test_anticipation_changes_where_the_first_movement_ends(protocol):
    m, starts, goals = protocol
    changed = 0
    for k in range(8):
        a = m.reach_sequence(starts[k], goals[k + 1:k + 3], anticipate=True, seed=k, kappa=3.0)
        g = m.reach_sequence(starts[k], goals[k + 1:k + 3], anticipate=False, seed=k)
        changed += not np.array_equal(a[0].postures[-1], g[0].postures[-1])
    assert changed >= 2


def test_a_bad_sequence_is_refused(protocol):
    m, starts, goals = protocol
    with pytest.raises(SurereachError, match="targets"):
        m.reach_sequence(starts[0], [])
    with pytest.raises(SurereachError, match="kappa"):
        m.reach_sequence(starts[0], goals[:2], kappa=-1)


# -- the constrained protocols, the sequences' ceiling ---------------------------------------

def test_the_protocol_rules_draw_a_joint_per_trial_as_stated():
    starts, goal_postures = sr.start_goal_set(ARM, 4)
    frozen = protocol_constraints(ARM, "frozen", starts, goal_postures, 4)
    drawn = np.random.default_rng(4).integers(0, 3, len(starts))
    assert [c[0].joints for c in frozen] == [(int(j),) for j in drawn]
    ranges = protocol_constraints(ARM, "range", starts, goal_postures, 4)
    drawn = np.random.default_rng(5).integers(0, 3, len(starts))
    for t, (c,) in enumerate(ranges):
        assert c.joint == drawn[t]
        assert c.lo <= goal_postures[t, c.joint] <= c.hi and c.hi - c.lo <= RANGE_WIDTH + 1e-12
        assert c.lo >= ARM.joint_limits[c.joint, 0] and c.hi <= ARM.joint_limits[c.joint, 1]
    assert max(c.hi - c.lo for (c,) in ranges) == pytest.approx(RANGE_WIDTH)
    with pytest.raises(SurereachError, match="one of frozen, range"):
        protocol_constraints(ARM, "splint", starts, goal_postures, 4)


def test_honoured_notices_a_held_joint_that_moved_or_an_end_outside_the_range():
    q = np.zeros((3, 3))
    q[1:, 0] = 0.3
    assert honoured(ARM, [sr.Frozen(1)], q)
    assert not honoured(ARM, [sr.Frozen(0)], q)
    assert honoured(ARM, [sr.JointRange(0, 0.2, 0.4)], q)
    assert not honoured(ARM, [sr.JointRange(0, 0.4, 0.6)], q)
    moved_back = q.copy()
    moved_back[2, 0] = 0.0                       # back at the start angle at the end: still moved
    assert not honoured(ARM, [sr.Frozen(0)], moved_back)


def test_the_constrained_protocol_reports_feasible_and_honoured_trials(model_20k):
    p = sr.ReachParams(controller="straight")
    r = sr.evaluate(model_20k, constraints="range", params=p, seed=2)
    assert r["feasible"] == 702 and r["constraints"] == "range"
    assert r["honoured"] == r["reached"] == r["reached_feasible"] and r["reached"] >= 400
    assert r["reached"] + sum(v for k, v in r["reasons"].items() if k != "reached") == 702
    with pytest.raises(SurereachError, match="location goals"):
        sr.evaluate(model_20k, constraints="frozen", goal="posture")
    with pytest.raises(SurereachError, match="constraints must be one of"):
        sr.evaluate(model_20k, constraints="wrist")


def test_the_sequences_ceiling_is_never_above_greedy_and_finds_a_saving():
    c = sequence_ceiling(ARM, 0, 12, samples=20_000)
    assert c["triples"] == 12
    assert 0.0 <= c["best_steps"] <= c["greedy_steps"]
    # a triple whose second target lies on the way: the best ends movement 1 toward it
    assert sequence_ceiling(ARM, 0, 40, samples=20_000)["saving"] > 0.0


def test_a_held_joint_keeps_the_goal_nodes_that_reach_the_target_at_its_angle(model_20k):
    """Of the target's goal column, a frozen joint leaves the nodes whose hand, with the held joint
    at its start angle, the learned forward model puts within tolerance (where any is)."""
    from surereach.control import constrain, prepare
    from surereach.planning import GoalKind
    m = model_20k
    su = prepare(m)
    starts, goal_postures = sr.start_goal_set(m.arm, 1)
    checked = 0
    for t in range(0, 702, 13):
        start, goal = starts[t], m.arm.hand(goal_postures[t])
        cons = [sr.Frozen(2)]
        bounds, band = resolve(m.arm, cons, start)
        c = constrain(m, su, bounds, band, start, goal, int(GoalKind.LOCATION))
        gw = c.setup.planner.goal_weight
        l_star = int(m.location_net.nearest(goal)[0])
        cols = su.planner.cols
        col = cols.posture[cols.indptr[l_star]:cols.indptr[l_star + 1]]
        band_ok = ~held_inhibition(m, bounds, start, band)[col]
        q = m.posture_net.nodes[col].copy()
        q[:, 2] = start[2]
        near = np.linalg.norm(m.predict(q)[:, -1] - goal, axis=1) <= su.params.tolerance
        if (band_ok & near).any():
            np.testing.assert_array_equal(gw[col] > 0, band_ok & near)
            checked += 1
        else:
            np.testing.assert_array_equal(gw[col] > 0, band_ok)
    assert checked >= 5


def test_the_goal_set_under_constraints_is_what_the_reach_plans(model_20k):
    from surereach.control import goal_set
    m = model_20k
    starts, goal_postures = sr.start_goal_set(m.arm, 1)
    start, target = starts[5], m.arm.hand(goal_postures[5])
    free = goal_set(m, target)
    rng = [sr.JointRange(1, float(goal_postures[5, 1]) - 0.3, float(goal_postures[5, 1]) + 0.3)]
    ranged = goal_set(m, target, constraints=rng)
    nodes = m.posture_net.nodes
    assert set(ranged.nodes) < set(free.nodes)
    assert np.all(np.abs(nodes[ranged.nodes, 1] - goal_postures[5, 1]) <= 0.3 + 1e-12)
    held = goal_set(m, target, constraints=[sr.Frozen(0)], start=start)
    assert held.inhibited.sum() > free.inhibited.sum()
    assert not held.inhibited[held.nodes].any()
    with pytest.raises(SurereachError, match="start posture"):
        goal_set(m, target, constraints=[sr.Frozen(0)])
