"""The reaching loop (Sec. 2.2): current node, most active neighbour, motor codes, transitions.

The arm's current node is the posture node nearest its proprioception. It moves
toward the most active non-inhibited out-neighbour by executing that edge's motor
code (or, with ReachParams.motor="node", by stepping toward the neighbour's node
position). With the distance rule the current node is searched again only after the
arm has moved at least the edge's length d from where it started the edge; with NNEM
after every movement. Every node that becomes current is inhibited for the rest of the
trial. The simulator checks every segment against every obstacle after every step.

A trial ends with one of REASONS:
- "reached": the hand is within tolerance of the target (posture goals: the current
  node is the goal node or the posture is within posture_tolerance);
- "stuck": the most active node was reached (stop_rule) and extra transitions are used up;
- "dead_end": every neighbour of the current node is inhibited or without activity;
- "collision": the next movement would have made a segment of the arm meet an obstacle
  (the simulator refuses it, so no recorded posture ever touches an obstacle);
- "step_cap": ReachParams.step_cap steps were taken.

The whole loop, goal activation and propagation included, is Numba: `run_trials`
evaluates a batch of trials with no Python per step or per trial.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numba as nb
import numpy as np

from .arm import arm_hits, arm_step, forward_one, standard_normal
from .planning import activate_location, propagate
from .tgng import grid_nearest
from .validation import check_int

__all__ = ["Trajectory", "REASONS"]

REASONS = ("reached", "stuck", "dead_end", "collision", "step_cap")
REACHED, STUCK, DEAD_END, COLLISION, STEP_CAP = range(5)


@nb.njit(cache=True)
def _at_goal(q, pts, goal, goal_node, c, tol):
    if goal_node < 0:
        dx = pts[pts.shape[0] - 1, 0] - goal[0]
        dy = pts[pts.shape[0] - 1, 1] - goal[1]
        return dx * dx + dy * dy <= tol * tol
    if c == goal_node:
        return True
    d2 = 0.0
    for j in range(q.shape[0]):
        d2 += (q[j] - goal[j]) ** 2
    return d2 <= tol * tol


# Controller configuration (int64 array) and state (int64 array) indices.
STOP_LOCAL, EXTRA, NNEM_RULE, MOTOR_NODE, MAX_EDGE_STEPS, STEP_CAP_CFG, APPROACH_STEPS = range(7)
SOFT, SMOOTH = range(2)
CUR, BEST, EDGE, EDGE_STEPS, FIRED, LEFT, NEW_NODE, IN_EDGE, MOVES, APPROACHING, APPROACH_USED = range(11)
N_STATE = 11
CONTINUE = -1
CONTINUE_GRAPH = -2  # internal: the approach handed control back to the graph


@nb.njit(cache=True)
def controller_start(q, act, grid, cfg, state, visits):
    """Begin a movement from posture q: the current node is the one nearest q."""
    nodes, cell_head, node_next, glo, gcell, gshape, gstrides = grid
    visits[:] = 0
    c, _ = grid_nearest(q, nodes, cell_head, node_next, glo, gcell, gshape, gstrides, np.inf)
    visits[c] = 1
    state[:] = 0
    state[CUR] = c
    state[BEST] = -1
    state[EDGE] = -1
    state[LEFT] = cfg[EXTRA]
    state[NEW_NODE] = 1
    gmax = 0.0
    for p in range(act.shape[0]):
        gmax = max(gmax, act[p])
    return gmax


@nb.njit(cache=True)
def _solve_spd_rows(A, R):
    """R <- R A^-1 for a small symmetric positive definite A, by Cholesky (no LAPACK, so
    no SciPy needed by Numba)."""
    n = A.shape[0]
    L = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1):
            v = A[i, j]
            for k in range(j):
                v -= L[i, k] * L[j, k]
            L[i, j] = math.sqrt(v) if i == j else v / L[j, j]
    for r in range(R.shape[0]):
        # solve A x = R[r] (A symmetric, so x = R[r] A^-1): L y = b, then L^T x = y
        for i in range(n):
            v = R[r, i]
            for k in range(i):
                v -= L[i, k] * R[r, k]
            R[r, i] = v / L[i, i]
        for i in range(n - 1, -1, -1):
            v = R[r, i]
            for k in range(i + 1, n):
                v -= L[k, i] * R[r, k]
            R[r, i] = v / L[i, i]


@nb.njit(cache=True)
def approach_command(q, hand, goal, c, graph, nodes, max_step, cmd):
    """A damped least-squares step of the hand toward the goal, with a Jacobian fitted to
    learned data only: the current node's graph neighbours, their postures and the hand
    positions the mapping expects for them. Returns False when there is too little data."""
    out_indptr, out_dst, in_indptr, in_src, expected = graph[0], graph[1], graph[4], graph[5], graph[6]
    nj = q.shape[0]
    if not np.isfinite(expected[c, 0]):
        return False
    A = np.eye(nj) * 1e-6
    B = np.zeros((2, nj))
    count = 0
    for side in range(2):
        lo_k = out_indptr[c] if side == 0 else in_indptr[c]
        hi_k = out_indptr[c + 1] if side == 0 else in_indptr[c + 1]
        for k in range(lo_k, hi_k):
            v = out_dst[k] if side == 0 else in_src[k]
            if not np.isfinite(expected[v, 0]):
                continue
            count += 1
            for i in range(nj):
                di = nodes[v, i] - nodes[c, i]
                for j in range(nj):
                    A[i, j] += di * (nodes[v, j] - nodes[c, j])
                for r in range(2):
                    B[r, i] += (expected[v, r] - expected[c, r]) * di
    if count < 2:
        return False
    J = B.copy()
    _solve_spd_rows(A, J)                    # J = B A^-1 (A symmetric positive definite)
    mu2 = 0.01
    a00 = mu2
    a01 = 0.0
    a11 = mu2
    for j in range(nj):
        a00 += J[0, j] * J[0, j]
        a01 += J[0, j] * J[1, j]
        a11 += J[1, j] * J[1, j]
    e0 = goal[0] - hand[0]
    e1 = goal[1] - hand[1]
    det = a00 * a11 - a01 * a01
    y = np.empty(2)
    y[0] = (a11 * e0 - a01 * e1) / det
    y[1] = (a00 * e1 - a01 * e0) / det
    s = 0.0
    for j in range(nj):
        cmd[j] = J[0, j] * y[0] + J[1, j] * y[1]
        s = max(s, abs(cmd[j]) / max_step[j])
    if s > 1.0:
        for j in range(nj):
            cmd[j] /= s
    return True


@nb.njit(cache=True)
def _approach_step(q, pts, goal, goal_node, tol, graph, nodes, max_step, cfg, state, cmd):
    """One step of the final approach; when its step budget (for the whole trial) is used
    up or the learned data do not fit a Jacobian, control returns to the graph."""
    if _at_goal(q, pts, goal, goal_node, state[CUR], tol):
        return REACHED
    if state[APPROACH_USED] < cfg[APPROACH_STEPS] and approach_command(
            q, pts[pts.shape[0] - 1], goal, state[CUR], graph, nodes, max_step, cmd):
        state[APPROACH_USED] += 1
        return CONTINUE
    state[APPROACH_USED] = cfg[APPROACH_STEPS]
    state[APPROACHING] = 0
    state[IN_EDGE] = 0
    state[NEW_NODE] = 1
    return CONTINUE_GRAPH


@nb.njit(cache=True)
def controller_command(q, pts, goal, goal_node, tol, gmax, act, inhibited, graph, grid, max_step,
                       cfg, fcfg, state, visits, qs, last, cmd):
    """The next motor command into cmd (returns CONTINUE), or the reason the movement ends.

    When no edge is being followed, decide: stop at the goal, apply the stop rule at a
    new current node, choose the most active available neighbour (a node visited k
    times counts with activity * inhibition**k).
    """
    out_indptr, out_dst, out_code = graph[0], graph[1], graph[2]
    nodes = grid[0]
    nj = q.shape[0]
    if state[APPROACHING]:
        status = _approach_step(q, pts, goal, goal_node, tol, graph, nodes, max_step, cfg, state, cmd)
        if status != CONTINUE_GRAPH:
            return status
    if state[IN_EDGE] == 0:
        c = state[CUR]
        if _at_goal(q, pts, goal, goal_node, c, tol):
            return REACHED
        best = -1
        be = -1
        ba = 0.0
        for k in range(out_indptr[c], out_indptr[c + 1]):
            v = out_dst[k]
            if inhibited[v]:
                continue
            a = act[v] * fcfg[SOFT] ** visits[v] if visits[v] > 0 else act[v]
            if a > ba:
                ba = a
                best = v
                be = k
        if (state[NEW_NODE] and goal_node < 0 and state[APPROACH_USED] < cfg[APPROACH_STEPS]
                and act[c] >= 1.0):
            # On the goal manifold (a_ext >= 1 > propagated activity): the final approach.
            state[APPROACHING] = 1
            status = _approach_step(q, pts, goal, goal_node, tol, graph, nodes, max_step, cfg, state, cmd)
            if status != CONTINUE_GRAPH:
                return status
        if state[NEW_NODE]:
            state[NEW_NODE] = 0
            if cfg[STOP_LOCAL]:
                at_max = act[c] > 0.0 and ba <= act[c]
            else:
                at_max = act[c] > 0.0 and act[c] >= gmax
            if state[FIRED] or at_max:
                state[FIRED] = 1
                if state[LEFT] == 0:
                    return STUCK
                state[LEFT] -= 1
        if best < 0:
            return DEAD_END
        for j in range(nj):
            qs[j] = q[j]
        state[BEST] = best
        state[EDGE] = be
        state[EDGE_STEPS] = 0
        state[IN_EDGE] = 1
    best = state[BEST]
    if cfg[MOTOR_NODE]:
        s = 0.0
        for j in range(nj):
            cmd[j] = nodes[best, j] - q[j]
            s = max(s, abs(cmd[j]) / max_step[j])
        if s > 1.0:
            for j in range(nj):
                cmd[j] /= s
    else:
        for j in range(nj):
            cmd[j] = out_code[state[EDGE], j]
    smooth = fcfg[SMOOTH]
    if smooth > 0.0 and state[MOVES] > 0:
        for j in range(nj):
            cmd[j] = smooth * last[j] + (1.0 - smooth) * cmd[j]
    for j in range(nj):
        last[j] = cmd[j]
    return CONTINUE


@nb.njit(cache=True)
def controller_moved(q, qp, graph, grid, cfg, state, visits, qs):
    """After the arm moved from qp to q: end the edge (distance rule: moved at least its
    length d from where it started; NNEM: after every movement; or no progress, or the
    step guard) and then search the current node again."""
    out_len = graph[3]
    nodes, cell_head, node_next, glo, gcell, gshape, gstrides = grid
    nj = q.shape[0]
    if state[APPROACHING]:
        state[MOVES] += 1
        state[CUR], _ = grid_nearest(q, nodes, cell_head, node_next, glo, gcell, gshape, gstrides, np.inf)
        return
    state[MOVES] += 1
    state[EDGE_STEPS] += 1
    d2_edge = out_len[state[EDGE]] ** 2
    prog2 = 0.0
    moved2 = 0.0
    rest2 = 0.0
    for j in range(nj):
        prog2 += (q[j] - qp[j]) ** 2
        moved2 += (q[j] - qs[j]) ** 2
        rest2 += (nodes[state[BEST], j] - q[j]) ** 2
    end = (cfg[NNEM_RULE] != 0 or state[EDGE_STEPS] >= cfg[MAX_EDGE_STEPS] or moved2 >= d2_edge
           or prog2 < 1e-14 or (cfg[MOTOR_NODE] != 0 and rest2 <= 0.01 * d2_edge))
    if end:
        state[IN_EDGE] = 0
        c_new, _ = grid_nearest(q, nodes, cell_head, node_next, glo, gcell, gshape, gstrides, np.inf)
        if c_new != state[CUR]:
            state[CUR] = c_new
            visits[c_new] += 1
            state[NEW_NODE] = 1


@nb.njit(cache=True)
def reach_trial(q0, goal, goal_node, tol, act, inhibited, graph, grid, armp, rng_state, rects,
                cfg, fcfg, traj):
    """One reaching trial from posture q0 in the simulator; postures into traj[0..steps].

    goal_node < 0: goal is a hand target (2,); else goal is a posture and goal_node its
    goal node. Returns (steps, reason code).
    """
    lengths, lo, hi, max_step, noise_sd = armp
    nj = q0.shape[0]
    q = q0.copy()
    qp = q0.copy()
    qs = q0.copy()
    cmd = np.empty(nj)
    last = np.zeros(nj)
    noise = np.zeros(nj)
    pts = np.empty((nj, 2))
    state = np.zeros(N_STATE, np.int64)
    visits = np.zeros(act.shape[0], np.int64)
    forward_one(q, lengths, pts)
    for j in range(nj):
        traj[0, j] = q[j]
    gmax = controller_start(q, act, grid, cfg, state, visits)
    steps = 0
    while True:
        status = controller_command(q, pts, goal, goal_node, tol, gmax, act, inhibited, graph, grid,
                                    max_step, cfg, fcfg, state, visits, qs, last, cmd)
        if status != CONTINUE:
            return steps, status
        if noise_sd > 0.0:
            for j in range(nj):
                noise[j] = noise_sd * standard_normal(rng_state)
        for j in range(nj):
            qp[j] = q[j]
        arm_step(q, cmd, noise, lo, hi, max_step)
        forward_one(q, lengths, pts)
        if rects.shape[0] > 0 and arm_hits(pts, rects):
            # The simulator refuses a movement into an obstacle: the arm stays where it
            # was (so no recorded posture ever touches one) and the trial fails.
            for j in range(nj):
                q[j] = qp[j]
            return steps, COLLISION
        steps += 1
        for j in range(nj):
            traj[steps, j] = q[j]
        if goal_node < 0 and _at_goal(q, pts, goal, goal_node, -1, tol):
            return steps, REACHED
        if steps >= cfg[STEP_CAP_CFG]:
            return steps, STEP_CAP
        controller_moved(q, qp, graph, grid, cfg, state, visits, qs)


@nb.njit(cache=True)
def plan(goal, goal_kind, mode, tau, xi, gamma, inhibited, hand_grid, cols, grid, graph, act):
    """Goal activation and propagation for one goal into act. Returns (goal_node, fallback)."""
    col_indptr, col_p, col_w = cols
    in_indptr, in_src = graph[4], graph[5]
    hnodes, hcell_head, hnode_next, hlo, hcell, hshape, hstrides = hand_grid
    nodes, cell_head, node_next, glo, gcell, gshape, gstrides = grid
    a_ext = np.zeros(act.shape[0])
    fallback = False
    goal_node = -1
    if goal_kind == 0:
        l, _ = grid_nearest(goal, hnodes, hcell_head, hnode_next, hlo, hcell, hshape, hstrides, np.inf)
        a, b = col_indptr[l], col_indptr[l + 1]
        fallback = activate_location(col_p[a:b], col_w[a:b], mode, tau, xi, a_ext)
    else:
        goal_node, _ = grid_nearest(goal, nodes, cell_head, node_next, glo, gcell, gshape, gstrides, np.inf)
        a_ext[goal_node] = 1.0 + xi
    propagate(a_ext, inhibited, in_indptr, in_src, gamma, act)
    return goal_node, fallback


@nb.njit(cache=True)
def run_trials(starts, goals, order, goal_kind, mode, tau, xi, gamma, tol, inhibited, hand_grid, cols, grid,
               graph, armp, seeds, rects, cfg, fcfg,
               out_steps, out_reason, out_path, out_straight, out_fallback, out_final):
    """A batch of trials; per trial: steps, reason, path length, straight-line distance
    (hand space for location goals, joint space for posture goals), fallback, and the
    final distance to the goal. Trials run in `order`; consecutive trials with the same
    goal share one plan (the plan depends on the goal alone)."""
    lengths = armp[0]
    nj = starts.shape[1]
    act = np.zeros(grid[0].shape[0])
    traj = np.empty((cfg[STEP_CAP_CFG] + 1, nj))
    pts = np.empty((nj, 2))
    prev = np.empty(2)
    rng = np.zeros(1, np.uint64)
    goal_node, fb = -1, False
    for k in range(order.shape[0]):
        t = order[k]
        same = k > 0
        if same:
            for j in range(goals.shape[1]):
                if goals[t, j] != goals[order[k - 1], j]:
                    same = False
                    break
        if not same:
            goal_node, fb = plan(goals[t], goal_kind, mode, tau, xi, gamma, inhibited, hand_grid, cols, grid,
                                 graph, act)
        rng[0] = seeds[t]
        steps, reason = reach_trial(starts[t], goals[t], goal_node, tol, act, inhibited, graph, grid, armp,
                                    rng, rects, cfg, fcfg, traj)
        path = 0.0
        if goal_kind == 0:
            forward_one(traj[0], lengths, pts)
            prev[0], prev[1] = pts[nj - 1, 0], pts[nj - 1, 1]
            out_straight[t] = math.hypot(prev[0] - goals[t, 0], prev[1] - goals[t, 1])
            for s in range(1, steps + 1):
                forward_one(traj[s], lengths, pts)
                path += math.hypot(pts[nj - 1, 0] - prev[0], pts[nj - 1, 1] - prev[1])
                prev[0], prev[1] = pts[nj - 1, 0], pts[nj - 1, 1]
            out_final[t] = math.hypot(prev[0] - goals[t, 0], prev[1] - goals[t, 1])
        else:
            d2 = 0.0
            for j in range(nj):
                d2 += (traj[0, j] - goals[t, j]) ** 2
            out_straight[t] = math.sqrt(d2)
            for s in range(1, steps + 1):
                d2 = 0.0
                for j in range(nj):
                    d2 += (traj[s, j] - traj[s - 1, j]) ** 2
                path += math.sqrt(d2)
            d2 = 0.0
            for j in range(nj):
                d2 += (traj[steps, j] - goals[t, j]) ** 2
            out_final[t] = math.sqrt(d2)
        out_steps[t] = steps
        out_reason[t] = reason
        out_path[t] = path
        out_fallback[t] = fb


@dataclass
class Trajectory:
    """One reaching movement.

    Attributes
    ----------
    postures : (steps + 1, n_joints) array, the posture after every step (start first)
    hands : (steps + 1, 2) array, the hand position after every step
    success, reason : whether the goal was reached, and why the trial ended (REASONS)
    steps : number of movements executed
    path_length : hand path length (location goals) or joint-space path (posture goals)
    qop : quality of path, path_length / straight-line distance from start to goal
    """

    postures: np.ndarray
    hands: np.ndarray
    success: bool
    reason: str
    steps: int
    path_length: float
    qop: float
    goal: np.ndarray
    goal_kind: str
    mode: str
    obstacles: np.ndarray = field(default_factory=lambda: np.zeros((0, 4)))
    fallback: bool = False

    def to_dict(self) -> dict:
        return {"success": self.success, "reason": self.reason, "steps": self.steps,
                "path_length": self.path_length, "qop": self.qop, "goal": self.goal.tolist(),
                "goal_kind": self.goal_kind, "mode": self.mode, "fallback": self.fallback,
                "start_posture": self.postures[0].tolist(), "final_posture": self.postures[-1].tolist(),
                "final_hand": self.hands[-1].tolist(), "obstacles": self.obstacles.tolist()}


# -- Python API ----------------------------------------------------------------------------

def _grid(net) -> tuple:
    return (net._nodes[: net.n_nodes], net._cell_head, net._node_next, net._lo, net._cell, net._shape,
            net._strides)


@dataclass
class _Setup:
    """Everything a reaching kernel reads, gathered once per call."""

    mode: str
    code: int
    params: object
    rects: np.ndarray
    inhibited: np.ndarray
    hand_grid: tuple
    cols: tuple
    grid: tuple
    graph: tuple
    armp: tuple
    cfg: np.ndarray
    fcfg: np.ndarray

    def tolerance(self, goal_kind: int) -> float:
        return self.params.tolerance if goal_kind == 0 else self.params.posture_tolerance


def _setup(model, mode, obstacles, params) -> _Setup:
    from .arm import obstacles_array
    from .errors import SurereachError
    from .params import ReachParams, check_mode
    from .planning import MODE_CODES, PlanningGraph, obstacle_inhibition

    mode = check_mode(mode)
    if params is None:
        params = ReachParams()
    elif not isinstance(params, ReachParams):
        raise SurereachError(f"params must be a ReachParams, got {type(params).__name__}")
    if model.posture_net.n_nodes == 0 or model.location_net.n_nodes == 0:
        raise SurereachError("the model has not learned anything yet: call learn_more(steps) first")
    rects = obstacles_array(obstacles)
    g = PlanningGraph.of(model)
    inhibited = obstacle_inhibition(model, g, rects, params.tau, params.obstacle_margin, params.obstacle_rule)
    arm = model.arm
    lim = arm.joint_limits
    armp = (arm.lengths, np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1]), arm.max_step,
            arm.noise)
    cfg = np.zeros(7, np.int64)
    cfg[[STOP_LOCAL, EXTRA, NNEM_RULE, MOTOR_NODE, MAX_EDGE_STEPS, STEP_CAP_CFG, APPROACH_STEPS]] = (
        params.stop_rule == "local", params.extra_transitions, mode == "NNEM" or params.transition == "nnem",
        params.motor == "node", params.max_edge_steps, params.step_cap, params.approach_steps)
    fcfg = np.array([params.inhibition, params.smoothing])
    return _Setup(mode, MODE_CODES[mode], params, rects, inhibited, _grid(model.location_net), g.cols["hand"],
                  _grid(model.posture_net), (g.out_indptr, g.out_dst, g.out_code, g.out_len, g.in_indptr, g.in_src, g.expected_hand),
                  armp, cfg, fcfg)


def _check_start(model, start, rects):
    from .arm import arm_hits
    from .errors import SurereachError
    q = model.arm.check_postures(start, "start posture")
    if q.ndim != 1:
        raise SurereachError(f"start posture must be one posture of {model.arm.n_joints} angles, got shape {q.shape}")
    if rects.shape[0] and arm_hits(model.arm.forward(q), rects):
        raise SurereachError(f"an obstacle covers the start posture {np.round(q, 4).tolist()}: "
                             "move the obstacle or choose another start")
    return q


def _trial_seeds(seed, n: int) -> np.ndarray:
    """The noise seeds of n trials, from the user's seed."""
    return np.random.default_rng(check_int("seed", seed)).integers(0, 2 ** 63, size=n, dtype=np.uint64)


def _reach(model, start, goal, goal_kind, mode, obstacles, params, seed) -> Trajectory:
    su = _setup(model, mode, obstacles, params)
    q0 = _check_start(model, start, su.rects)
    p = su.params
    act = np.zeros(su.grid[0].shape[0])
    goal_node, fallback = plan(goal, goal_kind, su.code, p.tau, p.xi, p.gamma, su.inhibited, su.hand_grid,
                               su.cols, su.grid, su.graph, act)
    traj = np.empty((p.step_cap + 1, model.arm.n_joints))
    steps, reason = reach_trial(q0, goal, goal_node, su.tolerance(goal_kind), act, su.inhibited, su.graph,
                                su.grid, su.armp, _trial_seeds(seed, 1), su.rects, su.cfg, su.fcfg, traj)
    postures = traj[: steps + 1].copy()
    hands = model.arm.hand(postures)
    if goal_kind == 0:
        path = float(np.sum(np.linalg.norm(np.diff(hands, axis=0), axis=1)))
        straight = float(np.linalg.norm(hands[0] - goal))
    else:
        path = float(np.sum(np.linalg.norm(np.diff(postures, axis=0), axis=1)))
        straight = float(np.linalg.norm(postures[0] - goal))
    return Trajectory(postures, hands, reason == REACHED, REASONS[reason], int(steps), path,
                      path / straight if straight > 0 else float("nan"), np.array(goal),
                      "location" if goal_kind == 0 else "posture", su.mode, su.rects, bool(fallback))


def reach(model, start_posture, target_xy, mode: str = "STD", obstacles=(), params=None,
          seed: int = 0) -> Trajectory:
    """Reach for a hand location target from a start posture (Sec. 2.2)."""
    from .planning import check_target
    return _reach(model, start_posture, check_target(model.arm, target_xy), 0, mode, obstacles, params, seed)


def reach_posture(model, start_posture, goal_posture, mode: str = "STD", obstacles=(), params=None,
                  seed: int = 0) -> Trajectory:
    """Move to a goal posture: its nearest posture node is activated and propagated.
    The goal-activation mode does not apply; NNEM still selects its transition rule."""
    from .errors import SurereachError
    goal = model.arm.check_postures(goal_posture, "goal posture")
    if goal.ndim != 1:
        raise SurereachError(f"goal posture must be one posture, got shape {goal.shape}")
    return _reach(model, start_posture, goal, 1, mode, obstacles, params, seed)


def run_batch(model, starts: np.ndarray, goals: np.ndarray, goal_kind: str, mode: str = "STD",
              obstacles=(), params=None, seed: int = 0) -> dict[str, np.ndarray]:
    """Many trials at once (no Python per trial): per-trial steps, reason codes, path
    lengths, straight-line distances, QoP, fallback flags and final goal distances."""
    from .arm import arm_hits
    from .errors import SurereachError
    if goal_kind not in ("location", "posture"):
        raise SurereachError(f"goal_kind must be 'location' or 'posture', got {goal_kind!r}")
    su = _setup(model, mode, obstacles, params)
    rects, p = su.rects, su.params
    arm = model.arm
    starts = np.ascontiguousarray(arm.check_postures(starts, "start postures"))
    if starts.ndim != 2:
        raise SurereachError(f"start postures must have shape (trials, {arm.n_joints}), got {starts.shape}")
    kind = 0 if goal_kind == "location" else 1
    if kind == 0:
        goals = np.array(goals, dtype=np.float64)
        if goals.shape != (starts.shape[0], 2) or not np.all(np.isfinite(goals)):
            raise SurereachError(f"location goals must be finite, of shape ({starts.shape[0]}, 2), got {goals.shape}")
        far = np.hypot(goals[:, 0], goals[:, 1]) > arm.reach + 1e-9
        if far.any():
            raise SurereachError(f"{far.sum()} location goal(s) lie outside the workspace (the arm reaches "
                                 f"{arm.reach:g}), the first {goals[far][0].tolist()}")
    else:
        goals = arm.check_postures(goals, "goal postures")
        if goals.shape != starts.shape:
            raise SurereachError(f"goal postures must have the shape of the start postures {starts.shape}, "
                                 f"got {goals.shape}")
    goals = np.ascontiguousarray(goals)
    if rects.shape[0]:
        pts = arm.forward(starts)
        hit = [i for i in range(len(starts)) if arm_hits(pts[i], rects)]
        if hit:
            raise SurereachError(f"an obstacle covers {len(hit)} start posture(s), the first "
                                 f"{np.round(starts[hit[0]], 4).tolist()}")
    T = starts.shape[0]
    seeds = _trial_seeds(seed, T)
    out = {"steps": np.zeros(T, np.int64), "reason": np.zeros(T, np.int64), "path": np.zeros(T),
           "straight": np.zeros(T), "fallback": np.zeros(T, np.bool_), "final_distance": np.zeros(T)}
    # trials grouped by goal (stable, so the order within a goal is kept): one plan per goal
    order = np.lexsort(goals.T[::-1]).astype(np.int64)
    run_trials(starts, goals, order, kind, su.code, p.tau, p.xi, p.gamma, su.tolerance(kind), su.inhibited,
               su.hand_grid, su.cols, su.grid, su.graph, su.armp, seeds, rects, su.cfg, su.fcfg, out["steps"],
               out["reason"], out["path"], out["straight"], out["fallback"], out["final_distance"])
    with np.errstate(divide="ignore", invalid="ignore"):
        out["qop"] = np.where(out["straight"] > 0, out["path"] / out["straight"], np.nan)
    return out


class ReachPolicy:
    """The learned controller as a policy: a callable obs -> action for a Gymnasium loop.

    The observation is [joint angles (n_joints), hand (x, y), target (x, y)], as in
    surereach/PlanarReach-v0; the action is the motor command divided by the arm's
    maximum step (in [-1, 1]). A new target (or :meth:`reset`) plans anew: goal
    activation, propagation, current node. The same controller kernels run the
    simulator's trials, so the policy moves exactly as :func:`reach` does. After the
    movement ends (reached, stuck, dead end) the action is zero; `status` says why.
    """

    def __init__(self, model, mode: str = "STD", params=None, obstacles=()) -> None:
        self.model = model
        self._su = _setup(model, mode, obstacles, params)
        n = self._su.grid[0].shape[0]
        nj = model.arm.n_joints
        self._act = np.zeros(n)
        self._state = np.zeros(N_STATE, np.int64)
        self._visits = np.zeros(n, np.int64)
        self._qs, self._last, self._cmd = np.zeros(nj), np.zeros(nj), np.zeros(nj)
        self._pts = np.zeros((nj, 2))
        self.reset()

    def reset(self) -> None:
        """Forget the current movement; the next observation plans anew."""
        self._target = None
        self._prev_q = None
        self.status: str | None = None

    def __call__(self, obs) -> np.ndarray:
        from .errors import SurereachError
        nj = self.model.arm.n_joints
        obs = np.asarray(obs, dtype=np.float64).ravel()
        if obs.shape != (nj + 4,) or not np.all(np.isfinite(obs)):
            raise SurereachError(f"observation must be {nj + 4} finite numbers (joint angles, hand x y, "
                                 f"target x y), got shape {obs.shape}")
        q = np.clip(obs[:nj], self.model.arm.joint_limits[:, 0], self.model.arm.joint_limits[:, 1])
        target = obs[nj + 2:]
        su, p = self._su, self._su.params
        if self._target is None or not np.array_equal(target, self._target):
            self.reset()
            self._target = target.copy()
            plan(target, 0, su.code, p.tau, p.xi, p.gamma, su.inhibited, su.hand_grid, su.cols, su.grid,
                 su.graph, self._act)
            self._gmax = controller_start(q, self._act, su.grid, su.cfg, self._state, self._visits)
        elif self._prev_q is not None:
            controller_moved(q, self._prev_q, su.graph, su.grid, su.cfg, self._state, self._visits, self._qs)
        self._prev_q = None
        if self.status is not None:
            return np.zeros(nj, np.float32)
        self._pts[-1] = obs[nj:nj + 2]
        code = controller_command(q, self._pts, target, -1, p.tolerance, self._gmax, self._act, su.inhibited,
                                  su.graph, su.grid, su.armp[3], su.cfg, su.fcfg, self._state, self._visits,
                                  self._qs, self._last, self._cmd)
        if code != CONTINUE:
            self.status = REASONS[code]
            return np.zeros(nj, np.float32)
        self._prev_q = q
        return np.clip(self._cmd / self.model.arm.max_step, -1.0, 1.0).astype(np.float32)
