"""A controller of your own: greedy hill-climbing over the posture graph toward the target.

    python examples/greedy_controller.py

At every step the arm's current node is the posture node nearest its sensed posture; the
controller aims at the out-neighbour whose hand, as the learned forward model predicts it at
the neighbour's posture, is nearest the target, and steps toward that neighbour's posture
(within the maximum step, scaled by `gain`). When no neighbour is nearer the target than the
current node, the movement ends "stuck". It reads only what the model learned. Importing this
module registers it: ``ReachParams(controller="greedy", gain=0.5)`` then runs it in `reach`,
`evaluate`, the experiments, the explorer and the Gymnasium policy, and
``surereach --plugin greedy_controller ...`` on the command line.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from surereach.controllers import Controller, register
from surereach.nearest import index_nearest
from surereach.params import Params, param
from surereach.planning import GoalKind
from surereach.simulator import CONTINUE, Reason, at_goal
from surereach.validation import Interval


@dataclass(frozen=True)
class GreedyParams(Params):
    """The greedy controller's own parameters (refused for any other controller)."""

    gain: float = param(1.0, Interval(0.0, 1.0, "right"))
    """The share of the way to the chosen neighbour's posture commanded per step."""


class GreedyConfig(NamedTuple):
    """What the kernels read (built once per reaching call, shared by all trials)."""

    node_hand: np.ndarray
    """(n_nodes, 2): each posture node's hand as the learned forward model predicts it."""
    gain: float


class GreedyState(NamedTuple):
    """What the kernels change during a trial."""

    aim: np.ndarray
    """(1,) int64: the neighbour aimed at (-1: none yet)."""


def build(model, params, mode, rects):
    """Config and initial state from the learned model (obstacles are left to the plant)."""
    nodes = model.posture_net.nodes
    node_hand = np.ascontiguousarray(model.predict(nodes)[:, -1, :])
    return GreedyConfig(node_hand, params.gain), GreedyState(np.full(1, -1, np.int64))


@nb.njit(cache=True)
def start(q, pts, task, body, cfg, state):
    state.aim[0] = -1


@nb.njit(cache=True)
def command(q, pts, task, body, cfg, state, cmd):
    """cmd <- a step toward the best neighbour's posture; or why the movement ends."""
    c, _ = index_nearest(q, body.index)            # the current node
    if at_goal(q, pts, task, c):
        return Reason.REACHED
    if task.goal_kind != GoalKind.LOCATION:
        return Reason.DEAD_END                     # this example handles hand targets only
    g, h = task.goal, cfg.node_hand
    best, best_d2 = -1, (h[c, 0] - g[0]) ** 2 + (h[c, 1] - g[1]) ** 2
    out = body.graph
    for k in range(out.out_indptr[c], out.out_indptr[c + 1]):
        v = out.out_dst[k]
        d2 = (h[v, 0] - g[0]) ** 2 + (h[v, 1] - g[1]) ** 2
        if d2 < best_d2 and not task.inhibited[v]:
            best, best_d2 = v, d2
    if best < 0:
        return Reason.STUCK
    state.aim[0] = best
    scale = 1.0
    for j in range(q.shape[0]):
        cmd[j] = cfg.gain * (body.index.nodes[best, j] - q[j])
        if abs(cmd[j]) * scale > body.arm.max_step[j]:
            scale = body.arm.max_step[j] / abs(cmd[j])
    for j in range(q.shape[0]):
        cmd[j] *= scale
    return CONTINUE


@nb.njit(cache=True)
def moved(q, qp, pts, task, body, cfg, state):
    pass


CONTROLLER = register(Controller("greedy", GreedyConfig, build, start, command, moved,
                                 summary="greedy: the neighbour whose predicted hand is nearest the target",
                                 reads_activity=False, params=GreedyParams))


if __name__ == "__main__":
    import surereach as sr

    model = sr.learn(steps=100_000, seed=0, progress=False)
    for name, params in (("graph (the paper's)", sr.ReachParams()),
                         ("greedy", sr.ReachParams(controller="greedy", gain=1.0))):
        r = sr.evaluate(model, "STD", params=params)
        print(f"{name:>20}: {r['reached']:.0f} of 702 reached, QoP {r['qop']:.2f}, mean steps {r['mean_steps']:.1f}")
