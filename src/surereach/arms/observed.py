"""A body known only by what was observed of it: :class:`ObservedArm`.

A robot's log or someone else's simulator (a Gymnasium environment) gives postures and
sensed points, not segment lengths or joint axes. An observed arm describes the motor space
such a log showed (the joint ranges, the continuous joints, the largest step a plan may take)
and the space its points moved in (a centre and a radius); its kinematics stay unknown, so
a body model learns them (:meth:`surereach.BodyModel.learn_from`) and it moves in its own
world, never in surereach's simulator.
"""

from __future__ import annotations

import math

import numpy as np

from ..errors import SurereachError
from ..geometry import wrap_angles
from .base import Arm, as_float_array, joint_table, motor_limits
from .kinematics import OBSERVED, ArmSpec, make_spec

__all__ = ["ObservedArm"]


class ObservedArm(Arm):
    """A body described by observation only.

    Parameters
    ----------
    joint_limits : sequence of (low, high) or None
        Each joint's range; None (or (-inf, inf)) for a continuous joint, whose angle is read
        wrapped into [-pi, pi).
    max_step : float or sequence of float
        The largest change of each joint one planned step may make (radians).
    centre, radius :
        The ball (the disc in the plane) the points were seen in: location spaces cover it.
    point_names : sequence of str
        Names of the sensed points, the hand last (default only the hand).
    """

    kind = "observed"
    has_kinematics = False

    def __init__(self, joint_limits, max_step, centre, radius, point_names=("hand",)) -> None:
        n = len(joint_limits) if hasattr(joint_limits, "__len__") else 0
        if not 1 <= n <= 64:
            raise SurereachError(f"joint_limits must be 1 to 64 (low, high) pairs, got {joint_limits!r}")
        self.joint_limits = joint_table(joint_limits, n)
        self.joint_limits.setflags(write=False)
        self.max_step, self.noise = motor_limits(max_step, 0.0, n)
        c = as_float_array("centre", centre)
        if c.shape not in ((2,), (3,)):
            raise SurereachError(f"centre must be 2 or 3 coordinates, got shape {c.shape}")
        self._centre = c
        r = float(as_float_array("radius", radius, ()))
        if not r > 0:
            raise SurereachError(f"radius must be positive, got {radius!r}")
        self._radius = r
        names = tuple(point_names) if not isinstance(point_names, str) else ()
        if not names or names[-1] != "hand" or len(set(names)) != len(names) \
                or not all(isinstance(x, str) and x for x in names):
            raise SurereachError(f"point_names must be unique names, the last 'hand', got {point_names!r}")
        self._names = names

    @classmethod
    def from_observations(cls, postures, points, max_step=None, continuous=None, point_names=("hand",),
                          step_quantile: float = 0.9) -> "ObservedArm":
        """The body a recorded sequence shows: postures (T, n_joints), points (T, n_points, dim).

        A joint is continuous where ``continuous`` says so (a sequence of joint indices), or by
        default where the recording saw it pass from pi to -pi (one step whose wrapped change is
        far smaller than its raw one); a continuous joint's recorded angles may be wrapped or not.
        The other joints' ranges are the recorded ones. ``max_step`` defaults to the
        `step_quantile` quantile of each joint's recorded step. The points' ball is the
        smallest about their bounding box's centre."""
        q = as_float_array("postures", postures)
        if q.ndim != 2 or q.shape[0] < 2 or q.shape[1] < 1:
            raise SurereachError(f"postures must have shape (steps >= 2, n_joints), got {q.shape}")
        x = as_float_array("points", points)
        if x.ndim != 3 or x.shape[0] != q.shape[0] or x.shape[2] not in (2, 3):
            raise SurereachError(f"points must have shape ({q.shape[0]}, n_points, 2 or 3), got {x.shape}")
        raw = np.diff(q, axis=0)
        wrapped = wrap_angles(raw)
        if continuous is None:
            cont = np.any(np.abs(raw - wrapped) > math.pi, axis=0)
        else:
            cont = np.zeros(q.shape[1], bool)
            idx = np.asarray(continuous, dtype=np.int64).ravel()
            if np.any((idx < 0) | (idx >= q.shape[1])):
                raise SurereachError(f"continuous must name joints 0 to {q.shape[1] - 1}, got {continuous!r}")
            cont[idx] = True
        steps = np.abs(np.where(cont, wrapped, raw))
        if max_step is None:
            if not 0 < step_quantile <= 1:
                raise SurereachError(f"step_quantile must be in (0, 1], got {step_quantile!r}")
            max_step = np.maximum(np.quantile(steps, step_quantile, axis=0), 1e-6)
        limits = [None if c else (float(lo), float(hi)) for c, lo, hi in zip(cont, q.min(axis=0), q.max(axis=0))]
        for j, row in enumerate(limits):
            if row is not None and not row[0] < row[1]:
                raise SurereachError(f"joint {j + 1} never moved in the recording: its range is unknown")
        flat = x.reshape(-1, x.shape[2])
        centre = 0.5 * (flat.min(axis=0) + flat.max(axis=0))
        radius = float(np.linalg.norm(flat - centre, axis=1).max())
        return cls(limits, max_step, centre, max(radius, 1e-9), point_names)

    @property
    def point_names(self) -> tuple[str, ...]:
        return self._names

    @property
    def reach(self) -> float:
        """The radius of the ball the points were seen in (about `base`, its centre)."""
        return self._radius

    def _build_spec(self) -> ArmSpec:
        n, k = self.n_joints, len(self._names)
        return make_spec(OBSERVED, lo=self.joint_limits[:, 0], hi=self.joint_limits[:, 1], max_step=self.max_step,
                         base=self._centre, frame_pos=np.zeros((n, 3)), frame_rot=np.tile(np.eye(3), (n, 1, 1)),
                         axes=np.zeros((n, 3)), point_joint=np.full(k, n - 1, np.int64), point_offset=np.zeros((k, 3)))

    def forward(self, postures) -> np.ndarray:
        raise SurereachError("an observed body's kinematics are unknown: a body model learns them "
                             "(BodyModel.learn_from, BodyModel.predict), and it moves in its own environment "
                             "(surereach.gym_agents), not in surereach's simulator")

    def step(self, posture, command, rng=None) -> np.ndarray:
        """The posture a planned command leads to (no noise: the plant's own is unknown), clipped
        to the step and the limits, continuous joints wrapped into [-pi, pi)."""
        return super().step(posture, command, None)

    def describe(self) -> str:
        return (f"observed (kinematics learned only), {self.n_joints} joints, sensing {list(self._names)}, "
                f"joint limits {self.limit_rows} (None: continuous), max step {self.max_step.tolist()}, "
                f"workspace centre {self._centre.tolist()} radius {self._radius}")

    def to_dict(self) -> dict:
        return {"kind": self.kind,
                "joint_limits": self.limit_rows,
                "max_step": self.max_step.tolist(), "centre": self._centre.tolist(), "radius": self._radius,
                "point_names": list(self._names)}

    @classmethod
    def from_dict(cls, d: dict) -> "ObservedArm":
        if not isinstance(d, dict) or d.get("kind") != cls.kind:
            raise SurereachError(f"not an observed arm's dict: {d!r}")
        missing = [k for k in ("joint_limits", "max_step", "centre", "radius", "point_names") if k not in d]
        if missing:
            raise SurereachError(f"an observed arm's dict lacks {', '.join(missing)}")
        return cls(d["joint_limits"], d["max_step"], d["centre"], d["radius"], d["point_names"])

    def __repr__(self) -> str:
        return f"ObservedArm(joints={self.n_joints}, points={list(self._names)}, reach={self._radius:.3g})"
