"""A body model learned inside someone else's Gymnasium environment, and an agent that reaches with it.

:func:`learn_agent` babbles in a ``gymnasium.Env`` the caller made (random actions, no
reward read), reading only its observations: joint angles, joint velocities, the hand and
the target. From that recording it learns

- the body model (:meth:`surereach.BodyModel.learn_from` on an
  :class:`~surereach.arms.ObservedArm`: the posture and location networks, the mapping and
  the forward model; joint 0 of Gymnasium's Reacher is continuous and read wrapped), and
- the joint dynamics, a linear model of one environment step (:func:`identify`), whose
  optimal-control gains make the tracking layer: a PD on the planned posture
  (:func:`tracking_lqr`, a discrete LQR: hand error against the action's squared size).

:class:`Agent` then reaches: at each new target it plans the movement with the body model's
controller (the straight controller or the paper's graph controller, run on the learned
forward model), and each step turns the plan into an action by the PD; near the end the
sensed hand corrects the goal posture. It never reads the simulator's state (``env.unwrapped``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, NamedTuple

import numpy as np
from tqdm.auto import tqdm

from .arms.observed import ObservedArm
from .body import BodyModel
from .errors import SurereachError
from .geometry import wrap_angles
from .params import MODES, LearningParams, Params, ReachParams, _sig3, param
from .policy import ReachPolicy
from .validation import Interval, Options

__all__ = ["READERS", "Agent", "AgentParams", "Babbling", "Dynamics", "Observation", "action_box", "agent_from_log", "babble", "identify", "learn_agent",
           "reacher_observation", "tracking_lqr"]


GAIN_STEPS = 4
"""The tracking gains are solved on a grid of hand distances, this many per factor of 2."""


class Observation(NamedTuple):
    """What an agent reads of one observation."""

    q: np.ndarray
    """Joint angles (n_joints,), continuous joints in [-pi, pi)."""
    qdot: np.ndarray
    """Joint velocities (n_joints,)."""
    hand: np.ndarray
    """The hand (dim,)."""
    target: np.ndarray
    """The target (dim,)."""


def reacher_observation(obs) -> Observation:
    """Gymnasium's Reacher (v5: 10 numbers; v4: 11): cos and sin of the two joints, the target,
    the joint velocities and the fingertip minus the target (its z dropped)."""
    o = np.asarray(obs, dtype=np.float64).ravel()
    if o.shape not in ((10,), (11,)) or not np.all(np.isfinite(o)):
        raise SurereachError(f"a Reacher observation is 10 (v5) or 11 (v4) finite numbers, got shape {o.shape}")
    target = o[4:6].copy()
    return Observation(wrap_angles(np.arctan2(o[2:4], o[0:2])), o[6:8].copy(), target + o[8:10], target)


READERS: dict[str, Callable] = {"Reacher": reacher_observation}
"""Observation readers by environment name (the id's part before "-v")."""


def _reader(env, read):
    if read is not None:
        if not callable(read):
            raise SurereachError(f"read must be a callable obs -> Observation, got {read!r}")
        return read
    spec = getattr(env, "spec", None)
    name = spec.id.split("-v")[0] if spec is not None and spec.id else ""
    if name not in READERS:
        raise SurereachError(f"no observation reader for {name or type(env).__name__!r}: give "
                             f"read=obs -> surereach.gym_agents.Observation (known: {', '.join(READERS)})")
    return READERS[name]


@dataclass(frozen=True)
class AgentParams(Params):
    """Parameters of a Gymnasium agent (:func:`learn_agent`). Ours: not in the paper."""

    mode: str = param("straight", Options(("straight",) + MODES))
    """The controller that plans the posture steps: "straight" (the learned forward model's
    line) or a configuration of the paper's graph controller (STD, 1ACT, ALLACT, NNEM)."""
    step_quantile: float = param(0.9, Interval(0.0, 1.0, "right"))
    """A planned step may change a joint by this quantile of the babbling's steps (ObservedArm.max_step)."""
    tracking_weight: float = param(0.7, Interval(0.0, math.inf, "neither"))
    """c: the tracking layer's cost of a squared hand error is c / d per step against the
    action's squared norm, d the sensed hand's distance from the target (the LQR's state
    weight, the quadratic with the distance's own slope at d; the PD's gains follow)."""
    distance_floor: float = param(0.01, Interval(0.0, 1.0, "neither"))
    """d is taken as at least this share of the reach (the gains stop growing there)."""
    tolerance_share: float = param(0.02, Interval(0.0, 1.0, "neither"))
    """The straight controller's plan ends with the predicted hand this close to the target, as a
    share of the reach (ReachParams.tolerance, in metres, is this times the reach)."""
    graph_tolerance_share: float = param(0.1, Interval(0.0, 1.0, "neither"))
    """The graph controller's plan ends so (coarser: its goals are nodes of the location space)."""
    correct_within: float = param(0.3, Interval(0.0, math.inf, "left"))
    """The sensed hand corrects the goal posture once the posture is this close to it (rad; 0: never)."""
    correct_gain: float = param(0.5, Interval(0.0, 1.0, "right"))
    """Share of the sensed hand's error the goal posture takes up per step."""
    candidates: int = param(12, Interval(0, 10_000, integer=True))
    """Besides the plan's goal, this many posture nodes nearest the target (by the forward
    model) are refined, and the movement takes the goal with the least tracking cost to go (0: the plan's)."""
    plan_cap: int = param(100, Interval(1, 100_000, integer=True))
    """The imagined movement ends after this many planned steps (ReachParams.step_cap)."""
    refine_steps: int = param(5, Interval(0, 1000, integer=True))
    """Gauss-Newton steps on the learned forward model that bring the plan's last posture to the target."""
    limit_margin: float = param(0.05, Interval(0.0, 0.5, "right"))
    """Steps within this share of a joint's range of its ends are left out of the dynamics' fit (contacts)."""


class Babbling(NamedTuple):
    """A babbling recording: observation t, the action taken there and whether t began an episode."""

    q: np.ndarray
    qdot: np.ndarray
    hand: np.ndarray
    action: np.ndarray
    start: np.ndarray
    """(T,) bool: observation t came from a reset (no step leads to it)."""


def babble(env, steps: int, rng: np.random.Generator, read: Callable | None = None,
           progress: bool = False) -> Babbling:
    """Random actions (uniform in the action box) for `steps` environment steps; episodes are
    reset with seeds drawn from `rng` when they end. Returns every observation but the last
    (the one after the last step has no action)."""
    read = _reader(env, read)
    if not isinstance(steps, (int, np.integer)) or isinstance(steps, bool) or steps < 1:
        raise SurereachError(f"steps must be a positive integer, got {steps!r}")
    lo, hi = action_box(env)
    obs, _ = env.reset(seed=int(rng.integers(2 ** 31)))
    first = read(obs)
    n, dim, m = first.q.shape[0], first.hand.shape[0], lo.shape[0]
    q, qd, hand = np.empty((steps, n)), np.empty((steps, n)), np.empty((steps, dim))
    act, start = lo + (hi - lo) * rng.random((steps, m)), np.zeros(steps, bool)
    start[0] = True
    bar = tqdm(total=steps, desc="babbling", unit="step", disable=not progress, mininterval=0.5)
    for t in range(steps):
        o = read(obs)
        q[t], qd[t], hand[t] = o.q, o.qdot, o.hand
        obs, _, term, trunc, _ = env.step(act[t].astype(np.float32))
        if (term or trunc) and t + 1 < steps:
            obs, _ = env.reset(seed=int(rng.integers(2 ** 31)))
            start[t + 1] = True
        bar.update()
    bar.close()
    return Babbling(q, qd, hand, act, start)


def action_box(env) -> tuple[np.ndarray, np.ndarray]:
    """The (low, high) of a bounded Box action space."""
    space = env.action_space
    lo, hi = (np.asarray(getattr(space, k, None), dtype=np.float64).ravel() for k in ("low", "high"))
    if lo.size == 0 or lo.shape != hi.shape or not (np.all(np.isfinite(lo)) and np.all(np.isfinite(hi))):
        raise SurereachError(f"the environment's action space must be a bounded Box, got {space!r}")
    return lo, hi


class Dynamics(NamedTuple):
    """One environment step, linear in the velocities and the action:
    ``q' - q = P @ [qdot, u, 1]``, ``qdot' = V @ [qdot, u, 1]``."""

    P: np.ndarray
    V: np.ndarray
    residual: np.ndarray
    """The fit's residual sd of (q' - q, qdot') per joint (2 n_joints,)."""

    def matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """(A, B) of the state [q - r, qdot] (a fixed reference r), the constant dropped."""
        n = self.P.shape[0]
        m = self.P.shape[1] - n - 1
        A = np.zeros((2 * n, 2 * n))
        A[:n, :n] = np.eye(n)
        A[:n, n:], A[n:, n:] = self.P[:, :n], self.V[:, :n]
        B = np.vstack([self.P[:, n:n + m], self.V[:, n:n + m]])
        return A, B


def identify(log: Babbling, arm: ObservedArm, limit_margin: float = 0.05) -> Dynamics:
    """Least squares of the joint dynamics over the recorded steps within episodes, leaving
    out steps near a limited joint's ends (where contacts act)."""
    ok = ~log.start[1:]
    lim = arm.joint_limits
    finite = ~arm.continuous
    if finite.any():
        margin = limit_margin * (lim[finite, 1] - lim[finite, 0])
        for qq in (log.q[:-1], log.q[1:]):
            ok &= np.all((qq[:, finite] > lim[finite, 0] + margin) & (qq[:, finite] < lim[finite, 1] - margin), axis=1)
    if ok.sum() < 4 * (log.q.shape[1] + log.action.shape[1] + 1):
        raise SurereachError(f"only {int(ok.sum())} recorded steps to fit the dynamics from: babble longer")
    Z = np.hstack([log.qdot[:-1], log.action[:-1], np.ones((log.q.shape[0] - 1, 1))])[ok]
    dq = log.q[1:] - log.q[:-1]
    dq[:, arm.continuous] = wrap_angles(dq[:, arm.continuous])
    Y = np.hstack([dq, log.qdot[1:]])[ok]
    W = np.linalg.lstsq(Z, Y, rcond=None)[0]
    n = log.q.shape[1]
    return Dynamics(W[:, :n].T.copy(), W[:, n:].T.copy(), (Y - Z @ W).std(axis=0))


def tracking_lqr(dyn: Dynamics, metric: np.ndarray, weight: float, iterations: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """The tracking layer's PD gains K (m, 2 n_joints), u = -K [q - r, qdot], and its cost to go
    P (x' P x from state x): the discrete LQR of the identified dynamics with the cost per
    step ``weight (q - r)' metric (q - r) + |u|^2`` (metric: the hand's, J'J for its slopes J;
    a little joint cost keeps it well posed). The Riccati equation is solved by the structured
    doubling algorithm (quadratic convergence: a handful of iterations)."""
    A, B = dyn.matrices()
    n, k = metric.shape[0], A.shape[0]
    Q = np.zeros_like(A)
    Q[:n, :n] = weight * metric + 1e-6 * weight * np.trace(metric) * np.eye(n)
    Ak, G, H = A.copy(), B @ B.T, Q.copy()
    eye = np.eye(k)
    for _ in range(iterations):
        W = eye + G @ H
        AW = np.linalg.solve(W.T, Ak.T).T                 # Ak W^-1
        H_new = H + Ak.T @ H @ np.linalg.solve(W, Ak)
        G = G + AW @ G @ Ak.T
        Ak = AW @ Ak
        done = np.allclose(H_new, H, rtol=1e-12, atol=0.0)
        H = 0.5 * (H_new + H_new.T)
        if done:
            break
    return np.linalg.solve(np.eye(B.shape[1]) + B.T @ H @ B, B.T @ H @ A), H


class Agent:
    """Reaches in the environment it learned in: ``agent.reset()`` at each episode, then
    ``action = agent.act(observation)`` each step."""

    def __init__(self, model: BodyModel, dynamics: Dynamics, params: AgentParams, action_box, read: Callable,
                 log: Babbling | None = None) -> None:
        self.model, self.dynamics, self.params, self.read = model, dynamics, params, read
        self.log = log
        """The babbling it learned from (None when not kept)."""
        self._action_box = action_box
        self._lo, self._hi = (np.asarray(b, dtype=np.float64) for b in action_box)
        arm = model.arm
        share = params.tolerance_share if params.mode == "straight" else params.graph_tolerance_share
        # the straight controller's clearances are for_arm's for a body not a planar chain; its
        # slopes the pooled ones the agent was measured with, and the model's Jacobian unrefined:
        # the plan's steps are imagined on the learned model, so they show nothing it does not know
        straight = {"controller": "straight", "slopes": "pooled", "jacobian": "model"}
        reach = ReachParams.for_arm(arm, tolerance=_sig3(share * arm.reach), step_cap=params.plan_cap,
                                    **(straight if params.mode == "straight" else {}))
        self._policy = ReachPolicy(model, "STD" if params.mode == "straight" else params.mode, reach)
        self._cont = arm.continuous
        self.reset()

    def reset(self) -> None:
        """Forget the current movement: the next observation plans anew."""
        self._target = None
        self.plan: np.ndarray | None = None
        """The postures the controller imagined for the current movement (steps + 1, n_joints), its goal last."""
        self.chosen: int | None = None
        """Which goal posture the current movement takes: 0 the plan's, k the k-th candidate's."""

    @property
    def goal(self) -> np.ndarray | None:
        """The goal posture of the current movement (None before the first observation)."""
        return None if self._target is None else self._goal.copy()

    def act(self, obs) -> np.ndarray:
        """The action (float32, within the action box) for this observation."""
        o = self.read(obs)
        if self._target is None or not np.array_equal(o.target, self._target):
            self._start(o)
        p = self.params
        e = self._error(o.q, self._goal)
        if p.correct_within > 0 and np.linalg.norm(e) < p.correct_within:
            # the sensed hand: where the goal posture puts it, linearly from here
            miss = o.target - (o.hand - self._jac @ e)
            self._goal = self.model.arm.step(self._goal, p.correct_gain * _damped_pinv(self._jac) @ miss)
            e = self._error(o.q, self._goal)
        u = -self._gains_at(float(np.linalg.norm(o.hand - o.target))) @ np.concatenate([e, o.qdot])
        return np.clip(u, self._lo, self._hi).astype(np.float32)

    def _start(self, o: Observation) -> None:
        self._target = o.target.copy()
        self.plan = self.imagine(o.q, o.target)
        goals = [self.refine(self.plan[-1], o.target)]
        if self.params.candidates:
            goals += [self.refine(q, o.target) for q in self.goal_candidates(o.target, self.params.candidates)]
        d0 = float(np.linalg.norm(o.hand - o.target))
        costs = []
        for g in goals:
            metric = self._line_metric(o.q, g)
            costs.append(self._riccati(metric, d0)[1])
        x0 = [np.concatenate([self._error(o.q, g), o.qdot]) for g in goals]
        best = int(np.argmin([x @ P @ x for x, P in zip(x0, costs)]))
        self._goal = goals[best]
        self.chosen = best
        self._jac = self.slopes(self._goal)
        self._metric = self._line_metric(o.q, self._goal)
        self._gains = {}

    def _error(self, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
        e = q - goal
        e[self._cont] = wrap_angles(e[self._cont])
        return e

    def _line_metric(self, q0: np.ndarray, goal: np.ndarray, points: int = 5) -> np.ndarray:
        """The hand's metric J'J averaged along the joint-space line from q0 to the goal (the
        way the PD takes; the goal's alone misjudges a long turn)."""
        e = self._error(goal, q0)
        qs = q0 + np.linspace(0.0, 1.0, points)[:, None] * e
        qs[:, self._cont] = wrap_angles(qs[:, self._cont])
        lo, hi = self.model.arm.joint_limits[:, 0], self.model.arm.joint_limits[:, 1]
        return np.mean([J.T @ J for J in map(self.slopes, np.clip(qs, lo, hi))], axis=0)

    def goal_candidates(self, target: np.ndarray, k: int) -> np.ndarray:
        """Up to k posture nodes' mean postures whose predicted hands lie nearest the target
        (the goal manifold as the forward model sees it)."""
        lm = self.model.local_models("pooled")
        dim = self.model.arm.dim
        d = np.linalg.norm(lm.mean_x[:, -dim:] - target, axis=1)
        d[~lm.known] = np.inf
        order = np.argsort(d, kind="stable")[:k]
        return lm.mean_q[order[np.isfinite(d[order])]]

    def _riccati(self, metric: np.ndarray, distance: float) -> tuple[np.ndarray, np.ndarray]:
        p, reach = self.params, self.model.arm.reach
        d = max(distance, p.distance_floor * reach)
        return tracking_lqr(self.dynamics, metric, p.tracking_weight / d)

    def _gains_at(self, distance: float) -> np.ndarray:
        """The PD gains at this hand distance: the quadratic cost that matches the distance's
        own slope there, w = tracking_weight / distance (on a grid of GAIN_STEPS per factor 2)."""
        p, reach = self.params, self.model.arm.reach
        d = max(distance, p.distance_floor * reach)
        k = int(round(GAIN_STEPS * math.log2(d / reach)))
        if k not in self._gains:
            self._gains[k] = tracking_lqr(self.dynamics, self._metric,
                                          p.tracking_weight / (reach * 2.0 ** (k / GAIN_STEPS)))[0]
        return self._gains[k]

    def refine(self, q: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The posture near q whose predicted hand is at the target (damped Gauss-Newton on the
        learned forward model, AgentParams.refine_steps steps, each kept within the arm's step and limits)."""
        arm = self.model.arm
        q = np.array(q, dtype=np.float64)
        for _ in range(self.params.refine_steps):
            miss = target - self.model.predict(q, "pooled")[-1]
            if not np.all(np.isfinite(miss)):
                break
            q = arm.step(q, _damped_pinv(self.slopes(q)) @ miss)
        return q

    def slopes(self, q: np.ndarray) -> np.ndarray:
        """The hand's slopes (dim, n_joints) at posture q by the learned forward model."""
        m = self.model
        lm = m.local_models("pooled")
        c, _ = m.posture_net.nearest(q[None])
        dim = m.arm.dim
        return lm.jac[int(c[0])][-dim:]

    def imagine(self, q0: np.ndarray, target: np.ndarray) -> np.ndarray:
        """The movement the body model's controller plans from q0 to the target, run on the
        learned forward model (its predicted hand is what the controller senses)."""
        arm, pol = self.model.arm, self._policy
        pol.reset()
        q = np.array(q0, dtype=np.float64)
        path = [q.copy()]
        for _ in range(pol.setup.params.step_cap):
            hand = self.model.predict(q, "pooled")[-1]
            if not np.all(np.isfinite(hand)):
                break
            a = pol(np.concatenate([q, hand, target]))
            if pol.status is not None:
                break
            q = arm.step(q, a.astype(np.float64) * arm.max_step)
            path.append(q.copy())
        return np.array(path)


def _damped_pinv(J: np.ndarray, mu2: float = 1e-4) -> np.ndarray:
    scale = float(np.mean(np.sum(J * J, axis=1))) or 1.0
    return J.T @ np.linalg.inv(J @ J.T + mu2 * scale * np.eye(J.shape[0]))


def learn_agent(env, steps: int = 20_000, seed: int = 0, params: AgentParams | None = None,
                read: Callable | None = None, learning: LearningParams | None = None,
                progress: bool = False, keep_log: bool = False, continuous=None) -> Agent:
    """Babble `steps` environment steps in `env`, learn the body model and the dynamics from the
    observations, and return the agent.

    Parameters
    ----------
    env : gymnasium.Env
        Made by the caller (e.g. ``gym.make("Reacher-v5")``); only reset, step, its action
        space and its observations are used.
    steps : int
        Environment steps of babbling (every one counts, resets included).
    seed : int
        Seeds the babbling's actions and resets, and the body model.
    params : AgentParams
        The agent's settings (default: the straight controller).
    read : callable, optional
        obs -> :class:`Observation`; default by the environment's name (:data:`READERS`).
    learning : LearningParams, optional
        Default ``LearningParams.for_arm`` of the observed body.
    progress : bool
        A progress bar while babbling.
    keep_log : bool
        Keep the babbling recording on the agent (``agent.log``).
    continuous : sequence of int, optional
        The joints without a range; default those the recording saw pass pi
        (ObservedArm.from_observations). Reacher's joint 0 turns freely; its joint 1 stops at
        +-3 rad, but MuJoCo's soft limit lets it past pi now and then, so its reading wraps too
        and a recording of a few thousand steps shows both as turning freely.
    """
    read = _reader(env, read)
    log = babble(env, steps, np.random.default_rng(seed), read, progress)
    return agent_from_log(log, action_box(env), read, seed, params, learning, keep_log, continuous)


def agent_from_log(log: Babbling, action_box, read: Callable, seed: int = 0, params: AgentParams | None = None,
                   learning: LearningParams | None = None, keep_log: bool = False, continuous=None) -> Agent:
    """The agent a babbling recording teaches (learn_agent without the babbling): the observed
    body (ObservedArm.from_observations), its body model (BodyModel.learn_from), the dynamics
    (identify); action_box: the (low, high) of the environment's actions; continuous: the
    joints without a range (default: those the recording saw pass pi)."""
    params = params if params is not None else AgentParams()
    if not isinstance(params, AgentParams):
        raise SurereachError(f"params must be an AgentParams, got {type(params).__name__}")
    if learning is not None and not isinstance(learning, LearningParams):
        raise SurereachError(f"learning must be a LearningParams, got {type(learning).__name__}")
    points = log.hand[:, None]
    arm = ObservedArm.from_observations(log.q, points, continuous=continuous, step_quantile=params.step_quantile)
    lp = learning if learning is not None else LearningParams.for_arm(arm)
    model = BodyModel(arm, lp, seed=seed).learn_from(log.q, points, starts=log.start)
    dyn = identify(log, arm, params.limit_margin)
    return Agent(model, dyn, params, action_box, read, log if keep_log else None)
