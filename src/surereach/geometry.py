"""The geometric rules every module shares, kept once: distances between points, angle
wrapping, a command scaled to the arm's bounded step, and which space points live in.

Distances in the plane are ``hypot`` (every planar result was measured with it, and the
pinned results depend on its last bit), the root of the summed squares in 3-D. Angles of
continuous joints wrap into [-pi, pi). A command longer than the arm's step in some joint
is shrunk as a whole, so its direction in joint space is kept. The kernels are inlined into
their callers (no call overhead per step); the NumPy functions are their array twins.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

__all__ = ["PLANE", "planar", "coordinates", "distance", "distances", "wrap_angle", "wrap_angles", "scale_to_step",
           "in_ball", "joint_change", "posture_distance2", "posture_distance"]

PLANE = 2
"""The dimension of a planar arm's points (the paper's arm)."""


def planar(dim: int) -> bool:
    """Whether points of dimension `dim` lie in the plane (else they are in 3-D space)."""
    return int(dim) == PLANE


def coordinates(dim: int) -> tuple[str, ...]:
    """The names of the coordinates of a point in `dim` dimensions: ("x", "y") or ("x", "y", "z")."""
    return ("x", "y") if planar(dim) else ("x", "y", "z")


@nb.njit(cache=True, inline="always")
def distance(a, b):
    """The distance of points a and b (dim,): hypot in the plane, the root of the summed
    squares in 3-D."""
    if a.shape[0] == PLANE:
        return math.hypot(a[0] - b[0], a[1] - b[1])
    d2 = 0.0
    for r in range(a.shape[0]):
        d2 += (a[r] - b[r]) ** 2
    return math.sqrt(d2)


def distances(x, y) -> np.ndarray:
    """The distances of points x and y along their last axis (broadcast): the rule of
    :func:`distance`, vectorised."""
    d = np.asarray(x, dtype=np.float64) - np.asarray(y, dtype=np.float64)
    if planar(d.shape[-1]):
        return np.hypot(d[..., 0], d[..., 1])
    return np.sqrt(np.sum(d ** 2, axis=-1))


@nb.njit(cache=True, inline="always")
def wrap_angle(v):
    """An angle wrapped into [-pi, pi)."""
    return (v + np.pi) % (2.0 * np.pi) - np.pi


def wrap_angles(a) -> np.ndarray:
    """Angles wrapped into [-pi, pi) (a new array): :func:`wrap_angle`, vectorised."""
    return (np.asarray(a, dtype=np.float64) + math.pi) % (2.0 * math.pi) - math.pi


@nb.njit(cache=True, inline="always")
def scale_to_step(cmd, max_step):
    """Shrink the command `cmd` (n_joints,) in place, as a whole, until no joint's change
    exceeds its `max_step`; a command within the step is left as it is."""
    r = 0.0
    for j in range(cmd.shape[0]):
        r = max(r, abs(cmd[j]) / max_step[j])
    if r > 1.0:
        for j in range(cmd.shape[0]):
            cmd[j] /= r


@nb.njit(cache=True, inline="always")
def in_ball(centre, radius, u, out):
    """The point of the disc (the ball, in 3-D) of `radius` about `centre` that uniform
    numbers u in [0, 1) (two in the plane, three in 3-D) stand for, into out (dim,): the
    point is uniform over the disc (ball) when u is."""
    if out.shape[0] == PLANE:
        r = radius * math.sqrt(u[0])
        a = 2.0 * math.pi * u[1]
        out[0] = centre[0] + r * math.cos(a)
        out[1] = centre[1] + r * math.sin(a)
        return
    r = radius * u[0] ** (1.0 / 3.0)
    z = 1.0 - 2.0 * u[1]                    # uniform on the sphere: z uniform, the azimuth uniform
    a = 2.0 * math.pi * u[2]
    s = math.sqrt(max(0.0, 1.0 - z * z))
    out[0] = centre[0] + r * s * math.cos(a)
    out[1] = centre[1] + r * s * math.sin(a)
    out[2] = centre[2] + r * z


@nb.njit(cache=True, inline="always")
def joint_change(to, frm, wrap):
    """The change of one joint from angle `frm` to `to`: the short way round where it wraps."""
    d = to - frm
    return wrap_angle(d) if wrap else d


@nb.njit(cache=True, inline="always")
def posture_distance2(a, b, wrap):
    """The squared Euclidean distance of postures a and b (n_joints,), each wrapping joint
    (wrap[j]) the short way round."""
    d2 = 0.0
    for j in range(a.shape[0]):
        d2 += joint_change(a[j], b[j], wrap[j]) ** 2
    return d2


@nb.njit(cache=True, inline="always")
def posture_distance(a, b, wrap):
    """The Euclidean distance of postures a and b: the root of :func:`posture_distance2`."""
    return math.sqrt(posture_distance2(a, b, wrap))
