"""The straight controller (ours): the hand on a straight line to the target, the posture
graph for what a straight line cannot do.

Learned data only. The kernels read the sensed joint angles and the sensed hand (the
last arm point; no other point) and, of the body model, the posture graph, the
mapping, and the learned forward model (`surereach.forward`: per posture node a local
linear model of the arm's points, the joint ranges and the largest step babbling
showed). They never read the arm's segment lengths, its analytic kinematics or
Jacobian, its limits or its step size: the simulator's plant alone does. With hinge slopes
(StraightParams.slopes, the default) it assumes what kind of body it has, a planar chain of
revolute joints with the shoulder at the origin of hand space, and learns where the joints are.

Plan (once per goal): the goal manifold is activated as the paper's mode says (Eq. 1,
Table 1: STD/NNEM above tau, 1ACT the strongest, ALLACT all connected; a posture goal
its nearest node); from it a Dijkstra search backwards over the posture graph gives
every non-inhibited node its distance-to-goal: the shortest hand path the learned
graph offers (edge cost: the distance between the hands the forward model predicts
for the edge's nodes; plus the last node's hand to the target). It plays the part of
the paper's propagated activity (Eq. 2 with an edge discount exp(-cost) is the same
search), in hand-path length instead of hops. A manifold node starts at `SEED_WEIGHT`
times its predicted hand's distance to the target: a manifold node is a promise of the
mapping, not a measured path, and a far one often cannot keep it. A posture goal uses distances in
posture space.

Control, every step, at the current node c (nearest the sensed posture):

- *line*: a resolved-rate step of at most `HAND_STEP` of the hand straight toward the
  target: damped least squares with the hand's learned Jacobian (with hinge slopes,
  StraightParams.slopes: the joints where c's model puts them at the current posture,
  turning the sensed hand; else c's fitted slopes); a joint that would leave its
  learned range is frozen and the step solved again without it (the hand then slides
  along the limit); the arm's redundancy goes to the plan: in the null space of the hand
  task the posture is pulled toward the route node `LOOKAHEAD` hops down the
  distance field from c, with what the learned step leaves each joint after the hand's
  step. A posture goal moves straight in joint space. With StraightParams.jacobian
  "refined" the hand's Jacobian is the model's refined by the trial's own executed steps
  (each shows the sensed hand's actual change, as Broyden's update and visual servoing
  use it): the least-squares fit of the recent steps, pulled toward the model by
  `REFINE_PRIOR`, the steps fading as the posture moves on (`REFINE_SPAN`). Where the
  model's slopes are poor (a body in 3-D, where they come from a fit of few samples) the
  line then follows the body as it is; the rollouts of anticipation keep the model's.
- *route*: the arm follows the graph's route itself (steps in posture space toward the
  route node) where the line would fail: when the line stalls (the goal not
  `STALL_PROGRESS` nearer in `STALL_WINDOW` steps: a joint limit, the unreachable ring
  around the base, a target behind the arm), when the next posture's predicted arm
  would meet an obstacle or its node is inhibited, or when anticipation says so.
- *anticipation* (the paper's "anticipation of action consequences ... for forward
  planning"): the line is first run on the learned forward model instead of the arm
  (`line_is_free`); the movement starts on the line only if that rollout reaches the
  goal (or the route is more than `DETOUR` times longer than the straight distance),
  else on the route, and on the route the rollout is tried again each time the route
  left has shortened by `RECHECK` below the shortest it was at any check, so the line
  resumes as soon as it is free, and a rollout that is wrong cannot send the arm back
  and forth between the line's stall and the route.

The route moves toward a route node that only ever moves down the distance field (it
cannot chatter between two nodes whose routes point at each other). After a stall the
null space pulls toward the manifold node whose predicted hand is nearest the target,
and the manifold nodes near the stalled posture stop being goals for the rest of the
trial (`drop_seeds`): the field is planned again without them, so the route leads to
the part of the manifold from which the line can get there (near a joint limit the
manifold falls apart into pieces, and the nearest piece may be one the line cannot
leave toward the target).

Obstacles: the controller inhibits its own nodes, those whose arm, as the forward model
predicts it at the node's posture, meets an obstacle grown by `node_clearance` (finer than
the mapping's inhibition, which knows locations only to theta_L); every step's predicted
arm is checked against the obstacles grown by `clearance` (StraightParams); where inhibition leaves no
route to the goal, the line may still get there.

Ends: "reached"; "dead_end" when the route is needed and neither the current node nor
any neighbour has one to the goal manifold, or when both the route's and the line's next
step would meet an obstacle; "stuck" after `MAX_STALLS` stalls; "collision" and
"step_cap" from the plant.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numba as nb
import numpy as np

from ..arms.kinematics import arm_hits
from ..dls import damped_solve, solve_rows
from ..forward import SLOPES, LocalModels, local_predict
from ..geometry import distance, joint_change, posture_distance, scale_to_step
from ..nearest import WALK_SKIN, Walk, index_nearest, index_nearest_from, index_nearest_walk, new_walk
from ..planning import (MODE_CODES, GoalKind, Planner, distance_field, in_edge_costs, predicted_hits, route_node,
                        unweighted)
from ..params import Params, param
from ..simulator import CONTINUE, Reason, at_goal
from ..validation import Interval, Options

__all__ = ["StraightParams", "inhibit", "StraightSlot", "StraightConfig", "StraightState", "build", "start",
           "command", "moved", "CONTROLLER",
           "HAND_STEP", "NULL_GAIN", "LOOKAHEAD", "STALL_WINDOW", "STALL_PROGRESS", "ROLLOUT_STEPS", "MAX_STALLS",
           "DAMPING", "CLEARANCE", "NODE_CLEARANCE", "ROLLOUT_SLACK", "RECHECK", "SEED_WEIGHT",
           "DETOUR", "DROP_RADIUS", "JACOBIANS", "LINES", "REFINE_PRIOR", "REFINE_SPAN", "line_is_free", "drop_seeds",
           "executed_step", "refined_jacobian"]

JACOBIANS = ("model", "refined")
"""The line's Jacobians (StraightParams.jacobian)."""
LINES = ("target", "corridor")
"""What the line steers for (StraightParams.line)."""


@dataclass(frozen=True)
class StraightParams(Params):
    """The straight controller's own parameters (ReachParams(controller="straight", ...))."""

    slopes: str = param("hinge", Options(SLOPES))
    """Ours: the learned forward model's slopes (surereach.forward.SLOPES), "hinge" (the
    learned arm points as a chain of hinges; a planar arm), "fit" (each node's least-squares
    fit), "pooled" (the fit over a node's and its graph neighbours' samples) or "near" (over
    its nearest nodes' in posture space)."""
    clearance: float = param(0.05, Interval(0.0, math.inf, "left"), optional=True)
    """Ours: obstacles grow by this much (workspace units) when the next posture's predicted
    arm is checked (ReachParams.for_arm scales it with the workspace of an arm in 3-D)."""
    node_clearance: float = param(0.1, Interval(0.0, math.inf, "left"), optional=True)
    """Ours: obstacles grow by this much when the posture nodes the controller inhibits are
    found (scaled as clearance)."""
    line: str = param("target", Options(LINES), optional=True)
    """Ours: "target", each step heads straight for the target from wherever the hand is;
    "corridor", back onto the straight line from where the line set out to the target (as a
    robot cell wants: less wander, some more path where the hand had left the line)."""
    jacobian: str = param("model", Options(JACOBIANS), optional=True)
    """Ours: the line's hand Jacobian, "model" (the learned forward model's at the current
    node) or "refined" (the model's, refined within a trial by the executed steps' sensed hand
    changes: a least-squares fit of the recent steps pulled toward the model, see
    `refined_jacobian`)."""


HAND_STEP = 0.05
"""Longest hand movement per step on the line (workspace units)."""
NULL_GAIN = 0.3
"""Share of the way to the route node the null-space pull asks for per step."""
LOOKAHEAD = 2
"""Hops down the distance field from the current node to the route node."""
STALL_WINDOW = 10
"""Steps over which the line's progress is judged."""
STALL_PROGRESS = 0.02
"""Least approach to the goal in STALL_WINDOW steps (hand space; posture goals: rad)."""
ROLLOUT_STEPS = 120
"""Longest anticipated line (steps of the forward model)."""
RECHECK = 0.3
"""On the route, the line is anticipated again once the route left is this much shorter
than where it was last anticipated (and the current node has changed)."""
ROLLOUT_SLACK = 0.05
"""The anticipated line is free when it ends this much beyond the tolerance of the goal
(the forward model's own error)."""
MAX_STALLS = 20
"""Stalls in a trial after which it ends as "stuck"."""
DAMPING = 0.01
"""Damping mu^2 of the least-squares step."""
CLEARANCE = StraightParams.clearance
"""The default of StraightParams.clearance."""
NODE_CLEARANCE = StraightParams.node_clearance
"""The default of StraightParams.node_clearance."""
SEED_WEIGHT = 6.0
"""A manifold node's distance-field value per unit of its predicted hand's distance to the target."""
DETOUR = 4.0
"""Until the first stall, the line is taken even against anticipation where the route is
longer than DETOUR times the straight distance (the sparse graph of many joints offers long routes)."""
REFINE_PRIOR = 0.1
"""With StraightParams.jacobian "refined": the weight of the model's Jacobian, in mean squared
learned steps (a step of the trial as long as the learned one weighs about 1 / REFINE_PRIOR
times as much; see `refined_jacobian`)."""
REFINE_SPAN = 1.0
"""With "refined": an executed step's weight falls by e as the posture moves this many learned
steps (norms) away from it (the Jacobian changes along the way; a step's length, not its age,
says how much)."""
DROP_RADIUS = 1.5
"""After a stall, manifold nodes within this many theta_P (posture distance) stop being goals for the trial."""


class StraightSlot(IntEnum):
    """The straight controller's integer state (StraightState.slots)."""

    CUR = 0
    """The current node."""
    ROUTE = 1
    """1 while the route is followed, 0 on the line."""
    STALLS = 2
    """Stalls in this trial."""
    SEEN = 3
    """Distances recorded in the progress window (up to STALL_WINDOW)."""
    PLANNED = 4
    """1 when `dist` holds the distance field of the goal in `goal`."""
    CHECKED = 5
    """The node at which the line was last anticipated."""
    BEST = 6
    """The goal manifold's node nearest the goal (-1: none): after a stall, the posture the
    line's null space pulls toward."""
    TARGET = 7
    """The route node being moved toward (-1: none yet). It only ever moves down the
    distance field, so the route cannot chatter between two nodes whose routes point at
    each other."""
    LAUNCH = 8
    """The route's end the line last set out from (-1: none)."""


class StraightConfig(NamedTuple):
    models: LocalModels
    node_hand: np.ndarray
    """(n_nodes, dim) the hand the forward model predicts at each node's posture."""
    planner: Planner
    """Goal activation's inputs (the mode's activation, tau, xi, the hand network and
    mapping), with the controller's own inhibition: the posture nodes whose arm, as the
    forward model predicts it at the node's posture, meets an obstacle grown by
    node_clearance (finer than the mapping's, which knows locations only to theta_L)."""
    rects: np.ndarray
    """Obstacles (n, 2 dim), grown by StraightParams.clearance."""
    base: np.ndarray
    """(dim,) where the arm is mounted: its predicted arm's first segment starts there."""
    drop_radius: float
    """DROP_RADIUS * theta_P."""
    hinge_at_q: bool
    """With hinge slopes (StraightParams.slopes): the line's Jacobian from the hinges where the
    forward model puts them at the current posture, turning the sensed hand."""
    in_cost: np.ndarray
    """(2, n_in_edges) each in-edge's cost for the distance field, by GoalKind: the length
    of its predicted hand movement (location goals) or of its posture movement (posture
    goals); computed once, so planning reads them in order instead of two nodes' rows."""
    refine: bool
    """StraightParams.jacobian == "refined": the executed steps refine the line's Jacobian."""
    prior: float
    """REFINE_PRIOR times the mean squared learned step: the weight of the model's Jacobian
    against the trial's steps (rad^2)."""
    span: float
    """REFINE_SPAN times the norm of the learned step (rad): an executed step's weight falls
    by e as the posture moves this far."""
    track: bool
    """StraightParams.line == "corridor": the line steers back onto the line from where it set out."""


class StraightState(NamedTuple):
    slots: np.ndarray
    """int64 (len(StraightSlot),)."""
    dist: np.ndarray
    """(n_nodes,) the distance field of the planned goal (inf: no route)."""
    goal: np.ndarray
    """The goal `dist` was planned for."""
    goal_kind: np.ndarray
    """(1,) its kind."""
    window: np.ndarray
    """(STALL_WINDOW,) the latest distances to the goal, a ring."""
    jac: np.ndarray
    """(dim, n_joints) scratch: the free joints' hand Jacobian."""
    free: np.ndarray
    """(n_joints,) scratch: the joints not frozen at their range."""
    pts: np.ndarray
    """(n_points, dim) scratch: predicted arm points."""
    nxt: np.ndarray
    """(n_joints,) scratch: the next posture."""
    hand: np.ndarray
    """(dim,) scratch: the hand the line starts from."""
    sim_q: np.ndarray
    """(n_joints,) scratch: the anticipated posture."""
    sim_cmd: np.ndarray
    """(n_joints,) scratch: the anticipated command."""
    checked: np.ndarray
    """(1,) the distance field's value where the line was last anticipated."""
    seeded: np.ndarray
    """(n_nodes,) bool: the goal manifold's nodes the distance field starts from."""
    dropped: np.ndarray
    """(n_nodes,) bool: manifold nodes dropped in this trial, near a posture where the line
    stalled (see `drop_seeds`)."""
    jh: np.ndarray
    """(dim, n_joints) scratch: the hand's Jacobian."""
    walk: Walk
    """The posture nodes near the arm, for the search of the current node after every step."""
    sqq: np.ndarray
    """(n_joints, n_joints) the trial's executed steps, sum of w dq dq^T (w: each step's
    weight, fading with the posture's way since; see `executed_step`)."""
    sxq: np.ndarray
    """(dim, n_joints) sum of w dh dq^T (dh: the sensed hand's change)."""
    prev_hand: np.ndarray
    """(dim,) the sensed hand before the last step."""
    origin: np.ndarray
    """(dim,) where the line set out from: the sensed hand at the start, or where the line
    resumed after the route (StraightParams.line "corridor" steers back onto the line from it)."""
    chol: np.ndarray
    """(n_joints, n_joints) scratch: a Cholesky factor."""
    row: np.ndarray
    """(n_joints,) scratch: an executed step's posture change."""

    @classmethod
    def new(cls, n_nodes: int, n_joints: int, skin: float, n_points: int | None = None,
            dim: int = 2) -> "StraightState":
        """A fresh state for a network of n_nodes, an arm of n_joints sensing n_points (default
        one per joint) in dim dimensions, and a walk list of that skin."""
        n, nj = n_nodes, n_joints
        P = nj if n_points is None else n_points
        return cls(slots=np.zeros(len(StraightSlot), np.int64), dist=np.full(n, np.inf), goal=np.zeros(max(nj, dim)),
                   goal_kind=np.full(1, -1, np.int64), window=np.zeros(STALL_WINDOW), jac=np.zeros((dim, nj)),
                   free=np.ones(nj, np.bool_), pts=np.zeros((P, dim)), nxt=np.zeros(nj), hand=np.zeros(dim),
                   sim_q=np.zeros(nj), sim_cmd=np.zeros(nj), checked=np.zeros(1), seeded=np.zeros(n, np.bool_),
                   dropped=np.zeros(n, np.bool_), jh=np.zeros((dim, nj)), walk=new_walk(nj, skin),
                   sqq=np.zeros((nj, nj)), sxq=np.zeros((dim, nj)), prev_hand=np.zeros(dim), origin=np.zeros(dim),
                   chol=np.zeros((nj, nj)), row=np.zeros(nj))


def build(model, params, mode: str, rects=None):
    """Config and state from the learned model only (the arm is not read but for its
    number of joints)."""
    from ..errors import SurereachError
    if model.forward.empty:
        raise SurereachError("the straight controller needs the learned forward model, and this model has none "
                             "(a model file of format 1): learn_more(steps) fills it in")
    lm = model.local_models(params.slopes)
    nodes = model.posture_net.nodes
    n, nj = nodes.shape
    dim, base = model.arm.dim, model.arm.base
    points = _node_points(model, lm)
    rects = np.zeros((0, 2 * dim)) if rects is None else np.asarray(rects, np.float64).reshape(-1, 2 * dim)
    grown = np.ascontiguousarray(rects + np.array([-params.clearance] * dim + [params.clearance] * dim))
    g = model.planning_graph()
    inhibited = _inhibited(lm, points, rects, base, params.node_clearance)
    planner = Planner(MODE_CODES[mode], params.tau, params.xi, params.gamma, inhibited,
                      model.location_net.node_index(), g.cols["hand"], *unweighted(n))
    node_hand = np.ascontiguousarray(points[:, -dim:])
    cfg = StraightConfig(lm, node_hand, planner, grown, np.array(base, np.float64), DROP_RADIUS * model.params.theta_p,
                         params.slopes == "hinge", in_edge_costs(g.arrays.in_indptr, g.arrays.in_src, node_hand, nodes),
                         params.jacobian == "refined", max(REFINE_PRIOR * float(np.mean(lm.step ** 2)), 1e-12),
                         REFINE_SPAN * float(np.sqrt(np.sum(lm.step ** 2))), params.line == "corridor")
    return cfg, StraightState.new(n, nj, WALK_SKIN * model.params.theta_p, points.shape[1] // dim, dim)


def _node_points(model, lm) -> np.ndarray:
    """Every arm point the forward model predicts at each node's own posture, the hand last."""
    nodes = model.posture_net.nodes
    return lm.mean_x + np.einsum("nrj,nj->nr", lm.jac, nodes - lm.mean_q)


def _inhibited(lm, points, rects, base, margin: float) -> np.ndarray:
    n, dim = points.shape[0], base.shape[0]
    if not len(rects):
        return np.zeros(n, np.bool_)
    node_grown = rects + np.array([-margin] * dim + [margin] * dim)
    return predicted_hits(np.ascontiguousarray(points.reshape(n, -1, dim)), lm.known, np.asarray(base, np.float64),
                          np.ascontiguousarray(node_grown))


def inhibit(model, graph, rects, params) -> np.ndarray:
    """The posture nodes whose arm, as the forward model predicts it at the node, comes within
    node_clearance of an obstacle (the ones the distance field avoids)."""
    lm = model.local_models(params.slopes)
    dim = model.arm.dim
    return _inhibited(lm, _node_points(model, lm), np.asarray(rects, np.float64).reshape(-1, 2 * dim), model.arm.base,
                      params.node_clearance)


@nb.njit(cache=True, inline="always")
def _goal_distance(q, pts, task):
    goal = task.goal
    if task.goal_kind == GoalKind.LOCATION:
        return distance(pts[pts.shape[0] - 1], goal)
    return posture_distance(q, goal, task.wrap)


@nb.njit(cache=True, inline="always")
def start(q, pts, task, body, cfg, state):
    """Plan the distance field for the goal (unless it is the one planned last), find the
    current node, clear the progress window."""
    s = state.slots
    same = s[StraightSlot.PLANNED] == 1 and state.goal_kind[0] == task.goal_kind
    if same:
        for i in range(task.goal.shape[0]):
            if state.goal[i] != task.goal[i]:
                same = False
                break
    if not same:
        state.dropped[:] = False
        s[StraightSlot.BEST] = distance_field(task, cfg.planner, cfg.node_hand, cfg.in_cost, SEED_WEIGHT,
                                              body.index.nodes, body.graph.in_indptr, body.graph.in_src,
                                              state.dist, state.seeded, state.dropped)
        for i in range(task.goal.shape[0]):
            state.goal[i] = task.goal[i]
        state.goal_kind[0] = task.goal_kind
        s[StraightSlot.PLANNED] = 1
    c, _ = index_nearest(q, body.index)
    state.walk.meta[2] = 0.0
    state.sqq[:, :] = 0.0
    state.sxq[:, :] = 0.0
    h = pts.shape[0] - 1
    for k in range(state.prev_hand.shape[0]):
        state.prev_hand[k] = pts[h, k]
        state.origin[k] = pts[h, k]
    s[StraightSlot.CUR] = c
    s[StraightSlot.STALLS] = 0
    s[StraightSlot.SEEN] = 0
    s[StraightSlot.TARGET] = -1
    s[StraightSlot.LAUNCH] = -1
    s[StraightSlot.CHECKED] = c
    state.checked[0] = state.dist[c]
    if line_is_free(q, task, cfg, state, body) or state.dist[c] > DETOUR * _goal_distance(q, pts, task):
        s[StraightSlot.ROUTE] = 0
    else:
        # the route, if there is one from here (else the line may still get through)
        g = body.graph
        r = route_node(c, 1, task.goal_kind, state.dist, cfg.node_hand, body.index.nodes, g.out_indptr, g.out_dst)
        s[StraightSlot.ROUTE] = 1 if r != c or np.isfinite(state.dist[c]) else 0


@nb.njit(cache=True)
def _line_location(q, hand, goal, r, jh, lo, hi, step, J, free, nodes, cmd, held, origin, track):
    """The resolved-rate hand step toward goal into cmd with the hand Jacobian jh (dim, nj),
    joints frozen at their learned range (and the held ones, `held`, throughout), the null
    space pulling toward route node r with what the learned step leaves of each joint (the
    hand's step is never shrunk for it). With `track`, toward the point HAND_STEP along the
    line from `origin` to goal beyond the hand's projection on it (back onto the line)."""
    nj = q.shape[0]
    dim = hand.shape[0]
    e = np.empty(dim)
    for k in range(dim):
        e[k] = goal[k] - hand[k]
    d = distance(hand, goal)
    length = distance(origin, goal)
    if track and length > 0.0:
        along = 0.0
        for k in range(dim):
            along += (hand[k] - origin[k]) * (goal[k] - origin[k])
        ahead = min(max(along / length, 0.0) + HAND_STEP, length)
        for k in range(dim):
            e[k] = origin[k] + ahead * (goal[k] - origin[k]) / length - hand[k]
        d = 0.0
        for k in range(dim):
            d += e[k] * e[k]
        d = math.sqrt(d)
    if d > HAND_STEP:
        for k in range(dim):
            e[k] *= HAND_STEP / d
    ez = np.empty(dim)
    jz = np.empty(dim)
    y = np.empty(dim)
    ones = np.ones(nj)
    for j in range(nj):
        free[j] = not held[j]
    for _ in range(nj):
        for j in range(nj):
            for k in range(dim):
                J[k, j] = jh[k, j] if free[j] else 0.0
        # the null-space pull z, minus its part the hand task sees: z - J^T A^-1 J z, A = J J^T + mu^2
        jz[:] = 0.0
        for j in range(nj):
            z = NULL_GAIN * (nodes[r, j] - q[j]) if free[j] else 0.0
            cmd[j] = z
            for k in range(dim):
                jz[k] += J[k, j] * z
        for k in range(dim):
            ez[k] = e[k] - jz[k]
        damped_solve(J, ez, DAMPING, y, ones)
        frozen = False
        for j in range(nj):
            cmd[j] += _row_dot(J, j, y)
            if free[j] and (q[j] + cmd[j] > hi[j] or q[j] + cmd[j] < lo[j]):
                free[j] = False
                frozen = True
        if not frozen:
            break
    # cmd = task t + null part; the null part scaled by the largest a in [0, 1] that keeps
    # every joint within its step (if the task alone exceeds a step, _limit scales it)
    damped_solve(J, e, DAMPING, y, ones)
    a = 1.0
    for j in range(nj):
        if not free[j]:
            cmd[j] = 0.0
            continue
        t = _row_dot(J, j, y)
        n = cmd[j] - t
        if n != 0.0:
            a = min(a, max(0.0, (step[j] - (t if n > 0.0 else -t)) / abs(n)))
    for j in range(nj):
        if free[j]:
            t = _row_dot(J, j, y)
            cmd[j] = t + a * (cmd[j] - t)


@nb.njit(cache=True, inline="always")
def _row_dot(J, j, y):
    """(J^T y)[j], summed in row order."""
    v = J[0, j] * y[0]
    for k in range(1, y.shape[0]):
        v += J[k, j] * y[k]
    return v


@nb.njit(cache=True, inline="always")
def _toward(q, target, cmd, wrap):
    """The step from q to target, a wrapping joint the short way round."""
    for j in range(q.shape[0]):
        cmd[j] = joint_change(target[j], q[j], wrap[j])


@nb.njit(cache=True, inline="always")
def _hold(cmd, held):
    """No command for a held joint (constraints.Frozen)."""
    for j in range(cmd.shape[0]):
        if held[j]:
            cmd[j] = 0.0


@nb.njit(cache=True)
def _blocked(q, cmd, c, routed, rects, base, models, nxt, pts, inhibited, index):
    """Whether the posture q + cmd is forbidden: its nearest node is inhibited (while the
    current node c is not, leaving an inhibited region being allowed, and c has a route,
    `routed`: where obstacle inhibition leaves no route to the goal the line may still get
    there), or the arm the forward model predicts there meets an obstacle."""
    if rects.shape[0] == 0:
        return False          # without obstacles no node is inhibited
    for j in range(q.shape[0]):
        nxt[j] = q[j] + cmd[j]
    n, _ = index_nearest_from(nxt, index, c)
    if routed and inhibited[n] and not inhibited[c]:
        return True
    dim = pts.shape[1]
    for p in range(pts.shape[0]):
        for k in range(dim):
            pts[p, k] = local_predict(models, c, nxt, dim * p + k)
    return arm_hits(pts, base, rects)


@nb.njit(cache=True, inline="always")
def _limit(q, cmd, models, wrap):
    """cmd within the learned largest step (scaled as a whole) and the learned range (but
    for a wrapping joint, which has none: across +-pi is the short way)."""
    lo, hi = models.q_lo, models.q_hi
    scale_to_step(cmd, models.step)
    for j in range(q.shape[0]):
        if not wrap[j]:
            cmd[j] = min(max(q[j] + cmd[j], lo[j]), hi[j]) - q[j]


@nb.njit(cache=True)
def _hand_jacobian(q, hand, c, cfg, out):
    """The hand's Jacobian at posture q with the hand at `hand`: node c's slopes, or with
    hinge slopes (a planar chain), the hinges where node c's model puts them at q (joint j
    about point j - 1, the first about the origin), turning the hand where it is, into out
    (dim, nj)."""
    m = cfg.models
    nj = q.shape[0]
    dim = hand.shape[0]
    if not cfg.hinge_at_q:
        hr = m.jac.shape[1] - dim
        for j in range(nj):
            for k in range(dim):
                out[k, j] = m.jac[c, hr + k, j]
        return out
    hx, hy = hand[0], hand[1]
    px = 0.0
    py = 0.0
    for j in range(nj):
        if j > 0:
            px = local_predict(m, c, q, 2 * (j - 1))
            py = local_predict(m, c, q, 2 * (j - 1) + 1)
        out[0, j] = -(hy - py)
        out[1, j] = hx - px
    return out


@nb.njit(cache=True, inline="always")
def _line(q, sensed, task, c, r, cfg, state, nodes, cmd, executed=True):
    """The line's command from posture q with the hand at `sensed` (dim,), at node c (on the
    arm, `executed`, with the Jacobian refined by the trial's steps if so chosen; in a
    rollout the model's alone)."""
    if task.goal_kind == GoalKind.LOCATION:
        hand = state.hand
        for k in range(hand.shape[0]):
            hand[k] = sensed[k]
        jh = _hand_jacobian(q, hand, c, cfg, state.jh)
        if executed and cfg.refine:
            refined_jacobian(jh, state.sqq, state.sxq, cfg.prior, state.chol)
        m = cfg.models
        _line_location(q, hand, task.goal, r, jh, m.q_lo, m.q_hi, m.step, state.jac, state.free, nodes, cmd,
                       task.bounds.held, state.origin, executed and cfg.track)
    else:
        _toward(q, task.goal, cmd, task.wrap)
        _hold(cmd, task.bounds.held)


@nb.njit(cache=True, inline="always")
def _walk_nearest(x, c, body):
    """A node near x found by walking the posture graph from c to ever nearer neighbours
    (in and out): the anticipated line moves a little per step, so this is almost always
    the nearest node, at the cost of a few distances instead of a grid search."""
    g = body.graph
    nodes = body.index.nodes
    bd = 0.0
    for i in range(x.shape[0]):
        bd += (nodes[c, i] - x[i]) ** 2
    moved = True
    while moved:
        moved = False
        for side in range(2):
            lo_k = g.out_indptr[c] if side == 0 else g.in_indptr[c]
            hi_k = g.out_indptr[c + 1] if side == 0 else g.in_indptr[c + 1]
            for k in range(lo_k, hi_k):
                v = g.out_dst[k] if side == 0 else g.in_src[k]
                d2 = 0.0
                for i in range(x.shape[0]):
                    d2 += (nodes[v, i] - x[i]) ** 2
                if d2 < bd:
                    bd = d2
                    c = v
                    moved = True
    return c


@nb.njit(cache=True)
def line_is_free(q, task, cfg, state, body):
    """Anticipation (forward planning): whether the line, run from q on the learned forward
    model instead of the arm (no noise), brings the predicted hand (or posture) within
    task.tol + ROLLOUT_SLACK of the goal without a stall and without a forbidden posture."""
    nodes = body.index.nodes
    models = cfg.models
    qs = state.sim_q
    cmd = state.sim_cmd
    nj = q.shape[0]
    for j in range(nj):
        qs[j] = q[j]
    hand = state.hand
    dim = hand.shape[0]
    hr = models.mean_x.shape[1] - dim
    location = task.goal_kind == GoalKind.LOCATION
    mark = np.inf
    c, _ = index_nearest_from(qs, body.index, state.slots[StraightSlot.CUR])
    last_c = -1
    r = -1
    for t in range(ROLLOUT_STEPS):
        c = _walk_nearest(qs, c, body)
        if c != last_c:
            r = route_node(c, LOOKAHEAD, task.goal_kind, state.dist, cfg.node_hand, nodes, body.graph.out_indptr,
                           body.graph.out_dst)
            last_c = c
        for k in range(dim):
            hand[k] = local_predict(models, c, qs, hr + k)
        d = distance(hand, task.goal) if location else posture_distance(qs, task.goal, task.wrap)
        if d <= task.tol + ROLLOUT_SLACK:
            return True
        if t % STALL_WINDOW == 0:
            if mark - d < STALL_PROGRESS:
                return False
            mark = d
        _line(qs, hand, task, c, r, cfg, state, nodes, cmd, False)
        if _blocked(qs, cmd, c, np.isfinite(state.dist[c]), cfg.rects, cfg.base, models, state.nxt, state.pts,
                    cfg.planner.inhibited, body.index):
            return False
        _limit(qs, cmd, models, task.wrap)
        for j in range(nj):
            qs[j] += cmd[j]
    return False


@nb.njit(cache=True, inline="always")
def _set_origin(hand, state):
    """The line sets out (again) from the sensed hand."""
    for k in range(state.origin.shape[0]):
        state.origin[k] = hand[k]


@nb.njit(cache=True, inline="always")
def command(q, pts, task, body, cfg, state, cmd):
    """The next command into cmd: on the line, or along the route (see the module docstring)."""
    s = state.slots
    dist = state.dist
    nodes = body.index.nodes
    c = s[StraightSlot.CUR]
    if at_goal(q, pts, task, c):
        return Reason.REACHED
    if s[StraightSlot.STALLS] > MAX_STALLS:
        return Reason.STUCK
    h = pts.shape[0] - 1
    if s[StraightSlot.ROUTE] and c != s[StraightSlot.CHECKED] and dist[c] < state.checked[0] - RECHECK:
        s[StraightSlot.CHECKED] = c
        state.checked[0] = dist[c]
        if line_is_free(q, task, cfg, state, body) or (s[StraightSlot.STALLS] == 0 and dist[c] > DETOUR * _goal_distance(q, pts, task)):
            s[StraightSlot.ROUTE] = 0
            s[StraightSlot.SEEN] = 0
            _set_origin(pts[h], state)
    r = route_node(c, LOOKAHEAD, task.goal_kind, dist, cfg.node_hand, nodes, body.graph.out_indptr,
                   body.graph.out_dst)
    pull = s[StraightSlot.BEST] if s[StraightSlot.STALLS] > 0 and s[StraightSlot.BEST] >= 0 else r
    if not s[StraightSlot.ROUTE]:
        _line(q, pts[h], task, c, pull, cfg, state, nodes, cmd)
        if _blocked(q, cmd, c, np.isfinite(dist[c]), cfg.rects, cfg.base, cfg.models, state.nxt, state.pts, cfg.planner.inhibited,
                    body.index):
            s[StraightSlot.ROUTE] = 1
            s[StraightSlot.TARGET] = -1
            s[StraightSlot.CHECKED] = c
            state.checked[0] = min(state.checked[0], dist[c])
    if s[StraightSlot.ROUTE]:
        t = s[StraightSlot.TARGET]
        if t < 0 or dist[r] < dist[t]:
            t = r
            s[StraightSlot.TARGET] = r
        if t != c:
            _toward(q, nodes[t], cmd, task.wrap)
            _hold(cmd, task.bounds.held)
        elif not np.isfinite(dist[c]):
            return Reason.DEAD_END
        else:
            # at the end of the route (on the goal manifold): the line again
            s[StraightSlot.LAUNCH] = c
            s[StraightSlot.ROUTE] = 0
            s[StraightSlot.SEEN] = 0
            _set_origin(pts[h], state)
            _line(q, pts[h], task, c, pull, cfg, state, nodes, cmd)
        if _blocked(q, cmd, c, False, cfg.rects, cfg.base, cfg.models, state.nxt, state.pts, cfg.planner.inhibited,
                    body.index):
            # the arm predicted one step along the route meets an obstacle: the line, if that is clear
            _line(q, pts[h], task, c, r, cfg, state, nodes, cmd)
            if _blocked(q, cmd, c, False, cfg.rects, cfg.base, cfg.models, state.nxt, state.pts, cfg.planner.inhibited,
                        body.index):
                return Reason.DEAD_END
    _limit(q, cmd, cfg.models, task.wrap)
    return CONTINUE


@nb.njit(cache=True, inline="always")
def moved(q, qp, pts, task, body, cfg, state):
    """The new current node; a stall of the line (too little progress over the window)
    hands the movement to the route."""
    s = state.slots
    if cfg.refine:
        executed_step(q, qp, pts[pts.shape[0] - 1], task.wrap, cfg.span, state)
    c, _ = index_nearest_walk(q, body.index, s[StraightSlot.CUR], state.walk)   # the arm moved a step
    s[StraightSlot.CUR] = c
    w = state.window
    k = s[StraightSlot.SEEN]
    d = _goal_distance(q, pts, task)
    if k >= STALL_WINDOW:
        before = w[k % STALL_WINDOW]
        if not s[StraightSlot.ROUTE] and before - d < STALL_PROGRESS:
            s[StraightSlot.ROUTE] = 1
            s[StraightSlot.TARGET] = -1
            s[StraightSlot.CHECKED] = c
            state.checked[0] = min(state.checked[0], state.dist[c])
            s[StraightSlot.STALLS] += 1
            s[StraightSlot.SEEN] = 0
            if task.goal_kind == GoalKind.LOCATION:
                drop_seeds(q, s[StraightSlot.LAUNCH], task, body, cfg, state)
            return
    w[k % STALL_WINDOW] = d
    s[StraightSlot.SEEN] = k + 1


@nb.njit(cache=True)
def executed_step(q, qp, hand, wrap, span, state):
    """Add the step just executed, qp -> q with the sensed hand moving from state.prev_hand to
    `hand`, to the trial's step statistics, the older steps' weight times exp(-|dq| / span)."""
    nj = q.shape[0]
    dim = hand.shape[0]
    dq = state.row
    n2 = 0.0
    for j in range(nj):
        dq[j] = joint_change(q[j], qp[j], wrap[j])
        n2 += dq[j] * dq[j]
    memory = math.exp(-math.sqrt(n2) / span)
    for i in range(nj):
        for j in range(nj):
            state.sqq[i, j] = memory * state.sqq[i, j] + dq[i] * dq[j]
    for k in range(dim):
        dh = hand[k] - state.prev_hand[k]
        for j in range(nj):
            state.sxq[k, j] = memory * state.sxq[k, j] + dh * dq[j]
        state.prev_hand[k] = hand[k]


@nb.njit(cache=True)
def refined_jacobian(jh, sqq, sxq, prior, A):
    """jh (dim, nj), the model's hand Jacobian, refined in place by the trial's executed steps:
    the J minimising sum_t w_t |dh_t - J dq_t|^2 + prior |J - J_model|^2, that is
    J = (prior J_model + S_xq)(prior I + S_qq)^-1 (A: (nj, nj) room for prior I + S_qq).
    Along the directions the recent steps moved, the sensed hand changes decide (the secant,
    as Broyden's update and visual servoing estimate it); along the others, the model."""
    nj = jh.shape[1]
    for i in range(nj):
        for j in range(nj):
            A[i, j] = sqq[i, j] + (prior if i == j else 0.0)
    for k in range(jh.shape[0]):
        for j in range(nj):
            jh[k, j] = prior * jh[k, j] + sxq[k, j]
    solve_rows(A, jh, A)


@nb.njit(cache=True)
def drop_seeds(q, launch, task, body, cfg, state):
    """After a stall: the manifold nodes within DROP_RADIUS theta_P of the posture q, and the
    route's end `launch` the line last set out from (-1: none), are no goal for the rest
    of the trial (the line could not get from there to the target: a joint limit, or too
    few nodes there to show the way), unless they are all that is left, and the distance
    field is planned again without them, so the route leads to the rest of the manifold.
    The field then no longer belongs to the goal alone: the next trial plans its own."""
    if task.goal_kind != GoalKind.LOCATION:
        return                 # a posture goal seeds no manifold (see distance_field)
    nodes = body.index.nodes
    # the seeded nodes are among the goal's location node's mapping column: scan only those
    planner = cfg.planner
    l, _ = index_nearest(task.goal, planner.hand_index)
    col = planner.cols.posture[planner.cols.indptr[l]:planner.cols.indptr[l + 1]]
    near = 0
    rest = 0
    for p in col:
        if state.seeded[p]:
            if _drops(p, q, launch, nodes, cfg.drop_radius):
                near += 1
            else:
                rest += 1
    if near == 0 or rest == 0:
        return
    for p in col:
        if state.seeded[p] and _drops(p, q, launch, nodes, cfg.drop_radius):
            state.dropped[p] = True
    s = state.slots
    s[StraightSlot.BEST] = distance_field(task, cfg.planner, cfg.node_hand, cfg.in_cost, SEED_WEIGHT, nodes,
                                          body.graph.in_indptr, body.graph.in_src, state.dist,
                                          state.seeded, state.dropped)
    s[StraightSlot.PLANNED] = 0
    s[StraightSlot.TARGET] = -1


@nb.njit(cache=True, inline="always")
def _drops(p, q, launch, nodes, radius):
    if p == launch:
        return True
    d2 = 0.0
    for j in range(q.shape[0]):
        d2 += (nodes[p, j] - q[j]) ** 2
    return d2 < radius * radius


def _controller():
    from .base import Controller
    return Controller("straight", StraightConfig, build, start, command, moved,
                      "the hand straight to the target from the learned forward model; the graph's route "
                      "where the line stalls or meets an obstacle", reads_activity=False, params=StraightParams,
                      inhibit=inhibit)


CONTROLLER = _controller()
