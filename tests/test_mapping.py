"""Hebbian inverse mapping and activity traces (Eqs. 3, 4): kernels against twins, invariants."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import reference as ref
from surereach import BodyModel, LearningParams, PlanarArm, SurereachError
from surereach.mapping import ActivityTrace, HebbianMapping


def kernel_trace(winners, lam, cutoff, chunks=(None,)):
    length = LearningParams(lam=lam, trace_cutoff=cutoff).trace_length
    tr = ActivityTrace(lam, cutoff, length)
    outs, a = [], 0
    for b in chunks:
        outs.append(tr.run(np.asarray(winners[a:b], np.int64)))
        a = b
    idx = np.concatenate([o[0] for o in outs])
    val = np.concatenate([o[1] for o in outs])
    n = np.concatenate([o[2] for o in outs])
    return idx, val, n, length, tr


def as_lists(idx, val, n):
    return [[(int(i), float(v)) for i, v in zip(idx[t, : n[t]], val[t, : n[t]])] for t in range(len(n))]


winner_seqs = st.lists(st.integers(0, 9), min_size=1, max_size=200)
lams = st.floats(0.05, 1.0)
cutoffs = st.floats(1e-4, 0.9)


@given(winner_seqs, lams, cutoffs)
def test_trace_kernel_equals_reference(winners, lam, cutoff):
    idx, val, n, length, _ = kernel_trace(winners, lam, cutoff)
    got = as_lists(idx, val, n)
    assert got == ref.trace_run(winners, lam, cutoff)
    # and the order-free dense form of Eq. 4
    dense = np.zeros((len(winners), 10))
    for t, entries in enumerate(got):
        for i, v in entries:
            dense[t, i] = v
    assert np.array_equal(dense, ref.trace_dense(winners, lam, cutoff, 10))


@given(winner_seqs, lams, cutoffs)
def test_trace_invariants(winners, lam, cutoff):
    idx, val, n, length, _ = kernel_trace(winners, lam, cutoff)
    assert np.all(n >= 1) and np.all(n <= length)
    for t, w in enumerate(winners):
        ids, vs = idx[t, : n[t]], val[t, : n[t]]
        assert len(set(ids.tolist())) == len(ids)
        assert w in ids
        assert vs[ids == w][0] >= lam
        assert np.all(vs > 0) and np.all(vs <= 1.0)
        assert np.all(vs[ids != w] >= cutoff)


@given(st.integers(1, 400), lams, st.floats(1e-6, 0.9), st.integers(1, 4))
def test_trace_with_many_distinct_winners_stays_within_its_length(T, lam, cutoff, hold):
    # every winner new (held `hold` steps): the trace holds as many nodes as it ever can
    winners = np.arange(T) // hold
    idx, val, n, length, _ = kernel_trace(winners, lam, cutoff)
    assert np.all(n <= length)
    assert as_lists(idx, val, n) == ref.trace_run(winners, lam, cutoff)


def test_trace_chunks_equal_whole():
    w = np.random.default_rng(0).integers(0, 30, 1000)
    whole = kernel_trace(w, 0.6, 1e-2)
    parts = kernel_trace(w, 0.6, 1e-2, chunks=(1, 400, 401, None))
    for a, b in zip(whole[:3], parts[:3]):
        assert np.array_equal(a, b)


def test_trace_state_roundtrip_and_validation():
    a = ActivityTrace(0.6, 1e-2, 8)
    a.run(np.array([0, 1, 2, 1]))
    b = ActivityTrace(0.6, 1e-2, 8)
    b.set_state(a.state())
    nxt = np.array([3, 1, 0, 0])
    for x, y in zip(a.run(nxt), b.run(nxt)):
        assert np.array_equal(x, y)
    for bad in [{"idx": np.array([0, 1]), "val": np.array([0.5])},
                {"idx": np.array([0]), "val": np.array([1.5])},
                {"idx": np.arange(9), "val": np.full(9, 0.1)}]:
        with pytest.raises(SurereachError):
            b.set_state(bad)


def test_trace_hand_computed():
    idx, val, n, _, _ = kernel_trace([0, 0, 1], 0.6, 0.1)
    assert as_lists(idx, val, n)[0] == [(0, 0.6)]
    (e0, e1) = as_lists(idx, val, n)[2]
    assert e0[0] == 0 and np.isclose(e0[1], 0.4 * (0.4 * 0.6 + 0.6))
    assert e1 == (1, 0.6)


# -- Hebbian ---------------------------------------------------------------------------


@st.composite
def hebbian_cases(draw):
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    T = draw(st.integers(1, 300))
    n_p = draw(st.integers(1, 12))
    n_l = draw(st.integers(1, 15))
    lam = draw(lams)
    cutoff = draw(st.floats(1e-3, 0.5))
    walk = np.cumsum(rng.integers(-1, 2, T))          # smooth winner sequences, like babbling
    wp = np.abs(walk) % n_p if draw(st.booleans()) else rng.integers(0, n_p, T)
    wl = (np.abs(walk) // 2) % n_l if draw(st.booleans()) else rng.integers(0, n_l, T)
    params = dict(alpha=draw(st.floats(0.01, 1.0)), alpha_decay=draw(st.floats(0.5, 1.0)),
                  decay_count=draw(st.sampled_from(["trace", "updates"])),
                  weight_floor=draw(st.sampled_from([0.0, 1e-3, 0.05])),
                  max_weights=draw(st.integers(1, 6)), recovery=draw(st.sampled_from([0.0, 0.0, 0.3, 1.0])))
    loc_trace = draw(st.booleans())
    return wp, wl, n_p, n_l, lam, cutoff, params, loc_trace


def run_kernel_hebbian(wp, wl, n_p, lam, cutoff, params, loc_trace):
    length = LearningParams(lam=lam, trace_cutoff=cutoff).trace_length
    trace = ActivityTrace(lam, cutoff, length).run(np.asarray(wp, np.int64))
    if loc_trace:
        loc = ActivityTrace(lam, cutoff, length).run(np.asarray(wl, np.int64))
    else:
        T = len(wl)
        loc = (np.asarray(wl, np.int64)[:, None], np.ones((T, 1)), np.ones(T, np.int64))
    m = HebbianMapping(params["alpha"], params["alpha_decay"], params["decay_count"],
                       params["weight_floor"], params["max_weights"], capacity=4, recovery=params["recovery"])
    m.ensure_rows(n_p)
    m.update(trace, loc, np.asarray(wp, np.int64))
    return m, trace, loc


@given(hebbian_cases())
def test_hebbian_kernel_equals_reference(case):
    wp, wl, n_p, n_l, lam, cutoff, params, loc_trace = case
    m, trace, loc = run_kernel_hebbian(wp, wl, n_p, lam, cutoff, params, loc_trace)
    r = ref.hebbian_run(as_lists(*trace), as_lists(*loc), params["alpha"], params["alpha_decay"],
                        params["decay_count"] == "trace", params["weight_floor"], params["max_weights"],
                        params["recovery"], wp)
    assert np.array_equal(m.dense(n_l), r.dense(n_p, n_l))
    assert np.array_equal(m.decay_n[:n_p], r.decay_vector(n_p))
    assert np.array_equal(m.n_used[:n_p], r.n_used(n_p))


@given(hebbian_cases())
def test_hebbian_weights_stay_in_unit_interval(case):
    wp, wl, n_p, n_l, lam, cutoff, params, loc_trace = case
    m, _, _ = run_kernel_hebbian(wp, wl, n_p, lam, cutoff, params, loc_trace)
    rows, locs, weights = m.rows()
    for p in range(n_p):
        k = m.n_used[p]
        assert 0 <= k <= params["max_weights"] and k <= m.cap[p]
        w, l = weights[rows == p], locs[rows == p]
        assert np.all(w >= 0.0) and np.all(w <= 1.0)
        assert np.all(w >= params["weight_floor"])
        assert len(set(l.tolist())) == k and np.all((l >= 0) & (l < n_l))
        assert w.sum() <= 1.0 + 1e-12          # a posture node's weights sum to at most 1


def test_hebbian_hand_computed():
    # One posture node, always fully active (lam = 1); location 0 then 1 then 0.
    m = HebbianMapping(alpha=0.5, alpha_decay=0.5, decay_count="updates", weight_floor=0.0, max_weights=4)
    m.ensure_rows(1)
    trace = (np.zeros((3, 1), np.int64), np.ones((3, 1)), np.ones(3, np.int64))
    loc = (np.array([[0], [1], [0]], np.int64), np.ones((3, 1)), np.ones(3, np.int64))
    m.update(trace, loc)
    # rates 0.5, 0.25, 0.125: w0 = .5 -> .375 -> .453125 ; w1 = 0 -> .25 -> .21875
    assert np.allclose(m.dense(2), [[0.453125, 0.21875]])
    assert np.array_equal(m.decay_n[:1], [3.0])


def test_decay_counts_trace_activity_or_updates():
    trace = (np.zeros((4, 1), np.int64), np.full((4, 1), 0.25), np.ones(4, np.int64))
    loc = (np.zeros((4, 1), np.int64), np.ones((4, 1)), np.ones(4, np.int64))
    for mode, expect in [("trace", 1.0), ("updates", 4.0)]:
        m = HebbianMapping(0.15, 0.99, mode, 1e-3, 48)
        m.ensure_rows(1)
        m.update(trace, loc)
        assert m.decay_n[0] == expect


def test_full_rows_replace_their_weakest_weight():
    m = HebbianMapping(alpha=0.5, alpha_decay=1.0, decay_count="updates", weight_floor=0.0, max_weights=2)
    m.ensure_rows(1)
    T = 3
    trace = (np.zeros((T, 1), np.int64), np.ones((T, 1)), np.ones(T, np.int64))
    loc = (np.array([[0], [1], [2]], np.int64), np.ones((T, 1)), np.ones(T, np.int64))
    m.update(trace, loc)
    # after 0, 1: w = [.25, .5]; at 2 both decay to [.125, .25] and .5 replaces the .125
    assert np.allclose(m.dense(3), [[0.0, 0.25, 0.5]])


def test_csc_view_equals_dense(small_model):
    for name, m in small_model.mappings.items():
        n_l = small_model.location_nets[name].n_nodes
        W = m.dense(n_l)
        indptr, p_idx, w = m.by_location(n_l)
        assert indptr[-1] == m.nnz == np.count_nonzero(W)
        for l in range(n_l):
            ps, ws = p_idx[indptr[l]:indptr[l + 1]], w[indptr[l]:indptr[l + 1]]
            assert np.array_equal(W[ps, l], ws)
            assert set(ps.tolist()) == set(np.flatnonzero(W[:, l]).tolist())
            assert np.all(np.diff(ws) <= 0)                   # strongest first


def test_mapping_arrays_roundtrip_and_validation(small_model):
    m = small_model.mapping
    n_l = small_model.location_net.n_nodes
    arrays = m.to_arrays()
    p = small_model.params
    m2 = HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor, p.max_weights)
    m2.set_arrays(arrays, n_l)
    assert np.array_equal(m2.dense(n_l), m.dense(n_l))
    assert set(arrays) == {"indptr", "loc", "w", "decay_n"} and arrays["w"].size == m.nnz
    bad_w = arrays["w"].copy()
    bad_w[0] = 1.5
    bad_l = arrays["loc"].copy()
    bad_l[0] = n_l
    bad_ptr = arrays["indptr"].copy()
    bad_ptr[1] = p.max_weights + 1
    for bad in [{**arrays, "w": bad_w}, {**arrays, "loc": bad_l}, {**arrays, "indptr": bad_ptr},
                {**arrays, "w": arrays["w"][:3]}, {**arrays, "indptr": arrays["indptr"][::-1]}]:
        with pytest.raises(SurereachError):
            HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor,
                           p.max_weights).set_arrays(bad, n_l)


def slot_arrays(m):
    """A mapping as format versions 1 and 2 stored it: max_weights slots per posture node."""
    n, K = m.n_posture, m.max_weights
    slot_l, slot_w = np.full((n, K), -1, np.int32), np.zeros((n, K))
    rows, locs, weights = m.rows()
    k = np.arange(rows.size) - np.repeat(np.cumsum(m.n_used[:n]) - m.n_used[:n], m.n_used[:n])
    slot_l[rows, k], slot_w[rows, k] = locs, weights
    return {"slot_l": slot_l, "slot_w": slot_w, "n_used": m.n_used[:n].copy(), "decay_n": m.decay_n[:n].copy()}


def test_mapping_reads_the_fixed_width_slots_of_format_2_and_learns_on(small_model, rng):
    m = small_model.mapping
    n_l = small_model.location_net.n_nodes
    p = small_model.params
    old = HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor, p.max_weights)
    old.set_arrays(slot_arrays(m), n_l)
    assert np.array_equal(old.dense(n_l), m.dense(n_l))
    for k, v in m.to_arrays().items():
        assert np.array_equal(old.to_arrays()[k], v), k
    # both learn on alike, though the loaded rows start with no room to spare
    T, n_p = 300, m.n_posture
    trace = (rng.integers(0, n_p, (T, 3)), rng.uniform(0.05, 1, (T, 3)), np.full(T, 3))
    loc = (rng.integers(0, n_l, (T, 2)), np.ones((T, 2)), np.full(T, 2))
    copy = HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor, p.max_weights)
    copy.set_arrays(m.to_arrays(), n_l)
    for mp in (old, copy):
        mp.update(tuple(a.copy() for a in trace), tuple(a.copy() for a in loc))
    assert np.array_equal(old.dense(n_l), copy.dense(n_l)) and old.nnz > m.nnz
    bad = slot_arrays(m)
    bad["slot_w"] = bad["slot_w"][:, :3]
    with pytest.raises(SurereachError, match="inconsistent"):
        HebbianMapping(p.alpha, p.alpha_decay, p.decay_count, p.weight_floor, p.max_weights).set_arrays(bad, n_l)


# -- the mappings of learned models ----------------------------------------------------


@st.composite
def learning_params(draw):
    return LearningParams(
        alpha=draw(st.floats(0.01, 1.0)), lam=draw(st.floats(0.1, 1.0)),
        alpha_decay=draw(st.floats(0.5, 1.0)), decay_count=draw(st.sampled_from(["trace", "updates"])),
        location_activity=draw(st.sampled_from(["winner", "trace"])),
        trace_cutoff=draw(st.floats(1e-3, 0.5)), weight_floor=draw(st.sampled_from([0.0, 1e-4, 1e-2])),
        max_weights=draw(st.integers(1, 64)), theta_l=draw(st.floats(0.1, 0.5)))


@given(learning_params(), st.integers(0, 1000))
def test_learned_weights_stay_in_unit_interval(params, seed):
    model = BodyModel(PlanarArm(), params, seed).learn_more(1500)
    n_p = model.posture_net.n_nodes
    for name, m in model.mappings.items():
        W = m.dense(model.location_nets[name].n_nodes)
        assert W.shape[0] == n_p
        assert np.all(W >= 0.0) and np.all(W <= 1.0)
        assert np.all(W.sum(axis=1) <= 1.0 + 1e-12)
        assert np.all(m.n_used[:n_p] <= params.max_weights)
        if params.weight_floor == 0.0:
            assert m.nnz > 0


def test_mapping_links_postures_to_their_hand_locations(model_20k):
    """The strongest location of a posture node lies near that node's hand position."""
    m, arm = model_20k, model_20k.arm
    W = m.mapping.dense(m.location_net.n_nodes)
    has = W.max(axis=1) > 0
    best = np.argmax(W[has], axis=1)
    hand = arm.hand(m.posture_net.nodes[has])
    d = np.linalg.norm(m.location_net.nodes[best] - hand, axis=1)
    assert has.mean() > 0.95
    assert np.median(d) < 2 * m.params.theta_l
    # against chance: the same distances to a random location node are far larger
    rnd = np.random.default_rng(0).integers(0, m.location_net.n_nodes, best.size)
    assert np.median(np.linalg.norm(m.location_net.nodes[rnd] - hand, axis=1)) > 3 * np.median(d)


@pytest.mark.parametrize("recovery", [0.0, 0.5])
def test_a_failed_prediction_lets_an_old_association_give_way(recovery):
    """Posture node 0 long with location 0 (its rate decelerated to ~0.1%), then with location 1:
    with recovery the row follows within a few steps; without, it keeps the old body."""
    m = HebbianMapping(alpha=0.15, alpha_decay=0.99, decay_count="trace", weight_floor=1e-3, max_weights=48,
                       recovery=recovery)
    m.ensure_rows(2)
    T = 500
    one = lambda l, n: (np.full((n, 1), l, np.int64), np.ones((n, 1)), np.ones(n, np.int64))
    m.update(one(0, T), one(0, T), np.zeros(T, np.int64))
    assert m.decay_n[0] == T and m.dense(2)[0, 0] > 0.99
    m.update(one(0, 20), one(1, 20), np.zeros(20, np.int64))
    w = m.dense(2)[0]
    if recovery:
        assert w[1] > 0.6 and w[0] < 0.4 and m.decay_n[0] == 20     # it restarted at the change
    else:
        assert w[1] < 0.05 and w[0] > 0.95 and m.decay_n[0] == T + 20
    with pytest.raises(SurereachError, match="posture winner"):
        HebbianMapping(0.15, 0.99, "trace", 1e-3, 48, recovery=0.5).update(one(0, 3), one(0, 3))
