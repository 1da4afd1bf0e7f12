"""Posture modules (surereach.modular): the grouping, limb frames, the planning kernels against
plain NumPy twins, learning and reaching end to end, persistence and refusals."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import surereach as sr
from surereach import modular as md
from surereach.control import run_batch
from surereach.arms.planar import DEFAULT_LENGTHS

ACT = {"STD": 0, "1ACT": 1, "ALLACT": 2}


def arm_of(n: int) -> sr.PlanarArm:
    return sr.PlanarArm(lengths=[sum(DEFAULT_LENGTHS) / n] * n, joint_limits=[(-2.0, 2.0)] * n)


def params_of(n: int, modules="auto", **kw) -> sr.LearningParams:
    return sr.LearningParams(theta_p=0.4 * math.sqrt(n / 3), posture_modules=modules, **kw)


@pytest.fixture(scope="module")
def model7():
    return sr.learn(arm_of(7), steps=150_000, params=params_of(7), seed=3, progress=False)


@pytest.fixture(scope="module")
def model5():
    return sr.learn(arm_of(5), steps=120_000, params=params_of(5), seed=4, progress=False)


# -- grouping -----------------------------------------------------------------------------------

@pytest.mark.parametrize("n, sizes", [(1, [1]), (3, [3]), (4, [2, 2]), (5, [3, 2]), (6, [3, 3]), (7, [3, 2, 2]),
                                      (8, [3, 3, 2]), (9, [3, 3, 3]), (10, [3, 3, 2, 2])])
def test_auto_groups_are_the_fewest_even_runs_larger_first(n, sizes):
    g = md.auto_groups(n)
    assert [len(x) for x in g] == sizes
    assert [j for x in g for j in x] == list(range(n))


@pytest.mark.parametrize("spec, words", [
    ([[0, 1, 2], [3, 4]], "exactly once"),
    ([[0, 1, 2], [3, 4], [5, 6], [6]], "exactly once"),
    ([[0, 2, 1], [3, 4], [5, 6]], "runs of neighbouring joints"),
    ([[3, 4], [0, 1, 2], [5, 6]], "runs of neighbouring joints"),
    ([[0, 1, 2, 3], [4, 5, 6]], "at most 3 joints"),
    ([[0], [1], [2], [3, 4], [5, 6]], "at most 3 posture modules"),
])
def test_a_bad_grouping_is_refused_in_one_line(spec, words):
    with pytest.raises(sr.SurereachError, match=words) as e:
        md.resolve_groups(sr.LearningParams(posture_modules=spec).posture_modules, arm_of(7))
    assert "\n" not in str(e.value)


def test_a_3d_arm_is_refused_with_the_reason():
    from surereach.arms.serial import SerialArm
    n = 6
    arm = SerialArm(np.tile([0.0, 0.0, 0.2], (n, 1)), np.tile(np.eye(3), (n, 1, 1)), np.tile([0.0, 1.0, 0.0], (n, 1)),
                    [(-2.0, 2.0)] * n, [(n - 1, np.array([0.0, 0.0, 0.2]))])
    with pytest.raises(sr.SurereachError, match="six dimensions"):
        md.resolve_groups("auto", arm)


def test_one_group_of_every_joint_is_the_single_space_bit_for_bit():
    a = sr.learn(sr.PlanarArm(), steps=6_000, params=sr.LearningParams(posture_modules="auto"), seed=1,
                 progress=False)
    b = sr.learn(sr.PlanarArm(), steps=6_000, seed=1, progress=False)
    assert type(a) is sr.BodyModel
    x, y = a._arrays(), b._arrays()
    assert x.keys() == y.keys()
    assert all(np.array_equal(x[k], y[k]) for k in x)
    assert a.posture_nodes == b.posture_net.n_nodes


# -- limb frames ---------------------------------------------------------------------------------

postures7 = st.lists(st.floats(-2.0, 2.0), min_size=7, max_size=7)


@given(st.lists(postures7, min_size=1, max_size=5))
def test_local_frames_compose_back_to_the_sensed_frames(qs):
    arm = arm_of(7)
    q = np.array(qs)
    ends = [2, 4, 6]
    levers = np.array([arm.lengths[j + 1:].sum() for j in ends])
    frames = md.limb_frames(arm.forward(q), ends)
    # the sensed angle is the sum of the joint angles up to the end
    assert np.allclose(np.cos(frames[..., 2]), np.cos(np.cumsum(q, axis=1)[:, ends]), atol=1e-9)
    local = md.local_frames(frames, levers)
    f = local[0].copy()
    f[:, 2] /= levers[0]
    for m in (1, 2):
        f = md.compose_frames(f, local[m], levers[m])
        assert np.allclose(f[:, :2], frames[:, m, :2], atol=1e-9)
        if m < 2:
            assert np.allclose(np.cos(f[:, 2] - frames[:, m, 2]), 1.0, atol=1e-9)


# -- the planning kernels against NumPy twins -----------------------------------------------------

def twin_goal_activity(ma, m, lval, act, tau, xi):
    a = np.zeros(ma.nodes.shape[0])
    for l in range(ma.l_off[m], ma.l_off[m + 1]):
        if lval[l] <= 0:
            continue
        s, e = ma.col_indptr[l], ma.col_indptr[l + 1]
        w, p = ma.col_w[s:e], ma.col_post[s:e]
        sel = {0: w >= tau, 1: np.arange(e - s) == 0, 2: np.ones(e - s, bool)}[act]
        if not sel.any() and e > s:
            sel = np.arange(e - s) == 0
        np.maximum.at(a, p[sel], (1 + xi * w[sel]) * lval[l])
    return a[ma.p_off[m]:ma.p_off[m + 1]]


def twin_hand_values(ma, frame, goal, R, weights, m_last, via=None):
    """For each frame node of the last module (or, via=(middle module), the best over the last
    module from each middle frame node): weights where the hand lands within R of the goal."""
    last = ma.frames[ma.l_off[m_last]:ma.l_off[m_last + 1], :2]

    def hand_ok(f):
        c, s = np.cos(f[2]), np.sin(f[2])
        h = f[:2] + np.stack([c * last[:, 0] - s * last[:, 1], s * last[:, 0] + c * last[:, 1]], 1)
        return ((h - goal) ** 2).sum(1) <= R * R

    w = weights[ma.l_off[m_last]:ma.l_off[m_last + 1]]
    if via is None:
        return np.where(hand_ok(frame), w, 0.0)
    mid = ma.frames[ma.l_off[via]:ma.l_off[via + 1]]
    out = []
    for l in mid:
        f = md.compose_frames(frame, l, ma.levers[via])
        ok = hand_ok(f)
        out.append(w[ok].max() if ok.any() else 0.0)
    return np.array(out)


@pytest.mark.parametrize("mode", list(ACT))
def test_goal_activity_and_column_values_equal_their_twins(model7, mode):
    ma = model7.kernel_arrays()
    rng = np.random.default_rng(0)
    lval = np.where(rng.random(ma.frames.shape[0]) < 0.1, rng.random(ma.frames.shape[0]), 0.0)
    values = rng.random(ma.nodes.shape[0])
    for m in range(3):
        a = np.zeros(ma.nodes.shape[0])
        md.goal_activity(ma, m, lval, ACT[mode], 0.15, 0.3, a)
        assert np.allclose(a[ma.p_off[m]:ma.p_off[m + 1]], twin_goal_activity(ma, m, lval, ACT[mode], 0.15, 0.3))
        u = np.zeros(ma.frames.shape[0])
        md.column_values(ma, m, values, ACT[mode], 0.15, u)
        for l in range(ma.l_off[m], ma.l_off[m + 1]):
            s, e = ma.col_indptr[l], ma.col_indptr[l + 1]
            w, p = ma.col_w[s:e], ma.col_post[s:e]
            sel = {0: w >= 0.15, 1: np.arange(e - s) == 0, 2: np.ones(e - s, bool)}[ACT[mode]]
            if not sel.any() and e > s:
                sel = np.arange(e - s) == 0
            assert u[l] == (values[p[sel]].max() if e > s else 0.0)


@given(st.floats(-1.2, 1.2), st.floats(-1.2, 1.2), st.floats(-math.pi, math.pi), st.floats(-1.5, 1.5),
       st.floats(-1.5, 1.5))
def test_hand_values_of_the_last_and_middle_modules_equal_their_twins(model7, fx, fy, phi, gx, gy):
    ma = model7.kernel_arrays()
    goal = np.array([gx, gy])
    u = np.random.default_rng(1).random(ma.frames.shape[0])
    lval = np.zeros(ma.frames.shape[0])
    md.last_values(ma, fx, fy, phi, goal, 0.1, u, lval)
    assert np.allclose(lval[ma.l_off[2]:ma.l_off[3]], twin_hand_values(ma, np.array([fx, fy, phi]), goal, 0.1, u, 2))
    md.middle_values(ma, fx, fy, phi, goal, 0.1, u, lval)
    assert np.allclose(lval[ma.l_off[1]:ma.l_off[2]],
                       twin_hand_values(ma, np.array([fx, fy, phi]), goal, 0.1, u, 2, via=1))


def test_the_first_module_plan_equals_its_twin(model7):
    """plan_first: the first module's frame values through the middle frame space (three modules)."""
    ma = model7.kernel_arrays()
    cfg, _ = md._config(sr.ReachParams(tolerance=0.1), "STD")
    n, nl = ma.nodes.shape[0], ma.frames.shape[0]
    cur = np.array([5, 7, 11])
    goal = np.array([0.6, 0.5])
    act, a_ext, u, lval = np.zeros(n), np.zeros(n), np.zeros(nl), np.zeros(nl)
    hits = md.middle_hits(ma, goal, 0.1)
    md.plan_first(ma, cur, goal, cfg, act, a_ext, u, lval, np.zeros(n, np.bool_), hits)
    # twin: hops by breadth-first search in each module's graph, then the chain by brute force
    hops = np.full(n, np.inf)
    for m in (1, 2):
        start = ma.p_off[m] + cur[m]
        hops[start] = 0
        frontier = [start]
        while frontier:
            nxt = []
            for v in frontier:
                for k in range(ma.in_indptr[v], ma.in_indptr[v + 1]):
                    p = ma.in_src[k]
                    if hops[p] == np.inf:
                        hops[p] = hops[v] + 1
                        nxt.append(p)
            frontier = nxt
    D = np.where(np.isfinite(hops), 0.7 ** hops, 0.0)
    uu = np.zeros(nl)
    md.column_values(ma, 1, D, 0, 0.15, uu)
    md.column_values(ma, 2, D, 0, 0.15, uu)
    assert np.allclose(u[ma.l_off[1]:], uu[ma.l_off[1]:])
    mid = ma.middle.copy()
    mid[:, 2] /= ma.levers[1]
    v1 = np.array([twin_hand_values(ma, f, goal, 0.1, uu, 2).max() for f in mid])
    n0 = ma.l_off[1]
    want = np.zeros(n0)
    for f in np.flatnonzero(v1 > 0):
        a, b = ma.table_indptr[f], ma.table_indptr[f + 1]
        np.maximum.at(want, ma.table_l0[a:b], uu[n0 + ma.table_j[a:b]] * v1[f])
    assert np.allclose(lval[:n0], want)
    assert want.max() > 0        # the goal is reachable: the test compares something
    assert np.allclose(a_ext[:ma.p_off[1]], twin_goal_activity(ma, 0, lval, 0, 0.15, 0.3))


def test_the_middle_hits_are_every_composition_within_the_tolerance(model7):
    ma = model7.kernel_arrays()
    goal = np.array([-0.4, 0.9])
    support, ptr, l2 = md.middle_hits(ma, goal, 0.1)
    mid = ma.middle.copy()
    mid[:, 2] /= ma.levers[1]
    ones = np.ones(ma.frames.shape[0])
    want = {f: set(np.flatnonzero(twin_hand_values(ma, x, goal, 0.1, ones, 2)) + ma.l_off[2])
            for f, x in enumerate(mid)}
    want = {f: v for f, v in want.items() if v}
    assert len(want) > 10
    assert list(support) == sorted(want)
    for i, f in enumerate(support):
        assert set(l2[ptr[i]:ptr[i + 1]]) == want[f]


def test_the_middle_table_holds_the_nearest_middle_node_of_each_composition(model7):
    ma = model7.kernel_arrays()
    f = ma.frames[: ma.l_off[1]].copy()
    f[:, 2] /= ma.levers[0]
    mid = ma.frames[ma.l_off[1]:ma.l_off[2]]
    rng = np.random.default_rng(2)
    for k in rng.integers(0, ma.table_l0.size, 50):
        l0, j = ma.table_l0[k], ma.table_j[k]
        node = np.searchsorted(ma.table_indptr, k, side="right") - 1
        c = md.compose_frames(f[l0], mid[j], ma.levers[1])
        x = np.r_[c[:2], sr.geometry.wrap_angle(c[2]) * ma.levers[1]]
        d = ((ma.middle - x) ** 2).sum(1)
        assert d[node] == pytest.approx(d.min())


# -- learning and reaching ------------------------------------------------------------------------

def test_learning_is_deterministic_and_has_far_fewer_posture_nodes(model7):
    again = sr.learn(arm_of(7), steps=150_000, params=params_of(7), seed=3, progress=False, threads=1)
    assert again.fingerprint() == model7.fingerprint()
    single = sr.learn(arm_of(7), steps=150_000, params=params_of(7, None), seed=3, progress=False)
    assert model7.posture_nodes * 10 < single.posture_nodes
    assert model7.posture_nodes == sum(m.posture.n_nodes for m in model7.modules)


def test_learning_from_recorded_movements_gives_the_babbled_model():
    arm = arm_of(5)
    a = sr.learn(arm, steps=30_000, params=params_of(5), seed=2, progress=False)
    from surereach.exploration import babbler
    q, cmd = babbler(arm, params_of(5), 2).run(30_000)
    b = md.ModularBodyModel(arm, params_of(5), seed=2).learn_from(q, arm.forward(q), cmd)
    for ma_, mb in zip(a.modules, b.modules):
        assert np.array_equal(ma_.posture.nodes, mb.posture.nodes)
        assert np.array_equal(ma_.frame.nodes, mb.frame.nodes)
        assert ma_.mapping.nnz == mb.mapping.nnz


@pytest.mark.parametrize("which", ["model5", "model7"])
def test_a_modular_model_reaches_most_targets_through_its_modules(which, request):
    model = request.getfixturevalue(which)
    starts, goals = sr.evaluation.start_goal_set(model.arm, seed=9)
    starts, goals = starts[:80], model.arm.hand(goals[:80])
    r = run_batch(model, starts, goals, "location", params=sr.ReachParams(tolerance=0.1), seed=9)
    ok = r["reason"] == 0
    assert ok.mean() >= 0.9
    assert np.all(r["final_distance"][ok] <= 0.1 + 1e-12)
    assert np.nanmean(r["qop"][ok]) < 8
    # the same trials one by one give the same outcomes, and any number of threads too
    t = model.reach(starts[0], goals[0], params=sr.ReachParams(tolerance=0.1), seed=9)
    assert t.steps == r["steps"][0] and t.success == ok[0]
    r1 = run_batch(model, starts, goals, "location", params=sr.ReachParams(tolerance=0.1), seed=9, threads=1)
    assert all(np.array_equal(r[k], r1[k], equal_nan=True) for k in r)


def test_a_single_reach_records_its_path(model7):
    starts, goals = sr.evaluation.start_goal_set(model7.arm, seed=5)
    t = model7.reach(starts[1], model7.arm.hand(goals[1]), params=sr.ReachParams(tolerance=0.1), seed=2)
    assert t.postures.shape == (t.steps + 1, 7) and t.hands.shape == (t.steps + 1, 2)
    assert np.allclose(model7.arm.hand(t.postures), t.hands)
    assert t.path_length == pytest.approx(np.sum(np.linalg.norm(np.diff(t.hands, axis=0), axis=1)))
    if t.success:
        assert np.linalg.norm(t.hands[-1] - t.goal) <= 0.1
    steps = np.abs(np.diff(t.postures, axis=0))
    assert np.all(steps <= model7.arm.max_step + 1e-12)


def test_posture_goals_move_every_module_to_its_part(model5):
    starts, goals = sr.evaluation.start_goal_set(model5.arm, seed=6)
    r = run_batch(model5, starts[:40], goals[:40], "posture", seed=1)
    assert (r["reason"] == 0).mean() >= 0.8
    ok = r["reason"] == 0
    assert np.all(r["path"][ok] >= r["straight"][ok] - 1e-9)


@pytest.mark.parametrize("mode", sr.MODES)
def test_evaluate_runs_every_mode(model5, mode):
    r = sr.evaluate(model5, mode, params=sr.ReachParams(tolerance=0.1))
    assert r["trials_per_set"] == 702 and r["reached"] >= 500
    assert np.isfinite(r["mean_final_distance"])


def test_save_and_load_keep_the_model(model5, tmp_path):
    path = model5.save(tmp_path / "m.npz")
    back = sr.BodyModel.load(path)
    assert isinstance(back, md.ModularBodyModel)
    assert back.fingerprint() == model5.fingerprint()
    starts, goals = sr.evaluation.start_goal_set(model5.arm, seed=2)
    g = model5.arm.hand(goals[:30])
    a = run_batch(model5, starts[:30], g, "location", seed=4)
    b = run_batch(back, starts[:30], g, "location", seed=4)
    assert all(np.array_equal(a[k], b[k], equal_nan=True) for k in a)
    # learning goes on bit for bit after the round trip
    assert back.learn_more(5_000).fingerprint() == model5.learn_more(5_000).fingerprint()


# -- refusals ------------------------------------------------------------------------------------

@pytest.mark.parametrize("kw, words", [
    (dict(obstacles=[sr.Obstacle(0.5, 0.5, 0.7, 0.7)] if hasattr(sr, "Obstacle") else [(0.5, 0.5, 0.7, 0.7)]),
     "obstacles"),
    (dict(constraints=[sr.JointRange(0, -0.5, 0.5)]), "constraints"),
    (dict(params=sr.ReachParams(controller="approach")), "approach controller reads one posture graph"),
    (dict(params=sr.ReachParams(smoothing=0.5)), "does not read smoothing"),
])
def test_what_the_modules_cannot_do_yet_is_refused_in_one_line(model5, kw, words):
    starts, goals = sr.evaluation.start_goal_set(model5.arm, seed=2)
    with pytest.raises(sr.SurereachError, match=words) as e:
        model5.reach(starts[0], model5.arm.hand(goals[0]), **kw)
    assert "\n" not in str(e.value)


def test_a_single_space_reader_is_told_what_a_modular_model_does(model5):
    with pytest.raises(sr.SurereachError, match="no single posture network"):
        model5.posture_net


def test_other_exploration_is_refused_for_now():
    with pytest.raises(sr.SurereachError, match="random babbling"):
        sr.learn(arm_of(5), steps=100, params=params_of(5, exploration="goal"), progress=False)


def test_nnem_searches_the_current_node_after_every_movement(model5):
    """NNEM differs from STD only in its transitions (Table 1): the same trials end otherwise."""
    starts, goals = sr.evaluation.start_goal_set(model5.arm, seed=8)
    g = model5.arm.hand(goals[:60])
    std = run_batch(model5, starts[:60], g, "location", "STD", seed=3)
    nnem = run_batch(model5, starts[:60], g, "location", "NNEM", seed=3)
    assert not np.array_equal(std["steps"], nnem["steps"])
    same = run_batch(model5, starts[:60], g, "location", "STD", params=sr.ReachParams(transition="nnem"), seed=3)
    assert all(np.array_equal(nnem[k], same[k], equal_nan=True) for k in nnem)


def test_a_body_model_of_one_space_refuses_parameters_that_make_modules():
    with pytest.raises(sr.SurereachError, match="make posture modules"):
        sr.BodyModel(arm_of(7), params_of(7))
    assert isinstance(sr.body.new_model(arm_of(7), params_of(7)), md.ModularBodyModel)
    assert type(sr.body.new_model(arm_of(7), params_of(7, None))) is sr.BodyModel


def test_the_papers_experiments_run_on_posture_modules(tmp_path):
    from surereach.experiments import ResultStore, Table1, run_experiment
    db = tmp_path / "t.db"
    run_experiment(Table1(runs=1, sets=1, steps=20_000, arm=arm_of(5), learning=params_of(5), modes=("STD",)), db,
                   serial=True, progress=False)
    (row,) = ResultStore(db).results()
    model = sr.learn(arm_of(5), steps=20_000, params=params_of(5), seed=0, progress=False)
    assert row["result"]["posture_nodes"] == model.posture_nodes
    assert row["result"]["modes"]["STD"]["reached"] == sr.evaluate(model, "STD")["reached"]


def test_the_policy_is_refused_in_one_line(model5):
    with pytest.raises(sr.SurereachError, match="one posture space"):
        model5.policy()


def test_the_composed_local_forward_models_predict_the_limbs(model7):
    q = model7.arm.random_postures(400, np.random.default_rng(7))
    pred = model7.predict(q)
    assert pred.shape == (400, 3, 2)
    true = model7.arm.forward(q)[:, model7.ends]
    err = np.linalg.norm(pred - true, axis=-1)
    assert np.nanmedian(err[:, -1]) < 0.05 and np.nanmedian(err[:, 0]) < 0.02
    # a node astride the sensed angle's seam at +-pi keeps its mean: no tail of errors
    assert np.nanpercentile(err[:, -1], 90) < 0.15
    single = sr.learn(arm_of(7), steps=150_000, params=params_of(7, None), seed=3, progress=False)
    one = np.linalg.norm(single.predict(q)[:, -1] - true[:, -1], axis=-1)
    assert np.nanmedian(err[:, -1]) < np.nanmedian(one) / 2     # the measured claim, at this learning
    assert model7.predict(q[0]).shape == (3, 2)


def test_the_composed_hand_and_its_jacobian_are_the_local_models_chained(model7):
    ma = model7.kernel_arrays()
    q = model7.arm.random_postures(30, np.random.default_rng(11))
    hand, jac = np.empty(2), np.empty((2, 7))
    for x in q:
        assert md.composed_hand(ma, x, hand, jac)
        assert np.allclose(hand, model7.predict(x)[-1], atol=1e-12)
        h = 1e-6
        for j in range(7):
            up, dn = x.copy(), x.copy()
            up[j] += h
            dn[j] -= h
            num = (model7.predict(up)[-1] - model7.predict(dn)[-1]) / (2 * h)
            if np.all(np.isfinite(num)) and np.linalg.norm(num) < 10:     # not across a node boundary
                assert np.allclose(jac[:, j], num, atol=1e-5)


def test_the_straight_controller_runs_on_the_composed_models(model7):
    starts, goals = sr.evaluation.start_goal_set(model7.arm, seed=9)
    g = model7.arm.hand(goals[:80])
    p = sr.ReachParams(tolerance=0.1, controller="straight")
    r = run_batch(model7, starts[:80], g, "location", params=p, seed=9)
    ok = r["reason"] == 0
    assert ok.mean() >= 0.9 and np.nanmedian(r["qop"][ok]) < 1.3
    t = model7.reach(starts[0], g[0], params=p, seed=9)
    assert t.steps == r["steps"][0] and t.success == ok[0]
    assert np.allclose(model7.arm.hand(t.postures), t.hands)
    with pytest.raises(sr.SurereachError, match="location goals"):
        run_batch(model7, starts[:2], goals[:2], "posture", params=p)


@pytest.mark.parametrize("graded", [False, True])
def test_propagating_one_module_equals_propagating_the_whole_graph_there(model7, graded):
    """No edge leaves a module, so Eq. 2 over one module's block is Eq. 2 over the union there."""
    ma = model7.kernel_arrays()
    n = ma.nodes.shape[0]
    rng = np.random.default_rng(4)
    a_ext = np.where(rng.random(n) < 0.05, 1.0 + (rng.random(n) if graded else 0.3), 0.0)
    whole = np.zeros(n)
    md.propagate(a_ext, np.zeros(n, np.bool_), ma.in_indptr, ma.in_src, 0.7, whole)
    keys, vals = np.empty(n + ma.in_src.size + 1), np.empty(n + ma.in_src.size + 1, np.int64)
    for m in range(3):
        act = np.full(n, -1.0)
        md.propagate_module(ma, m, a_ext, np.zeros(n, np.bool_), 0.7, act, keys, vals)
        a, b = ma.p_off[m], ma.p_off[m + 1]
        assert np.array_equal(act[a:b], whole[a:b])
        assert np.all(act[:a] == -1.0) and np.all(act[b:] == -1.0)      # no other module touched
