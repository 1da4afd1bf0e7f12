"""Time Growing Neural Gas: the kernel against its brute-force twin, growth, grid search."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import reference as ref
from surereach import TGNG, LearningParams, PlanarArm, SurereachError
from surereach.exploration.random import Babbler
from surereach.nearest import LEAF_SIZE, TREE_MIN_DIM, index_nearest_walk, new_walk


def babbling_data(n_joints=3, steps=3000, seed=0):
    arm = PlanarArm([1.0, 0.8, 0.6, 0.5, 0.4, 0.3, 0.2][:n_joints], (-3.0, 3.0), 0.1, 0.005)
    P, C = Babbler(arm, LearningParams(babble_amplitude=0.1, babble_redraw=0.2), seed).run(steps)
    return arm, P, C


def assert_same_network(net: TGNG, r, winners=None, ref_winners=None):
    assert np.array_equal(net.nodes, r.nodes)
    assert np.array_equal(net.edges, r.edges)
    assert np.array_equal(net.motor_codes, r.motor_codes)
    assert np.array_equal(net.edge_counts, r.edge_counts)
    if winners is not None:
        assert np.array_equal(winners, ref_winners)


# -- the kernel against the reference --------------------------------------------------


@pytest.mark.parametrize("theta,eps,min_nodes", [(0.4, 0.075, 150), (0.25, 0.2, 250), (0.3, 0.0, 300),
                                                 (0.15, 1.0, 10)])
def test_posture_network_equals_reference(theta, eps, min_nodes):
    arm, P, C = babbling_data(3, 3000, seed=1)
    net = TGNG(3, theta, eps, arm.joint_limits, 3, capacity=16)     # small: forces growth
    w = net.partial_fit(P, C)
    r = ref.tgng_fit(P, C, theta, eps)
    assert net.n_nodes > min_nodes
    assert_same_network(net, r["net"], w, r["winners"])


def test_eps_one_drags_a_single_node_along_a_slow_walk():
    # each babbling step is shorter than theta, so the winner jumps to every input
    arm, P, C = babbling_data(3, 500, seed=1)
    net = TGNG(3, 0.6, 1.0, arm.joint_limits, 3)
    assert set(net.partial_fit(P, C).tolist()) == {0}
    assert np.array_equal(net.nodes, P[-1:]) and net.n_edges == 0


def test_location_network_equals_reference():
    arm, P, C = babbling_data(3, 3000, seed=2)
    H = arm.hand(P)
    box = [(-arm.reach, arm.reach)] * 2
    net = TGNG(2, 0.2, 0.2, box, 3, capacity=16)
    w = net.partial_fit(H, C)
    r = ref.tgng_fit(H, C, 0.2, 0.2)
    assert net.n_nodes > 30
    assert_same_network(net, r["net"], w, r["winners"])


@pytest.mark.parametrize("n_joints,theta", [(1, 0.05), (5, 0.4), (7, 0.6)])
def test_other_dimensions_equal_reference(n_joints, theta):
    arm, P, C = babbling_data(n_joints, 2000, seed=3)
    net = TGNG(n_joints, theta, 0.1, arm.joint_limits, n_joints)
    w = net.partial_fit(P, C)
    r = ref.tgng_fit(P, C, theta, 0.1)
    assert_same_network(net, r["net"], w, r["winners"])


def test_many_nodes_in_five_dimensions_equal_reference():
    # A tiny threshold in 5 dimensions: thousands of nodes, a deep box tree.
    rng = np.random.default_rng(0)
    X = np.clip(np.cumsum(rng.normal(0, 0.03, (2500, 5)), axis=0), -1, 1)
    net = TGNG(5, 0.02, 0.3, [(-1, 1)] * 5, 2)
    M = rng.normal(size=(2500, 2))
    w = net.partial_fit(X, M)
    r = ref.tgng_fit(X, M, 0.02, 0.3)
    assert_same_network(net, r["net"], w, r["winners"])


@pytest.mark.parametrize("n_joints", [3, 7])
def test_chunked_fit_equals_whole_fit(n_joints):
    # capacity 16: nodes, edges and (7 joints) the box tree grow many times on the way
    arm, P, C = babbling_data(n_joints, 3000, seed=4)
    theta = 0.4 * math.sqrt(n_joints / 3)
    whole = TGNG(n_joints, theta, 0.075, arm.joint_limits, n_joints)
    w_whole = whole.partial_fit(P, C)
    parts = TGNG(n_joints, theta, 0.075, arm.joint_limits, n_joints, capacity=16)
    w_parts = np.concatenate([parts.partial_fit(P[a:b], C[a:b]) for a, b in
                              [(0, 1), (1, 700), (700, 701), (701, 3000)]])
    assert whole.n_nodes > 100
    assert np.array_equal(w_whole, w_parts)
    for k, v in whole.to_arrays().items():
        assert np.array_equal(v, parts.to_arrays()[k]), k


def test_reset_succession_starts_no_edge():
    net = TGNG(1, 0.5, 0.0, [(0, 10)], 1)
    net.partial_fit([[1.0], [2.0]])
    assert net.edges.tolist() == [[0, 1]]
    net.reset_succession()
    net.partial_fit([[3.0]])
    assert net.n_nodes == 3 and net.edges.tolist() == [[0, 1]]
    net.partial_fit([[4.0]])
    assert net.edges.tolist() == [[0, 1], [2, 3]]


def test_hand_made_sequence():
    net = TGNG(1, 1.0, 0.5, [(-10, 10)], 1)
    w = net.partial_fit([[0.0], [0.5], [3.0], [0.25], [3.0], [0.0]],
                        [[9.0], [1.0], [2.0], [3.0], [4.0], [5.0]])
    # 0 -> node 0; 0.5 within theta: node 0 moves to 0.25; 3.0 -> node 1; 0.25 -> node 0
    # (stays at 0.25); 3.0 -> node 1; 0.0 -> node 0 moves to 0.125
    assert w.tolist() == [0, 0, 1, 0, 1, 0]
    assert net.nodes.ravel().tolist() == [0.125, 3.0]
    assert net.edges.tolist() == [[0, 1], [1, 0]]
    assert net.edge_counts.tolist() == [2, 2]
    assert net.motor_codes.ravel().tolist() == [3.0, 4.0]   # mean of (2, 4) and of (3, 5)
    assert net.edge_lengths.tolist() == [2.875, 2.875]
    assert net.neighbours(0).tolist() == [1] and net.neighbours(1).tolist() == [0]


def test_exactly_theta_away_is_not_a_new_node():
    net = TGNG(1, 0.5, 0.0, [(0, 4)], 1)
    net.partial_fit([[1.0], [1.5]])
    assert net.n_nodes == 1
    net.partial_fit([[2.0000001]])
    assert net.n_nodes == 2


# -- properties ------------------------------------------------------------------------


@st.composite
def input_sequences(draw):
    dim = draw(st.integers(1, 5))
    theta = draw(st.floats(0.05, 1.0))
    eps = draw(st.sampled_from([0.0, 0.075, 0.2, 0.5, 1.0]))
    seed = draw(st.integers(0, 2**32 - 1))
    kind = draw(st.sampled_from(["walk", "uniform", "few"]))
    rng = np.random.default_rng(seed)
    T = 150
    if kind == "walk":
        X = np.clip(np.cumsum(rng.normal(0, theta / 2, (T, dim)), axis=0), -1, 1)
    elif kind == "uniform":
        X = rng.uniform(-1, 1, (T, dim))
    else:                                    # repeated points: exact ties and zero distances
        X = rng.uniform(-1, 1, (5, dim))[rng.integers(0, 5, T)]
    return dim, theta, eps, X, rng.normal(size=(T, 2))


@given(input_sequences())
def test_growth_rule_replayed_one_input_at_a_time(case):
    """A node is inserted at x iff every node existing then is farther than theta;
    otherwise the nearest node wins and moves toward x by eps; motor codes are means."""
    dim, theta, eps, X, M = case
    net = TGNG(dim, theta, eps, [(-1, 1)] * dim, 2, capacity=16)
    seen: dict[tuple[int, int], list] = {}
    prev = -1
    for x, m in zip(X, M):
        before = net.nodes.copy()
        (w,) = net.partial_fit(x[None], m[None])
        if len(before) == 0 or np.min(np.linalg.norm(before - x, axis=1)) > theta:
            assert net.n_nodes == len(before) + 1 and w == len(before)
            assert np.array_equal(net.nodes[w], x)
        else:
            assert net.n_nodes == len(before)
            j, _ = ref.nearest(before, x)
            assert w == j
            assert np.allclose(net.nodes[w], before[w] + eps * (x - before[w]), rtol=0, atol=1e-15)
            moved = np.ones(len(before), bool)
            moved[w] = False
            assert np.array_equal(net.nodes[moved], before[moved])
        if prev >= 0 and prev != w:
            seen.setdefault((prev, int(w)), []).append(m)
        prev = int(w)
    edges = [tuple(e) for e in net.edges.tolist()]
    assert sorted(edges) == sorted(seen)
    for e, code, count in zip(edges, net.motor_codes, net.edge_counts):
        assert count == len(seen[e])
        assert np.allclose(code, np.mean(seen[e], axis=0), atol=1e-12)


@given(input_sequences())
def test_inserted_nodes_are_farther_than_theta_from_older_nodes(case):
    dim, theta, eps, X, M = case
    r = ref.RefTGNG(dim, theta, eps, 2)
    r.fit(X, M)
    net = TGNG(dim, theta, eps, [(-1, 1)] * dim, 2)
    net.partial_fit(X, M)
    assert net.n_nodes == len(r.nodes) == len(r.insertions)
    assert np.array_equal(net.nodes, r.nodes)
    one = TGNG(dim, theta, eps, [(-1, 1)] * dim, 2)          # the same inputs one at a time
    for x, m in zip(X, M):
        before = one.nodes.copy()
        one.partial_fit(x[None], m[None])
        if one.n_nodes > len(before) and len(before):
            assert np.min(np.linalg.norm(before - x, axis=1)) > theta
        elif len(before):
            assert np.min(np.linalg.norm(before - x, axis=1)) <= theta


@st.composite
def point_sets(draw):
    dim = draw(st.integers(1, 10))
    theta = draw(st.floats(0.3 if dim >= 4 else 0.05, 1.5))
    seed = draw(st.integers(0, 2**32 - 1))
    n = draw(st.integers(1, 60 if dim < TREE_MIN_DIM else 400))
    rng = np.random.default_rng(seed)
    lo = rng.uniform(-2, 0, dim)
    hi = lo + rng.uniform(0.5, 3, dim)
    N = rng.uniform(lo, hi, (n, dim))
    if draw(st.booleans()):                       # clustered in a corner of the box
        N = lo + (N - lo) * 0.2
    if n > 2 and draw(st.booleans()):             # duplicate nodes: ties go to the lower index
        N[rng.integers(0, n, n // 3)] = N[rng.integers(0, n)]
    return dim, theta, np.column_stack([lo, hi]), N, rng


@given(point_sets())
def test_nearest_equals_brute_force(case):
    """Grid (up to 3 dimensions) and box tree (4 to 10) alike."""
    dim, theta, bounds, N, rng = case
    net = TGNG.from_arrays({"nodes": N, "src": np.zeros(0, int), "dst": np.zeros(0, int),
                            "code": np.zeros((0, 1)), "count": np.zeros(0, int), "prev": np.array(-1)},
                           dim, theta, 0.1, bounds, 1)
    lo, hi = bounds[:, 0], bounds[:, 1]
    span = hi - lo
    Q = np.vstack([
        rng.uniform(lo, hi, (20, dim)),                       # inside the box
        rng.uniform(lo - 3 * span, hi + 3 * span, (20, dim)),  # mostly outside it
        N[rng.integers(0, len(N), 5)],                        # on nodes
        net._lo + net._cell * rng.integers(0, 4, (5, dim)),   # on grid lines
    ])
    idx, dist = net.nearest(Q)
    for q, i, d in zip(Q, idx, dist):
        j, d2 = ref.nearest(N, q)
        assert i == j
        assert d == math.sqrt(d2)


@given(point_sets(), st.integers(1, 40))
def test_k_nearest_equals_brute_force(case, k):
    """Each node's k nearest other nodes, nearest first, ties to the lower index: box tree and
    grid-indexed networks alike."""
    dim, theta, bounds, N, _ = case
    if len(N) < 2:
        return
    k = min(k, len(N) - 1)
    net = TGNG.from_arrays({"nodes": N, "src": np.zeros(0, int), "dst": np.zeros(0, int),
                            "code": np.zeros((0, 1)), "count": np.zeros(0, int), "prev": np.array(-1)},
                           dim, theta, 0.1, bounds, 1)
    got = net.k_nearest(k)
    d2 = ((N[:, None, :] - N[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    want = np.lexsort((np.broadcast_to(np.arange(len(N)), d2.shape), d2), axis=1)[:, :k]
    np.testing.assert_array_equal(got, want)
    with pytest.raises(SurereachError, match="k must lie in"):
        net.k_nearest(len(N))


@nb.njit(cache=False)
def _walk_queries(X, index, walk, h=-1):
    out = np.empty(X.shape[0], np.int64)
    d2 = np.empty(X.shape[0])
    for t in range(X.shape[0]):
        h, d2[t] = index_nearest_walk(X[t], index, h, walk)
        out[t] = h
    return out, d2


@given(point_sets(), st.floats(0.01, 2.0), st.floats(0.005, 1.5))
def test_walk_nearest_equals_brute_force(case, skin, step):
    """Along a walk (steps of about `step` theta, some jumps), the walk list's answers are
    the brute-force scan's, ties to the lower index, for any skin."""
    dim, theta, bounds, N, rng = case
    net = TGNG.from_arrays({"nodes": N, "src": np.zeros(0, int), "dst": np.zeros(0, int),
                            "code": np.zeros((0, 1)), "count": np.zeros(0, int), "prev": np.array(-1)},
                           dim, theta, 0.1, bounds, 1)
    lo, hi = bounds[:, 0], bounds[:, 1]
    moves = rng.normal(0, step * theta / math.sqrt(dim), (80, dim))
    Q = np.clip(lo + rng.uniform(0, 1, dim) * (hi - lo) + np.cumsum(moves, axis=0), lo - 1, hi + 1)
    Q[rng.integers(0, 80, 8)] = rng.uniform(lo, hi, (8, dim))        # jumps: the hint far from the query
    Q[rng.integers(0, 80, 4)] = N[rng.integers(0, len(N), 4)]       # onto nodes (ties among duplicates)
    idx, d2 = _walk_queries(Q, net.node_index(), new_walk(dim, skin * theta))
    for q, i, d in zip(Q, idx, d2):
        j, dj = ref.nearest(N, q)
        assert i == j and d == dj


def test_walk_list_answers_most_steps_of_a_7_joint_walk():
    """The list is what makes a walk cheap: along a slow walk most queries must be answered
    from it (a list is held, and its anchor stays: it was not remade), each exactly."""
    rng = np.random.default_rng(4)
    N = rng.uniform(-2, 2, (3000, 7))
    net = TGNG.from_arrays({"nodes": N, "src": np.zeros(0, int), "dst": np.zeros(0, int),
                            "code": np.zeros((0, 1)), "count": np.zeros(0, int), "prev": np.array(-1)},
                           7, 0.6, 0.1, [(-2, 2)] * 7, 1)
    walk = new_walk(7, 0.3)
    Q = np.cumsum(rng.normal(0, 0.02, (400, 7)), axis=0)
    from_list, h = 0, -1
    for q in Q:
        before = walk.anchor.copy()
        i, _ = _walk_queries(q[None], net.node_index(), walk, h)
        from_list += walk.meta[2] > 0 and np.array_equal(before, walk.anchor)
        h = i[0]
        assert h == ref.nearest(N, q)[0]
    assert from_list > 3 * len(Q) // 4


def check_box_tree(net):
    """Every node is in exactly one leaf, its coordinates copied there exactly, inside the
    box of that leaf and of each tree node above it; inner tree nodes hold no nodes; the
    recorded depth is the deepest leaf's."""
    tree, nodes = net._tree, net.nodes
    size = int(tree.size[0])
    seen = np.zeros(net.n_nodes, int)
    deepest = 0
    for t in range(size):
        if tree.child[t] >= 0:
            assert tree.count[t] == 0
            for c in (tree.child[t], tree.child[t] + 1):
                assert tree.parent[c] == t
            continue
        assert 0 <= tree.count[t] <= LEAF_SIZE
        depth, a = 0, t
        while tree.parent[a] >= 0:
            a, depth = tree.parent[a], depth + 1
        deepest = max(deepest, depth)
        for k in range(tree.count[t]):
            j = tree.ids[t, k]
            assert tree.leaf[j] == t and tree.slot[j] == k
            assert np.array_equal(tree.pts[t, k], nodes[j])
            seen[j] += 1
            a = t
            while a >= 0:
                assert np.all(tree.box[a, 0] <= nodes[j]) and np.all(nodes[j] <= tree.box[a, 1]), (j, a)
                a = tree.parent[a]
    assert np.all(seen == 1)
    assert tree.size[1] == deepest


@given(st.integers(TREE_MIN_DIM, 10), st.integers(0, 2**32 - 1), st.floats(0.05, 0.6), st.floats(0.0, 1.0))
def test_box_tree_holds_every_node_while_learning(dim, seed, theta, eps):
    rng = np.random.default_rng(seed)
    X = np.clip(np.cumsum(rng.normal(0, 0.1, (600, dim)), axis=0), -1, 1)
    net = TGNG(dim, theta, eps, [(-1, 1)] * dim, 1, capacity=16)
    w = net.partial_fit(X[:300])
    check_box_tree(net)
    w = np.concatenate([w, net.partial_fit(X[300:])])
    check_box_tree(net)
    r = ref.tgng_fit(X, np.zeros((len(X), 1)), theta, eps)
    assert np.array_equal(w, r["winners"])


def test_grid_nearest_on_a_learned_network_with_far_queries(rng):
    arm, P, C = babbling_data(3, 3000, seed=5)
    net = TGNG(3, 0.4, 0.075, arm.joint_limits, 3)
    net.partial_fit(P, C)
    Q = np.vstack([rng.uniform(-3, 3, (300, 3)), rng.uniform(-30, 30, (100, 3))]).reshape(4, 100, 3)
    idx, dist = net.nearest(Q)
    assert idx.shape == dist.shape == (4, 100)
    for q, i, d in zip(Q.reshape(-1, 3), idx.ravel(), dist.ravel()):
        j, d2 = ref.nearest(net.nodes, q)
        assert i == j and d == math.sqrt(d2)


def test_motor_codes_point_from_source_to_target(model_20k):
    """Over the posture edges of a learned model, the mean command executed on an edge
    points from its source node toward its target node."""
    net = model_20k.posture_net
    e = net.edges
    d = net.nodes[e[:, 1]] - net.nodes[e[:, 0]]
    c = net.motor_codes
    ok = (np.linalg.norm(c, axis=1) > 0) & (np.linalg.norm(d, axis=1) > 0)
    assert ok.mean() > 0.99
    cos = np.sum(c * d, 1)[ok] / np.linalg.norm(c[ok], axis=1) / np.linalg.norm(d[ok], axis=1)
    assert cos.mean() > 0.5
    # the same statistic with codes given to the wrong edges is about zero
    shuffled = np.random.default_rng(0).permutation(np.flatnonzero(ok))
    cs = c[shuffled]
    cos_s = np.sum(cs * d[ok], 1) / np.linalg.norm(cs, axis=1) / np.linalg.norm(d[ok], axis=1)
    assert abs(cos_s.mean()) < 0.15


def test_learned_network_invariants(model_20k):
    for net in (model_20k.posture_net, *model_20k.location_nets.values()):
        e = net.edges
        assert np.all(e[:, 0] != e[:, 1])
        assert len({tuple(x) for x in e.tolist()}) == len(e)             # no duplicate edges
        assert net.n_edges >= net.n_nodes - 1       # every inserted node is entered by an edge
        assert np.all(net.edge_counts >= 1)
        assert net.edge_counts.sum() <= model_20k.steps - 1
        assert np.all(net.nodes >= net.bounds[:, 0]) and np.all(net.nodes <= net.bounds[:, 1])
        assert np.all(np.abs(net.motor_codes) <= 0.1)
        assert np.allclose(net.edge_lengths, np.linalg.norm(net.nodes[e[:, 1]] - net.nodes[e[:, 0]], axis=1))
        for v in range(0, net.n_nodes, 97):
            assert net.neighbours(v).tolist() == sorted(e[e[:, 0] == v, 1].tolist())


# -- persistence -----------------------------------------------------------------------


def test_arrays_roundtrip_then_continue_equals_uninterrupted():
    arm, P, C = babbling_data(3, 4000, seed=6)
    a = TGNG(3, 0.4, 0.075, arm.joint_limits, 3)
    a.partial_fit(P[:2500], C[:2500])
    b = TGNG.from_arrays(a.to_arrays(), 3, 0.4, 0.075, arm.joint_limits, 3)
    assert np.array_equal(b.nodes, a.nodes) and np.array_equal(b.edges, a.edges)
    wa = a.partial_fit(P[2500:], C[2500:])
    wb = b.partial_fit(P[2500:], C[2500:])
    assert np.array_equal(wa, wb)
    for k, v in a.to_arrays().items():
        assert np.array_equal(v, b.to_arrays()[k]), k


def test_from_arrays_rejects_invalid_arrays():
    good = TGNG(2, 0.3, 0.1, [(-1, 1)] * 2, 1)
    good.partial_fit([[0.0, 0.0], [0.5, 0.5], [0.9, -0.9]])
    arrays = good.to_arrays()
    args = (2, 0.3, 0.1, [(-1, 1)] * 2, 1)
    assert TGNG.from_arrays(arrays, *args).n_edges == 2
    for key, value in [("dst", np.array([1, 5], np.int32)), ("src", np.array([1, 1], np.int32)),
                       ("count", np.array([1, 0])), ("count", np.array([1])),
                       ("nodes", np.array([[0, 0], [0.5, 0.5], [7.0, 0.0]])),
                       ("nodes", np.array([[0, 0], [0.5, np.nan], [0.9, 0.9]])), ("prev", np.array(9))]:
        with pytest.raises(SurereachError):
            TGNG.from_arrays({**arrays, key: value}, *args)


def test_constructor_and_input_validation():
    with pytest.raises(SurereachError, match="dim"):
        TGNG(0, 0.1, 0.1, [], 1)
    with pytest.raises(SurereachError, match="theta"):
        TGNG(1, 0.0, 0.1, [(0, 1)], 1)
    with pytest.raises(SurereachError, match="theta"):
        TGNG(1, math.nan, 0.1, [(0, 1)], 1)
    with pytest.raises(SurereachError, match="eps"):
        TGNG(1, 0.1, 1.5, [(0, 1)], 1)
    with pytest.raises(SurereachError, match="bounds"):
        TGNG(1, 0.1, 0.1, [(1, 0)], 1)
    net = TGNG(2, 0.1, 0.1, [(0, 1), (0, 1)], 1)
    with pytest.raises(SurereachError, match="no nodes"):
        net.nearest([0.5, 0.5])
    with pytest.raises(SurereachError, match="shape"):
        net.partial_fit(np.zeros((3, 3)))
    with pytest.raises(SurereachError, match="finite"):
        net.partial_fit([[0.5, np.nan]])
    with pytest.raises(SurereachError, match="bounds"):
        net.partial_fit([[0.5, 1.5]])
    with pytest.raises(SurereachError, match="motor"):
        net.partial_fit([[0.5, 0.5]], np.zeros((1, 2)))
    net.partial_fit([[0.5, 0.5]])
    with pytest.raises(SurereachError, match="2 coordinates"):
        net.nearest([0.5, 0.5, 0.5])
    assert net.n_nodes == 1


@pytest.mark.parametrize("dim", [3, 5])
def test_a_copy_is_independent_and_answers_as_the_original(rng, dim):
    net = TGNG(dim, 0.3, 0.1, [(-1.0, 1.0)] * dim, dim)
    net.partial_fit(rng.uniform(-1, 1, (2000, dim)))
    twin = net.copy()
    queries = rng.uniform(-1, 1, (300, dim))
    assert np.array_equal(twin.nearest(queries)[0], net.nearest(queries)[0])
    nodes = twin.nodes.copy()
    net.partial_fit(rng.uniform(-1, 1, (2000, dim)))           # the original learns on
    assert np.array_equal(twin.nodes, nodes) and net.n_nodes > twin.n_nodes
    brute = np.argmin(((queries[:, None, :] - nodes[None]) ** 2).sum(axis=2), axis=1)
    assert np.array_equal(twin.nearest(queries)[0], brute)
