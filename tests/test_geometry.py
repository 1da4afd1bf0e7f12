"""surereach.geometry: the shared rules of distance, angle wrapping, step scaling and uniform
points in a disc or ball, each kernel against its NumPy twin or its defining property."""

from __future__ import annotations

import math

import numba as nb
import numpy as np
from hypothesis import example, given, settings
from hypothesis import strategies as st

from surereach.geometry import (coordinates, distance, distances, in_ball, planar, posture_distance,
                                posture_distance2, scale_to_step, wrap_angle, wrap_angles)

finite = st.floats(-1e3, 1e3, allow_nan=False)


@nb.njit   # not cached: a cached copy would not see an edit of the inlined kernel
def _scaled(cmd, step):
    out = cmd.copy()
    scale_to_step(out, step)
    return out


@nb.njit   # not cached: a cached copy would not see an edit of the inlined kernel
def _wrapped(v):
    return wrap_angle(v)


@nb.njit   # not cached: a cached copy would not see an edit of the inlined kernel
def _ball(centre, radius, u):
    out = np.empty(centre.shape[0])
    in_ball(centre, radius, u, out)
    return out


@given(st.sampled_from([2, 3]), st.lists(finite, min_size=6, max_size=6))
def test_distance_is_hypot_in_the_plane_and_the_root_of_squares_in_3d(dim, v):
    a, b = np.array(v[:dim]), np.array(v[3:3 + dim])
    # the C library's hypot (NumPy's and Numba's; Python's own math.hypot rounds otherwise)
    expected = np.hypot(*(a - b)) if dim == 2 else math.sqrt(float(np.sum((a - b) ** 2)))
    assert distance(a, b) == expected            # to the bit: the pinned results depend on it
    assert distances(a[None], b)[0] == expected


@given(st.floats(-50.0, 50.0, allow_nan=False))
def test_wrapping_lands_in_minus_pi_to_pi_a_whole_number_of_turns_away(v):
    w = _wrapped(v)
    assert -math.pi <= w < math.pi + 1e-12
    turns = (v - w) / (2 * math.pi)
    assert abs(turns - round(turns)) < 1e-9
    assert w == wrap_angles(np.array([v]))[0]


@settings(max_examples=60)
@given(st.lists(st.floats(-5.0, 5.0, allow_nan=False), min_size=1, max_size=7),
       st.floats(0.01, 1.0))
@example([0.12, -0.05], 0.1)       # just beyond the step
@example([0.1, -0.05], 0.1)        # at the step: left as it is
def test_a_command_beyond_the_step_is_shrunk_as_a_whole_to_the_step(cmd, step):
    cmd = np.array(cmd)
    steps = np.full(cmd.size, step) * np.linspace(1.0, 2.0, cmd.size)
    out = _scaled(cmd, steps)
    ratio = np.max(np.abs(cmd) / steps)
    if ratio <= 1.0:
        assert np.array_equal(out, cmd)
    else:
        assert np.max(np.abs(out) / steps) <= 1.0 + 1e-12 and abs(np.max(np.abs(out) / steps) - 1.0) < 1e-12
        np.testing.assert_allclose(out * ratio, cmd, rtol=1e-12, atol=1e-300)


def test_points_in_a_disc_or_ball_lie_inside_it_and_spread_uniformly():
    rng = np.random.default_rng(0)
    for dim, mean_radius in ((2, 2 / 3), (3, 3 / 4)):     # E r / R of a uniform disc and ball
        centre = np.arange(dim, dtype=np.float64)
        pts = np.array([_ball(centre, 0.5, rng.random(dim)) for _ in range(20_000)])
        r = np.linalg.norm(pts - centre, axis=1)
        assert r.max() <= 0.5 + 1e-12
        assert abs(r.mean() / 0.5 - mean_radius) < 0.01
        assert np.all(np.abs(pts.mean(axis=0) - centre) < 0.01)


def test_the_plane_and_its_coordinates():
    assert planar(2) and not planar(3)
    assert coordinates(2) == ("x", "y") and coordinates(3) == ("x", "y", "z")


@given(st.lists(st.floats(-3.14, 3.14), min_size=6, max_size=6), st.lists(st.booleans(), min_size=3, max_size=3))
def test_posture_distance_takes_each_wrapping_joint_the_short_way(v, wrap):
    a, b, w = np.array(v[:3]), np.array(v[3:]), np.array(wrap)
    d = a - b
    d[w] = wrap_angles(d[w])
    assert math.isclose(posture_distance2(a, b, w), float(np.sum(d ** 2)), rel_tol=1e-15, abs_tol=1e-300)
    assert posture_distance(a, b, w) == math.sqrt(posture_distance2(a, b, w))
    if w.all():                                   # no wrapped change exceeds pi
        assert posture_distance(a, b, w) <= math.pi * math.sqrt(3) + 1e-9
