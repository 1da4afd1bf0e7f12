"""The paper's controller (Sec. 2.2): current node, most active neighbour, motor codes,
distance-based transitions.

The arm's current node is the posture node nearest its proprioception. It moves
toward the most active non-inhibited out-neighbour by executing that edge's motor
code (or, with GraphParams.motor="node", by stepping toward the neighbour's node
position). With the distance rule the current node is searched again only after the
arm has moved at least the distance d from where it started the edge; with NNEM
after every movement. A node visited k times counts with activity * inhibition**k when
the next neighbour is chosen. How d is estimated and how a visit inhibits are readings
of words the paper gives no formula for (GraphParams.transition_distance,
distance_scale, inhibition_rule). When the most active node has been reached (the stop
rule) and the target has not, the trial fails ("stuck").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numba as nb
import numpy as np

from ..geometry import joint_change, scale_to_step
from ..params import Params, param
from ..planning import obstacle_inhibition
from ..simulator import CONTINUE, Reason, at_goal
from ..validation import Interval, Options
from ..nearest import WALK_SKIN, Walk, index_nearest, index_nearest_from, index_nearest_walk, new_walk

__all__ = ["GraphParams", "inhibit", "most_active_neighbour", "Slot", "GraphConfig", "GraphState", "build", "start", "command", "moved", "CONTROLLER"]


_RATE = Interval(0.0, 1.0)


@dataclass(frozen=True)
class GraphParams(Params):
    """The graph controller's own parameters (ReachParams(controller="graph", ...)): how it
    moves along the posture graph (Sec. 2.2) and how obstacles inhibit nodes (Sec. 3.2)."""

    stop_rule: str = param("global", Options(("global", "local")))
    """When "the highest activated node in posture space is reached" (Sec. 3.1) and the
    target is not, the trial fails. "global": the most active node of the whole
    network (our reading of the paper); "local": any node none of whose non-inhibited
    neighbours is more active."""
    extra_transitions: int = param(0, Interval(0, 1_000_000, integer=True))
    """Node transitions still allowed after the stop rule fired (0 = the paper). Ours."""
    transition: str = param("distance", Options(("distance", "nnem")))
    """When to search for a new current node (Sec. 2.2): "distance" after moving at
    least the edge's length d; "nnem" after every movement (mode NNEM forces this)."""
    motor: str = param("code", Options(("code", "node")))
    """What is executed toward the chosen neighbour: "code" the edge's mean motor
    command (the paper); "node" a step toward the neighbour's node position, scaled to
    the maximum step (an option inside the architecture; benchmarks/reaching_report.md)."""
    inhibition: float = param(0.5, _RATE)
    """Inhibition of visited nodes (Sec. 2.2: a visited node becomes "less interesting
    for the arm to aim at"): when the next neighbour is chosen, a node visited k times
    counts with activity * inhibition**k. 0 means a visited node is never aimed at again
    (a node whose neighbours were all visited is then a dead end); our default 0.5 makes
    each visit halve a node's interest, so the arm goes back only when that is clearly
    best and never loops for long. Obstacle-inhibited nodes are never chosen."""
    smoothing: float = param(0.0, Interval(0.0, 1.0, "left"))
    """Low-pass filter of executed commands, cmd <- s * previous + (1 - s) * cmd; the
    paper suggests it (Sec. 3.2, "Low-pass filters in the motion generation may
    alleviate this problem"). 0 = none (the paper's system)."""
    transition_distance: str = param("edge", Options(("edge", "aim")))
    """How the "approximate distance d the arm has to travel when starting at node v and
    aiming at neighbor node w" is estimated (Sec. 2.2): "edge" the distance between v and
    w (our reading); "aim" the distance from the posture where the arm began the edge to w."""
    distance_scale: float = param(1.0, Interval(0.0, 10.0, "right"))
    """d is this times the distance transition_distance estimates (Sec. 2.2 calls d
    approximate; 1 = as estimated). Ours."""
    inhibition_rule: str = param("visits", Options(("visits", "once")))
    """How a visit makes a node "less interesting" (Sec. 2.2): "visits" activity *
    inhibition**k after k visits (our reading); "once" activity * inhibition after any."""
    max_edge_steps: int = param(20, Interval(1, 1_000_000, integer=True))
    """At most this many steps are spent following one edge (guard; ours)."""
    obstacle_margin: float = param(0.2, Interval(0.0, float("inf"), "left"))
    """Location nodes (and, with obstacle_rule="segments", predicted arm segments)
    within this distance of an obstacle inhibit postures (Sec. 3.2, "neurons near and
    within obstacles"). Ours: theta_L at the defaults; 0.1 let about 3x more trials
    collide, 0.3 left most trials without a free path (benchmarks/reaching_report.py)."""

    obstacle_rule: str = param("segments", Options(("points", "segments")))
    """Which postures obstacles inhibit (Sec. 3.2): "points", those mapped (w >= tau) to
    location nodes near an obstacle; "segments" (default) also those whose arm, as the
    mapping predicts it (strongest location node per space, joined by segments), passes
    near an obstacle: the paper's "postures that are possibly causing crashes"."""


def inhibit(model, graph, rects, params) -> np.ndarray:
    """The posture nodes obstacles inhibit (planning.obstacle_inhibition by the margin and rule)."""
    return obstacle_inhibition(model, graph, rects, params.tau, params.obstacle_margin, params.obstacle_rule)


class Slot(IntEnum):
    """The graph controller's integer state (GraphState.slots), one entry each."""

    CUR = 0
    """The current node: the posture node nearest the posture when last searched."""
    BEST = 1
    """The neighbour being aimed at."""
    EDGE = 2
    """The out-edge (index into PostureGraph.out_*) being followed."""
    EDGE_STEPS = 3
    """Steps taken along that edge."""
    FIRED = 4
    """1 once the stop rule has fired in this trial."""
    LEFT = 5
    """Node transitions still allowed after the stop rule fired."""
    NEW_NODE = 6
    """1 when the current node changed since the last decision (the stop rule is applied then)."""
    IN_EDGE = 7
    """1 while an edge is being followed (no decision is taken)."""
    MOVES = 8
    """Movements made in this trial (smoothing starts after the first)."""
    TOUCHED = 9
    """Distinct nodes made current in this trial (the first entries of GraphState.touched)."""


class GraphConfig(NamedTuple):
    """The graph controller's parameters, from ReachParams and the mode."""

    stop_local: bool
    """stop_rule == "local"."""
    extra: int
    """extra_transitions."""
    nnem: bool
    """Search the current node after every movement (mode NNEM or transition="nnem")."""
    motor_node: bool
    """motor == "node": step toward the neighbour's node position instead of the edge's code."""
    max_edge_steps: int
    inhibition: float
    smoothing: float
    aim_distance: bool
    """transition_distance == "aim": d is measured from the edge's start posture to w."""
    distance_scale: float
    inhibit_once: bool
    """inhibition_rule == "once"."""


class GraphState(NamedTuple):
    """The graph controller's state within a trial (reset by start)."""

    slots: np.ndarray
    """int64 (len(Slot),), indexed by Slot."""
    visits: np.ndarray
    """How often each posture node became current (n_nodes,) int64."""
    touched: np.ndarray
    """The nodes whose visits are not 0 (n_nodes,), so that a trial resets only those."""
    edge_start: np.ndarray
    """The posture where the current edge began (n_joints,)."""
    last: np.ndarray
    """The previous command, for smoothing (n_joints,)."""
    walk: Walk
    """NNEM's list of the posture nodes near the arm, for its search after every movement."""


def config(params, mode: str) -> GraphConfig:
    """The graph controller's config for these ReachParams and mode."""
    return GraphConfig(params.stop_rule == "local", params.extra_transitions,
                       mode == "NNEM" or params.transition == "nnem", params.motor == "node",
                       params.max_edge_steps, params.inhibition, params.smoothing,
                       params.transition_distance == "aim", params.distance_scale,
                       params.inhibition_rule == "once")


def state(n_nodes: int, n_joints: int, theta: float) -> GraphState:
    """A fresh state for a network of n_nodes (inserted at least theta apart) and an arm
    of n_joints."""
    return GraphState(np.zeros(len(Slot), np.int64), np.zeros(n_nodes, np.int64), np.zeros(n_nodes, np.int64),
                      np.zeros(n_joints), np.zeros(n_joints), new_walk(n_joints, WALK_SKIN * theta))


def build(model, params, mode: str, rects=None) -> tuple[GraphConfig, GraphState]:
    """Config and initial state for a model, ReachParams and mode (obstacles act through
    the inhibited nodes of the task)."""
    return config(params, mode), state(model.posture_net.n_nodes, model.arm.n_joints, model.params.theta_p)


@nb.njit(cache=True, inline="always")
def most_active_neighbour(c, act, inhibited, visits, out_indptr, out_dst, inhibition, once):
    """The out-neighbour of node c to aim at: the most active one not inhibited, a node visited k
    times counting with act * inhibition**k (`once`: act * inhibition after any visit). Returns
    (node, its out-edge, that activity); (-1, -1, 0.0) if none has activity."""
    best = -1
    be = -1
    ba = 0.0
    for k in range(out_indptr[c], out_indptr[c + 1]):
        v = out_dst[k]
        if inhibited[v]:
            continue
        if visits[v] == 0:
            a = act[v]
        elif once:
            a = act[v] * inhibition
        else:
            a = act[v] * inhibition ** visits[v]
        if a > ba:
            ba = a
            best = v
            be = k
    return best, be, ba


@nb.njit(cache=True, inline="always")
def start(q, pts, task, body, cfg, state):
    """Begin a movement from posture q: the current node is the one nearest q."""
    s = state.slots
    visits, touched = state.visits, state.touched
    for k in range(s[Slot.TOUCHED]):
        visits[touched[k]] = 0
    c, _ = index_nearest(q, body.index)
    state.walk.meta[2] = 0.0
    visits[c] = 1
    touched[0] = c
    s[:] = 0
    s[Slot.TOUCHED] = 1
    s[Slot.CUR] = c
    s[Slot.BEST] = -1
    s[Slot.EDGE] = -1
    s[Slot.LEFT] = cfg.extra
    s[Slot.NEW_NODE] = 1


@nb.njit(cache=True, inline="always")
def command(q, pts, task, body, cfg, state, cmd):
    """The next motor command into cmd (returns CONTINUE), or the reason the movement ends.

    When no edge is being followed, decide: stop at the goal, apply the stop rule at a
    new current node, choose the most active available neighbour (a node visited k
    times counts with activity * inhibition**k).
    """
    # arrays taken out of their tuples once (an attribute read in a loop costs a reference count)
    s = state.slots
    visits = state.visits
    act, inhibited = task.act, task.inhibited
    out_indptr, out_dst, out_code = body.graph.out_indptr, body.graph.out_dst, body.graph.out_code
    nodes = body.index.nodes
    max_step = body.arm.max_step
    nj = q.shape[0]
    if s[Slot.IN_EDGE] == 0:
        c = s[Slot.CUR]
        if at_goal(q, pts, task, c):
            return Reason.REACHED
        best, be, ba = most_active_neighbour(c, act, inhibited, visits, out_indptr, out_dst, cfg.inhibition,
                                             cfg.inhibit_once)
        if s[Slot.NEW_NODE]:
            s[Slot.NEW_NODE] = 0
            if cfg.stop_local:
                at_max = act[c] > 0.0 and ba <= act[c]
            else:
                at_max = act[c] > 0.0 and act[c] >= task.act_max
            if s[Slot.FIRED] or at_max:
                s[Slot.FIRED] = 1
                if s[Slot.LEFT] == 0:
                    return Reason.STUCK
                s[Slot.LEFT] -= 1
        if best < 0:
            return Reason.DEAD_END
        edge_start = state.edge_start
        for j in range(nj):
            edge_start[j] = q[j]
        s[Slot.BEST] = best
        s[Slot.EDGE] = be
        s[Slot.EDGE_STEPS] = 0
        s[Slot.IN_EDGE] = 1
    best = s[Slot.BEST]
    if cfg.motor_node:
        for j in range(nj):
            cmd[j] = joint_change(nodes[best, j], q[j], task.wrap[j])     # a wrapping joint the short way
        scale_to_step(cmd, max_step)
    else:
        for j in range(nj):
            cmd[j] = out_code[s[Slot.EDGE], j]
    smooth = cfg.smoothing
    last = state.last
    if smooth > 0.0 and s[Slot.MOVES] > 0:
        for j in range(nj):
            cmd[j] = smooth * last[j] + (1.0 - smooth) * cmd[j]
    for j in range(nj):
        last[j] = cmd[j]
    return CONTINUE


@nb.njit(cache=True, inline="always")
def moved(q, qp, pts, task, body, cfg, state):
    """After the arm moved from qp to q: end the edge (distance rule: moved at least d
    from where it started; NNEM: after every movement; or no progress, or the
    step guard) and then search the current node again."""
    s = state.slots
    nodes = body.index.nodes
    qs = state.edge_start
    nj = q.shape[0]
    s[Slot.MOVES] += 1
    s[Slot.EDGE_STEPS] += 1
    prog2 = 0.0
    moved2 = 0.0
    rest2 = 0.0
    for j in range(nj):
        prog2 += (q[j] - qp[j]) ** 2
        moved2 += (q[j] - qs[j]) ** 2
        rest2 += (nodes[s[Slot.BEST], j] - q[j]) ** 2
    if cfg.aim_distance:   # from where the edge began to the aimed node; else the stored edge length
        aim2 = 0.0
        for j in range(nj):
            aim2 += (nodes[s[Slot.BEST], j] - qs[j]) ** 2
        d_edge = math.sqrt(aim2)
    else:
        d_edge = body.graph.out_len[s[Slot.EDGE]]
    d2_edge = (cfg.distance_scale * d_edge) ** 2
    end = (cfg.nnem or s[Slot.EDGE_STEPS] >= cfg.max_edge_steps or moved2 >= d2_edge
           or prog2 < 1e-14 or (cfg.motor_node and rest2 <= 0.01 * d2_edge))
    if end:
        s[Slot.IN_EDGE] = 0
        if cfg.nnem:
            c_new, _ = index_nearest_walk(q, body.index, s[Slot.CUR], state.walk)
        else:
            c_new, _ = index_nearest_from(q, body.index, s[Slot.CUR])
        if c_new != s[Slot.CUR]:
            s[Slot.CUR] = c_new
            if state.visits[c_new] == 0:
                state.touched[s[Slot.TOUCHED]] = c_new
                s[Slot.TOUCHED] += 1
            state.visits[c_new] += 1
            s[Slot.NEW_NODE] = 1


def _controller():
    from .base import Controller
    return Controller("graph", GraphConfig, build, start, command, moved,
                      "the paper's controller: most active neighbour over the posture graph (Sec. 2.2)",
                      params=GraphParams, inhibit=inhibit)


CONTROLLER = _controller()
