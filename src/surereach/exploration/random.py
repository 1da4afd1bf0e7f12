"""Random motor babbling, the paper's (Sec. 2.1, 3): LearningParams(exploration="random").

Each step a new command, uniform in +-amplitude per joint, is drawn with probability
`redraw`; otherwise the previous command is held, so movements are piecewise straight
in joint space. Each of the three random streams (redraw decisions, commands, motor
noise) has its own generator spawned from the seed, so drawing them in chunks of any
size gives the same numbers: learning 50k + 50k steps equals learning 100k.
"""

from __future__ import annotations

import json

import numba as nb
import numpy as np

from ..arms import Arm
from ..arms.kinematics import arm_step

__all__ = ["babble", "Babbler", "STRATEGY"]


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
    """Random babbling: the arm's current posture, the held command, the generators; the base
    of every strategy's babbler (see surereach.exploration), whose hooks it leaves empty."""

    refresh_every = 0
    """Steps between two refresh(model) calls; 0: it never reads the model."""

    def __init__(self, arm: Arm, params, seed: int) -> None:
        self.arm = arm
        self.amplitude = float(params.babble_amplitude)
        self.redraw = float(params.babble_redraw)
        ss = np.random.SeedSequence(seed)
        self._rngs = [np.random.Generator(np.random.PCG64(s)) for s in ss.spawn(3)]
        lim = np.where(arm.continuous[:, None], 0.0, arm.joint_limits)
        self.posture = lim.mean(axis=1)                                   # a continuous joint starts at 0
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

    def refresh(self, model) -> None:
        """Read the body model (at every multiple of refresh_every steps); random babbling does not."""

    def record(self, hand_winners: np.ndarray) -> None:
        """See the hand location winners of the last run's steps; random babbling does not."""

    def change_arm(self, arm: Arm, bounds: np.ndarray) -> None:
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


def _strategy():
    from .base import Strategy
    return Strategy("random", Babbler, summary="random motor babbling, the paper's (Sec. 2.1)")


STRATEGY = _strategy()
