"""The simulated plant and the reaching loops every controller runs in.

A reaching trial alternates a controller and the plant. The controller (one module
under ``surereach/controllers/``) decides the next motor command from the sensed posture
and hand; the plant adds motor noise, moves the arm within its limits and maximum
step, computes the arm's points and refuses a movement that would make a segment meet
an obstacle (so no recorded posture ever touches one). The loop ends the trial when
the hand is within tolerance of a location target, when the controller says why it
stops (a :class:`Reason`), or at the step cap.

Controllers plug in at the kernel level: ``controller_start``, ``controller_command``
and ``controller_moved`` below are resolved at compile time, by the type of the
controller's config (a ``NamedTuple``), to that controller's kernels, so the loops
here are written once, compiled once per controller, and cached on disk like every
other kernel (a controller registered from outside the package runs in copies of its own,
see `loops`). `surereach.controllers` registers the kernels.

What kernels read travels in NamedTuples built by the classes that own the data:
:class:`Task` (the goal and its plan), :class:`Body` (posture graph, nearest-node
index, arm), a controller's config and state.
"""

from __future__ import annotations

import inspect
import types
from enum import IntEnum
from pathlib import Path
from typing import NamedTuple

import numba as nb
import numpy as np

from ._inline import inlined
from .arms.kinematics import ArmSpec, arm_hits, arm_points, arm_step, standard_normal
from .constraints import Bounds, satisfied
from .geometry import distance, posture_distance, posture_distance2
from .planning import GoalKind, PostureGraph, plan
from .nearest import NodeIndex

__all__ = ["Reason", "REASONS", "CONTINUE", "Task", "Body", "Trials", "TrialResults", "TrialSettings", "no_recording", "Loops", "loops",
           "reach_trial", "run_trials", "trajectory_metrics", "plant_move", "start_kernel", "command_kernel",
           "moved_kernel"]


class Reason(IntEnum):
    """Why a trial ended."""

    REACHED = 0
    """The hand is within tolerance of the target (posture goals: the controller is at the goal)."""
    STUCK = 1
    """The most active node was reached (the stop rule) and no transitions are left."""
    DEAD_END = 2
    """Every neighbour of the current node is inhibited or without activity."""
    COLLISION = 3
    """The next movement would have made a segment meet an obstacle (the plant refused it)."""
    STEP_CAP = 4
    """ReachParams.step_cap steps were taken."""
    INFEASIBLE = 5
    """The constraints (surereach.constraints) leave no posture node of the target's mapping
    to aim at: the trial ends before it moves."""


REASONS = tuple(r.name.lower() for r in Reason)
"""The names of the reasons, in code order: "reached", "stuck", "dead_end", "collision", "step_cap",
"infeasible"."""
CONTINUE = -1
"""What a controller's command kernel returns while the movement goes on."""


class Task(NamedTuple):
    """One goal and its plan, as the controllers read them."""

    goal: np.ndarray
    """A hand target (dim,) or a goal posture (n_joints,)."""
    goal_kind: int
    """A planning.GoalKind."""
    goal_node: int
    """The goal posture's nearest posture node; -1 for a location goal."""
    tol: float
    """Distance to the goal at which it counts as reached (hand space or joint space)."""
    act: np.ndarray
    """The activity propagated over the posture graph for this goal (n_nodes,)."""
    act_max: float
    """The highest of that activity (0 if none), found once per plan."""
    inhibited: np.ndarray
    """Posture nodes obstacles (and held joints) inhibit (n_nodes,) bool."""
    bounds: Bounds
    """The constraints beside the goal (surereach.constraints): ranges the final posture must
    satisfy, joints that must not move."""
    wrap: np.ndarray
    """(n_joints,) bool: the continuous joints (limits -inf, inf), whose differences go the
    short way round."""


class Body(NamedTuple):
    """What a controller reads of the learned body model and the arm."""

    graph: PostureGraph
    index: NodeIndex
    """The posture network's nodes and nearest-node grid."""
    arm: ArmSpec


@nb.njit(cache=True, inline="always")
def at_goal(q, pts, task, c):
    """Whether the goal is reached: the hand (last row of pts) within tolerance of a
    location target; for a posture goal, current node c is the goal node or the posture
    is within tolerance of the goal posture. Either way the posture must satisfy the
    task's kinematic constraints (task.bounds)."""
    goal, tol = task.goal, task.tol
    if task.goal_kind == GoalKind.LOCATION:
        h = pts.shape[0] - 1
        d2 = 0.0
        for r in range(pts.shape[1]):
            d2 += (pts[h, r] - goal[r]) ** 2
        return d2 <= tol * tol and satisfied(q, pts, task.bounds)
    if not satisfied(q, pts, task.bounds):
        return False
    if c == task.goal_node:
        return True
    return posture_distance2(q, goal, task.wrap) <= tol * tol


# -- the controller seam -------------------------------------------------------------------
# Pure-Python stand-ins: Numba replaces each call by the registered kernel of the config's
# type (see surereach.controllers.register), so a loop compiled for one controller calls
# that controller's kernels directly.

KERNELS: dict[type, tuple] = {}
"""Config NamedTuple class -> (start, command, moved) kernels; filled by controllers.register."""


def controller_start(q, pts, task, body, cfg, state):
    """Begin a movement from posture q."""
    raise NotImplementedError("a controller kernel runs inside compiled code only")


def controller_command(q, pts, task, body, cfg, state, cmd):
    """The next motor command into cmd (returns CONTINUE), or the Reason the movement ends."""
    raise NotImplementedError("a controller kernel runs inside compiled code only")


def controller_moved(q, qp, pts, task, body, cfg, state):
    """The arm moved from qp to q (pts are q's points)."""
    raise NotImplementedError("a controller kernel runs inside compiled code only")


def _kernel(cfg, which: int, stub):
    """The registered kernel for the config's type, as the seam inlines it: the kernel's own
    Python function where its parameters are named as the stub's (one level of inlining less
    for Numba to compile, about a tenth of a controller loop's compile time), else a wrapper
    calling it."""
    try:
        k = KERNELS[cfg.instance_class][which]
    except (AttributeError, KeyError):
        raise TypeError(f"no controller is registered for a config of type {cfg}") from None
    if list(inspect.signature(k.py_func).parameters) == list(inspect.signature(stub).parameters):
        return k.py_func
    return _WRAPPERS[which](k)


_WRAPPERS = (lambda k: lambda q, pts, task, body, cfg, state: k(q, pts, task, body, cfg, state),
             lambda k: lambda q, pts, task, body, cfg, state, cmd: k(q, pts, task, body, cfg, state, cmd),
             lambda k: lambda q, qp, pts, task, body, cfg, state: k(q, qp, pts, task, body, cfg, state))


@inlined(controller_start)
def _start_impl(q, pts, task, body, cfg, state):
    return _kernel(cfg, 0, controller_start)


@inlined(controller_command)
def _command_impl(q, pts, task, body, cfg, state, cmd):
    return _kernel(cfg, 1, controller_command)


@inlined(controller_moved)
def _moved_impl(q, qp, pts, task, body, cfg, state):
    return _kernel(cfg, 2, controller_moved)


@nb.njit(cache=True)
def start_kernel(q, pts, task, body, cfg, state):
    """controller_start, callable from Python (the Gymnasium policy)."""
    controller_start(q, pts, task, body, cfg, state)


@nb.njit(cache=True)
def command_kernel(q, pts, task, body, cfg, state, cmd):
    """controller_command, callable from Python."""
    return controller_command(q, pts, task, body, cfg, state, cmd)


@nb.njit(cache=True)
def moved_kernel(q, qp, pts, task, body, cfg, state):
    """controller_moved, callable from Python."""
    controller_moved(q, qp, pts, task, body, cfg, state)


# -- the plant -----------------------------------------------------------------------------

@nb.njit(cache=True, inline="always")
def plant_move(q, qp, cmd, noise, arm, rects, pts):
    """Execute cmd (plus noise) from q, in place: q <- the arm's next posture, qp <- the
    previous one, pts <- q's points. A movement that would make a segment meet an
    obstacle is refused (q and pts stay as they were); returns whether it was."""
    for j in range(q.shape[0]):
        qp[j] = q[j]
    arm_step(q, cmd, noise, arm.lo, arm.hi, arm.max_step)
    arm_points(q, arm, pts)
    if rects.shape[0] > 0 and arm_hits(pts, arm.base, rects):
        for j in range(q.shape[0]):
            q[j] = qp[j]
        arm_points(q, arm, pts)
        return True
    return False


@nb.njit(cache=True, inline="always")
def reach_trial(q0, task, body, cfg, state, rng_state, rects, step_cap, traj, hands):
    """One reaching trial from posture q0 in the simulator; postures into traj[0..steps],
    hand positions into hands[0..steps]. Returns (steps, reason code). A held joint
    (task.bounds.held) is commanded nothing and gets no noise: it does not move.

    Inlined into run_trials, which every evaluation and single reach runs through: a
    controller's trial then compiles once, inside that loop (compiled on its own as well,
    and linked into run_trials, it cost the straight controller's first run a fifth more)."""
    arm = body.arm
    held = task.bounds.held
    nj = q0.shape[0]
    q = q0.copy()
    qp = q0.copy()
    cmd = np.empty(nj)
    noise = np.zeros(nj)
    h, dim = arm.point_joint.shape[0] - 1, arm.base.shape[0]
    pts = np.empty((h + 1, dim))
    arm_points(q, arm, pts)
    for j in range(nj):
        traj[0, j] = q[j]
    for r in range(dim):
        hands[0, r] = pts[h, r]
    controller_start(q, pts, task, body, cfg, state)
    steps = 0
    while True:
        status = controller_command(q, pts, task, body, cfg, state, cmd)
        if status != CONTINUE:
            return steps, status
        if arm.noise > 0.0:
            for j in range(nj):
                noise[j] = arm.noise * standard_normal(rng_state)
        for j in range(nj):
            if held[j]:
                cmd[j] = 0.0
                noise[j] = 0.0
        if plant_move(q, qp, cmd, noise, arm, rects, pts):
            return steps, Reason.COLLISION
        steps += 1
        for j in range(nj):
            traj[steps, j] = q[j]
        for r in range(dim):
            hands[steps, r] = pts[h, r]
        if task.goal_kind == GoalKind.LOCATION and at_goal(q, pts, task, -1):
            return steps, Reason.REACHED
        if steps >= step_cap:
            return steps, Reason.STEP_CAP
        controller_moved(q, qp, pts, task, body, cfg, state)


@nb.njit(cache=True)
def trajectory_metrics(traj, hands, steps, goal, goal_kind, wrap):
    """(path length, straight-line distance from start to goal, final distance to the
    goal) of a trial's postures traj[0..steps] and hand positions hands[0..steps]: in hand
    space for a location goal, joint space for a posture goal (a wrapping joint, wrap[j],
    the short way round). Quality of path is path / straight."""
    path = 0.0
    if goal_kind == GoalKind.LOCATION:
        for s in range(1, steps + 1):
            path += distance(hands[s], hands[s - 1])
        return path, distance(hands[0], goal), distance(hands[steps], goal)
    for s in range(1, steps + 1):
        path += posture_distance(traj[s], traj[s - 1], wrap)
    return path, posture_distance(traj[0], goal, wrap), posture_distance(traj[steps], goal, wrap)


class Trials(NamedTuple):
    """A batch of trials: start postures (T, n_joints), goals (T, dim) or (T, n_joints) and
    each trial's noise seed (T,) uint64."""

    starts: np.ndarray
    goals: np.ndarray
    seeds: np.ndarray


class TrialSettings(NamedTuple):
    """What every trial of a run_trials batch shares, beside the body and the controller."""

    goal_kind: int
    """A planning.GoalKind."""
    planner: object
    """The plan's inputs (a planning.Planner)."""
    spread: bool
    """Whether a plan propagates activity over the posture graph (the controller reads it)."""
    tol: float
    """Distance to the goal at which it counts as reached: metres of hand space for a
    location goal, radians of joint space for a posture goal."""
    rects: np.ndarray
    """The obstacles (n, 2 dim)."""
    step_cap: int
    """Most steps a trial takes."""
    bounds: Bounds
    """The kinematic constraints every trial keeps (constraints.unconstrained for none)."""


def no_recording(n_joints: int) -> np.ndarray:
    """A `record` for run_trials that records no trial."""
    return np.empty((0, 1, n_joints))


class TrialResults(NamedTuple):
    """What run_trials writes per trial (T,) each."""

    steps: np.ndarray
    reason: np.ndarray
    """A Reason."""
    path: np.ndarray
    """Path length (see trajectory_metrics)."""
    straight: np.ndarray
    """Straight-line distance from the start to the goal."""
    fallback: np.ndarray
    """Whether STD's goal set was empty and fell back to the strongest node."""
    final: np.ndarray
    """The final distance to the goal."""

    @staticmethod
    def zeros(n_trials: int) -> "TrialResults":
        """Results of n_trials trials, all zero, for run_trials to fill."""
        return TrialResults(np.zeros(n_trials, np.int64), np.zeros(n_trials, np.int64), np.zeros(n_trials),
                            np.zeros(n_trials), np.zeros(n_trials, np.bool_), np.zeros(n_trials))


@nb.njit(cache=True, nogil=True)
def run_trials(trials, order, goal_kind, planner, spread, tol, body, cfg, state, rects, step_cap, bounds, out,
               record):
    """A batch of Trials into TrialResults `out` (see trajectory_metrics), every trial with
    the settings of a TrialSettings, passed as its fields by name
    (``run_trials(trials, order, **settings._asdict(), body=..., ...)``; the loop ran 8%
    slower with the bundle itself as one argument, and as slow with the fields in another
    order: measured, the machine code's layout). Trials run in `order`; consecutive trials
    with the same goal share one plan (the plan depends on the goal alone). Trial t's
    postures go into record[t, 0..steps] (record: (T, step_cap + 1, n_joints)), unless it has
    no rows (`no_recording`)."""
    starts, goals, seeds = trials.starts, trials.goals, trials.seeds
    out_steps, out_reason, out_path, out_straight = out.steps, out.reason, out.path, out.straight
    out_fallback, out_final = out.fallback, out.final
    nj = starts.shape[1]
    act = np.zeros(body.index.nodes.shape[0])
    traj = np.empty((step_cap + 1, nj))
    hands = np.empty((step_cap + 1, body.arm.base.shape[0]))
    rng = np.zeros(1, np.uint64)
    wrap = np.empty(nj, np.bool_)
    for j in range(nj):
        wrap[j] = body.arm.lo[j] == -np.inf and body.arm.hi[j] == np.inf
    goal_node, fb, act_max = -1, False, 0.0
    for k in range(order.shape[0]):
        t = order[k]
        same = k > 0
        if same:
            for j in range(goals.shape[1]):
                if goals[t, j] != goals[order[k - 1], j]:
                    same = False
                    break
        if not same:
            goal_node, fb = plan(goals[t], goal_kind, planner, body.graph, body.index, act, spread)
            act_max = 0.0
            for p in range(act.shape[0]):
                act_max = max(act_max, act[p])
        rng[0] = seeds[t]
        task = Task(goals[t], goal_kind, goal_node, tol, act, act_max, planner.inhibited, bounds, wrap)
        steps, reason = reach_trial(starts[t], task, body, cfg, state, rng, rects, step_cap, traj, hands)
        out_path[t], out_straight[t], out_final[t] = trajectory_metrics(traj, hands, steps, goals[t], goal_kind,
                                                                        wrap)
        if record.shape[0] > 0:
            for s in range(steps + 1):
                for j in range(nj):
                    record[t, s, j] = traj[s, j]
        out_steps[t] = steps
        out_reason[t] = reason
        out_fallback[t] = fb


class Loops(NamedTuple):
    """The loops and kernel entry points one controller runs in."""

    reach_trial: object
    run_trials: object
    start: object
    command: object
    moved: object


_LOOP_NAMES = Loops._fields[:2] + ("start_kernel", "command_kernel", "moved_kernel")
_COPIES: dict[tuple[str, str], Loops] = {}


def loops(key: tuple[str, str] | None = None) -> Loops:
    """The loops one controller runs in, all kept in Numba's disk cache: the package's own
    (`key` None), or copies of them for a controller registered from outside the package,
    named by its `key` (owner, version: surereach._cache.code_key).

    Numba keeps one cache index per function, and an entry naming a user's config class
    would make the package's index unreadable in every process that cannot import the
    user's module; a copy's index is opened only where its controller runs. Numba does not
    notice when the file of an inlined kernel changes, so the version (a hash of the
    controller's sources) is part of the copies' names, and the cached copies of the same
    owner's other versions are deleted."""
    if key is None:
        return Loops(*(globals()[name] for name in _LOOP_NAMES))
    if key not in _COPIES:
        owner, version = key
        scope = dict(globals())
        for name in _LOOP_NAMES:
            original = globals()[name]
            f = original.py_func
            copy = types.FunctionType(f.__code__, scope, f.__name__, f.__defaults__, f.__closure__)
            copy.__qualname__ = f"{name}__{owner}_{version}"
            # the copies call each other: reach_trial in run_trials is this key's copy
            options = {k: v for k, v in original.targetoptions.items() if k in ("inline", "nogil")}
            scope[name] = nb.njit(copy, cache=True, **options)
            _drop_other_versions(scope[name], f"{f.__module__.rsplit('.', 1)[-1]}.{name}__{owner}_", version)
        _COPIES[key] = Loops(*(scope[name] for name in _LOOP_NAMES))
    return _COPIES[key]


def _drop_other_versions(dispatcher, prefix: str, version: str) -> None:
    """Delete the cache files of `prefix` (a loop's copy for one owner) but this version's."""
    try:
        folder = Path(dispatcher._cache._cache_path)
        stale = [f for f in folder.glob(prefix + "*") if not f.name.startswith(f"{prefix}{version}-")]
    except (AttributeError, OSError):   # pragma: no cover - another Numba's internals; a folder not there
        return
    for f in stale:
        if f.suffix in (".nbi", ".nbc"):
            f.unlink(missing_ok=True)
