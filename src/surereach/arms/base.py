"""What every body offers the rest of the package: :class:`Arm`, the one interface of the
arm seam.

An arm has joints with limits, a maximum step per movement and motor noise; it senses
points (elbow, wrist, ..., the hand last) in 2 or 3 dimensions; it moves, and its
segments (base to first point, then point to point) may meet obstacles. Subclasses give
the kinematics as an :class:`~surereach.arms.kinematics.ArmSpec` (``spec``) and their
description (``to_dict`` / ``from_dict``, ``kind``); everything else is written here once,
on the seam's kernels.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from ..errors import SurereachError
from ..geometry import planar, wrap_angles
from ..validation import check_target, check_targets, starts_mask
from .kinematics import ArmSpec, arm_hits, arm_points_many, arm_step
from .obstacle import obstacles_array

__all__ = ["Arm", "as_float_array", "joint_table", "motor_limits", "DEFAULT_MAX_STEP", "DEFAULT_NOISE"]

DEFAULT_MAX_STEP = 0.089
"""Every arm's largest change of a joint per step by default (radians): the calibrated planar
arm's (README "The arm and how it was calibrated"); PlanarArm, SerialArm, from_mujoco and
pusher share it."""
DEFAULT_NOISE = 0.008
"""Every arm's motor noise by default (standard deviation, radians), the calibrated planar arm's."""


def _has_non_number(value) -> bool:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "iuf"
    if isinstance(value, (list, tuple)):
        return any(_has_non_number(v) for v in value)
    return False


def as_float_array(name: str, value, shape: tuple[int, ...] | None = None) -> np.ndarray:
    """value as a finite float array (of `shape`), or a one-line SurereachError naming `name`."""
    if _has_non_number(value):
        raise SurereachError(f"{name} must be numbers, got {value!r}")
    try:
        a = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise SurereachError(f"{name} must be numbers, got {value!r}") from exc
    if shape is not None and a.shape != shape:
        raise SurereachError(f"{name} must have shape {shape}, got shape {a.shape}")
    if not np.all(np.isfinite(a)):
        raise SurereachError(f"{name} must be finite, got {value!r}")
    return a


def motor_limits(max_step, noise, n: int) -> tuple[np.ndarray, float]:
    """An arm's largest step per joint (a positive number or n of them) as (n,) and its motor
    noise (a non-negative number of radians), checked."""
    step = as_float_array("max_step", max_step)
    if step.ndim == 0:
        step = np.full(n, float(step))
    if step.shape != (n,) or np.any(step <= 0):
        raise SurereachError(f"max_step must be a positive number or {n} positive numbers, got {max_step!r}")
    noise_a = as_float_array("noise", noise)
    if noise_a.ndim != 0 or noise_a < 0:
        raise SurereachError(f"noise must be a non-negative number (radians), got {noise!r}")
    return step, float(noise_a)


def _is_free_row(row) -> bool:
    """Whether a row of a joint table says "no limits": None or (None, None)."""
    return row is None or (isinstance(row, (list, tuple)) and len(row) == 2 and all(v is None for v in row))


def joint_table(joint_limits, n: int, *, continuous: bool = True) -> np.ndarray:
    """The joint limits of n joints as an (n, 2) array of (low, high), checked the one way
    every kind of arm shares: n (low, high) pairs, or one pair for every joint; where
    `continuous` is allowed, None, (None, None) or (-inf, inf) for a joint without limits
    (read as (-inf, inf)); otherwise finite, low < high."""
    free = "; None (or (-inf, inf)) for a continuous joint" if continuous else ""
    if isinstance(joint_limits, (str, bytes)) or not hasattr(joint_limits, "__len__"):
        raise SurereachError(f"joint_limits must be numbers, {n} (low, high) pairs{free}, got {joint_limits!r}")
    rows = list(joint_limits)
    if continuous:
        rows = [(-math.inf, math.inf) if _is_free_row(r) else r for r in rows]
    if _has_non_number(rows) or any(r is None or (isinstance(r, (list, tuple)) and None in r) for r in rows):
        raise SurereachError(f"joint_limits must be numbers, {n} (low, high) pairs{free}, got {joint_limits!r}")
    try:
        lim = np.array(rows, dtype=np.float64)
    except (TypeError, ValueError):
        raise SurereachError(f"joint_limits must have shape ({n}, 2) (one (low, high) pair per joint) or (2,), "
                             f"got {joint_limits!r}") from None
    if lim.shape == (2,):
        lim = np.tile(lim, (n, 1))
    if lim.shape != (n, 2):
        raise SurereachError(f"joint_limits must have shape ({n}, 2) (one (low, high) pair per joint) or (2,), "
                             f"got shape {lim.shape}")
    for j, (lo, hi) in enumerate(lim.tolist()):
        unlimited = lo == -math.inf and hi == math.inf
        if not (math.isfinite(lo) and math.isfinite(hi)) and not (continuous and unlimited):
            raise SurereachError(f"joint_limits must be finite{free}: joint {j + 1}'s are {[lo, hi]}")
        if not unlimited and not lo < hi:
            raise SurereachError(f"joint_limits must be (low, high) with low < high: joint {j + 1}'s are {[lo, hi]}")
    return lim


class Arm:
    """A body: the interface every module reads (learning, reaching, evaluation, the
    environment, files). Subclasses set ``joint_limits`` (n_joints, 2), ``max_step``
    (n_joints,), ``noise`` and implement ``_build_spec``, ``point_names``, ``to_dict``,
    ``from_dict``, ``reach`` and ``kind``."""

    kind: str = ""
    """The name ``to_dict`` records and the registry of kinds reads (surereach.arms.register)."""

    # -- capabilities: what callers ask instead of the dimension of the points ----------
    has_kinematics: bool = True
    """Whether ``forward`` knows the body (an observed body's kinematics are only learned)."""
    planar_chain: bool = False
    """Whether the body is a planar chain of segments (``lengths``; each angle relative to the
    previous segment, one sensed point per joint): what hinge slopes, the explorer's drawing
    and the experiments whose scenes are the paper's plane read."""
    scaled_defaults: bool = True
    """Whether its recommended parameters are the paper's carried over by its scale
    (LearningParams.for_arm, ReachParams.for_arm, the evaluation's separation as a share of
    the reach); False for a body the paper's numbers were written for, which takes them as
    they are (surereach.params.recommended reads it)."""
    joint_limits: np.ndarray
    max_step: np.ndarray
    noise: float

    # -- description -------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return int(self.joint_limits.shape[0])

    @property
    def continuous(self) -> np.ndarray:
        """(n_joints,) bool: True where a joint turns without limits."""
        c = np.isinf(self.joint_limits[:, 0])
        c.setflags(write=False)
        return c

    @property
    def limit_rows(self) -> list:
        """The joint limits as plain data: (low, high) per joint, None for a continuous one
        (what joint_table reads and to_dict writes)."""
        return [None if c else row for c, row in zip(self.continuous, self.joint_limits.tolist())]

    @property
    def point_names(self) -> tuple[str, ...]:
        """Names of the sensed points, base to hand; the last is always "hand"."""
        raise NotImplementedError

    @property
    def n_points(self) -> int:
        return len(self.point_names)

    @property
    def dim(self) -> int:
        """The dimension of the space the points live in (2 or 3)."""
        return int(self.spec().base.shape[0])

    @property
    def in_plane(self) -> bool:
        """Whether the points live in the plane (figures draw it flat), else in 3-D."""
        return planar(self.dim)

    def describe(self) -> str:
        """One line saying what the body is (surereach info prints it)."""
        return (f"{self.kind or type(self).__name__}, {self.n_joints} joints, sensing {list(self.point_names)}, "
                f"joint limits {self.joint_limits.tolist()}, max step {self.max_step.tolist()}, noise {self.noise}")

    @property
    def base(self) -> np.ndarray:
        """Where the first segment starts (dim,)."""
        return self.spec().base

    @property
    def reach(self) -> float:
        """Largest distance of the hand from the base."""
        raise NotImplementedError

    @property
    def inner_reach(self) -> float:
        """A lower bound of the hand's distance from the base: no target nearer is reachable."""
        return 0.0

    def spec(self) -> ArmSpec:
        """The arm as the kernels read it (built once: an arm does not change)."""
        return self._spec

    @functools.cached_property
    def _spec(self) -> ArmSpec:
        return self._build_spec()

    def _build_spec(self) -> ArmSpec:
        raise NotImplementedError

    def to_dict(self) -> dict:
        raise NotImplementedError

    def __eq__(self, other: object) -> bool:
        return type(other) is type(self) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))

    # -- kinematics --------------------------------------------------------------------
    def check_postures(self, postures, name: str = "posture") -> np.ndarray:
        """Postures as a float array (..., n_joints), finite and within the joint limits."""
        q = as_float_array(name, postures)
        if q.ndim == 0 or q.shape[-1] != self.n_joints:
            raise SurereachError(f"{name} must have {self.n_joints} joint angles (last axis), got shape {q.shape}")
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        if np.any(q < lo) or np.any(q > hi):
            raise SurereachError(f"{name} {np.round(q, 4).tolist()} is outside the joint limits "
                                 f"{self.joint_limits.tolist()}")
        return q

    def forward(self, postures) -> np.ndarray:
        """The sensed points, shape (..., n_points, dim), the hand last (vectorised)."""
        q = as_float_array("postures", postures)
        if q.ndim == 0 or q.shape[-1] != self.n_joints:
            raise SurereachError(f"postures must have {self.n_joints} joint angles (last axis), got shape {q.shape}")
        flat = np.ascontiguousarray(q.reshape(-1, self.n_joints))
        out = np.empty((flat.shape[0], self.n_points, self.dim))
        arm_points_many(flat, self.spec(), out)
        return out.reshape(q.shape[:-1] + (self.n_points, self.dim))

    def hand(self, postures) -> np.ndarray:
        """Hand positions, shape (..., dim)."""
        return self.forward(postures)[..., -1, :]

    def step(self, posture, command, rng: np.random.Generator | None = None) -> np.ndarray:
        """The posture after executing `command` once (with noise drawn from `rng`)."""
        q = self.check_postures(posture).copy()
        cmd = as_float_array("command", command, (self.n_joints,))
        noise = (rng.standard_normal(self.n_joints) * self.noise if rng is not None and self.noise > 0
                 else np.zeros(self.n_joints))
        arm_step(q, cmd, noise, self.joint_limits[:, 0], self.joint_limits[:, 1], self.max_step)
        return q

    def check_recording(self, postures, points, commands=None, starts=None, before=None):
        """A recorded sequence of movements of this arm, checked (what learn_from reads): the
        postures (T, n_joints), the sensed points (T, n_points, dim), the commands (T, n_joints;
        default each step's posture change, the first from `before` (else zero), a continuous
        joint's change wrapped into [-pi, pi), zero at a start) and `starts` as a (T,) bool mask.
        Returns (postures, points, commands, starts), contiguous."""
        q = np.ascontiguousarray(self.check_postures(postures, "postures"))
        if q.ndim != 2:
            raise SurereachError(f"postures must have shape (steps, {self.n_joints}), got {q.shape}")
        T, shape = q.shape[0], (q.shape[0], self.n_points, self.dim)
        x = np.ascontiguousarray(as_float_array("points", points))
        if x.shape != shape:
            raise SurereachError(f"points must have shape {shape} (steps, the arm's points {list(self.point_names)}, "
                                 f"{self.dim} coordinates), got {x.shape}")
        new = starts_mask(starts, T)
        if commands is None:
            cmd = np.diff(q, axis=0, prepend=(q[0] if before is None else before)[None])
            # a continuous joint's recorded angle may be wrapped: no step turns it by more than pi
            cont = self.continuous
            if cont.any():
                cmd[:, cont] = wrap_angles(cmd[:, cont])
            cmd[new] = 0.0
        else:
            cmd = np.ascontiguousarray(as_float_array("commands", commands))
            if cmd.shape != q.shape:
                raise SurereachError(f"commands must have the shape of the postures {q.shape}, got {cmd.shape}")
        return q, x, np.ascontiguousarray(cmd), new

    def random_postures(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n postures uniform within the joint limits, continuous joints uniform in [-pi, pi]."""
        lo = np.where(self.continuous, -math.pi, self.joint_limits[:, 0])
        hi = np.where(self.continuous, math.pi, self.joint_limits[:, 1])
        return lo + (hi - lo) * rng.random((n, self.n_joints))

    def mean_point_bound(self, cov: np.ndarray) -> np.ndarray:
        """An upper bound (k, n_points) of ``norm(mean f(q) - f(mean q))``, the distance of each
        point's mean from the point at the mean posture, for k sets of postures of covariance
        cov (k, n_joints, n_joints) (model files are checked against it). Taylor's remainder
        with ``norm(d2 p / dq_i dq_j) <= 2 norm(p - c_j) <= 4 reach`` (c_j a joint's centre) and
        ``E norm1(dq)^2 <= n_joints tr(cov)``: the same for every point."""
        tr = np.maximum(np.trace(cov, axis1=1, axis2=2), 0.0)
        return np.repeat((2.0 * self.n_joints * self.reach * tr)[:, None], self.n_points, axis=1)

    # -- obstacles ---------------------------------------------------------------------
    def obstacles(self, obstacles) -> np.ndarray:
        """Obstacles as kernels read them (n, 2 dim): rectangles for a planar arm, boxes in 3-D."""
        return obstacles_array(obstacles, self.dim)

    def collides(self, posture, obstacles) -> bool:
        """Whether any segment of the arm in `posture` meets any obstacle (exact test)."""
        boxes = self.obstacles(obstacles)
        if boxes.shape[0] == 0:
            return False
        pts = self.forward(self.check_postures(posture))
        return bool(arm_hits(pts, self.base, boxes))

    # -- targets -----------------------------------------------------------------------
    def check_targets(self, targets, name: str = "target") -> np.ndarray:
        """Hand targets as a float array (..., dim) within the arm's reach of its base."""
        return check_targets(self.reach, targets, name, self.inner_reach, self.base)

    def check_target(self, target, name: str = "target") -> np.ndarray:
        """One hand target (dim,) within the arm's reach of its base."""
        return check_target(self.reach, target, name, self.inner_reach, self.base)
