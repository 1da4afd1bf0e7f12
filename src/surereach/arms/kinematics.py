"""The arm seam as kernels read it: :class:`ArmSpec`, the plant step, the sensed points of a
posture and the body's collision with obstacles, for every kind of arm.

An arm (:class:`surereach.arms.PlanarArm`, :class:`surereach.arms.SerialArm`) builds one
ArmSpec; every kernel that moves or senses the body calls `arm_step`, `arm_points` and
`arm_hits` with it and never asks which kind of arm it is. Both kinds share the one
NamedTuple type (the fields a kind does not use are empty arrays), so each kernel is
compiled once for every arm, and the kind is a branch taken at run time.

Every result goes through these kernels, never through NumPy's vectorised sin and cos:
those are dispatched by CPU (AVX-512 rounds differently from AVX2), the C library's scalar
ones called here are not.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ..errors import SurereachError
from ..geometry import wrap_angle

__all__ = ["ArmSpec", "make_spec", "PLANAR", "SERIAL", "OBSERVED", "arm_step", "arm_points", "arm_points_many", "arm_hits",
           "segment_hits_box", "forward_one", "chain_points", "splitmix_next", "standard_normal"]

PLANAR = 0
"""ArmSpec.kind of a planar chain (segment lengths, each angle relative to the previous segment)."""
SERIAL = 1
"""ArmSpec.kind of a chain of revolute joints in 3-D (fixed transforms and axes)."""
OBSERVED = 2
"""ArmSpec.kind of a body known only by what was observed of it (its kinematics unknown)."""


class ArmSpec(NamedTuple):
    """What the kernels read of an arm (built by the arm's ``spec()``)."""

    kind: int
    """PLANAR, SERIAL or OBSERVED."""
    lengths: np.ndarray
    """Segment lengths (n_joints,), base to hand, of a planar arm; empty for a serial one."""
    lo: np.ndarray
    """Lower joint limits (n_joints,)."""
    hi: np.ndarray
    """Upper joint limits (n_joints,)."""
    max_step: np.ndarray
    """Largest change of each joint per step (n_joints,)."""
    noise: float
    """Standard deviation of the motor noise."""
    base: np.ndarray
    """(dim,) where the body's first segment starts: the origin of a planar arm, the first
    joint's centre of a serial one; the arm's collision segments run base, point 0, point 1, ..."""
    frame_pos: np.ndarray
    """(n_joints, 3) of a serial arm: joint j's centre in joint j - 1's frame (the world for j = 0)."""
    frame_rot: np.ndarray
    """(n_joints, 3, 3) of a serial arm: joint j's frame's orientation in joint j - 1's, at angle 0."""
    axes: np.ndarray
    """(n_joints, 3) of a serial arm: each joint's axis (unit) in its own frame."""
    point_joint: np.ndarray
    """(n_points,) int64: the joint whose frame each sensed point moves with (non-decreasing,
    the hand last); for a planar arm point j ends segment j."""
    point_offset: np.ndarray
    """(n_points, 3) of a serial arm: each point in its joint's frame."""


KINDS = (PLANAR, SERIAL, OBSERVED)
"""The kinematics the kernels know (ArmSpec.kind)."""


def make_spec(kind: int, *, lo, hi, max_step, base, point_joint, noise: float = 0.0, lengths=(), frame_pos=(),
              frame_rot=(), axes=(), point_offset=()) -> ArmSpec:
    """An ArmSpec of contiguous, read-only arrays: every arm's spec has the same Numba type,
    so a kernel compiles once for all of them. A kind gives the fields its kinematics read;
    the others are left empty (a planar chain its lengths, a serial one its transforms, axes
    and point offsets)."""
    if kind not in KINDS:
        raise SurereachError(f"an ArmSpec's kind must be one of the kernels' kinematics PLANAR, SERIAL, OBSERVED "
                             f"({', '.join(map(str, KINDS))}), got {kind!r}")

    def ro(a, shape_of_empty=(0,), dtype=np.float64):
        a = np.array(a, dtype=dtype, order="C")
        if a.size == 0:
            a = np.zeros(shape_of_empty, dtype)
        a.setflags(write=False)
        return a
    return ArmSpec(int(kind), ro(lengths), ro(lo), ro(hi), ro(max_step), float(noise), ro(base), ro(frame_pos, (0, 3)),
                   ro(frame_rot, (0, 3, 3)), ro(axes, (0, 3)), ro(point_joint, dtype=np.int64),
                   ro(point_offset, (0, 3)))


# -- the plant -----------------------------------------------------------------------------

@nb.njit(cache=True)
def arm_step(q, command, noise, lo, hi, max_step):
    """Execute one motor command in place: q += clip(command + noise), then joint limits; a
    continuous joint (limits -inf, inf) is wrapped into [-pi, pi)."""
    for j in range(q.shape[0]):
        d = command[j] + noise[j]
        if d > max_step[j]:
            d = max_step[j]
        elif d < -max_step[j]:
            d = -max_step[j]
        v = q[j] + d
        if lo[j] == -np.inf and hi[j] == np.inf:
            v = wrap_angle(v)
        elif v < lo[j]:
            v = lo[j]
        elif v > hi[j]:
            v = hi[j]
        q[j] = v


# -- forward kinematics --------------------------------------------------------------------

@nb.njit(cache=True)
def forward_one(q, lengths, out):
    """Joint positions of one posture of a planar arm into out (n_joints, 2), the hand last."""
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
def chain_points(q, arm, out):
    """The sensed points of one posture of a serial arm into out (n_points, 3).

    Walks the chain once: joint j's frame is joint j - 1's moved by the fixed transform
    (frame_pos[j], frame_rot[j]) and then turned by q[j] about its axis (Rodrigues'
    formula), and each point is placed in its joint's frame as soon as that is known."""
    R = np.eye(3)
    x = np.zeros(3)
    T = np.empty((3, 3))
    k = 0
    n_points = arm.point_joint.shape[0]
    for j in range(q.shape[0]):
        p, F, a = arm.frame_pos[j], arm.frame_rot[j], arm.axes[j]
        for r in range(3):
            x[r] += R[r, 0] * p[0] + R[r, 1] * p[1] + R[r, 2] * p[2]
        for r in range(3):
            for c in range(3):
                T[r, c] = R[r, 0] * F[0, c] + R[r, 1] * F[1, c] + R[r, 2] * F[2, c]
        c_, s_ = math.cos(q[j]), math.sin(q[j])
        v = 1.0 - c_
        # the rotation by q[j] about a, row by row: c I + s [a]x + (1 - c) a a^T
        G00, G01, G02 = c_ + v * a[0] * a[0], v * a[0] * a[1] - s_ * a[2], v * a[0] * a[2] + s_ * a[1]
        G10, G11, G12 = v * a[1] * a[0] + s_ * a[2], c_ + v * a[1] * a[1], v * a[1] * a[2] - s_ * a[0]
        G20, G21, G22 = v * a[2] * a[0] - s_ * a[1], v * a[2] * a[1] + s_ * a[0], c_ + v * a[2] * a[2]
        for r in range(3):
            R[r, 0] = T[r, 0] * G00 + T[r, 1] * G10 + T[r, 2] * G20
            R[r, 1] = T[r, 0] * G01 + T[r, 1] * G11 + T[r, 2] * G21
            R[r, 2] = T[r, 0] * G02 + T[r, 1] * G12 + T[r, 2] * G22
        while k < n_points and arm.point_joint[k] == j:
            o = arm.point_offset[k]
            for r in range(3):
                out[k, r] = x[r] + R[r, 0] * o[0] + R[r, 1] * o[1] + R[r, 2] * o[2]
            k += 1


@nb.njit(cache=True)
def arm_points(q, arm, out):
    """The sensed points of posture q into out (n_points, dim), the hand last."""
    if arm.kind == PLANAR:
        forward_one(q, arm.lengths, out)
    elif arm.kind == SERIAL:
        chain_points(q, arm, out)
    else:                   # an observed body's kinematics are unknown
        out[:] = np.nan


@nb.njit(cache=True)
def arm_points_many(q, arm, out):
    """The sensed points of postures q (n, n_joints) into out (n, n_points, dim)."""
    for i in range(q.shape[0]):
        arm_points(q[i], arm, out[i])


# -- collision -----------------------------------------------------------------------------

@nb.njit(cache=True)
def segment_hits_box(p0, p1, box):
    """Whether the segment p0-p1 (dim,) meets the closed axis-aligned box (lo..., hi...)
    (2 dim,): Liang-Barsky's clip, one pair of faces per axis."""
    dim = p0.shape[0]
    t0 = 0.0
    t1 = 1.0
    for a in range(dim):
        d = p1[a] - p0[a]
        for side in range(2):
            if side == 0:
                p, qq = -d, p0[a] - box[a]
            else:
                p, qq = d, box[dim + a] - p0[a]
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
def arm_hits(points, base, boxes):
    """Whether any segment of the arm (base, then points (n_points, dim)) meets any box
    (n_boxes, 2 dim)."""
    for b in range(boxes.shape[0]):
        if segment_hits_box(base, points[0], boxes[b]):
            return True
        for j in range(1, points.shape[0]):
            if segment_hits_box(points[j - 1], points[j], boxes[b]):
                return True
    return False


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
