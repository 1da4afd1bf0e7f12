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
import math
from dataclasses import dataclass
from typing import Iterable, NamedTuple, Sequence

import numba as nb
import numpy as np

from .errors import SurereachError

__all__ = ["PlanarArm", "Obstacle", "ArmSpec"]

# The calibrated default arm (module docstring). surereach 0.1 had 1.0/0.8/0.6, +-3.0 rad,
# 0.1 rad and 0.005 rad; its model files carry their arm and still load as they were.
DEFAULT_LENGTHS = (1.01, 0.42, 0.31)
DEFAULT_JOINT_LIMIT = 2.9
DEFAULT_MAX_STEP = 0.089
DEFAULT_NOISE = 0.008


@nb.njit(cache=True)
def arm_step(q, command, noise, lo, hi, max_step):
    """Execute one motor command in place: q += clip(command + noise), then joint limits."""
    for j in range(q.shape[0]):
        d = command[j] + noise[j]
        if d > max_step[j]:
            d = max_step[j]
        elif d < -max_step[j]:
            d = -max_step[j]
        v = q[j] + d
        if v < lo[j]:
            v = lo[j]
        elif v > hi[j]:
            v = hi[j]
        q[j] = v


@nb.njit(cache=True)
def forward_one(q, lengths, out):
    """Joint positions of one posture into out (n_joints, 2), the hand last."""
    a = 0.0
    x = 0.0
    y = 0.0
    for j in range(q.shape[0]):
        a += q[j]
        x += lengths[j] * math.cos(a)
        y += lengths[j] * math.sin(a)
        out[j, 0] = x
        out[j, 1] = y


@nb.njit(cache=True)
def forward_many(q, lengths, out):
    """Joint positions of postures q (n, n_joints) into out (n, n_joints, 2).

    Every result goes through this (and forward_one), never through NumPy's vectorised
    sin and cos: those are dispatched by CPU (AVX-512 rounds differently from AVX2), the
    C library's scalar ones called here are not."""
    for i in range(q.shape[0]):
        forward_one(q[i], lengths, out[i])


@nb.njit(cache=True)
def segment_hits_rect(x0, y0, x1, y1, rx0, ry0, rx1, ry1):
    """Whether segment (x0, y0)-(x1, y1) meets the closed rectangle (Liang-Barsky clip)."""
    t0 = 0.0
    t1 = 1.0
    dx = x1 - x0
    dy = y1 - y0
    for k in range(4):
        if k == 0:
            p, qq = -dx, x0 - rx0
        elif k == 1:
            p, qq = dx, rx1 - x0
        elif k == 2:
            p, qq = -dy, y0 - ry0
        else:
            p, qq = dy, ry1 - y0
        if p == 0.0:
            if qq < 0.0:
                return False
        else:
            r = qq / p
            if p < 0.0:
                if r > t1:
                    return False
                if r > t0:
                    t0 = r
            else:
                if r < t0:
                    return False
                if r < t1:
                    t1 = r
    return True


@nb.njit(cache=True)
def arm_hits(points, rects):
    """Whether any segment of the arm (base at origin, then points) meets any rectangle."""
    for r in range(rects.shape[0]):
        px = 0.0
        py = 0.0
        for j in range(points.shape[0]):
            if segment_hits_rect(px, py, points[j, 0], points[j, 1],
                                 rects[r, 0], rects[r, 1], rects[r, 2], rects[r, 3]):
                return True
            px = points[j, 0]
            py = points[j, 1]
    return False


@dataclass(frozen=True)
class Obstacle:
    """An axis-aligned rectangle [x0, x1] x [y0, y1] in the workspace."""

    x0: float
    y0: float
    x1: float
    y1: float

    def __post_init__(self) -> None:
        vals = (self.x0, self.y0, self.x1, self.y1)
        if not all(isinstance(v, (int, float, np.floating, np.integer)) and not isinstance(v, bool)
                   for v in vals):
            raise SurereachError(f"obstacle corners must be numbers, got {vals!r}")
        if not all(math.isfinite(float(v)) for v in vals):
            raise SurereachError(f"obstacle corners must be finite, got {vals!r}")
        if not (self.x0 < self.x1 and self.y0 < self.y1):
            raise SurereachError(
                f"obstacle {vals!r} is degenerate: give it as X0 Y0 X1 Y1 with X0 < X1 and Y0 < Y1")
        for name in ("x0", "y0", "x1", "y1"):
            object.__setattr__(self, name, float(getattr(self, name)))

    @staticmethod
    def square(cx: float, cy: float, size: float) -> "Obstacle":
        """A square of side `size` centred at (cx, cy)."""
        h = size / 2.0
        return Obstacle(cx - h, cy - h, cx + h, cy + h)

    def as_array(self) -> np.ndarray:
        return np.array([self.x0, self.y0, self.x1, self.y1])


def obstacles_array(obstacles: Iterable[Obstacle | Sequence[float]]) -> np.ndarray:
    """Obstacles as an (n, 4) float array; tuples (x0, y0, x1, y1) are accepted."""
    if isinstance(obstacles, Obstacle):
        obstacles = [obstacles]
    if isinstance(obstacles, np.ndarray) and obstacles.ndim == 2 and obstacles.shape[1] == 4:
        obstacles = obstacles.tolist()
    hint = "give obstacles as a list of Obstacle or of (x0, y0, x1, y1) tuples"
    try:
        items = list(obstacles)
    except TypeError:
        raise SurereachError(f"obstacles must be a list, got {obstacles!r}: {hint}") from None
    rows = []
    for o in items:
        if isinstance(o, Obstacle):
            rows.append(o.as_array())
            continue
        try:
            vals = tuple(o)
        except TypeError:
            raise SurereachError(f"obstacle {o!r} is not four numbers: {hint}") from None
        if len(vals) != 4:
            raise SurereachError(f"obstacle {o!r} has {len(vals)} numbers, not 4 (x0, y0, x1, y1): {hint}")
        rows.append(Obstacle(*vals).as_array())
    return np.array(rows, dtype=np.float64).reshape(-1, 4)


def _has_non_number(value) -> bool:
    if isinstance(value, (bool, np.bool_, str, bytes)):
        return True
    if isinstance(value, np.ndarray):
        return value.dtype.kind not in "iuf"
    if isinstance(value, (list, tuple)):
        return any(_has_non_number(v) for v in value)
    return False


def _as_float_array(name: str, value, shape: tuple[int, ...] | None = None) -> np.ndarray:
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


class ArmSpec(NamedTuple):
    """What the kernels read of an arm (built by :meth:`PlanarArm.spec`)."""

    lengths: np.ndarray
    """Segment lengths (n_joints,), base to hand."""
    lo: np.ndarray
    """Lower joint limits (n_joints,)."""
    hi: np.ndarray
    """Upper joint limits (n_joints,)."""
    max_step: np.ndarray
    """Largest change of each joint per step (n_joints,)."""
    noise: float
    """Standard deviation of the motor noise."""


class PlanarArm:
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
        lim = _as_float_array("joint_limits", joint_limits)
        if lim.shape == (2,):
            lim = np.tile(lim, (n, 1))
        if lim.shape != (n, 2):
            raise SurereachError(f"joint_limits must have shape ({n}, 2) (one (low, high) pair per "
                                 f"joint) or (2,), got shape {lim.shape}")
        if np.any(lim[:, 0] >= lim[:, 1]):
            raise SurereachError(f"each joint limit must be (low, high) with low < high, got {lim.tolist()}")
        step = _as_float_array("max_step", max_step)
        if step.ndim == 0:
            step = np.full(n, float(step))
        if step.shape != (n,) or np.any(step <= 0):
            raise SurereachError(f"max_step must be a positive number or {n} positive numbers, got {max_step!r}")
        noise_a = _as_float_array("noise", noise)
        if noise_a.ndim != 0 or noise_a < 0:
            raise SurereachError(f"noise must be a non-negative number (radians), got {noise!r}")
        self.lengths = lengths_a
        self.joint_limits = lim
        self.max_step = step
        self.noise = float(noise_a)
        for a in (self.lengths, self.joint_limits, self.max_step):
            a.setflags(write=False)

    # -- description -------------------------------------------------------------------
    @property
    def n_joints(self) -> int:
        return int(self.lengths.size)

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
        out = np.empty((q.shape[0], n, 2))
        forward_many(q, lengths, out)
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

    def to_dict(self) -> dict:
        return {"lengths": self.lengths.tolist(), "joint_limits": self.joint_limits.tolist(),
                "max_step": self.max_step.tolist(), "noise": self.noise}

    @classmethod
    def from_dict(cls, d: dict) -> "PlanarArm":
        return cls(d["lengths"], d["joint_limits"], d["max_step"], d["noise"])

    def __eq__(self, other: object) -> bool:
        return isinstance(other, PlanarArm) and self.to_dict() == other.to_dict()

    def __hash__(self) -> int:
        return hash(repr(self.to_dict()))

    def __repr__(self) -> str:
        return (f"PlanarArm(lengths={self.lengths.tolist()}, joint_limits={self.joint_limits.tolist()}, "
                f"max_step={self.max_step.tolist()}, noise={self.noise})")

    def spec(self) -> ArmSpec:
        """The arm as the kernels read it."""
        lim = self.joint_limits
        return ArmSpec(self.lengths, np.ascontiguousarray(lim[:, 0]), np.ascontiguousarray(lim[:, 1]),
                       self.max_step, self.noise)

    # -- kinematics --------------------------------------------------------------------
    def check_postures(self, postures, name: str = "posture") -> np.ndarray:
        """Postures as a float array (..., n_joints), finite and within the joint limits."""
        q = _as_float_array(name, postures)
        if q.ndim == 0 or q.shape[-1] != self.n_joints:
            raise SurereachError(f"{name} must have {self.n_joints} joint angles (last axis), got shape {q.shape}")
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        if np.any(q < lo) or np.any(q > hi):
            raise SurereachError(f"{name} {np.round(q, 4).tolist()} is outside the joint limits "
                                 f"{self.joint_limits.tolist()}")
        return q

    def forward(self, postures) -> np.ndarray:
        """Joint positions, shape (..., n_joints, 2), the hand last (vectorised)."""
        q = _as_float_array("postures", postures)
        if q.ndim == 0 or q.shape[-1] != self.n_joints:
            raise SurereachError(f"postures must have {self.n_joints} joint angles (last axis), got shape {q.shape}")
        flat = np.ascontiguousarray(q.reshape(-1, self.n_joints))
        out = np.empty((flat.shape[0], self.n_joints, 2))
        forward_many(flat, self.lengths, out)
        return out.reshape(q.shape + (2,))

    def hand(self, postures) -> np.ndarray:
        """Hand positions, shape (..., 2)."""
        return self.forward(postures)[..., -1, :]

    def step(self, posture, command, rng: np.random.Generator | None = None) -> np.ndarray:
        """The posture after executing `command` once (with noise drawn from `rng`)."""
        q = self.check_postures(posture).copy()
        cmd = _as_float_array("command", command, (self.n_joints,))
        noise = (rng.standard_normal(self.n_joints) * self.noise if rng is not None and self.noise > 0
                 else np.zeros(self.n_joints))
        arm_step(q, cmd, noise, self.joint_limits[:, 0], self.joint_limits[:, 1], self.max_step)
        return q

    def random_postures(self, n: int, rng: np.random.Generator) -> np.ndarray:
        """n postures uniform within the joint limits."""
        lo, hi = self.joint_limits[:, 0], self.joint_limits[:, 1]
        return lo + (hi - lo) * rng.random((n, self.n_joints))

    # -- obstacles ---------------------------------------------------------------------
    def collides(self, posture, obstacles) -> bool:
        """Whether any segment of the arm in `posture` meets any obstacle (exact test)."""
        rects = obstacles_array(obstacles)
        if rects.shape[0] == 0:
            return False
        pts = self.forward(self.check_postures(posture))
        return bool(arm_hits(pts, rects))


# Motor noise while reaching is drawn inside the Numba reaching loop from a small
# counter-based generator (SplitMix64, Box-Muller), seeded per trial from the user's
# numpy Generator: deterministic, and no numbers drawn in Python per step.
_GOLDEN = np.uint64(0x9E3779B97F4A7C15)
_MIX1 = np.uint64(0xBF58476D1CE4E5B9)
_MIX2 = np.uint64(0x94D049BB133111EB)


@nb.njit(cache=True)
def splitmix_next(state):
    """Next 64-bit output of SplitMix64; state is a uint64 array of one element."""
    state[0] += _GOLDEN
    z = state[0]
    z = (z ^ (z >> np.uint64(30))) * _MIX1
    z = (z ^ (z >> np.uint64(27))) * _MIX2
    return z ^ (z >> np.uint64(31))


@nb.njit(cache=True)
def standard_normal(state):
    """A standard normal number (Box-Muller) from the SplitMix64 state."""
    u1 = ((splitmix_next(state) >> np.uint64(11)) + np.uint64(1)) * (1.0 / 9007199254740992.0)
    u2 = (splitmix_next(state) >> np.uint64(11)) * (1.0 / 9007199254740992.0)
    return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)
