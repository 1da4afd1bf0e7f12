"""Motor babbling (Sec. 2.1, 3): the arm movements the body model learns from.

Random babbling (the paper's, LearningParams.exploration="random"):

Each step a new command, uniform in +-amplitude per joint, is drawn with probability
`redraw`; otherwise the previous command is held, so movements are piecewise straight
in joint space. Each of the three random streams (redraw decisions, commands, motor
noise) has its own generator spawned from the seed, so drawing them in chunks of any
size gives the same numbers: learning 50k + 50k steps equals learning 100k.

Goal babbling and curiosity (exploration="goal", "curiosity"; :class:`GoalBabbler`), beyond
the paper, which names both as ways to learn faster: the arm follows goals in hand space
with its current body model, mixed with the random command.
"""

from __future__ import annotations

import json
import math

import numba as nb
import numpy as np

from .arm import PlanarArm, arm_step, forward_one
from .errors import SurereachError
from .forward import hinge_jacobians
from .nearest import index_nearest_from
from .tgng import TGNG

__all__ = ["Babbler", "GoalBabbler", "babbler"]


@nb.njit(cache=True)
def babble(q, command, redraw_u, new_commands, noise, redraw, lo, hi, max_step, postures, commands):
    """Run len(redraw_u) babbling steps from posture q, updating q and command in place.

    postures[t] is the posture after step t; commands[t] the command executed there,
    clipped to the maximum step (the noise-free motor command a motor code averages).
    """
    for t in range(redraw_u.shape[0]):
        if redraw_u[t] < redraw:
            for j in range(q.shape[0]):
                command[j] = new_commands[t, j]
        arm_step(q, command, noise[t], lo, hi, max_step)
        for j in range(q.shape[0]):
            postures[t, j] = q[j]
            c = command[j]
            commands[t, j] = min(max(c, -max_step[j]), max_step[j])


class Babbler:
    """The babbling process: the arm's current posture, the held command, the generators."""

    def __init__(self, arm: PlanarArm, amplitude: float, redraw: float, seed: int) -> None:
        self.arm = arm
        self.amplitude = float(amplitude)
        self.redraw = float(redraw)
        ss = np.random.SeedSequence(seed)
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in ss.spawn(3)]
        self.posture = arm.joint_limits.mean(axis=1).copy()
        self.command = self._rngs[1].uniform(-self.amplitude, self.amplitude, arm.n_joints)

    def run(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        """Babble `steps` steps; returns postures (steps, n_joints) and commands (steps, n_joints)."""
        n = self.arm.n_joints
        u = self._rngs[0].random(steps)
        new = self._rngs[1].uniform(-self.amplitude, self.amplitude, (steps, n))
        noise = self._rngs[2].standard_normal((steps, n)) * self.arm.noise
        postures = np.empty((steps, n))
        commands = np.empty((steps, n))
        lim = self.arm.joint_limits
        babble(self.posture, self.command, u, new, noise, self.redraw,
               np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1]),
               self.arm.max_step, postures, commands)
        return postures, commands

    def change_arm(self, arm: PlanarArm, bounds: np.ndarray) -> None:
        """Babble with `arm` from now on (as many joints), starting from the current posture
        moved into its limits; bounds: the box of every posture learned so far."""
        self.arm = arm
        self.posture = np.clip(self.posture, arm.joint_limits[:, 0], arm.joint_limits[:, 1])

    # -- persistence -------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        rng_state = json.dumps([g.bit_generator.state for g in self._rngs])
        return {"posture": self.posture.copy(), "command": self.command.copy(),
                "rng": np.array(rng_state)}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        self.posture = np.array(state["posture"], dtype=np.float64)
        self.command = np.array(state["command"], dtype=np.float64)
        for g, s in zip(self._rngs, json.loads(str(state["rng"]))):
            g.bit_generator.state = s


# -- goal babbling and curiosity (exploration="goal" / "curiosity") -------------------------

DAMPING = 0.1
"""Damping of the explorer's least-squares inverse step (length units): steps stay bounded
near stretched, singular postures, where the learned hand Jacobian loses rank."""
LIMIT_WEIGHT = 1e-3
"""Weight of a joint in the explorer's inverse step where it would press into the end of its
learned range (within one maximum step of it)."""
CURIOSITY_FAST, CURIOSITY_SLOW = 0.5, 0.125
"""Rates of the fast and the slow running mean of a region's prediction error per refresh:
learning progress is slow - fast, positive while the error falls."""


@nb.njit(cache=True)
def _pick_target(u, targets, cum, expand, out):
    """A new goal-path target: a region drawn by the cumulative weights `cum` (u[0]), then a
    point uniform in the disc of radius `expand` about it (u[1], u[2]), so the explored
    region grows at its borders."""
    lo, hi = 0, cum.shape[0] - 1
    while lo < hi:
        mid = (lo + hi) // 2
        if cum[mid] < u[0]:
            lo = mid + 1
        else:
            hi = mid
    r = expand * math.sqrt(u[1])
    a = 2.0 * math.pi * u[2]
    out[0] = targets[lo, 0] + r * math.cos(a)
    out[1] = targets[lo, 1] + r * math.sin(a)


@nb.njit(cache=True, inline="always")
def _weighted_dls(J, ex, ey, w, dq):
    """dq = W J^T (J W J^T + damping^2 I)^-1 e for the 2 x nj Jacobian J, W = diag(w)."""
    a = DAMPING * DAMPING
    b = 0.0
    d = DAMPING * DAMPING
    for j in range(J.shape[1]):
        a += w[j] * J[0, j] * J[0, j]
        b += w[j] * J[0, j] * J[1, j]
        d += w[j] * J[1, j] * J[1, j]
    det = a * d - b * b
    vx = (d * ex - b * ey) / det
    vy = (a * ey - b * ex) / det
    for j in range(J.shape[1]):
        dq[j] = w[j] * (J[0, j] * vx + J[1, j] * vy)


@nb.njit(cache=True)
def inverse_step(J, ex, ey, q, q_lo, q_hi, max_step, w, dq):
    """The explorer's step dq toward a hand error (ex, ey) with hand Jacobian J (2 x nj): damped
    least squares, again with the joints that would press into an end of their learned range
    (q_lo, q_hi; within a maximum step of it) weighted LIMIT_WEIGHT, so the others take over
    (the arm does not stall at a limit, where it could follow no goal); scaled to the largest
    step. w is scratch space."""
    nj = q.shape[0]
    for j in range(nj):
        w[j] = 1.0
    _weighted_dls(J, ex, ey, w, dq)
    pressed = False
    for j in range(nj):
        if (dq[j] < 0.0 and q[j] - q_lo[j] < max_step[j]) or (dq[j] > 0.0 and q_hi[j] - q[j] < max_step[j]):
            w[j] = LIMIT_WEIGHT
            pressed = True
    if pressed:
        _weighted_dls(J, ex, ey, w, dq)
    scale = 1.0
    for j in range(nj):
        if abs(dq[j]) * scale > max_step[j]:
            scale = max_step[j] / abs(dq[j])
    for j in range(nj):
        dq[j] *= scale


@nb.njit(cache=True)
def goal_babble(q, command, redraw_u, new_commands, noise, target_u, redraw, lo, hi, max_step, lengths,
                index, mean_q, hand_x, hand_jac, known, q_lo, q_hi, step, targets, cum, path, hint, speed, expand,
                explore, postures, commands, errors):
    """Goal babbling for len(redraw_u) steps: the goal moves along straight paths (`speed` per
    step) to targets drawn by `cum` among `targets`; each step mixes the inverse step the learned
    hand model gives toward the goal with the held random command (weight `explore`).

    The body model is the snapshot (index, mean_q, hand_x, hand_jac, known, q_lo, q_hi, step)
    of the posture nodes' learned local models, the joint ranges seen and the largest step
    each joint was seen to take: the step at posture q is `inverse_step` with the hand
    Jacobian of q's nearest node, toward the goal from the sensed hand, within that learned
    step (the explorer knows its body from what it learned, not from the arm: lo, hi and
    max_step are the plant's, which moves the arm). path = [goal x, goal y, target x, target y, has goal]; hint[0] is the
    nearest node of q. errors[t]: the snapshot's hand prediction error at the posture after
    step t (NaN where its node has no samples or there is no snapshot). q, command, path and
    hint are updated in place.
    """
    nj = q.shape[0]
    n = index.nodes.shape[0]
    m = targets.shape[0]
    pts = np.empty((nj, 2))
    dq = np.empty(nj)
    w = np.empty(nj)
    cmd = np.empty(nj)
    c = hint[0]
    if n > 0:
        forward_one(q, lengths, pts)     # the sensed arm; after each step again, read by the next
    for t in range(redraw_u.shape[0]):
        if redraw_u[t] < redraw:
            for j in range(nj):
                command[j] = new_commands[t, j]
        for j in range(nj):
            cmd[j] = command[j]
        if m > 0 and n > 0 and known[c]:
            if path[4] == 0.0:
                path[0], path[1] = pts[nj - 1, 0], pts[nj - 1, 1]
                _pick_target(target_u[t], targets, cum, expand, path[2:4])
                path[4] = 1.0
            gx, gy = path[2] - path[0], path[3] - path[1]
            dist = math.sqrt(gx * gx + gy * gy)
            if dist <= speed:
                path[0], path[1] = path[2], path[3]
                _pick_target(target_u[t], targets, cum, expand, path[2:4])
            else:
                path[0] += gx / dist * speed
                path[1] += gy / dist * speed
            inverse_step(hand_jac[c], path[0] - pts[nj - 1, 0], path[1] - pts[nj - 1, 1], q, q_lo, q_hi,
                         step, w, dq)
            for j in range(nj):
                held = min(max(command[j], -step[j]), step[j])
                cmd[j] = (1.0 - explore) * dq[j] + explore * held
        arm_step(q, cmd, noise[t], lo, hi, max_step)
        for j in range(nj):
            postures[t, j] = q[j]
            commands[t, j] = min(max(cmd[j], -max_step[j]), max_step[j])
        errors[t] = np.nan
        if n > 0:
            forward_one(q, lengths, pts)
            c, _ = index_nearest_from(q, index, c)
            if known[c]:
                px, py = hand_x[c, 0], hand_x[c, 1]
                for j in range(nj):
                    px += hand_jac[c, 0, j] * (q[j] - mean_q[c, j])
                    py += hand_jac[c, 1, j] * (q[j] - mean_q[c, j])
                errors[t] = math.sqrt((px - pts[nj - 1, 0]) ** 2 + (py - pts[nj - 1, 1]) ** 2)
    hint[0] = c


class GoalBabbler(Babbler):
    """Goal babbling (exploration="goal"; Rolf, Steil & Gienger 2010) or curiosity-driven goal
    babbling (exploration="curiosity"; Oudeyer, Kaplan & Hafner 2007), from the same random
    streams as :class:`Babbler` plus one for the goal targets.

    The goal moves along straight paths, `goal_speed` per step, to targets near the hand
    location nodes learned so far (uniform in a disc of radius `goal_expand` about one): "goal"
    draws the node uniformly, so the paths cross the whole region explored so far and push
    its borders; "curiosity" draws it by the learning progress of the region the node stands
    for (the fall of the hand prediction error there; a share `curiosity_mix` uniformly). The
    arm moves toward the goal by the current body model: the learned hand Jacobian of its
    posture's nearest node (the forward model's hinge slopes), mixed with the random babbling
    command (`explore_noise`), which also explores the redundant directions the goal leaves free.

    The body model the explorer reads is a snapshot taken by :meth:`refresh` every
    `explore_every` steps (the learner cuts its chunks there), kept in the state, so any
    chunking, checkpoint or save-and-load in between gives the same movements. Before the
    first snapshot with learned nodes the movements are random babbling's.
    """

    def __init__(self, arm: PlanarArm, params, seed: int) -> None:
        super().__init__(arm, params.babble_amplitude, params.babble_redraw, seed)
        self.params = params
        self.curious = params.exploration == "curiosity"
        self.bounds = np.array(arm.joint_limits, np.float64)
        self._goal_rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed).spawn(4)[3]))
        self.path = np.zeros(5)
        self.hint = np.zeros(1, np.int64)
        nj = arm.n_joints
        self._set_snapshot(np.zeros((0, nj)), np.zeros((0, nj)), np.zeros((0, 2)), np.zeros((0, 2, nj)),
                           np.zeros(0, bool), np.zeros((nj, 2)), np.zeros(nj), np.zeros((0, 2)))
        # curiosity: per hand location node (region), this refresh's error sum and count,
        # the fast and slow running means of its errors (NaN: never visited)
        self.region = {"sum": np.zeros(0), "count": np.zeros(0), "fast": np.zeros(0), "slow": np.zeros(0)}
        self._errors = np.zeros(0)

    def change_arm(self, arm: PlanarArm, bounds: np.ndarray) -> None:
        super().change_arm(arm, bounds)
        self.bounds = np.array(bounds, np.float64)
        s = self.snapshot
        self._set_snapshot(s["nodes"], s["mean_q"], s["hand_x"], s["hand_jac"], s["known"], s["range"], s["step"],
                           s["targets"])

    def _set_snapshot(self, nodes, mean_q, hand_x, hand_jac, known, joint_range, step, targets, net=None) -> None:
        """The snapshot's arrays and its nodes' nearest-node index: a copy of the posture network
        `net`, or (net None) one built for `nodes` (any exact index answers the same)."""
        nj = self.arm.n_joints
        if net is None:
            empty = {"src": np.zeros(0, np.int32), "dst": np.zeros(0, np.int32), "code": np.zeros((0, nj)),
                     "count": np.zeros(0, np.int64), "prev": np.array(-1)}
            net = TGNG.from_arrays({"nodes": nodes, **empty}, nj, self.params.theta_p, 0.0, self.bounds, nj)
        self._net = net
        # copies: the live networks go on learning while the snapshot is read
        self.snapshot = {"nodes": np.array(nodes, np.float64), "mean_q": np.array(mean_q, np.float64),
                         "hand_x": np.array(hand_x, np.float64), "hand_jac": np.array(hand_jac, np.float64),
                         "known": np.array(known, bool), "range": np.array(joint_range, np.float64),
                         "step": np.array(step, np.float64), "targets": np.array(targets, np.float64)}
        self._cum = self._weights()

    def _weights(self) -> np.ndarray:
        """Cumulative target weights over the snapshot's regions (ends at 1)."""
        m = self.snapshot["targets"].shape[0]
        w = np.full(m, 1.0 / max(m, 1))
        if self.curious and m:
            progress = np.zeros(m)
            k = min(m, self.region["fast"].size)
            seen = np.isfinite(self.region["fast"][:k])
            progress[:k][seen] = np.maximum(self.region["slow"][:k][seen] - self.region["fast"][:k][seen], 0.0)
            # a region not visited yet promises as much as the most promising one
            progress[:k][~seen] = progress.max()
            progress[k:] = progress.max()
            if progress.sum() > 0:
                mix = self.params.curiosity_mix
                w = mix * w + (1.0 - mix) * progress / progress.sum()
        cum = np.cumsum(w)
        if m:
            cum[-1] = 1.0
        return cum

    def refresh(self, model) -> None:
        """Take the explorer's snapshot of `model` (at a multiple of explore_every steps)."""
        if self.curious:
            self._update_regions()
        net, f = model.posture_net, model.forward
        n, nj = net.n_nodes, self.arm.n_joints
        if n == 0 or f.empty:
            return
        # the forward model's local models of the hand alone (it has a row per posture node)
        mean_x = f.mean_x[:n]
        self._set_snapshot(net.nodes, f.mean_q[:n], mean_x[:, 2 * nj - 2:], hinge_jacobians(mean_x, hand_only=True),
                           f.count[:n] > 0, np.stack([f.q_lo, f.q_hi], axis=1), f.step, model.location_net.nodes,
                           net.copy())
        self.hint[0] = int(self._net.nearest(self.posture)[0])

    def record(self, regions: np.ndarray) -> None:
        """Curiosity: add the last run's prediction errors to the regions (hand location
        winners, one per step) they were made in."""
        if not self.curious:
            return
        e = self._errors
        ok = np.isfinite(e)
        m = int(regions.max()) + 1 if regions.size else 0
        grow = m - self.region["sum"].size
        if grow > 0:
            for key, fill in (("sum", 0.0), ("count", 0.0), ("fast", np.nan), ("slow", np.nan)):
                self.region[key] = np.concatenate([self.region[key], np.full(grow, fill)])
        # summed step by step in order (not per chunk), so any chunking gives the same sums
        np.add.at(self.region["sum"], regions[ok], e[ok])
        np.add.at(self.region["count"], regions[ok], 1.0)

    def _update_regions(self) -> None:
        r = self.region
        visited = r["count"] > 0
        mean = np.where(visited, r["sum"] / np.maximum(r["count"], 1), np.nan)
        new = visited & ~np.isfinite(r["fast"])
        # a region's first errors start both means: the slow one at twice the error, so a
        # region entered now shows progress at once and is not left before it is learned
        r["fast"][new], r["slow"][new] = mean[new], 2.0 * mean[new]
        old = visited & ~new
        r["fast"][old] += CURIOSITY_FAST * (mean[old] - r["fast"][old])
        r["slow"][old] += CURIOSITY_SLOW * (mean[old] - r["slow"][old])
        r["sum"][:] = 0.0
        r["count"][:] = 0.0

    def run(self, steps: int) -> tuple[np.ndarray, np.ndarray]:
        n = self.arm.n_joints
        u = self._rngs[0].random(steps)
        new = self._rngs[1].uniform(-self.amplitude, self.amplitude, (steps, n))
        noise = self._rngs[2].standard_normal((steps, n)) * self.arm.noise
        target_u = self._goal_rng.random((steps, 3))
        postures, commands, errors = np.empty((steps, n)), np.empty((steps, n)), np.empty(steps)
        lim, s, p = self.arm.joint_limits, self.snapshot, self.params
        goal_babble(self.posture, self.command, u, new, noise, target_u, self.redraw,
                    np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1]), self.arm.max_step,
                    self.arm.lengths, self._net.node_index(), s["mean_q"], s["hand_x"], s["hand_jac"], s["known"],
                    np.ascontiguousarray(s["range"][:, 0]), np.ascontiguousarray(s["range"][:, 1]), s["step"],
                    s["targets"],
                    self._cum, self.path, self.hint, p.goal_speed, p.goal_expand, p.explore_noise,
                    postures, commands, errors)
        self._errors = errors
        return postures, commands

    # -- persistence -------------------------------------------------------------------
    def state(self) -> dict[str, np.ndarray]:
        out = super().state()
        out["goal_rng"] = np.array(json.dumps(self._goal_rng.bit_generator.state))
        out["path"], out["hint"] = self.path.copy(), self.hint.copy()
        out.update({f"snapshot/{k}": v.copy() for k, v in self.snapshot.items()})
        out.update({f"region/{k}": v.copy() for k, v in self.region.items()})
        return out

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        super().set_state(state)
        try:
            self._goal_rng.bit_generator.state = json.loads(str(state["goal_rng"]))
            path = np.array(state["path"], np.float64)
            hint = np.array(state["hint"], np.int64)
            # a file of surereach <= 0.2.0 has no learned step: its explorer used the arm's, and goes on so
            snap = {k: np.asarray(state[f"snapshot/{k}"]) if f"snapshot/{k}" in state or k != "step"
                    else np.array(self.arm.max_step) for k in self.snapshot}
            region = {k: np.array(state[f"region/{k}"], np.float64) for k in self.region}
        except KeyError as exc:
            raise SurereachError(f"the saved goal babbling state lacks {exc}") from exc
        n, nj = snap["nodes"].shape[0], self.arm.n_joints
        shapes = {"nodes": (n, nj), "mean_q": (n, nj), "hand_x": (n, 2), "hand_jac": (n, 2, nj), "known": (n,),
                  "range": (nj, 2), "step": (nj,)}
        if (any(snap[k].shape != v for k, v in shapes.items()) or snap["targets"].ndim != 2
                or snap["targets"].shape[1] != 2 or path.shape != (5,) or hint.shape != (1,)
                or not (0 <= hint[0] < max(n, 1)) or len({v.shape for v in region.values()}) != 1):
            raise SurereachError("the saved goal babbling state is invalid")
        self.path, self.hint, self.region = path, hint, region
        self._set_snapshot(snap["nodes"].astype(np.float64), snap["mean_q"].astype(np.float64),
                           snap["hand_x"].astype(np.float64), snap["hand_jac"].astype(np.float64),
                           snap["known"].astype(bool), snap["range"].astype(np.float64),
                           snap["step"].astype(np.float64), snap["targets"].astype(np.float64))


def babbler(arm: PlanarArm, params, seed: int) -> Babbler:
    """The babbling process `params.exploration` names (LearningParams)."""
    if params.exploration == "random":
        return Babbler(arm, params.babble_amplitude, params.babble_redraw, seed)
    return GoalBabbler(arm, params, seed)
