"""Goal babbling (ours, beyond the paper, which names it as a way to learn faster; Rolf, Steil
& Gienger 2010): LearningParams(exploration="goal").

The arm follows goals in hand space with its current body model, mixed with the random
command. The goal moves along straight paths, `goal_speed` per step, to targets near the
hand location nodes learned so far (uniform in a disc of radius `goal_expand` about one,
drawn uniformly), so the paths cross the whole region explored so far and push its borders.
The arm moves toward the goal by the current body model: the learned hand Jacobian of its
posture's nearest node (the forward model's hinge slopes), mixed with the random babbling
command (`explore_noise`), which also explores the redundant directions the goal leaves free.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from ..arms import Arm
from ..arms.kinematics import arm_points, arm_step
from ..dls import damped_solve
from ..errors import SurereachError
from ..geometry import in_ball
from ..nearest import NodeIndex, index_nearest_from
from ..params import Params, param
from ..tgng import TGNG
from ..validation import Interval
from .random import Babbler

__all__ = ["GoalParams", "Snapshot", "GoalModel", "GoalConfig", "Streams", "goal_babble", "inverse_step",
           "GoalBabbler", "STRATEGY"]


@dataclass(frozen=True)
class GoalParams(Params):
    """Goal babbling's own parameters (LearningParams(exploration="goal", ...)); optional fields,
    so a model of another strategy keeps its file."""

    explore_every: int = param(1000, Interval(1, 10_000_000, integer=True), optional=True)
    """Steps between two snapshots of the body model the explorer moves by (ours)."""
    goal_speed: float = param(0.05, Interval(0.0, math.inf, "neither"), optional=True)
    """How far the goal moves along its path per step (hand-space units; ours)."""
    goal_expand: float = param(0.4, Interval(0.0, math.inf, "left"), optional=True)
    """Targets are uniform within this distance of a learned hand location node, so
    exploration reaches past the region known so far (ours: 2 theta_L)."""
    explore_noise: float = param(0.7, Interval(0.0, 1.0), optional=True)
    """The share of the random babbling command (clipped to the largest step) in each
    movement, the rest the body model's step toward the goal (ours: of 0.3-0.8, tried on 4
    learning runs, seeds 100-103, 20,000 steps, 3 joints, 0.7 and 0.8 reached most goals)."""


class Snapshot(NamedTuple):
    """The body model as the explorer reads it, taken at a refresh (copies: the live networks
    go on learning while it is read)."""

    nodes: np.ndarray
    """The posture nodes (n, n_joints)."""
    mean_q: np.ndarray
    """Each node's mean posture (n, n_joints), of its learned local model."""
    hand_x: np.ndarray
    """Each node's mean hand (n, dim)."""
    hand_jac: np.ndarray
    """Each node's hand Jacobian (n, dim, n_joints): the forward model's hinge slopes (a
    planar arm), its pooled slopes in 3-D."""
    known: np.ndarray
    """Whether the node has samples (n,) bool."""
    range: np.ndarray
    """The joint ranges seen (n_joints, 2)."""
    step: np.ndarray
    """The largest step each joint was seen to take (n_joints,)."""
    targets: np.ndarray
    """The hand location nodes (m, dim) the goal targets are drawn about."""


class GoalModel(NamedTuple):
    """What goal_babble reads of a snapshot: the nodes' index and the learned data."""

    index: NodeIndex
    """The snapshot's posture nodes, indexed (a TreeIndex from 4 joints on)."""
    mean_q: np.ndarray
    hand_x: np.ndarray
    hand_jac: np.ndarray
    known: np.ndarray
    q_lo: np.ndarray
    q_hi: np.ndarray
    step: np.ndarray
    targets: np.ndarray
    cum: np.ndarray
    """Cumulative weights of drawing each target (ends at 1)."""


class GoalConfig(NamedTuple):
    speed: float
    """goal_speed."""
    expand: float
    """goal_expand."""
    explore: float
    """explore_noise."""


class Streams(NamedTuple):
    """The random numbers of a run of n steps."""

    redraw_u: np.ndarray
    """(n,) uniform: a new command where below the redraw probability."""
    new_commands: np.ndarray
    """(n, n_joints) the commands drawn."""
    noise: np.ndarray
    """(n, n_joints) the motor noise."""
    target_u: np.ndarray
    """(n, 1 + dim) uniform: the goal path's next target (a region, then a point about it)."""


DAMPING = 0.1
"""Damping of the explorer's least-squares inverse step (length units): steps stay bounded
near stretched, singular postures, where the learned hand Jacobian loses rank."""
LIMIT_WEIGHT = 1e-3
"""Weight of a joint in the explorer's inverse step where it would press into the end of its
learned range (within one maximum step of it)."""


@nb.njit(cache=True)
def _pick_target(u, targets, cum, expand, out):
    """A new goal-path target: a region drawn by the cumulative weights `cum` (u[0]), then a
    point uniform in the disc (ball, in 3-D) of radius `expand` about it (u[1:]), so the
    explored region grows at its borders."""
    lo, hi = 0, cum.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if cum[mid] < u[0]:
            lo = mid + 1
        else:
            hi = mid
    in_ball(targets[lo], expand, u[1:], out)


@nb.njit(cache=True, inline="always")
def _weighted_dls(J, e, w, y, dq):
    """dq = W J^T (J W J^T + damping^2 I)^-1 e for the dim x nj Jacobian J, W = diag(w); y scratch."""
    damped_solve(J, e, DAMPING * DAMPING, y, w)
    for j in range(J.shape[1]):
        v = J[0, j] * y[0]
        for k in range(1, y.shape[0]):
            v += J[k, j] * y[k]
        dq[j] = w[j] * v


@nb.njit(cache=True)
def inverse_step(J, e, q, q_lo, q_hi, max_step, w, dq):
    """The explorer's step dq toward a hand error e (dim,) with hand Jacobian J (dim x nj): damped
    least squares, again with the joints that would press into an end of their learned range
    (q_lo, q_hi; within a maximum step of it) weighted LIMIT_WEIGHT, so the others take over
    (the arm does not stall at a limit, where it could follow no goal); scaled to the largest
    step. w is scratch space."""
    nj = q.shape[0]
    y = np.empty(e.shape[0])
    for j in range(nj):
        w[j] = 1.0
    _weighted_dls(J, e, w, y, dq)
    pressed = False
    for j in range(nj):
        if (dq[j] < 0.0 and q[j] - q_lo[j] < max_step[j]) or (dq[j] > 0.0 and q_hi[j] - q[j] < max_step[j]):
            w[j] = LIMIT_WEIGHT
            pressed = True
    if pressed:
        _weighted_dls(J, e, w, y, dq)
    scale = 1.0
    for j in range(nj):
        if abs(dq[j]) * scale > max_step[j]:
            scale = max_step[j] / abs(dq[j])
    for j in range(nj):
        dq[j] *= scale


@nb.njit(cache=True)
def goal_babble(q, command, streams, redraw, arm, model, cfg, path, hint, postures, commands, errors):
    """Goal babbling for len(streams.redraw_u) steps: the goal moves along straight paths
    (cfg.speed per step) to targets drawn by model.cum among model.targets; each step mixes the
    inverse step the learned hand model gives toward the goal with the held random command
    (weight cfg.explore).

    The body model is a GoalModel: the posture nodes' learned local models, the joint ranges
    seen and the largest step each joint was seen to take: the step at posture q is
    `inverse_step` with the hand Jacobian of q's nearest node, toward the goal from the sensed
    hand, within that learned step (the explorer knows its body from what it learned, not from
    the arm: the ArmSpec `arm` is the plant's, which moves the arm). path = [goal (dim),
    target (dim), has goal]; hint[0] is the nearest node of q. errors[t]: the snapshot's
    hand prediction error at the posture after step t (NaN where its node has no samples or
    there is no snapshot). q, command, path and hint are updated in place.
    """
    redraw_u, new_commands, noise, target_u = streams.redraw_u, streams.new_commands, streams.noise, streams.target_u
    lo, hi, max_step = arm.lo, arm.hi, arm.max_step
    index, mean_q, hand_x, hand_jac, known = model.index, model.mean_q, model.hand_x, model.hand_jac, model.known
    q_lo, q_hi, step, targets, cum = model.q_lo, model.q_hi, model.step, model.targets, model.cum
    speed, expand, explore = cfg.speed, cfg.expand, cfg.explore
    nj = q.shape[0]
    n = index.nodes.shape[0]
    m = targets.shape[0]
    h, dim = arm.point_joint.shape[0] - 1, arm.base.shape[0]
    pts = np.empty((h + 1, dim))
    err = np.empty(dim)
    has = 2 * dim
    dq = np.empty(nj)
    w = np.empty(nj)
    cmd = np.empty(nj)
    c = hint[0]
    if n > 0:
        arm_points(q, arm, pts)     # the sensed arm; after each step again, read by the next
    for t in range(redraw_u.shape[0]):
        if redraw_u[t] < redraw:
            for j in range(nj):
                command[j] = new_commands[t, j]
        for j in range(nj):
            cmd[j] = command[j]
        if m > 0 and n > 0 and known[c]:
            if path[has] == 0.0:
                for k in range(dim):
                    path[k] = pts[h, k]
                _pick_target(target_u[t], targets, cum, expand, path[dim:has])
                path[has] = 1.0
            d2 = 0.0
            for k in range(dim):
                d2 += (path[dim + k] - path[k]) * (path[dim + k] - path[k])
            dist = math.sqrt(d2)
            if dist <= speed:
                for k in range(dim):
                    path[k] = path[dim + k]
                _pick_target(target_u[t], targets, cum, expand, path[dim:has])
            else:
                for k in range(dim):
                    path[k] += (path[dim + k] - path[k]) / dist * speed
            for k in range(dim):
                err[k] = path[k] - pts[h, k]
            inverse_step(hand_jac[c], err, q, q_lo, q_hi, step, w, dq)
            for j in range(nj):
                held = min(max(command[j], -step[j]), step[j])
                cmd[j] = (1.0 - explore) * dq[j] + explore * held
        arm_step(q, cmd, noise[t], lo, hi, max_step)
        for j in range(nj):
            postures[t, j] = q[j]
            commands[t, j] = min(max(cmd[j], -max_step[j]), max_step[j])
        errors[t] = np.nan
        if n > 0:
            arm_points(q, arm, pts)
            c, _ = index_nearest_from(q, index, c)
            if known[c]:
                d2 = 0.0
                for k in range(dim):
                    p = hand_x[c, k]
                    for j in range(nj):
                        p += hand_jac[c, k, j] * (q[j] - mean_q[c, j])
                    d2 += (p - pts[h, k]) ** 2
                errors[t] = math.sqrt(d2)
    hint[0] = c




def _hand_rows(lm, dim: int):
    """The hand's rows of local models (mean_x (n, dim), jac (n, dim, nj)), as hand_models gives
    them for a planar arm."""
    return lm._replace(mean_x=np.ascontiguousarray(lm.mean_x[:, -dim:]), jac=np.ascontiguousarray(lm.jac[:, -dim:]))


class GoalBabbler(Babbler):
    """Goal babbling, from the same random streams as random babbling's :class:`Babbler` plus
    one for the goal targets (see the module docstring).

    The body model the explorer reads is a :class:`Snapshot` taken by :meth:`refresh` every
    `explore_every` steps (the learner cuts its chunks there), kept in the state, so any
    chunking, checkpoint or save-and-load in between gives the same movements. Before the
    first snapshot with learned nodes the movements are random babbling's.
    """

    def __init__(self, arm: Arm, params, seed: int) -> None:
        super().__init__(arm, params, seed)
        self.params = params
        self.refresh_every = params.explore_every
        self.bounds = np.array(arm.joint_limits, np.float64)
        self._goal_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed).spawn(4)[3]))
        self.path = np.zeros(2 * arm.dim + 1)
        self.hint = np.zeros(1, np.int64)
        nj, dim = arm.n_joints, arm.dim
        self._errors = np.zeros(0)
        self._set_snapshot(Snapshot(np.zeros((0, nj)), np.zeros((0, nj)), np.zeros((0, dim)), np.zeros((0, dim, nj)),
                                    np.zeros(0, bool), np.zeros((nj, 2)), np.zeros(nj), np.zeros((0, dim))))

    def change_arm(self, arm: Arm, bounds: np.ndarray) -> None:
        super().change_arm(arm, bounds)
        self.bounds = np.array(bounds, np.float64)
        self._set_snapshot(self.snapshot)

    def _set_snapshot(self, snap: Snapshot, net=None) -> None:
        """The snapshot (copied) and its nodes' nearest-node index: a copy of the posture network
        `net`, or (net None) one built for its nodes (any exact index answers the same)."""
        nj = self.arm.n_joints
        if net is None:
            empty = {"src": np.zeros(0, np.int32), "dst": np.zeros(0, np.int32), "code": np.zeros((0, nj)),
                     "count": np.zeros(0, np.int64), "prev": np.array(-1)}
            net = TGNG.from_arrays({"nodes": snap.nodes, **empty}, nj, self.params.theta_p, 0.0, self.bounds, nj)
        self._net = net
        self.snapshot = Snapshot(*(np.array(a, bool if k == "known" else np.float64)
                                   for k, a in zip(Snapshot._fields, snap)))
        self._cum = self._weights()

    def _weights(self) -> np.ndarray:
        """Cumulative target weights over the snapshot's targets (ends at 1): uniform."""
        m = self.snapshot.targets.shape[0]
        cum = np.cumsum(np.full(m, 1.0 / max(m, 1)))
        if m:
            cum[-1] = 1.0
        return cum

    def refresh(self, model) -> None:
        """Take the explorer's snapshot of `model` (at a multiple of explore_every steps)."""
        net, f = model.posture_net, model.forward
        if net.n_nodes == 0 or f.empty:
            return
        # hinge slopes read a planar chain; any other body pools its nodes' slopes
        h = f.hand_models() if self.arm.planar_chain else _hand_rows(model.local_models("pooled"), self.arm.dim)
        self._set_snapshot(Snapshot(net.nodes, h.mean_q, h.mean_x, h.jac, h.known, np.stack([h.q_lo, h.q_hi], axis=1),
                                    h.step, model.location_net.nodes), net.copy())
        self.hint[0] = int(self._net.nearest(self.posture)[0])

    def run(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        n = self.arm.n_joints
        streams = Streams(self._rngs[0].random(steps),
                          self._rngs[1].uniform(-self.amplitude, self.amplitude, (steps, n)),
                          self._rngs[2].standard_normal((steps, n)) * self.arm.noise,
                          self._goal_rng.random((steps, 1 + self.arm.dim)))
        postures, commands, errors = np.empty((steps, n)), np.empty((steps, n)), np.empty(steps)
        s, p = self.snapshot, self.params
        model = GoalModel(self._net.node_index(), s.mean_q, s.hand_x, s.hand_jac, s.known,
                          np.ascontiguousarray(s.range[:, 0]), np.ascontiguousarray(s.range[:, 1]), s.step,
                          s.targets, self._cum)
        goal_babble(self.posture, self.command, streams, self.redraw, self.arm.spec(), model,
                    GoalConfig(p.goal_speed, p.goal_expand, p.explore_noise), self.path, self.hint,
                    postures, commands, errors)
        self._errors = errors
        return postures, commands

    # -- persistence -------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        out = super().state()
        out["goal_rng"] = np.array(json.dumps(self._goal_rng.bit_generator.state))
        out["path"], out["hint"] = self.path.copy(), self.hint.copy()
        out.update({f"snapshot/{k}": v.copy() for k, v in self.snapshot._asdict().items()})
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        super().set_state(state)
        try:
            self._goal_rng.bit_generator.state = json.loads(str(state["goal_rng"]))
            path = np.array(state["path"], np.float64)
            hint = np.array(state["hint"], np.int64)
            # a file of surereach <= 0.2.0 has no learned step: its explorer used the arm's, and goes on so
            snap = {k: np.asarray(state[f"snapshot/{k}"]) if f"snapshot/{k}" in state or k != "step"
                    else np.array(self.arm.max_step) for k in Snapshot._fields}
        except KeyError as exc:
            raise SurereachError(f"the saved goal babbling state lacks {exc}") from exc
        n, nj, dim = snap["nodes"].shape[0], self.arm.n_joints, self.arm.dim
        shapes = {"nodes": (n, nj), "mean_q": (n, nj), "hand_x": (n, dim), "hand_jac": (n, dim, nj), "known": (n,),
                  "range": (nj, 2), "step": (nj,)}
        if (any(snap[k].shape != v for k, v in shapes.items()) or snap["targets"].ndim != 2
                or snap["targets"].shape[1] != dim or path.shape != (2 * dim + 1,) or hint.shape != (1,)
                or not (0 <= hint[0] < max(n, 1))):
            raise SurereachError("the saved goal babbling state is invalid")
        self.path, self.hint = path, hint
        self._set_snapshot(Snapshot(**snap))


def _strategy():
    from .base import Strategy
    return Strategy("goal", GoalBabbler, GoalParams,
                    "goal babbling: goals along paths across the hand space explored so far (ours)")


STRATEGY = _strategy()
