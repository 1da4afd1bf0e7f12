"""The simulated kinematic planar arm (Sec. 2): kinematics, limits, noisy steps, obstacles.

Joint angle j is relative to segment j - 1 (the first to the x axis); the base is at
the origin. A motor command is a vector of small joint-angle changes; executing it
adds Gaussian motor noise, clips the change to the maximum step per joint (the
paper's "torque constraints") and the posture to the joint limits.

Default geometry (the paper gives none): segments 1.01, 0.42, 0.31, every joint limited
to +-2.9 rad, maximum step 0.089 rad, motor noise 0.008 rad. These are the calibrated
setting (`surereach experiment calibrate`, README "The arm and how it was calibrated"):
with the babbling of LearningParams' defaults they give the paper's network sizes
(about 2,000 posture nodes at theta_P = 0.4, 4,000 at 0.3) and the STD row of its Table 1
closest to the paper's, on learning seeds and trial sets kept apart from the evaluation's.
"""

from __future__ import annotations

import functools
from typing import Sequence

import numpy as np

from ..errors import SurereachError
from .base import Arm, as_float_array as _as_float_array
from .base import DEFAULT_MAX_STEP, DEFAULT_NOISE, joint_table, motor_limits
from .kinematics import PLANAR, ArmSpec, make_spec

__all__ = ["PlanarArm"]

# The calibrated default arm (module docstring; its step and noise are every arm's defaults,
# arms.base). surereach 0.1 had 1.0/0.8/0.6, +-3.0 rad, 0.1 rad and 0.005 rad; its model
# files carry their arm and still load as they were.
DEFAULT_LENGTHS = (1.01, 0.42, 0.31)
DEFAULT_JOINT_LIMIT = 2.9


class PlanarArm(Arm):
    """A kinematic planar arm with any number of segments.

    Parameters
    ----------
    lengths : sequence of float
        Segment lengths, base to hand; their number is the number of joints.
    joint_limits : array (n_joints, 2) or (2,), optional
        Lower and upper limit of each joint angle, radians (default +-2.9 each).
    max_step : float or sequence of float
        Largest change of each joint angle per step, radians.
    noise : float
        Standard deviation of the Gaussian motor noise added to every command, radians.
    """

    kind = "planar"
    planar_chain = True
    scaled_defaults = False     # the paper's parameters were written for the planar chain

    def __init__(self, lengths: Sequence[float] = DEFAULT_LENGTHS,
                 joint_limits=None, max_step=DEFAULT_MAX_STEP, noise: float = DEFAULT_NOISE) -> None:
        lengths_a = _as_float_array("lengths", lengths)
        if lengths_a.ndim != 1 or not 1 <= lengths_a.size <= 32:
            raise SurereachError(f"lengths must be a list of 1 to 32 segment lengths, got {lengths!r}")
        if np.any(lengths_a <= 0):
            raise SurereachError(f"segment lengths must be positive, got {lengths!r}")
        n = lengths_a.size
        if joint_limits is None:
            joint_limits = [(-DEFAULT_JOINT_LIMIT, DEFAULT_JOINT_LIMIT)] * n
        lim = joint_table(joint_limits, n, continuous=False)
        self.lengths = lengths_a
        self.joint_limits = lim
        self.max_step, self.noise = motor_limits(max_step, noise, n)
        for a in (self.lengths, self.joint_limits, self.max_step):
            a.setflags(write=False)

    @property
    def reach(self) -> float:
        """Largest distance of the hand from the base."""
        return float(self.lengths.sum())

    @functools.cached_property
    def inner_reach(self) -> float:
        """A lower bound of the hand's distance from the base within the joint limits: no
        target nearer than this can be reached. Up to 3 joints the smallest distance over a
        grid of postures (the first joint turns the arm only), less what the grid can miss
        (half its spacing times the lengths each joint moves); beyond, the lengths' bound
        2 max(l) - sum(l), which holds whatever the limits."""
        n, lengths = self.n_joints, self.lengths
        bound = max(0.0, 2.0 * float(lengths.max()) - float(lengths.sum()))
        if n == 1:
            return float(lengths[0])
        if n > 3:
            return bound
        points = 301 if n == 3 else 20001
        axes = [np.linspace(lo, hi, points) for lo, hi in self.joint_limits[1:]]
        q = np.zeros((points ** (n - 1), n))
        q[:, 1:] = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1).reshape(-1, n - 1)
        out = self.forward(q)
        nearest = float(np.sqrt((out[:, -1, 0] ** 2 + out[:, -1, 1] ** 2).min()))
        spacing = (self.joint_limits[1:, 1] - self.joint_limits[1:, 0]) / (points - 1)
        missed = float(np.sum(0.5 * spacing * np.cumsum(lengths[::-1])[::-1][1:]))
        return max(bound, nearest - missed)

    @property
    def point_names(self) -> tuple[str, ...]:
        """Names of the segment end points, base to hand (elbow, wrist, hand for 3)."""
        n = self.n_joints
        if n <= 3:
            return (("elbow", "wrist")[: n - 1]) + ("hand",)
        return tuple(f"joint{i + 1}" for i in range(n - 1)) + ("hand",)

    def mean_point_bound(self, cov: np.ndarray) -> np.ndarray:
        """The planar chain's bound: sum over segments i up to the point of l_i Var(a_i) / 2,
        a_i the absolute angle of segment i (``norm(u'') = 1`` for ``u(a) = (cos a, sin a)``)."""
        # a_k = q_0 + ... + q_k: Var(a_k) sums the covariance's top-left (k+1) x (k+1) block
        var_a = np.maximum(np.diagonal(cov.cumsum(axis=1).cumsum(axis=2), axis1=1, axis2=2), 0.0)
        return 0.5 * np.cumsum(self.lengths * var_a, axis=1)

    def describe(self) -> str:
        return (f"{self.n_joints} segments {self.lengths.tolist()}, joint limits {self.joint_limits.tolist()}, "
                f"max step {self.max_step.tolist()}, noise {self.noise}")

    def to_dict(self) -> dict:
        return {"lengths": self.lengths.tolist(), "joint_limits": self.joint_limits.tolist(),
                "max_step": self.max_step.tolist(), "noise": self.noise}

    @classmethod
    def from_dict(cls, d: dict) -> "PlanarArm":
        return cls(d["lengths"], d["joint_limits"], d["max_step"], d["noise"])

    def __repr__(self) -> str:
        return (f"PlanarArm(lengths={self.lengths.tolist()}, joint_limits={self.joint_limits.tolist()}, "
                f"max_step={self.max_step.tolist()}, noise={self.noise})")

    def _build_spec(self) -> ArmSpec:
        lim, n = self.joint_limits, self.n_joints
        return make_spec(PLANAR, lengths=self.lengths, lo=lim[:, 0], hi=lim[:, 1], max_step=self.max_step,
                         noise=self.noise, base=np.zeros(2), point_joint=np.arange(n))
