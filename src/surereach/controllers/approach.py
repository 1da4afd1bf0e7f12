"""The graph controller with a final approach phase (ours; ReachParams(controller="approach")).

The paper's controller brings the arm to the goal manifold; there the hand is often
still a tolerance or two from the target. When the current node is on the manifold
(external activity a_ext >= 1 exceeds any propagated activity) the approach takes over:
damped least-squares steps of the hand toward the target, with a Jacobian fitted to
learned data only (the current node's graph neighbours, their postures and the hand
positions the mapping expects for them). When its step budget (for the whole trial) is
used up, or the learned data do not fit a Jacobian, control returns to the graph
controller, whose stop rule then decides.
"""

from __future__ import annotations

from dataclasses import dataclass
from enum import IntEnum
from typing import NamedTuple

import numba as nb
import numpy as np

from ..dls import damped_solve, solve_rows
from ..geometry import scale_to_step
from ..planning import GoalKind
from ..simulator import CONTINUE, Reason, at_goal
from ..nearest import index_nearest
from ..params import param
from ..validation import Interval
from . import graph
from .graph import Slot

__all__ = ["ApproachParams", "ApproachSlot", "ApproachConfig", "ApproachState", "build", "start", "command", "moved",
           "approach_command", "CONTROLLER"]

TO_GRAPH = -2
"""approach_step's answer when control returns to the graph controller."""


@dataclass(frozen=True)
class ApproachParams(graph.GraphParams):
    """The approach controller's parameters: the graph controller's and its budget."""

    approach_steps: int = param(60, Interval(1, 1_000_000, integer=True))
    """The final approach phase's step budget per trial, for location goals (ours: 60, the
    budget of benchmarks/reaching_report.md): when the stop rule fires, up to this many damped least-squares steps move
    the sensed hand toward the target, with a Jacobian fitted to learned data only (the
    current node's neighbours and the hand positions the mapping expects for them)."""


class ApproachSlot(IntEnum):
    """The approach phase's integer state (ApproachState.slots)."""

    APPROACHING = 0
    """1 while the approach is in control."""
    USED = 1
    """Approach steps used in this trial."""


class ApproachConfig(NamedTuple):
    graph: graph.GraphConfig
    steps: int
    """approach_steps: the approach's step budget per trial."""


class ApproachState(NamedTuple):
    graph: graph.GraphState
    slots: np.ndarray
    """int64 (len(ApproachSlot),)."""


def build(model, params, mode: str, rects=None) -> tuple[ApproachConfig, ApproachState]:
    cfg, st = graph.build(model, params, mode, rects)
    return ApproachConfig(cfg, params.approach_steps), ApproachState(st, np.zeros(len(ApproachSlot), np.int64))


@nb.njit(cache=True)
def approach_command(q, hand, goal, c, g, nodes, max_step, cmd, held):
    """A damped least-squares step of the hand toward the goal into cmd, with a Jacobian
    fitted to learned data only: node c's graph neighbours (PostureGraph g), their
    postures and the hand positions the mapping expects for them; the held joints
    (`held`, bool) take no part. Returns False when there is too little data."""
    expected = g.expected_hand
    out_indptr, out_dst, in_indptr, in_src = g.out_indptr, g.out_dst, g.in_indptr, g.in_src
    nj = q.shape[0]
    if not np.isfinite(expected[c, 0]):
        return False
    dim = hand.shape[0]
    A = np.eye(nj) * 1e-6
    B = np.zeros((dim, nj))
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
                for r in range(dim):
                    B[r, i] += (expected[v, r] - expected[c, r]) * di
    if count < 2:
        return False
    J = B.copy()
    solve_rows(A, J, np.zeros(A.shape))     # J = B A^-1 (A symmetric positive definite)
    for j in range(nj):
        if held[j]:
            for r in range(dim):
                J[r, j] = 0.0
    e = np.empty(dim)
    for r in range(dim):
        e[r] = goal[r] - hand[r]
    y = np.empty(dim)
    damped_solve(J, e, 0.01, y, np.ones(nj))
    for j in range(nj):
        v = J[0, j] * y[0]
        for r in range(1, dim):
            v += J[r, j] * y[r]
        cmd[j] = v
    scale_to_step(cmd, max_step)
    return True


@nb.njit(cache=True)
def _approach_step(q, pts, task, body, cfg, state, cmd):
    """One step of the final approach, or TO_GRAPH when control returns to the graph."""
    gs = state.graph.slots
    a = state.slots
    if at_goal(q, pts, task, gs[Slot.CUR]):
        return Reason.REACHED
    if a[ApproachSlot.USED] < cfg.steps and approach_command(
            q, pts[pts.shape[0] - 1], task.goal, gs[Slot.CUR], body.graph, body.index.nodes, body.arm.max_step,
            cmd, task.bounds.held):
        a[ApproachSlot.USED] += 1
        return CONTINUE
    a[ApproachSlot.USED] = cfg.steps
    a[ApproachSlot.APPROACHING] = 0
    gs[Slot.IN_EDGE] = 0
    gs[Slot.NEW_NODE] = 1
    return TO_GRAPH


@nb.njit(cache=True, inline="always")
def start(q, pts, task, body, cfg, state):
    graph.start(q, pts, task, body, cfg.graph, state.graph)
    state.slots[:] = 0


@nb.njit(cache=True, inline="always")
def command(q, pts, task, body, cfg, state, cmd):
    """The approach while it is in control; it takes control when the graph controller
    is about to decide at a new current node on the goal manifold of a location goal."""
    gs = state.graph.slots
    a = state.slots
    if a[ApproachSlot.APPROACHING]:
        status = _approach_step(q, pts, task, body, cfg, state, cmd)
        if status != TO_GRAPH:
            return status
    elif (gs[Slot.IN_EDGE] == 0 and gs[Slot.NEW_NODE] and task.goal_kind == GoalKind.LOCATION
          and a[ApproachSlot.USED] < cfg.steps and task.act[gs[Slot.CUR]] >= 1.0):
        if at_goal(q, pts, task, gs[Slot.CUR]):
            return Reason.REACHED
        a[ApproachSlot.APPROACHING] = 1
        status = _approach_step(q, pts, task, body, cfg, state, cmd)
        if status != TO_GRAPH:
            return status
    return graph.command(q, pts, task, body, cfg.graph, state.graph, cmd)


@nb.njit(cache=True, inline="always")
def moved(q, qp, pts, task, body, cfg, state):
    if state.slots[ApproachSlot.APPROACHING]:
        gs = state.graph.slots
        gs[Slot.MOVES] += 1
        gs[Slot.CUR], _ = index_nearest(q, body.index)
        return
    graph.moved(q, qp, pts, task, body, cfg.graph, state.graph)


def _controller():
    from .base import Controller
    return Controller("approach", ApproachConfig, build, start, command, moved,
                      "the graph controller with a final damped least-squares approach (approach_steps)",
                      params=ApproachParams, inhibit=graph.inhibit)


CONTROLLER = _controller()
