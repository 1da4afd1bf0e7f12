"""planning.py: goal activation (Eq. 1, Table 1 modes), propagation (Eq. 2), the planning
graph and obstacle inhibition, each against a slow, obviously correct NumPy twin."""

from __future__ import annotations

import functools
import inspect

import numpy as np
import pytest
from hypothesis import assume, given, settings
from hypothesis import strategies as st

import surereach as sr
from surereach.arms import obstacles_array
from surereach.arms.kinematics import arm_hits
from surereach.evaluation import FIG3_OBSTACLES
from surereach.planning import (MODE_CODES, PlanningGraph, activate_location, heap_pop, heap_push, obstacle_inhibition,
                                propagate)
from surereach.validation import check_target

# --------------------------------------------------------------------------------------
# twins
# --------------------------------------------------------------------------------------


def propagate_twin(a_ext, inhibited, edges, gamma):
    """Eq. 2 by synchronous sweeps until nothing changes:
    a_p = max(a_ext_p, gamma * max over out-neighbours q of a_q); inhibited nodes are 0
    and pass nothing on (edges: (m, 2) array of directed edges p -> q)."""
    a_ext = np.asarray(a_ext, float)
    inhibited = np.asarray(inhibited, bool)
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    n = a_ext.size
    act = np.where(inhibited, 0.0, a_ext)
    for _ in range(10 * n + 10):
        best = np.zeros(n)
        if edges.shape[0]:
            np.maximum.at(best, edges[:, 0], act[edges[:, 1]])
        new = np.where(inhibited, 0.0, np.maximum(a_ext, gamma * best))
        if np.array_equal(new, act):
            return act
        act = new
    raise AssertionError("the sweeps did not converge")


def in_csr(n, edges):
    """The sources of the edges into each node (the arrays propagate reads)."""
    edges = np.asarray(edges, np.int64).reshape(-1, 2)
    order = np.lexsort((edges[:, 0], edges[:, 1]))
    in_src = np.ascontiguousarray(edges[order, 0], dtype=np.int64)
    in_indptr = np.zeros(n + 1, np.int64)
    np.cumsum(np.bincount(edges[:, 1], minlength=n), out=in_indptr[1:])
    return in_indptr, in_src


def run_propagate(a_ext, inhibited, edges, gamma):
    n = len(a_ext)
    in_indptr, in_src = in_csr(n, edges)
    act = np.full(n, -7.0)        # garbage on entry: propagate must overwrite every entry
    propagate(np.asarray(a_ext, np.float64), np.asarray(inhibited, np.bool_), in_indptr, in_src,
              float(gamma), act)
    return act


def activate_twin(wcol, mode, tau, xi):
    """Eq. 1 / Table 1 from a dense weight column (0 = no stored weight):
    STD every node with w >= tau (none: the strongest alone, a fallback), 1ACT the
    strongest only, ALLACT every node keeping a weight. Returns (a_ext, fallback)."""
    wcol = np.asarray(wcol, float)
    a = np.zeros(wcol.size)
    nz = np.flatnonzero(wcol > 0)
    if nz.size == 0:
        return a, True
    strongest = nz[np.argmax(wcol[nz])]       # ties: the lowest posture node index
    if mode == "1ACT":
        sel, fallback = np.array([strongest]), False
    elif mode == "ALLACT":
        sel, fallback = nz, False
    else:
        sel = nz[wcol[nz] >= tau]
        fallback = sel.size == 0
        if fallback:
            sel = np.array([strongest])
    a[sel] = wcol[sel] * xi + 1.0
    return a, fallback


def column_arrays(wcol):
    """A dense column as the (posture nodes, weights) arrays of a CSC column, strongest
    first, ties by node index."""
    wcol = np.asarray(wcol, float)
    nz = np.flatnonzero(wcol > 0)
    order = np.lexsort((nz, -wcol[nz]))
    return np.ascontiguousarray(nz[order], np.int64), np.ascontiguousarray(wcol[nz][order], np.float64)


def run_activate(col_p, col_w, n, mode, tau, xi):
    a = np.zeros(n)
    fb = activate_location(col_p, col_w, MODE_CODES[mode], float(tau), float(xi), a)
    return a, bool(fb)


def rect_distance(X, r):
    """Distance of points X (n, 2) to the closed rectangle r = (x0, y0, x1, y1)."""
    cx = np.clip(X[:, 0], r[0], r[2])
    cy = np.clip(X[:, 1], r[1], r[3])
    return np.hypot(X[:, 0] - cx, X[:, 1] - cy)


def inhibition_twin(model, rects, tau, margin):
    """Posture nodes mapped with w >= tau to a location node (any space) within margin
    of an obstacle, from the dense mapping matrices."""
    n_p = model.posture_net.n_nodes
    inh = np.zeros(n_p, bool)
    for name, net in model.location_nets.items():
        X = np.asarray(net.nodes)
        W = model.mappings[name].dense(net.n_nodes)
        assert W.shape == (n_p, net.n_nodes)
        near = np.zeros(net.n_nodes, bool)
        for r in rects:
            near |= rect_distance(X, r) <= margin
        inh |= np.any(W[:, near] >= tau, axis=1)
    return inh


# --------------------------------------------------------------------------------------
# models
# --------------------------------------------------------------------------------------


@functools.lru_cache(maxsize=None)
def model_20k():
    return sr.learn(steps=20_000, seed=0, progress=False)


@functools.lru_cache(maxsize=None)
def model_2joint():
    return sr.learn(sr.PlanarArm(lengths=(1.0, 0.7)), steps=8_000, seed=3, progress=False)


# --------------------------------------------------------------------------------------
# propagation
# --------------------------------------------------------------------------------------


@st.composite
def graphs(draw, max_nodes=24):
    n = draw(st.integers(1, max_nodes))
    edges = draw(st.lists(st.tuples(st.integers(0, n - 1), st.integers(0, n - 1)), max_size=4 * n))
    edges = np.array(edges, np.int64).reshape(-1, 2)
    inhibited = np.array(draw(st.lists(st.booleans(), min_size=n, max_size=n)), bool)
    return n, edges, inhibited


@given(g=graphs(), data=st.data(), gamma=st.floats(0.01, 0.99))
def test_propagate_equals_sweep_twin_on_random_graphs(g, data, gamma):
    n, edges, inhibited = g
    a_ext = np.array(data.draw(st.lists(st.one_of(st.just(0.0), st.floats(0.0, 3.0)), min_size=n, max_size=n)))
    act = run_propagate(a_ext, inhibited, edges, gamma)
    twin = propagate_twin(a_ext, inhibited, edges, gamma)
    np.testing.assert_allclose(act, twin, rtol=1e-12, atol=0)
    assert np.all(act >= 0)
    assert np.all(act <= a_ext.max() + 1e-15)
    assert np.all(act[inhibited] == 0)
    assert np.all(act[~inhibited] >= a_ext[~inhibited])


@given(g=graphs(), data=st.data(), gamma=st.floats(0.05, 0.95), u=st.floats(0.0, 0.999))
def test_propagated_activity_is_below_external_activity(g, data, gamma, u):
    """Eq. 1 activities lie in [1, 1 + xi]; with xi < 1/gamma - 1 no propagated value
    reaches the smallest external one (the paper: "propagated activity will always be
    smaller than externally induced activity"), so sources keep their own a_ext."""
    n, edges, inhibited = g
    xi = u * (1.0 / gamma - 1.0)                 # u < 1: xi < 1/gamma - 1 by construction
    is_src = np.array(data.draw(st.lists(st.booleans(), min_size=n, max_size=n)))
    assume(is_src.any())
    w = np.array(data.draw(st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n)))
    a_ext = np.where(is_src, w * xi + 1.0, 0.0)
    act = run_propagate(a_ext, inhibited, edges, gamma)
    smallest = a_ext[is_src].min()
    prop = ~is_src & ~inhibited
    assert np.all(act[prop] < smallest)
    np.testing.assert_array_equal(act[is_src & ~inhibited], a_ext[is_src & ~inhibited])
    assert np.all(act[inhibited] == 0)
    np.testing.assert_allclose(act, propagate_twin(a_ext, inhibited, edges, gamma), rtol=1e-12, atol=0)


@given(ops=st.lists(st.one_of(st.none(), st.integers(0, 6).map(float), st.floats(-1e3, 1e3)), max_size=300))
def test_heap_pops_the_largest_key_pushed_so_far(ops):
    """Pushes (a key) and pops (None) in any order against a sorted list: each pop gives
    the largest key still held, with a value pushed with that key (ties in any order)."""
    keys, vals = np.empty(len(ops) + 1), np.empty(len(ops) + 1, np.int64)
    size, held = 0, []
    for t, op in enumerate(ops):
        if op is not None:
            size = heap_push(keys, vals, size, op, t)
            held.append((op, t))
        elif held:
            key, val, size = heap_pop(keys, vals, size)
            top = max(k for k, _ in held)
            assert key == top and (key, val) in held
            held.remove((key, val))
        assert size == len(held)
    while held:
        key, val, size = heap_pop(keys, vals, size)
        assert key == max(k for k, _ in held)
        held.remove((key, val))
    assert size == 0


def test_propagate_chain_is_geometric_and_respects_direction():
    """0 -> 1 -> 2 -> 3, goal at 3: activity gamma**hops flows backwards along the edges,
    never forwards; an inhibited node cuts the chain."""
    edges = np.array([[0, 1], [1, 2], [2, 3]])
    a_ext = np.array([0.0, 0.0, 0.0, 1.3])
    act = run_propagate(a_ext, np.zeros(4, bool), edges, 0.7)
    np.testing.assert_allclose(act, [1.3 * 0.7 ** 3, 1.3 * 0.7 ** 2, 1.3 * 0.7, 1.3])
    act = run_propagate(np.array([1.3, 0.0, 0.0, 0.0]), np.zeros(4, bool), edges, 0.7)
    np.testing.assert_array_equal(act, [1.3, 0.0, 0.0, 0.0])
    act = run_propagate(a_ext, np.array([False, True, False, False]), edges, 0.7)
    np.testing.assert_allclose(act, [0.0, 0.0, 1.3 * 0.7, 1.3])


def test_propagate_on_learned_posture_graph():
    model = model_20k()
    g = model.planning_graph()
    edges = model.posture_net.edges.astype(np.int64)
    rng = np.random.default_rng(7)
    n = g.n_nodes
    for trial in range(4):
        a_ext = np.zeros(n)
        src = rng.choice(n, size=rng.integers(1, 30), replace=False)
        a_ext[src] = 1.0 + 0.3 * rng.random(src.size)
        inhibited = rng.random(n) < (0.0, 0.05, 0.2, 0.5)[trial]
        act = np.zeros(n)
        propagate(a_ext, inhibited, g.arrays.in_indptr, g.arrays.in_src, 0.7, act)
        twin = propagate_twin(a_ext, inhibited, edges, 0.7)
        np.testing.assert_allclose(act, twin, rtol=1e-12, atol=0)
        assert np.all(act[inhibited] == 0)
        if trial == 0:
            assert np.count_nonzero(act) > n // 2     # activity really spreads over the graph
        prop = (a_ext == 0) & ~inhibited
        assert np.all(act[prop] < a_ext[src].min())


# --------------------------------------------------------------------------------------
# goal activation
# --------------------------------------------------------------------------------------


@st.composite
def columns(draw):
    n = draw(st.integers(1, 30))
    w = np.array(draw(st.lists(st.one_of(st.just(0.0), st.floats(1e-3, 1.0), st.sampled_from([0.15, 0.5])),
                               min_size=n, max_size=n)))
    return w


@pytest.mark.parametrize("mode", sorted(MODE_CODES))
@given(w=columns(), data=st.data(), xi=st.floats(0.0, 2.0))
def test_activate_location_equals_twin_on_random_columns(mode, w, data, xi):
    nz = w[w > 0]
    tau = data.draw(st.one_of(st.floats(0.0, 1.0), st.sampled_from(list(nz) or [0.3])))
    col_p, col_w = column_arrays(w)
    a, fb = run_activate(col_p, col_w, w.size, mode, tau, xi)
    twin, twin_fb = activate_twin(w, mode, tau, xi)
    np.testing.assert_array_equal(a, twin)
    assert fb == twin_fb


@pytest.mark.parametrize("mode", sorted(MODE_CODES))
def test_activate_location_empty_column(mode):
    a, fb = run_activate(np.zeros(0, np.int64), np.zeros(0), 5, mode, 0.15, 0.3)
    np.testing.assert_array_equal(a, np.zeros(5))
    assert fb is True


def test_std_falls_back_to_strongest_when_no_weight_reaches_tau():
    w = np.array([0.0, 0.05, 0.12, 0.0, 0.12, 0.02])
    col_p, col_w = column_arrays(w)
    a, fb = run_activate(col_p, col_w, w.size, "STD", 0.15, 0.3)
    assert fb is True
    np.testing.assert_array_equal(np.flatnonzero(a), [2])
    assert a[2] == 0.12 * 0.3 + 1.0
    a, fb = run_activate(col_p, col_w, w.size, "STD", 0.12, 0.3)     # w >= tau is inclusive
    assert fb is False
    np.testing.assert_array_equal(np.flatnonzero(a), [2, 4])


@pytest.mark.parametrize("mode", ["STD", "1ACT", "ALLACT", "NNEM"])
def test_activate_location_equals_twin_on_learned_mapping(mode):
    model = model_20k()
    g = model.planning_graph()
    n_l = model.location_net.n_nodes
    W = model.mappings["hand"].dense(n_l)
    indptr, p_idx, w = g.cols["hand"]
    counts = {"fallback": 0, "sizes": []}
    for tau in (0.15, 0.4):
        for l in range(n_l):
            a_, b_ = indptr[l], indptr[l + 1]
            a, fb = run_activate(p_idx[a_:b_], w[a_:b_], g.n_nodes, mode, tau, 0.3)
            twin, twin_fb = activate_twin(W[:, l], mode, tau, 0.3)
            np.testing.assert_array_equal(a, twin)
            assert fb == twin_fb
            counts["fallback"] += fb
            counts["sizes"].append(np.count_nonzero(a))
    sizes = np.array(counts["sizes"])
    if mode == "1ACT":
        assert np.all(sizes <= 1)
    if mode == "ALLACT":
        assert sizes.mean() > 1.0


def test_mode_sizes_are_ordered_on_learned_mapping():
    """1ACT's goal set is one node, inside STD's, inside ALLACT's (for every location node)."""
    model = model_20k()
    g = model.planning_graph()
    indptr, p_idx, w = g.cols["hand"]
    for l in range(model.location_net.n_nodes):
        sl = slice(indptr[l], indptr[l + 1])
        sets = {m: set(np.flatnonzero(run_activate(p_idx[sl], w[sl], g.n_nodes, m, 0.15, 0.3)[0]))
                for m in ("1ACT", "STD", "ALLACT")}
        assert sets["1ACT"] <= sets["STD"] <= sets["ALLACT"]


def test_mode_codes_cover_every_mode():
    assert set(MODE_CODES) == set(sr.MODES)
    assert MODE_CODES["NNEM"] == MODE_CODES["STD"]
    assert len({MODE_CODES[m] for m in ("STD", "1ACT", "ALLACT")}) == 3


# --------------------------------------------------------------------------------------
# planning graph
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("which", ["3joint", "2joint"])
def test_planning_graph_csr_matches_edges(which):
    model = model_20k() if which == "3joint" else model_2joint()
    g = PlanningGraph(model)
    net = model.posture_net
    E = net.edges.astype(np.int64)
    codes = np.asarray(net.motor_codes)
    n = net.n_nodes
    assert g.n_nodes == n
    assert E.shape[0] > n                     # a connected-looking graph, not a trivial one
    index = {(int(u), int(v)): k for k, (u, v) in enumerate(E)}
    assert len(index) == E.shape[0]           # TGNG edges are unique
    for arr in (g.arrays.out_indptr, g.arrays.in_indptr):
        assert arr[0] == 0 and arr[-1] == E.shape[0] and np.all(np.diff(arr) >= 0)
    assert g.arrays.out_dst.shape == g.arrays.in_src.shape == (E.shape[0],)
    assert g.arrays.out_code.shape == codes.shape and g.arrays.out_len.shape == (E.shape[0],)
    for v in range(n):
        sl = slice(g.arrays.out_indptr[v], g.arrays.out_indptr[v + 1])
        dst = g.arrays.out_dst[sl]
        np.testing.assert_array_equal(dst, np.sort(E[E[:, 0] == v, 1]))
        np.testing.assert_array_equal(dst, net.neighbours(v))
        for k, q in zip(range(sl.start, sl.stop), dst):
            e = index[(v, int(q))]
            np.testing.assert_array_equal(g.arrays.out_code[k], codes[e])
            np.testing.assert_allclose(g.arrays.out_len[k], np.linalg.norm(net.nodes[q] - net.nodes[v]), rtol=1e-12)
        src = g.arrays.in_src[g.arrays.in_indptr[v]:g.arrays.in_indptr[v + 1]]
        np.testing.assert_array_equal(src, np.sort(E[E[:, 1] == v, 0]))


def test_planning_graph_columns_match_dense_mapping():
    model = model_20k()
    g = model.planning_graph()
    assert set(g.cols) == set(model.location_nets)
    for name, net in model.location_nets.items():
        n_l = net.n_nodes
        W = model.mappings[name].dense(n_l)
        indptr, p_idx, w = g.cols[name]
        assert indptr.shape == (n_l + 1,) and indptr[-1] == p_idx.size == w.size
        l_of = np.repeat(np.arange(n_l), np.diff(indptr))
        W2 = np.zeros_like(W)
        W2[p_idx, l_of] = w
        np.testing.assert_array_equal(W2, W)
        assert np.count_nonzero(W) == w.size
        for l in range(n_l):
            ws = w[indptr[l]:indptr[l + 1]]
            assert np.all(np.diff(ws) <= 0)   # strongest first
        assert np.all((w > 0) & (w <= 1))


def test_planning_graph_cache_follows_learning():
    model = sr.learn(steps=3_000, seed=5, progress=False)
    g1 = model.planning_graph()
    assert model.planning_graph() is g1
    model.learn_more(3_000)
    g2 = model.planning_graph()
    assert g2 is not g1
    assert g2.n_nodes == model.posture_net.n_nodes
    assert g2.arrays.out_indptr[-1] == model.posture_net.n_edges


# --------------------------------------------------------------------------------------
# obstacle inhibition
# --------------------------------------------------------------------------------------



def _has_rules():
    return "rule" in inspect.signature(obstacle_inhibition).parameters


def inhibit(model, g, rects, tau, margin, rule="points"):
    """obstacle_inhibition under the paper's rule ("points": location nodes near an
    obstacle and the postures mapped to them), whatever the default rule is."""
    if _has_rules():
        return obstacle_inhibition(model, g, rects, tau, margin, rule)
    assert rule == "points"
    return obstacle_inhibition(model, g, rects, tau, margin)


def predicted_arm_twin(model):
    """Each posture node's arm as the mapping predicts it: per location space the node of
    its strongest weight (dense argmax), and whether every space has a weight."""
    n_p = model.posture_net.n_nodes
    names = model.arm.point_names
    pts = np.zeros((n_p, len(names), 2))
    known = np.ones(n_p, bool)
    for s, name in enumerate(names):
        net = model.location_nets[name]
        W = model.mappings[name].dense(net.n_nodes)
        known &= (W > 0).any(axis=1)
        pts[:, s] = np.asarray(net.nodes)[np.argmax(W, axis=1)]
    return pts, known


@settings(max_examples=40)
@given(cx=st.floats(-2.2, 2.2), cy=st.floats(-2.2, 2.2), wx=st.floats(0.02, 0.8), wy=st.floats(0.02, 0.8),
       second=st.booleans(), tau=st.floats(0.01, 0.6), margin=st.floats(0.0, 0.4))
def test_obstacle_inhibition_equals_twin(cx, cy, wx, wy, second, tau, margin):
    model = model_20k()
    g = model.planning_graph()
    rects = [(cx - wx / 2, cy - wy / 2, cx + wx / 2, cy + wy / 2)]
    if second:
        rects.append((-cy - wy / 2, cx - wx / 2, -cy + wy / 2, cx + wx / 2))
    inh = inhibit(model, g, rects, tau, margin)
    assert inh.dtype == np.bool_ and inh.shape == (g.n_nodes,)
    np.testing.assert_array_equal(inh, inhibition_twin(model, rects, tau, margin))


@settings(max_examples=25)
@given(cx=st.floats(-2.2, 2.2), cy=st.floats(-2.2, 2.2), size=st.floats(0.05, 0.8),
       tau=st.floats(0.01, 0.6), margin=st.floats(0.0, 0.4))
def test_segment_rule_adds_the_predicted_arms_that_meet_an_obstacle(cx, cy, size, tau, margin):
    """rule="segments": the "points" postures plus every posture node whose predicted arm
    (strongest location node per space, joined from the base) meets an obstacle grown by
    the margin (as the implementation grows it: a rectangle, not rounded corners)."""
    if not _has_rules():
        pytest.skip("obstacle_inhibition has no rule parameter")
    model = model_20k()
    g = model.planning_graph()
    rect = (cx - size / 2, cy - size / 2, cx + size / 2, cy + size / 2)
    seg = inhibit(model, g, [rect], tau, margin, "segments")
    pts_rule = inhibition_twin(model, [rect], tau, margin)
    pts, known = predicted_arm_twin(model)
    grown = obstacles_array([rect]) + np.array([-margin, -margin, margin, margin])
    hits = np.array([known[p] and bool(arm_hits(pts[p], np.zeros(2), grown)) for p in range(len(pts))])
    np.testing.assert_array_equal(seg, pts_rule | hits)


def test_obstacle_inhibition_fig3_and_edge_cases():
    model = model_20k()
    g = model.planning_graph()
    assert not inhibit(model, g, [], 0.15, 0.1).any()
    inh = inhibit(model, g, FIG3_OBSTACLES, 0.15, 0.1)
    np.testing.assert_array_equal(inh, inhibition_twin(model, FIG3_OBSTACLES, 0.15, 0.1))
    assert 0 < inh.sum() < g.n_nodes
    # Obstacle objects and tuples are the same; a larger margin inhibits a superset
    objs = [sr.Obstacle(*r) for r in FIG3_OBSTACLES]
    np.testing.assert_array_equal(inhibit(model, g, objs, 0.15, 0.1), inh)
    wide = inhibit(model, g, FIG3_OBSTACLES, 0.15, 0.3)
    assert np.all(wide[inh]) and wide.sum() > inh.sum()
    # a higher tau inhibits a subset
    strict = inhibit(model, g, FIG3_OBSTACLES, 0.4, 0.1)
    assert np.all(inh[strict]) and strict.sum() < inh.sum()
    # an obstacle far outside the reach of the arm inhibits nothing
    assert not inhibit(model, g, [(10.0, 10.0, 11.0, 11.0)], 0.15, 0.1).any()
    with pytest.raises(sr.SurereachError, match="degenerate"):
        inhibit(model, g, [(0.5, 0.5, 0.2, 0.9)], 0.15, 0.1)
    if _has_rules():
        seg = inhibit(model, g, FIG3_OBSTACLES, 0.15, 0.1, "segments")
        assert np.all(seg[inh])
        assert not inhibit(model, g, [(10.0, 10.0, 11.0, 11.0)], 0.15, 0.1, "segments").any()


def test_check_target():
    arm = sr.PlanarArm()
    np.testing.assert_array_equal(check_target(arm.reach, [arm.reach, 0.0]), [arm.reach, 0.0])
    for bad, msg in [([arm.reach + 0.1, 0.0], "outside the workspace"), ([np.nan, 0.0], "finite"),
                     ([0.0, np.inf], "finite"), ([1.0, 0.0, 0.0], "two numbers"), ("ab", "two numbers")]:
        with pytest.raises(sr.SurereachError, match=msg):
            check_target(arm.reach, bad)


def test_the_planners_mode_is_a_plain_int_so_the_loops_dispatch_fast():
    """An enum member among a kernel's arguments sends Numba's dispatcher down its slow path
    (measured: run_trials' dispatch 98 us a call with the enum, 13 us without)."""
    from surereach.control import prepare
    m = sr.learn(steps=3000, seed=0, progress=False)
    for mode in sr.MODES:
        assert type(prepare(m, mode).planner.activation) is int
    assert all(type(v) is int for v in MODE_CODES.values())
