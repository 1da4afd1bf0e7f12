"""The learned controller as a policy for a Gymnasium loop (surereach/PlanarReach-v0, surereach/Reach-v0)."""

from __future__ import annotations

import numpy as np

from .constraints import PointRange, check_constraints, resolve, unconstrained
from .control import constrain, prepare
from .errors import SurereachError
from .geometry import coordinates
from .planning import GoalKind, plan
from .simulator import CONTINUE, REASONS, Reason, Task

__all__ = ["ReachPolicy"]


class ReachPolicy:
    """The learned controller as a policy: a callable obs -> action for a Gymnasium loop.

    The observation is [joint angles (n_joints), hand (dim), target (dim)], as in
    surereach/PlanarReach-v0 and surereach/Reach-v0; the action is the motor command divided by the arm's
    maximum step (in [-1, 1]). A new target (or :meth:`reset`) plans anew: goal
    activation, propagation, current node. The same controller kernels run the
    simulator's trials, so the policy moves exactly as :func:`surereach.control.reach`
    does. After the movement ends (reached, stuck, dead end) the action is zero;
    `status` says why. `setup` is what the controller reads (a surereach.control.Setup:
    the plan's inputs, the controller's config and its state).

    constraints: JointRange and Frozen constraints beside every target (surereach.constraints),
    resolved at the posture where the policy plans for a target (a frozen joint is held there).
    A held joint's action is always 0; motor noise the environment adds is its own. PointRange
    is refused: the policy senses the joint angles and the hand only. Where the constraints
    leave the target no goal, `status` is "infeasible" and the action 0. An environment that
    ends its episode when the hand is within tolerance ends it before a JointRange is met if the
    hand gets there first: test the range in the loop, as :func:`surereach.control.reach` does.
    """

    def __init__(self, model, mode: str = "STD", params=None, obstacles=(), constraints=()) -> None:
        self.model = model
        self.setup = prepare(model, mode, obstacles, params)
        self.constraints = check_constraints(constraints)
        if any(isinstance(c, PointRange) for c in self.constraints):
            raise SurereachError("ReachPolicy senses the joint angles and the hand only, not the arm's other "
                                 "points: a PointRange cannot be checked; give JointRange or Frozen constraints")
        self._su = self.setup
        nj = model.arm.n_joints
        self._act = np.zeros(self.setup.body.index.nodes.shape[0])
        self._cmd = np.zeros(nj)
        self._pts = np.zeros((model.arm.n_points, model.arm.dim))
        self._bounds = unconstrained(nj, model.arm.n_points, model.arm.dim)
        self.reset()

    def reset(self) -> None:
        """Forget the current movement; the next observation plans anew."""
        self._task = None
        self._prev_q = None
        self.status: str | None = None

    def __call__(self, obs) -> np.ndarray:
        nj, dim = self.model.arm.n_joints, self.model.arm.dim
        obs = np.asarray(obs, dtype=np.float64).ravel()
        xyz = " ".join(coordinates(dim))
        if obs.shape != (nj + 2 * dim,) or not np.all(np.isfinite(obs)):
            raise SurereachError(f"observation must be {nj + 2 * dim} finite numbers (joint angles, hand {xyz}, "
                                 f"target {xyz}), got shape {obs.shape}")
        q = np.clip(obs[:nj], self.model.arm.joint_limits[:, 0], self.model.arm.joint_limits[:, 1])
        target = obs[nj + dim:]
        su = self._su
        # Only the hand is sensed: the controllers read the last row of the points.
        self._pts[-1] = obs[nj:nj + dim]
        if self._task is None or not np.array_equal(target, self._task.goal):
            self.reset()
            kind = int(GoalKind.LOCATION)
            su, bounds = self.setup, self._bounds
            if self.constraints:
                bounds, band = resolve(self.model.arm, self.constraints, q)
                c = constrain(self.model, self.setup, bounds, band, q, target, kind)
                su = c.setup
                if not c.feasible:
                    self.status = REASONS[Reason.INFEASIBLE]
            self._su = su
            plan(target, kind, su.planner, su.body.graph, su.body.index, self._act, su.controller.reads_activity)
            self._task = Task(target.copy(), kind, -1, su.params.tolerance, self._act,
                              float(self._act.max(initial=0.0)), su.planner.inhibited, bounds,
                              np.ascontiguousarray(self.model.arm.continuous))
            if self.status is None:
                su.controller.loops.start(q, self._pts, self._task, su.body, su.cfg, su.state)
        elif self._prev_q is not None:
            su.controller.loops.moved(q, self._prev_q, self._pts, self._task, su.body, su.cfg, su.state)
        self._prev_q = None
        if self.status is not None:
            return np.zeros(nj, np.float32)
        code = su.controller.loops.command(q, self._pts, self._task, su.body, su.cfg, su.state, self._cmd)
        if code != CONTINUE:
            self.status = REASONS[code]
            return np.zeros(nj, np.float32)
        self._cmd[self._task.bounds.held] = 0.0
        self._prev_q = q
        return np.clip(self._cmd / self.model.arm.max_step, -1.0, 1.0).astype(np.float32)
