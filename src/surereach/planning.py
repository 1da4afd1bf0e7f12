"""Goal activation, inhibition and propagation over the posture graph (Sec. 2.2, Eqs. 1, 2).

Eq. 2, a_p <- max(a_ext_p, gamma * max_{q in N(p)} a_q), iterated to its fixed point,
gives every node the best discounted goal activity it can reach:
a_p = max over goal nodes s and paths p -> ... -> s of a_ext_s * gamma**hops. That is a
max-product path problem, solved exactly by a Dijkstra search (max-heap on activity)
backwards along the directed edges, in O(E log N), or at the paper's parameters by a
breadth-first search in O(N + E) (see `propagate`). Inhibited nodes take no part: they
keep activity 0 and pass none on.

Goal activation (Table 1): for a location target the nearest hand location node l* is
found and the mapping column w[., l*] read:

- STD (and NNEM): every posture node with w >= tau, a_ext = w * xi + 1 (Eq. 1); when no
  weight reaches tau, the strongest node alone (a "fallback", counted);
- 1ACT: the strongest posture node only;
- ALLACT: every posture node "connected" to l*, i.e. keeping any weight (w >=
  LearningParams.weight_floor; weaker weights are not stored).

A posture goal activates the posture node nearest the goal posture (a_ext = 1 + xi).

Constraints beside the goal and anticipation of the next target (surereach.constraints,
control.reach_sequence) weigh a location goal's activity per node (Planner.goal_weight,
`weigh_goal`): 0 takes a node out of the goal manifold.

The straight controller plans by a distance field instead (`distance_field`): Dijkstra's
search from the goal manifold in path length, and `route_node` follows it down.
"""

from __future__ import annotations

import math
from enum import IntEnum
from typing import NamedTuple

import numba as nb
import numpy as np

from .arms.kinematics import arm_hits
from .geometry import distance, distances
from .nearest import NodeIndex, index_nearest

__all__ = ["PlanningGraph", "PostureGraph", "MappingColumns", "Planner", "GoalKind", "Activation", "plan",
           "propagate", "dijkstra_block", "activate_location", "weigh_goal", "unweighted", "obstacle_inhibition", "heap_push",
           "heap_pop", "predicted_hits", "edge_cost", "in_edge_costs", "distance_field", "route_node"]


class GoalKind(IntEnum):
    """What a reaching goal is: a hand location or a posture (joint angles)."""

    LOCATION = 0
    POSTURE = 1

    @property
    def label(self) -> str:
        return self.name.lower()


class Activation(IntEnum):
    """Which posture nodes a location target activates (Eq. 1, Table 1)."""

    THRESHOLD = 0
    """STD and NNEM: weights >= tau, or the strongest alone (a fallback)."""
    STRONGEST = 1
    """1ACT: the strongest weight only."""
    CONNECTED = 2
    """ALLACT: every weight kept."""


MODE_CODES = {"STD": int(Activation.THRESHOLD), "1ACT": int(Activation.STRONGEST),
              "ALLACT": int(Activation.CONNECTED), "NNEM": int(Activation.THRESHOLD)}
"""The goal activation of each Table 1 configuration (NNEM differs in its transitions), as
plain ints: an enum member in a kernel's arguments (Planner.activation) sends Numba's
dispatcher down its slow path (measured: run_trials' dispatch 98 us a call with it, 13 us
without)."""
_CONNECTED = MODE_CODES["ALLACT"]


class PostureGraph(NamedTuple):
    """The posture graph as kernels read it (CSR in both directions; built by PlanningGraph)."""

    out_indptr: np.ndarray
    """Edges out of node v are out_indptr[v]:out_indptr[v + 1] (n_nodes + 1,)."""
    out_dst: np.ndarray
    """Target of each out-edge, sorted by target within a node."""
    out_code: np.ndarray
    """Mean motor command of each out-edge (n_edges, n_joints)."""
    out_len: np.ndarray
    """Length d of each out-edge (posture space)."""
    in_indptr: np.ndarray
    """Edges into node v are in_indptr[v]:in_indptr[v + 1]."""
    in_src: np.ndarray
    """Source of each in-edge, for propagation."""
    expected_hand: np.ndarray
    """Where the mapping expects each node's hand (n_nodes, dim); NaN without weights."""


class MappingColumns(NamedTuple):
    """One location space's mapping by location node (CSC), strongest weight first."""

    indptr: np.ndarray
    """Weights of location node l are indptr[l]:indptr[l + 1]."""
    posture: np.ndarray
    """Posture node of each weight."""
    weight: np.ndarray
    """The weight w[p, l]."""


class Planner(NamedTuple):
    """What goal activation and propagation read besides the posture graph (built once
    per reaching call)."""

    activation: int
    """An Activation."""
    tau: float
    xi: float
    gamma: float
    inhibited: np.ndarray
    """Posture nodes obstacles inhibit (n_nodes,) bool."""
    hand_index: NodeIndex
    """The hand location network's nodes and nearest-node grid."""
    cols: MappingColumns
    """The hand mapping by location node."""
    goal_weight: np.ndarray
    """(n_nodes,) a factor on each node's goal activity (constraints: 0 for a node that is no
    goal; anticipation: more for nodes from which the next target is near); read only when
    `weighted`."""
    weighted: bool
    """Whether goal_weight applies (else goal activation is the paper's, untouched)."""


def unweighted(n_nodes: int) -> tuple[np.ndarray, bool]:
    """The (goal_weight, weighted) fields of a Planner without weighting."""
    return np.ones(n_nodes), False


@nb.njit(cache=True)
def activate_location(col_p, col_w, mode, tau, xi, a_ext):
    """Eq. 1 for one location node's column (posture nodes col_p, weights col_w, strongest
    first) into a_ext (zeros on entry). Returns True when STD fell back to the strongest."""
    if col_p.shape[0] == 0:
        return True
    if mode == Activation.STRONGEST:
        a_ext[col_p[0]] = col_w[0] * xi + 1.0
        return False
    fallback = True
    for k in range(col_p.shape[0]):
        if mode == Activation.CONNECTED or col_w[k] >= tau:
            a_ext[col_p[k]] = col_w[k] * xi + 1.0
            fallback = False
    if fallback:
        a_ext[col_p[0]] = col_w[0] * xi + 1.0
    return fallback


@nb.njit(cache=True)
def weigh_goal(col_p, col_w, goal_weight, xi, a_ext):
    """Multiply the goal activity a_ext (of one location node's column col_p, col_w, as
    activate_location left it) by goal_weight. If nothing is left, every node of the column
    with a weight gets w * xi + 1 times its weight (as ALLACT would activate it). Returns
    whether it had to (a fallback); a_ext stays 0 where the column has no weighted node."""
    left = False
    for k in range(col_p.shape[0]):
        p = col_p[k]
        a_ext[p] *= goal_weight[p]
        if a_ext[p] > 0.0:
            left = True
    if left:
        return False
    activate_location(col_p, col_w, _CONNECTED, 0.0, xi, a_ext)
    for k in range(col_p.shape[0]):
        a_ext[col_p[k]] *= goal_weight[col_p[k]]
    return True


@nb.njit(cache=True, inline="always")
def heap_push(keys, vals, size, key, val):
    """Push (key, val) on the max-heap keys[:size], vals[:size]; returns the new size.

    A 4-ary heap (children of i: 4i+1 .. 4i+4) that moves a hole instead of swapping:
    half the levels of a binary heap, and a node's children share a cache line (the
    Dijkstra searches over 80,000-node graphs ran 2x faster, measured)."""
    i = size
    while i > 0:
        parent = (i - 1) >> 2
        if keys[parent] >= key:
            break
        keys[i] = keys[parent]
        vals[i] = vals[parent]
        i = parent
    keys[i] = key
    vals[i] = val
    return size + 1


@nb.njit(cache=True, inline="always")
def heap_pop(keys, vals, size):
    """Pop the largest key of the max-heap: returns (key, val, new size)."""
    key, val = keys[0], vals[0]
    size -= 1
    last_key, last_val = keys[size], vals[size]
    i = 0
    while True:
        c = 4 * i + 1
        if c >= size:
            break
        best = c
        best_key = keys[c]
        for j in range(c + 1, min(c + 4, size)):
            if keys[j] > best_key:
                best_key = keys[j]
                best = j
        if last_key >= best_key:
            break
        keys[i] = best_key
        vals[i] = vals[best]
        i = best
    keys[i] = last_key
    vals[i] = last_val
    return key, val, size


@nb.njit(cache=True)
def propagate(a_ext, inhibited, in_indptr, in_src, gamma, act):
    """The fixed point of Eq. 2 into act: a_p = max(a_ext_p, gamma * max over p's
    out-neighbours q of a_q), over non-inhibited nodes; inhibited nodes get 0.

    When gamma * max(a_ext) <= min(a_ext > 0) (the paper's "propagated activity will
    always be smaller than externally induced activity": xi = 0.3, gamma = 0.7), the
    fewest hops to a goal node decide, and a breadth-first search in O(N + E) is exact;
    otherwise a Dijkstra search on activity, O(E log N).
    """
    lo_ext = np.inf
    hi_ext = 0.0
    for p in range(a_ext.shape[0]):
        if a_ext[p] > 0.0 and not inhibited[p]:
            lo_ext = min(lo_ext, a_ext[p])
            hi_ext = max(hi_ext, a_ext[p])
    if gamma * hi_ext <= lo_ext:
        _propagate_bfs(a_ext, inhibited, in_indptr, in_src, gamma, act)
    else:
        _propagate_dijkstra(a_ext, inhibited, in_indptr, in_src, gamma, act)


@nb.njit(cache=True)
def _propagate_bfs(a_ext, inhibited, in_indptr, in_src, gamma, act):
    n = a_ext.shape[0]
    layer = np.full(n, -1, np.int64)
    queue = np.empty(n, np.int64)
    head = 0
    tail = 0
    for p in range(n):
        act[p] = 0.0
        if a_ext[p] > 0.0 and not inhibited[p]:
            act[p] = a_ext[p]
            layer[p] = 0
            queue[tail] = p
            tail += 1
    # All of layer h is popped before any node of layer h + 1, so a node's activity
    # (gamma times its best out-neighbour in the layer before) is final when popped.
    while head < tail:
        s = queue[head]
        head += 1
        b = gamma * act[s]
        for k in range(in_indptr[s], in_indptr[s + 1]):
            p = in_src[k]
            if inhibited[p]:
                continue
            if layer[p] < 0:
                layer[p] = layer[s] + 1
                act[p] = b
                queue[tail] = p
                tail += 1
            elif layer[p] == layer[s] + 1 and b > act[p]:
                act[p] = b


@nb.njit(cache=True)
def _propagate_dijkstra(a_ext, inhibited, in_indptr, in_src, gamma, act):
    n = a_ext.shape[0]
    keys = np.empty(n + in_src.shape[0] + 1)
    vals = np.empty(n + in_src.shape[0] + 1, np.int64)
    dijkstra_block(a_ext, inhibited, in_indptr, in_src, gamma, act, 0, n, keys, vals)


@nb.njit(cache=True, inline="always")
def dijkstra_block(a_ext, inhibited, in_indptr, in_src, gamma, act, lo, hi, keys, vals):
    """Eq. 2's fixed point by the Dijkstra search on activity over nodes lo:hi, which no edge
    leaves (the whole graph, or one posture module's block of a disjoint union); keys, vals: a
    heap's room for those nodes and their edges."""
    size = 0
    for p in range(lo, hi):
        if inhibited[p] or a_ext[p] <= 0.0:
            act[p] = 0.0
        else:
            act[p] = a_ext[p]
            size = heap_push(keys, vals, size, a_ext[p], p)
    while size > 0:
        a, s, size = heap_pop(keys, vals, size)
        if a < act[s]:
            continue
        b = gamma * a
        for k in range(in_indptr[s], in_indptr[s + 1]):
            p = in_src[k]
            if not inhibited[p] and b > act[p]:
                act[p] = b
                size = heap_push(keys, vals, size, b, p)


@nb.njit(cache=True)
def plan(goal, goal_kind, planner, graph, index, act, spread=True):
    """Goal activation and propagation for one goal over the posture graph (a
    PostureGraph, its nodes' NodeIndex) into act. Returns (goal_node, fallback): the goal
    node of a posture goal (-1 for a location goal), and whether STD fell back.
    spread=False: the goal activation only (act untouched), for a controller that does
    not read the propagated activity."""
    a_ext = np.zeros(act.shape[0])
    fallback = False
    goal_node = -1
    if goal_kind == GoalKind.LOCATION:
        l, _ = index_nearest(goal, planner.hand_index)
        cols = planner.cols
        a, b = cols.indptr[l], cols.indptr[l + 1]
        fallback = activate_location(cols.posture[a:b], cols.weight[a:b], planner.activation, planner.tau,
                                     planner.xi, a_ext)
        if planner.weighted:
            fallback = weigh_goal(cols.posture[a:b], cols.weight[a:b], planner.goal_weight, planner.xi,
                                  a_ext) or fallback
    else:
        goal_node, _ = index_nearest(goal, index)
        a_ext[goal_node] = 1.0 + planner.xi
    if spread:
        propagate(a_ext, planner.inhibited, graph.in_indptr, graph.in_src, planner.gamma, act)
    return goal_node, fallback


# -- the distance field over the posture graph (the straight controller's plan) ---------------

@nb.njit(cache=True, inline="always")
def edge_cost(u, v, kind, node_hand, nodes):
    """The length of the edge u -> v: of its hand movement (node_hand, each node's hand) for a
    location goal, of its posture movement for a posture goal."""
    d2 = 0.0
    if kind == GoalKind.LOCATION:
        for i in range(node_hand.shape[1]):
            d2 += (node_hand[u, i] - node_hand[v, i]) ** 2
    else:
        for i in range(nodes.shape[1]):
            d2 += (nodes[u, i] - nodes[v, i]) ** 2
    return math.sqrt(d2)


@nb.njit(cache=True)
def in_edge_costs(in_indptr, in_src, node_hand, nodes):
    """(2, n_in_edges) edge_cost of every in-edge, for both goal kinds (GoalKind rows)."""
    out = np.empty((2, in_src.shape[0]))
    for s in range(in_indptr.shape[0] - 1):
        for k in range(in_indptr[s], in_indptr[s + 1]):
            out[GoalKind.LOCATION, k] = edge_cost(in_src[k], s, GoalKind.LOCATION, node_hand, nodes)
            out[GoalKind.POSTURE, k] = edge_cost(in_src[k], s, GoalKind.POSTURE, node_hand, nodes)
    return out


@nb.njit(cache=True)
def distance_field(task, planner, node_hand, in_cost, seed_weight, nodes, in_indptr, in_src, dist, seeded, dropped):
    """dist <- for every node, the cost of the cheapest path over the posture graph to the
    goal manifold (inf: none), Dijkstra's search from the manifold in path length (in_cost,
    see in_edge_costs); a manifold node starts at seed_weight times its hand's (node_hand)
    distance to the target. The planner's inhibited nodes take no part, dropped ones are no
    goal. seeded <- the manifold nodes used. Returns the manifold node nearest the goal (by its
    hand; a posture goal: the goal node), or -1. task: a simulator.Task."""
    n = nodes.shape[0]
    inhibited = planner.inhibited
    goal = task.goal
    kind = task.goal_kind
    dist[:] = np.inf
    seeded[:] = False
    keys = np.empty(n + in_src.shape[0] + 1)
    vals = np.empty(n + in_src.shape[0] + 1, np.int64)
    size = 0
    best = -1
    if kind == GoalKind.LOCATION:
        a_ext = np.zeros(n)
        l, _ = index_nearest(goal, planner.hand_index)
        cols = planner.cols
        a, b = cols.indptr[l], cols.indptr[l + 1]
        activate_location(cols.posture[a:b], cols.weight[a:b], planner.activation, planner.tau, planner.xi, a_ext)
        if planner.weighted:
            weigh_goal(cols.posture[a:b], cols.weight[a:b], planner.goal_weight, planner.xi, a_ext)
        for p in range(n):
            if a_ext[p] > 0.0 and not inhibited[p] and not dropped[p]:
                seeded[p] = True
                dist[p] = seed_weight * distance(node_hand[p], goal)
                size = heap_push(keys, vals, size, -dist[p], p)
                if best < 0 or dist[p] < dist[best]:
                    best = p
    elif not inhibited[task.goal_node]:
        g = task.goal_node
        best = g
        d2 = 0.0
        for i in range(nodes.shape[1]):
            d2 += (nodes[g, i] - goal[i]) ** 2
        dist[g] = math.sqrt(d2)
        size = heap_push(keys, vals, size, -dist[g], g)
    cost = in_cost[kind]
    # a min-heap by negated keys on planning's max-heap
    while size > 0:
        key, s, size = heap_pop(keys, vals, size)
        d = -key
        if d > dist[s]:
            continue
        for k in range(in_indptr[s], in_indptr[s + 1]):
            p = in_src[k]
            if inhibited[p]:
                continue
            nd = d + cost[k]
            if nd < dist[p]:
                dist[p] = nd
                size = heap_push(keys, vals, size, -nd, p)
    return best


@nb.njit(cache=True)
def route_node(c, hops, kind, dist, node_hand, nodes, out_indptr, out_dst):
    """The node `hops` steps down the distance field from c: each step to the out-neighbour
    nearer the goal with the least edge cost + distance (the optimal successor)."""
    for _ in range(hops):
        best = -1
        bd = np.inf
        for k in range(out_indptr[c], out_indptr[c + 1]):
            v = out_dst[k]
            if dist[v] < dist[c]:
                d = dist[v] + edge_cost(c, v, kind, node_hand, nodes)
                if d < bd:
                    bd = d
                    best = v
        if best < 0:
            break
        c = best
    return c


class PlanningGraph:
    """The posture graph and the mappings in the arrays planning and control read.

    `arrays` is the PostureGraph (CSR, both directions: out-edges sorted by target, with
    motor codes and lengths; in-edges for propagation); `cols` each location space's
    mapping by location node (MappingColumns). Built by :meth:`BodyModel.planning_graph`,
    which keeps it until the model learns again.
    """

    def __init__(self, model) -> None:
        net = model.posture_net
        n = net.n_nodes
        e = net.edges.astype(np.int64)
        order = np.lexsort((e[:, 1], e[:, 0]))
        self.n_nodes = n
        out_indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(e[:, 0], minlength=n), out=out_indptr[1:])
        order_in = np.lexsort((e[:, 0], e[:, 1]))
        in_indptr = np.zeros(n + 1, np.int64)
        np.cumsum(np.bincount(e[:, 1], minlength=n), out=in_indptr[1:])
        self.cols = {name: MappingColumns(*m.by_location(model.location_nets[name].n_nodes))
                     for name, m in model.mappings.items()}
        self.arrays = PostureGraph(
            out_indptr=out_indptr, out_dst=np.ascontiguousarray(e[order, 1]),
            out_code=np.ascontiguousarray(net.motor_codes[order]),
            out_len=np.ascontiguousarray(net.edge_lengths[order]), in_indptr=in_indptr,
            in_src=np.ascontiguousarray(e[order_in, 0]), expected_hand=expected_locations(model, "hand"))


@nb.njit(cache=True)
def predicted_hits(points, known, base, rects):
    """For each posture node: whether its predicted arm (base, then points[p]) meets an obstacle."""
    out = np.zeros(points.shape[0], np.bool_)
    for p in range(points.shape[0]):
        if known[p]:
            out[p] = arm_hits(points[p], base, rects)
    return out


def predicted_points(model) -> tuple[np.ndarray, np.ndarray]:
    """Where the mapping places each posture node's elbow, wrist and hand: the location
    node of its strongest weight in each space. Returns points (n_posture, n_points, dim)
    and whether every space had a weight for the node."""
    n = model.posture_net.n_nodes
    names = model.arm.point_names
    points = np.zeros((n, len(names), model.arm.dim))
    known = np.ones(n, np.bool_)
    for s, name in enumerate(names):
        l, has = model.mappings[name].strongest(n)
        known &= has
        points[:, s] = model.location_nets[name].nodes[l]
    return points, known


def expected_locations(model, name: str = "hand") -> np.ndarray:
    """Where each posture node puts a point of the arm, as the mapping knows it: the
    weight-averaged position of the location nodes it maps to (n_posture, dim); NaN for a
    node without weights. Learned data only, used by the approach phase."""
    return model.mappings[name].weighted_mean(model.location_nets[name].nodes, model.posture_net.n_nodes)


def obstacle_inhibition(model, graph: PlanningGraph, obstacles, tau: float, margin: float,
                        rule: str = "segments") -> np.ndarray:
    """Posture nodes inhibited by obstacles (Sec. 3.2).

    "points" (the paper's words): every location node (elbow, wrist and hand spaces) in
    or within `margin` of an obstacle is inhibited, and so is every posture node the
    mapping links to one of them with a weight >= tau. "segments" adds the postures the
    inverse kinematics marks as "possibly causing crashes" between those points: a
    posture node whose predicted arm (the strongest-mapped location node in each space,
    joined by straight segments from the base) meets an obstacle grown by `margin` on
    every side (so near a corner up to sqrt(dim) * margin away).
    """
    rects = model.arm.obstacles(obstacles)
    d = model.arm.dim
    inhibited = np.zeros(graph.n_nodes, np.bool_)
    if rects.shape[0] == 0:
        return inhibited
    for name, net in model.location_nets.items():
        X = net.nodes
        # each node's distance from each box, per axis: how far it lies outside the box's range
        out = np.maximum(np.maximum(rects[None, :, :d] - X[:, None, :], X[:, None, :] - rects[None, :, d:]), 0.0)
        dist = distances(out, 0.0)
        near = np.flatnonzero(np.any(dist <= margin, axis=1))
        indptr, p_idx, w = graph.cols[name]
        for l in near:
            a, b = indptr[l], indptr[l + 1]
            inhibited[p_idx[a:b][w[a:b] >= tau]] = True
    if rule == "segments":
        points, known = predicted_points(model)
        grown = rects + np.array([-margin] * d + [margin] * d)
        inhibited |= predicted_hits(points, known, model.arm.base, grown)
    return inhibited
