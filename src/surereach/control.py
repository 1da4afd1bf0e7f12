"""Goal-directed reaching (Sec. 2.2) from Python: one trial (`reach`, `reach_posture`), a
batch (`run_batch`), and what they share (`prepare`).

A reaching call plans (goal activation and propagation over the posture graph,
planning.py), then runs the controller ReachParams.controller names (one module under
surereach/controllers/) in the simulated plant (simulator.py) until the trial ends
with one of REASONS:

- "reached": the hand is within tolerance of the target (posture goals: the current
  node is the goal node or the posture is within posture_tolerance);
- "stuck": the most active node was reached (stop_rule) and extra transitions are used up;
- "dead_end": every neighbour of the current node is inhibited or without activity;
- "collision": the next movement would have made a segment of the arm meet an obstacle
  (the simulator refuses it, so no recorded posture ever touches an obstacle);
- "step_cap": ReachParams.step_cap steps were taken;
- "infeasible": the constraints beside the goal (surereach.constraints) leave the target no
  posture node to aim at (the trial does not move).

With constraints (`constraints=`: JointRange, PointRange, Frozen) the goal manifold keeps
the nodes that satisfy them, held joints' far nodes are inhibited and held joints do not
move (`constrain`); `reach_sequence` chains movements, each anticipating the next target.

The whole loop, goal activation and propagation included, is Numba: `run_batch`
evaluates a batch of trials with no Python per step or per trial.
"""

from __future__ import annotations

from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field, replace
from queue import Empty, SimpleQueue

import numpy as np

from . import controllers
from .arms.kinematics import arm_hits
from .errors import SurereachError
from .parallel import resolve_threads
from .params import ReachParams, check_mode
from .constraints import Bounds, Frozen, check_constraints, goal_mask, held_inhibition, resolve, unconstrained
from .planning import MODE_CODES, GoalKind, Planner, activate_location, plan, propagate, unweighted, weigh_goal
from .simulator import REASONS, Body, Reason, TrialResults, Trials, TrialSettings, no_recording
from .validation import Interval, Options, check_int

__all__ = ["Trajectory", "REASONS", "Setup", "prepare", "GoalSet", "goal_set", "reach", "reach_posture", "run_batch",
           "trial_seeds", "Constrained", "constrain", "reach_sequence", "ANTICIPATION"]


@dataclass
class Trajectory:
    """One reaching movement.

    Attributes
    ----------
    postures : (steps + 1, n_joints) array, the posture after every step (start first)
    hands : (steps + 1, dim) array, the hand position after every step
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


@dataclass(frozen=True)
class Setup:
    """Everything a reaching call reads, gathered once (see :func:`prepare`)."""

    mode: str
    params: ReachParams
    rects: np.ndarray
    """The obstacles, (n, 2 dim): rectangles (x0, y0, x1, y1) or boxes (lo, hi)."""
    controller: controllers.Controller
    planner: Planner
    body: Body
    cfg: tuple
    """The controller's config (its NamedTuple)."""
    state: tuple
    """The controller's state (its NamedTuple of arrays; reset at every trial's start)."""

    def tolerance(self, goal_kind: int) -> float:
        return self.params.tolerance if goal_kind == GoalKind.LOCATION else self.params.posture_tolerance

    def settings(self, goal_kind: int, bounds, rects: np.ndarray | None = None) -> TrialSettings:
        """What every trial of a batch toward goals of `goal_kind` under `bounds` shares (the
        obstacles `rects`, default this setup's)."""
        return TrialSettings(int(goal_kind), self.planner, self.controller.reads_activity, self.tolerance(goal_kind),
                             self.rects if rects is None else rects, self.params.step_cap, bounds)


def prepare(model, mode: str = "STD", obstacles=(), params: ReachParams | None = None) -> Setup:
    """Check a reaching call's arguments and gather what its kernels read: the plan's
    inputs, the body, obstacle inhibition, the controller's config and state."""
    mode = check_mode(mode)
    if params is None:
        params = ReachParams()
    elif not isinstance(params, ReachParams):
        raise SurereachError(f"params must be a ReachParams, got {type(params).__name__}")
    if model.posture_net.n_nodes == 0 or model.location_net.n_nodes == 0:
        raise SurereachError("the model has not learned anything yet: call learn_more(steps) first")
    rects = model.arm.obstacles(obstacles)
    g = model.planning_graph()
    ctrl = controllers.get(params.controller)
    inhibited = (ctrl.inhibit(model, g, rects, params) if ctrl.inhibit is not None and len(rects)
                 else np.zeros(g.n_nodes, np.bool_))
    index = model.posture_net.node_index()
    planner = Planner(MODE_CODES[mode], params.tau, params.xi, params.gamma, inhibited,
                      model.location_net.node_index(), g.cols["hand"], *unweighted(g.n_nodes))
    cfg, state = ctrl.build(model, params, mode, rects)
    return Setup(mode, params, rects, ctrl, planner, Body(g.arrays, index, model.arm.spec()), cfg, state)


@dataclass(frozen=True)
class GoalSet:
    """What planning makes of one location target (Eq. 1 and 2), as plain data: see :func:`goal_set`."""

    target: np.ndarray
    location_node: int
    """l*, the hand location node nearest the target."""
    nodes: np.ndarray
    """The posture nodes that get external activity, strongest weight first."""
    weights: np.ndarray
    """Their weights w[p, l*]."""
    a_ext: np.ndarray
    """The external activity of every posture node (Eq. 1)."""
    fallback: bool
    """STD found no weight >= tau and fell back to the strongest node."""
    inhibited: np.ndarray
    """The posture nodes obstacles (and held joints' bands) inhibit for the chosen controller (bool)."""
    activity: np.ndarray
    """The activity propagated from a_ext over the posture graph (Eq. 2)."""
    setup: Setup
    """The reaching call's inputs (mode, params, obstacles, graph) it was planned with."""


def goal_set(model, target, mode: str = "STD", params: ReachParams | None = None, obstacles=(), constraints=(),
             start=None) -> GoalSet:
    """The goal activation of a location target and its propagation, as the reaching loops
    compute them (planning.activate_location and propagate), for figures and the explorer.

    constraints (surereach.constraints) weigh the goal activity and inhibit nodes as a reach
    under them does; a Frozen joint is held at its angle in `start` (required then)."""
    su = prepare(model, mode, obstacles, params)
    target = model.arm.check_target(target)
    graph = model.planning_graph()
    planner = su.planner
    constraints = check_constraints(constraints)
    if constraints:
        if start is None:
            if any(isinstance(c, Frozen) for c in constraints):
                raise SurereachError("a Frozen constraint holds joints at their start angles: give the start posture")
            start = model.arm.joint_limits.mean(axis=1)
        q0 = model.arm.check_postures(start, "start posture")
        bounds, band = resolve(model.arm, constraints, q0)
        su = constrain(model, su, bounds, band, q0, target, int(GoalKind.LOCATION)).setup
        planner = su.planner
    l_star = int(model.location_net.nearest(target)[0])
    cols = planner.cols
    a, b = cols.indptr[l_star], cols.indptr[l_star + 1]
    a_ext = np.zeros(graph.n_nodes)
    fallback = bool(activate_location(cols.posture[a:b], cols.weight[a:b], planner.activation, su.params.tau,
                                      su.params.xi, a_ext))
    if planner.weighted:
        fallback = bool(weigh_goal(cols.posture[a:b], cols.weight[a:b], planner.goal_weight, planner.xi, a_ext)
                        or fallback)
    weight = dict(zip(cols.posture[a:b].tolist(), cols.weight[a:b].tolist()))
    nodes = np.flatnonzero(a_ext > 0)
    w = np.array([weight.get(int(p), 0.0) for p in nodes])
    order = np.argsort(-w, kind="stable")
    act = np.zeros(graph.n_nodes)
    propagate(a_ext, planner.inhibited, graph.arrays.in_indptr, graph.arrays.in_src, su.params.gamma, act)
    return GoalSet(target, int(l_star), nodes[order], w[order], a_ext, fallback, planner.inhibited, act, su)


SHARED_PIECES_FROM = 10_000
"""Posture nodes from which a threaded batch is cut into many pieces the threads share
(below, one piece per thread: a piece costs ~0.4 ms of calling from Python, more than the
balance gains when trials are cheap; measured on 3 and 7 joints)."""


def _goal_pieces(order: np.ndarray, goals: np.ndarray, n: int, per_thread: int = 16) -> list[np.ndarray]:
    """`order` (trials grouped by goal) cut only where the goal changes (each goal is
    planned once) into pieces for n threads to share, longest first: a goal alone, or
    consecutive goals joined until a piece has about 1 / per_thread of the trials per
    thread."""
    g = goals[order]
    starts = np.flatnonzero(np.any(g[1:] != g[:-1], axis=1)) + 1
    least = len(order) / (per_thread * n)
    pieces, begin = [], 0
    for end in [*starts.tolist(), len(order)]:
        if end - begin >= least or end == len(order):
            pieces.append(order[begin:end])
            begin = end
    return sorted(pieces, key=len, reverse=True)


def _copied(state):
    """A copy of a controller state (a NamedTuple of arrays and NamedTuples)."""
    if isinstance(state, np.ndarray):
        return state.copy()
    if isinstance(state, tuple) and hasattr(state, "_fields"):
        return type(state)(*(_copied(x) for x in state))
    return state


def _check_simulable(model) -> None:
    if not model.arm.has_kinematics:
        raise SurereachError(f"{model.arm!r}'s kinematics are unknown, so surereach cannot simulate its movements: "
                             "it moves in its own environment (surereach.gym_agents, or model.policy in your loop)")


def _check_start(model, start, rects):
    q = model.arm.check_postures(start, "start posture")
    if q.ndim != 1:
        raise SurereachError(f"start posture must be one posture of {model.arm.n_joints} angles, got shape {q.shape}")
    if rects.shape[0] and arm_hits(model.arm.forward(q), model.arm.base, rects):
        raise SurereachError(f"an obstacle covers the start posture {np.round(q, 4).tolist()}: "
                             "move the obstacle or choose another start")
    return q


def trial_seeds(seed, n: int) -> np.ndarray:
    """The motor-noise seeds of n trials, from the user's seed."""
    return np.random.default_rng(check_int("seed", seed)).integers(0, 2 ** 63, size=n, dtype=np.uint64)


def aim_with_held(model, gw, col, held, start, goal, tolerance: float) -> None:
    """Zero the goal weight gw of the goal column's nodes (col) whose hand, once the held joints
    are at their start angles, the learned forward model puts farther than `tolerance` from
    the goal: a node within the band of a held joint is the goal only if the arm, which cannot
    turn that joint to the node's angle, reaches the target from there. Where no weighted node
    would be left, gw stays as it was (the band's nodes remain the goal)."""
    live = col[gw[col] > 0.0]
    if live.size == 0:
        return
    q = model.posture_net.nodes[live].copy()
    q[:, held] = np.asarray(start, np.float64)[held]
    hand = model.predict(q)[:, -1]
    with np.errstate(invalid="ignore"):             # NaN: a node the forward model has no samples of
        near = np.linalg.norm(hand - goal, axis=1) <= tolerance
    if near.any():
        gw[live[~near]] = 0.0


@dataclass(frozen=True)
class Constrained:
    """A reaching call's Setup under constraints (see :func:`constrain`)."""

    setup: Setup
    feasible: bool
    """False: the constraints leave the target's mapping column no node to aim at (or a posture
    goal violates them); the trial ends at once with the reason "infeasible"."""


def constrain(model, su: Setup, bounds: Bounds, band, start, goal, goal_kind: int, weight=None) -> Constrained:
    """`su` for one trial with constraints (`bounds`, `band`: constraints.resolve) from `start`
    to `goal`, and anticipation's weights on the goal activity (`weight`, (n_nodes,) or None):
    held joints' out-of-band nodes inhibited, the goal activity weighed (planning.weigh_goal) by
    the kinematic mask, the band (and, for a location goal, :func:`aim_with_held`) and `weight`.
    The controller state is a fresh copy."""
    held = bool(bounds.held.any())
    if not (held or bounds.kinematic or weight is not None):
        return Constrained(replace(su, state=_copied(su.state)), True)
    n = su.planner.inhibited.shape[0]
    extra = held_inhibition(model, bounds, start, band) if held else np.zeros(n, np.bool_)
    gw = goal_mask(model, bounds).astype(np.float64) if bounds.kinematic else np.ones(n)
    gw[extra] = 0.0
    if weight is not None:
        gw = gw * weight

    def weighed(p):
        return p._replace(inhibited=p.inhibited | extra, goal_weight=gw, weighted=True)

    planner = weighed(su.planner)
    cfg = su.cfg
    if "planner" in getattr(cfg, "_fields", ()):     # a controller that plans with its own Planner (straight)
        cfg = cfg._replace(planner=weighed(cfg.planner))
    feasible = True
    if goal_kind == GoalKind.LOCATION:
        l_star = int(model.location_net.nearest(goal)[0])
        cols = planner.cols
        col = cols.posture[cols.indptr[l_star]:cols.indptr[l_star + 1]]
        if held and not model.forward.empty:
            aim_with_held(model, gw, col, bounds.held, start, goal, su.tolerance(goal_kind))
        feasible = bool(np.any(gw[col] > 0.0))
    else:
        q0 = np.asarray(start, np.float64)
        feasible = bool(np.all(goal[bounds.held] == q0[bounds.held]) and np.all(goal >= bounds.joint_lo)
                        and np.all(goal <= bounds.joint_hi))
        if feasible and bounds.kinematic and model.arm.has_kinematics:
            pts = model.arm.forward(goal)
            feasible = bool(np.all(pts >= bounds.point_lo) and np.all(pts <= bounds.point_hi))
    return Constrained(replace(su, planner=planner, cfg=cfg, state=_copied(su.state)), feasible)


def _reach(model, start, goal, goal_kind, mode, obstacles, params, seed, constraints=(), weight=None,
           su=None) -> Trajectory:
    _check_simulable(model)
    seeds = trial_seeds(seed, 1)
    su = prepare(model, mode, obstacles, params) if su is None else su
    q0 = _check_start(model, start, su.rects)
    if goal_kind == GoalKind.LOCATION:
        d = goal.shape[0]
        covered = [r for r in su.rects if np.all(r[:d] <= goal) and np.all(goal <= r[d:])]
        if covered:
            corners = "(x0, y0, x1, y1)" if d == 2 else "(lo, hi)"
            raise SurereachError(f"the target {np.round(goal, 4).tolist()} lies inside the obstacle "
                                 f"{np.round(covered[0], 4).tolist()} {corners}: the hand cannot get there; "
                                 "move the target or the obstacle")
    bounds, band = resolve(model.arm, constraints, q0)
    c = constrain(model, su, bounds, band, q0, goal, int(goal_kind), weight)
    su = c.setup
    if not c.feasible:
        postures = q0[None].copy()
        hands = model.arm.hand(postures)
        return Trajectory(postures, hands, False, REASONS[Reason.INFEASIBLE], 0, 0.0, float("nan"), np.array(goal),
                          GoalKind(goal_kind).label, su.mode, su.rects, False)
    # one trial through the loop every evaluation runs (so it compiles once), recorded
    cap, arm = su.params.step_cap, model.arm
    record = np.empty((1, cap + 1, arm.n_joints))
    out = TrialResults.zeros(1)
    su.controller.loops.run_trials(Trials(np.ascontiguousarray(q0[None], np.float64),
                                          np.ascontiguousarray(goal[None], np.float64), seeds),
                                   np.zeros(1, np.int64), **su.settings(goal_kind, bounds)._asdict(), body=su.body,
                                   cfg=su.cfg, state=su.state, out=out, record=record)
    steps, reason, path, straight = int(out.steps[0]), int(out.reason[0]), float(out.path[0]), float(out.straight[0])
    postures = record[0, : steps + 1].copy()
    return Trajectory(postures, arm.hand(postures), reason == Reason.REACHED, REASONS[reason], steps,
                      path, path / straight if straight > 0 else float("nan"), np.array(goal),
                      GoalKind(goal_kind).label, su.mode, su.rects, bool(out.fallback[0]))


def reach(model, start_posture, target_xy, mode: str = "STD", obstacles=(), params=None,
          seed: int = 0, constraints=()) -> Trajectory:
    """Reach for a hand location target from a start posture (Sec. 2.2); `constraints`
    (surereach.constraints: JointRange, PointRange, Frozen) beside the target."""
    if getattr(model, "modular", False):
        return _modular_trajectory(model, start_posture, target_xy, "location", mode, obstacles, params, seed,
                                   constraints)
    target = model.arm.check_target(target_xy)
    return _reach(model, start_posture, target, GoalKind.LOCATION, mode, obstacles, params, seed, constraints)


def _modular_trajectory(model, start, goal, kind: str, mode, obstacles, params, seed, constraints) -> Trajectory:
    """One trial of a modular model (surereach.modular) as a Trajectory."""
    P, H, reason, steps, path, straight, fb, g = model.trial(start, goal, kind, mode, obstacles, params,
                                                            int(trial_seeds(seed, 1)[0]), constraints)
    return Trajectory(P, H, reason == Reason.REACHED, REASONS[reason], steps, path,
                      path / straight if straight > 0 else float("nan"), g, kind, check_mode(mode), np.zeros((0, 4)),
                      fb)


def reach_posture(model, start_posture, goal_posture, mode: str = "STD", obstacles=(), params=None,
                  seed: int = 0, constraints=()) -> Trajectory:
    """Move to a goal posture: its nearest posture node is activated and propagated.
    The goal-activation mode does not apply; NNEM still selects its transition rule.
    With `constraints`, a goal posture that violates them ends the trial as "infeasible"."""
    if getattr(model, "modular", False):
        return _modular_trajectory(model, start_posture, goal_posture, "posture", mode, obstacles, params, seed,
                                   constraints)
    goal = model.arm.check_postures(goal_posture, "goal posture")
    if goal.ndim != 1:
        raise SurereachError(f"goal posture must be one posture, got shape {goal.shape}")
    return _reach(model, start_posture, goal, GoalKind.POSTURE, mode, obstacles, params, seed, constraints)


ANTICIPATION = 0.5
"""reach_sequence's default weight kappa of the next target's activity on the goal manifold."""


def reach_sequence(model, start_posture, targets, mode: str = "STD", obstacles=(), params=None, seed: int = 0,
                   constraints=(), anticipate: bool = True, kappa: float = ANTICIPATION) -> list[Trajectory]:
    """Reach for hand targets one after the other, each movement starting where the last ended.

    With `anticipate` (Herbort & Butz 2007's anticipation in SURE_REACH), every movement but
    the last chooses, among the postures that reach its target, one from which the next
    target is near: the activity propagated from the next target's goal set over the posture
    graph (a, normalised to its largest value) weighs the goal activity of this target's nodes
    by 1 + kappa * a. Without, it is the greedy sequence of single reaches. A movement that fails
    does not stop the sequence: the next starts where it ended. Movement k's motor noise has
    seed `seed + k`. Returns one Trajectory per target.
    """
    kappa = float(Interval(0.0, 1e6).check("kappa", kappa))
    pts = model.arm.check_targets(targets, "targets")
    if pts.ndim != 2 or pts.shape[0] == 0:
        raise SurereachError(f"targets must be a list of hand targets ({model.arm.dim} numbers each), "
                             f"got shape {np.shape(targets)}")
    _check_simulable(model)
    su = prepare(model, mode, obstacles, params)
    q = model.arm.check_postures(start_posture, "start posture")
    check_constraints(constraints)
    out = []
    for k in range(pts.shape[0]):
        weight = None
        if anticipate and kappa > 0.0 and k + 1 < pts.shape[0]:
            weight = _anticipation(model, su, constraints, q, pts[k + 1], kappa)
        traj = _reach(model, q, pts[k], GoalKind.LOCATION, mode, obstacles, params, seed + k, constraints,
                      weight, su)
        out.append(traj)
        q = traj.postures[-1]
    return out


def _anticipation(model, su: Setup, constraints, q, target, kappa: float) -> np.ndarray:
    """1 + kappa * the next target's propagated activity, normalised (see reach_sequence)."""
    bounds, band = resolve(model.arm, constraints, q)
    c = constrain(model, su, bounds, band, q, target, int(GoalKind.LOCATION))
    act = np.zeros(su.body.index.nodes.shape[0])
    plan(target, int(GoalKind.LOCATION), c.setup.planner, su.body.graph, su.body.index, act, True)
    top = act.max(initial=0.0)
    return 1.0 + kappa * (act / top if top > 0 else act)


def run_batch(model, starts: np.ndarray, goals: np.ndarray, goal_kind: str, mode: str = "STD",
              obstacles=(), params=None, seed: int = 0, threads: int | None = None,
              constraints=()) -> dict[str, np.ndarray]:
    """Many trials at once (no Python per trial): per-trial steps, reason codes, path
    lengths, straight-line distances, QoP, fallback flags and final goal distances.

    threads: groups of trials with the same goal run in threads at once (default: see
    :mod:`surereach.parallel`); every trial's outcome is the same for any number.
    constraints: constraints beside the goal (surereach.constraints) for every trial, or one
    list per trial; constrained trials are planned one by one from Python (a frozen joint's
    plan depends on the start), each a compiled trial as without."""
    if getattr(model, "modular", False):      # posture modules (surereach.modular)
        n = np.shape(starts)[0] if np.ndim(starts) == 2 else 0
        return model.run_trials(starts, goals, goal_kind, mode, obstacles, params, trial_seeds(seed, n), threads,
                                constraints)
    kinds = {k.label: k for k in GoalKind}
    kind = kinds[Options(tuple(kinds)).check("goal_kind", goal_kind)]
    _check_simulable(model)
    arm = model.arm
    starts = np.ascontiguousarray(arm.check_postures(starts, "start postures"))
    if starts.ndim != 2:
        raise SurereachError(f"start postures must have shape (trials, {arm.n_joints}), got {starts.shape}")
    seeds = trial_seeds(seed, starts.shape[0])
    su = prepare(model, mode, obstacles, params)
    if kind == GoalKind.LOCATION:
        goals = arm.check_targets(goals, "location goal")
        if goals.shape != (starts.shape[0], arm.dim):
            raise SurereachError(f"location goals must have shape ({starts.shape[0]}, {arm.dim}), got {goals.shape}")
    else:
        goals = arm.check_postures(goals, "goal postures")
        if goals.shape != starts.shape:
            raise SurereachError(f"goal postures must have the shape of the start postures {starts.shape}, "
                                 f"got {goals.shape}")
    goals = np.ascontiguousarray(goals)
    rects = su.rects
    if rects.shape[0]:
        pts = arm.forward(starts)
        hit = [i for i in range(len(starts)) if arm_hits(pts[i], arm.base, rects)]
        if hit:
            raise SurereachError(f"an obstacle covers {len(hit)} start posture(s), the first "
                                 f"{np.round(starts[hit[0]], 4).tolist()}")
    T = starts.shape[0]
    per_trial = _per_trial_constraints(constraints, T)
    results = TrialResults.zeros(T)
    out = {"steps": results.steps, "reason": results.reason, "path": results.path, "straight": results.straight,
           "fallback": results.fallback, "final_distance": results.final}
    if per_trial is not None:
        _run_constrained(model, su, starts, goals, kind, seeds, per_trial, results)
        with np.errstate(divide="ignore", invalid="ignore"):
            out["qop"] = np.where(out["straight"] > 0, out["path"] / out["straight"], np.nan)
        return out
    # trials grouped by goal (stable, so the order within a goal is kept): one plan per goal
    order = np.lexsort(goals.T[::-1]).astype(np.int64)
    n = resolve_threads(threads, T)
    pieces = _goal_pieces(order, goals, n, 16 if model.posture_net.n_nodes >= SHARED_PIECES_FROM else 1)
    n = min(n, len(pieces))

    trials = Trials(starts, goals, seeds)
    settings = su.settings(kind, unconstrained(arm.n_joints, arm.n_points, arm.dim))._asdict()
    unrecorded = no_recording(arm.n_joints)

    def run(part, state):
        su.controller.loops.run_trials(trials, part, **settings, body=su.body, cfg=su.cfg, state=state, out=results,
                                       record=unrecorded)

    if n == 1:
        run(order, su.state)
    else:
        # Goals differ widely in cost (a goal whose trials run to the step cap costs as
        # much as many others), so each thread takes the next piece when done with one;
        # each has its own copy of the fresh controller state (a trial starts from it).
        queue = SimpleQueue()
        for part in pieces:
            queue.put(part)

        def worker(state):
            while True:
                try:
                    part = queue.get_nowait()
                except Empty:
                    return
                run(part, state)

        states = [su.state] + [_copied(su.state) for _ in range(n - 1)]
        with ThreadPoolExecutor(n, thread_name_prefix="surereach-reach") as pool:
            for f in [pool.submit(worker, st) for st in states]:
                f.result()
    with np.errstate(divide="ignore", invalid="ignore"):
        out["qop"] = np.where(out["straight"] > 0, out["path"] / out["straight"], np.nan)
    return out


def _per_trial_constraints(constraints, T: int):
    """run_batch's constraints as one tuple per trial, or None when there are none."""
    if constraints is None:
        return None
    try:
        same = check_constraints(constraints)
    except SurereachError:
        same = None
    if same is not None:
        return [same] * T if same else None
    per = list(constraints)
    if len(per) != T:
        raise SurereachError(f"constraints must be one list for every trial or one list per trial ({T}), "
                             f"got {len(per)} lists")
    per = [check_constraints(c) for c in per]
    return per if any(per) else None


def _run_constrained(model, su: Setup, starts, goals, kind, seeds, per_trial, results) -> None:
    """run_batch's constrained trials, one plan each, into `results` (see run_batch)."""
    arm = model.arm
    trials = Trials(starts, goals, seeds)
    unrecorded = no_recording(arm.n_joints)
    hands = arm.hand(starts) if kind == GoalKind.LOCATION else None
    for t in range(starts.shape[0]):
        bounds, band = resolve(arm, per_trial[t], starts[t])
        c = constrain(model, su, bounds, band, starts[t], goals[t], int(kind))
        if not c.feasible:
            d = float(np.linalg.norm((hands[t] if hands is not None else starts[t]) - goals[t]))
            results.reason[t] = Reason.INFEASIBLE
            results.straight[t] = results.final[t] = d
            continue
        s = c.setup
        s.controller.loops.run_trials(trials, np.array([t], np.int64), **s.settings(kind, bounds)._asdict(), body=s.body,
                                      cfg=s.cfg, state=s.state, out=results, record=unrecorded)
