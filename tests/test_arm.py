"""The planar arm: kinematics, limits, noisy steps, obstacles and collisions."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

import reference as ref
from surereach import Obstacle, PlanarArm, SurereachError
from surereach.arms import obstacles_array
from surereach.arms.kinematics import arm_step, forward_one, segment_hits_box


def segment_hits_rect(x0, y0, x1, y1, rx0, ry0, rx1, ry1):
    """The seam's segment-box test on a segment and rectangle given as numbers."""
    return segment_hits_box(np.array([x0, y0]), np.array([x1, y1]), np.array([rx0, ry0, rx1, ry1]))

# -- strategies ------------------------------------------------------------------------

lengths_st = st.lists(st.floats(0.05, 3.0), min_size=1, max_size=7)


@st.composite
def arms(draw, max_joints=7):
    lengths = draw(st.lists(st.floats(0.05, 3.0), min_size=1, max_size=max_joints))
    n = len(lengths)
    lo = draw(st.lists(st.floats(-3.1, 0.0), min_size=n, max_size=n))
    span = draw(st.lists(st.floats(0.01, 4.0), min_size=n, max_size=n))
    step = draw(st.lists(st.floats(0.001, 0.5), min_size=n, max_size=n))
    noise = draw(st.sampled_from([0.0, 0.005, 0.1]))
    limits = [(a, a + s) for a, s in zip(lo, span)]
    assume(all(a < b for a, b in limits))
    return PlanarArm(lengths, limits, step, noise)


@st.composite
def arm_and_posture(draw, max_joints=7):
    arm = draw(arms(max_joints))
    u = draw(st.lists(st.floats(0.0, 1.0), min_size=arm.n_joints, max_size=arm.n_joints))
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    q = np.clip(lo + np.array(u) * (hi - lo), lo, hi)
    return arm, q


# -- kinematics ------------------------------------------------------------------------


def test_default_geometry():
    arm = PlanarArm()
    assert arm.lengths.tolist() == [1.01, 0.42, 0.31]        # the calibrated setting (README)
    assert arm.joint_limits.tolist() == [[-2.9, 2.9]] * 3
    assert arm.max_step.tolist() == [0.089] * 3 and arm.noise == 0.008
    assert arm.point_names == ("elbow", "wrist", "hand")
    assert math.isclose(arm.reach, 1.74)


def test_point_names_for_other_sizes():
    assert PlanarArm([1.0]).point_names == ("hand",)
    assert PlanarArm([1.0, 1.0]).point_names == ("elbow", "hand")
    assert PlanarArm([1.0] * 5).point_names == ("joint1", "joint2", "joint3", "joint4", "hand")


def test_forward_of_known_postures():
    arm = PlanarArm([1.0, 0.8, 0.6])
    P = arm.forward([0.0, 0.0, 0.0])
    assert np.allclose(P, [[1.0, 0.0], [1.8, 0.0], [2.4, 0.0]])
    P = arm.forward([math.pi / 2, -math.pi / 2, math.pi / 2])
    assert np.allclose(P, [[0.0, 1.0], [0.8, 1.0], [0.8, 1.6]])
    assert np.allclose(arm.hand([math.pi / 2, 0.0, 0.0]), [0.0, 2.4])


def test_forward_batch_shapes(rng):
    arm = PlanarArm()
    Q = arm.random_postures(24, rng).reshape(2, 4, 3, 3)
    P = arm.forward(Q)
    assert P.shape == (2, 4, 3, 3, 2)
    assert np.array_equal(P[1, 2, 0], arm.forward(Q[1, 2, 0]))
    assert arm.hand(Q).shape == (2, 4, 3, 2)
    with pytest.raises(SurereachError, match="3 joint angles"):
        arm.forward(np.zeros((5, 2)))


@given(arm_and_posture())
def test_forward_preserves_segment_lengths(arg):
    arm, q = arg
    P = np.vstack([[0.0, 0.0], arm.forward(q)])
    seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
    assert np.allclose(seg, arm.lengths, rtol=1e-12, atol=1e-12)
    assert np.linalg.norm(P[-1]) <= arm.reach + 1e-12


@given(arm_and_posture())
def test_forward_is_rotation_equivariant(arg):
    # Turning the first joint by phi rotates every point by phi about the base.
    arm, q = arg
    phi = 0.3
    q2 = q.copy()
    q2[0] += phi
    R = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    assert np.allclose(arm.forward(q2), arm.forward(q) @ R.T, atol=1e-12)


def test_forward_twins_bit_for_bit(rng):
    """PlanarArm.forward (NumPy, vectorised), forward_one (Numba) and the reference agree."""
    for n in (1, 2, 3, 5, 7):
        arm = PlanarArm(rng.uniform(0.1, 2.0, n))
        Q = arm.random_postures(500, rng)
        P = arm.forward(Q)
        R = ref.forward(Q, arm.lengths)
        assert np.array_equal(P, R)
        out = np.empty((n, 2))
        for q, r in zip(Q, R):
            forward_one(q, arm.lengths, out)
            assert np.array_equal(out, r)


# -- steps -----------------------------------------------------------------------------


def test_arm_step_kernel_equals_reference(rng):
    for n in (1, 3, 6):
        lo = rng.uniform(-3, -0.5, n)
        hi = rng.uniform(0.5, 3, n)
        max_step = rng.uniform(0.01, 0.3, n)
        q = rng.uniform(lo, hi)
        for _ in range(3000):
            command = rng.normal(0, 0.3, n)
            noise = rng.normal(0, 0.05, n)
            expect = ref.arm_step(q, command, noise, lo, hi, max_step)
            arm_step(q, command, noise, lo, hi, max_step)
            assert np.array_equal(q, expect)


@given(arm_and_posture(), st.data())
def test_step_respects_limits_and_max_step(arg, data):
    arm, q = arg
    n = arm.n_joints
    seed = data.draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    for _ in range(20):
        scale = data.draw(st.sampled_from([0.01, 0.3, 5.0]))
        command = rng.normal(0, scale, n)
        q_new = arm.step(q, command, rng)
        lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
        assert np.all(q_new >= lo) and np.all(q_new <= hi)
        assert np.all(np.abs(q_new - q) <= arm.max_step + 1e-12)
        q = q_new


def test_step_uses_the_noise_it_draws():
    arm = PlanarArm(noise=0.01)
    q = np.array([0.1, -0.2, 0.3])
    cmd = np.array([0.02, 0.0, -0.05])
    got = arm.step(q, cmd, np.random.default_rng(7))
    noise = np.random.default_rng(7).standard_normal(3) * 0.01
    assert np.array_equal(got, ref.arm_step(q, cmd, noise, -3.0, 3.0, 0.1))
    assert np.array_equal(arm.step(q, cmd), q + cmd)           # no rng: no noise
    assert np.array_equal(q, [0.1, -0.2, 0.3])                  # the input is not changed


def test_step_clips_at_limits_and_max_step():
    arm = PlanarArm([1.0, 1.0], joint_limits=[(-1.0, 1.0), (0.0, 2.0)], max_step=[0.1, 0.5], noise=0.0)
    assert np.allclose(arm.step([0.95, 1.0], [1.0, -2.0]), [1.0, 0.5])
    assert np.allclose(arm.step([-0.95, 0.1], [-0.08, -0.3]), [-1.0, 0.0])


def test_step_rejects_bad_postures_and_commands():
    arm = PlanarArm()
    with pytest.raises(SurereachError, match="joint limits"):
        arm.step([3.5, 0.0, 0.0], [0.0, 0.0, 0.0])
    with pytest.raises(SurereachError, match="command"):
        arm.step([0.0, 0.0, 0.0], [0.0, 0.0])
    with pytest.raises(SurereachError, match="finite"):
        arm.step([0.0, math.nan, 0.0], [0.0, 0.0, 0.0])


def test_random_postures_within_limits(rng):
    arm = PlanarArm([1.0, 1.0], joint_limits=[(-0.5, 0.2), (1.0, 3.0)])
    Q = arm.random_postures(1000, rng)
    assert Q.shape == (1000, 2)
    assert np.all(Q >= arm.joint_limits[:, 0]) and np.all(Q <= arm.joint_limits[:, 1])
    assert Q[:, 0].min() < -0.4 and Q[:, 1].max() > 2.9


# -- construction ----------------------------------------------------------------------


@pytest.mark.parametrize("kwargs,fragment", [
    ({"lengths": []}, "lengths"),
    ({"lengths": [1.0, -0.5]}, "positive"),
    ({"lengths": [1.0, 0.0]}, "positive"),
    ({"lengths": [1.0, math.nan]}, "finite"),
    ({"lengths": ["a"]}, "lengths"),
    ({"lengths": [1.0, 1.0], "joint_limits": [(1.0, -1.0), (0, 1)]}, "low < high"),
    ({"lengths": [1.0, 1.0], "joint_limits": [(0.0, 1.0)] * 3}, "joint_limits"),
    ({"max_step": 0.0}, "max_step"),
    ({"max_step": [0.1, 0.1]}, "max_step"),
    ({"noise": -0.1}, "noise"),
])
def test_invalid_arms_raise(kwargs, fragment):
    with pytest.raises(SurereachError, match=fragment):
        PlanarArm(**kwargs)


def test_arm_dict_roundtrip_equality_and_read_only():
    arm = PlanarArm([1.0, 0.5], joint_limits=(-2.0, 2.5), max_step=[0.1, 0.2], noise=0.0)
    assert arm.joint_limits.tolist() == [[-2.0, 2.5], [-2.0, 2.5]]
    back = PlanarArm.from_dict(arm.to_dict())
    assert back == arm and hash(back) == hash(arm)
    assert back != PlanarArm([1.0, 0.5])
    with pytest.raises(ValueError):
        arm.lengths[0] = 3.0


# -- obstacles -------------------------------------------------------------------------


def test_obstacle_validation_and_square():
    o = Obstacle.square(1.0, 2.0, 0.5)
    assert (o.x0, o.y0, o.x1, o.y1) == (0.75, 1.75, 1.25, 2.25)
    assert obstacles_array([o, (0, 0, 1, 1)]).tolist() == [[0.75, 1.75, 1.25, 2.25], [0.0, 0.0, 1.0, 1.0]]
    assert obstacles_array([]).shape == (0, 4)
    for bad in [(1, 0, 0, 1), (0, 0, 0, 1), (0, 0, math.nan, 1), ("a", 0, 1, 1), (True, 0, 1, 1)]:
        with pytest.raises(SurereachError):
            Obstacle(*bad)


HAND_CASES = [
    # (segment, rectangle, expected)
    ((0.2, 0.2, 0.8, 0.8), (0, 0, 1, 1), True),      # fully inside
    ((-1, 0.5, 2, 0.5), (0, 0, 1, 1), True),         # crosses, no endpoint inside
    ((1, 1, 2, 2), (0, 0, 1, 1), True),              # endpoint on a corner
    ((0, 2, 2, 0), (0, 0, 1, 1), True),              # touches the corner (1, 1) only
    ((0, 2.1, 2.1, 0), (0, 0, 1, 1), False),         # passes just beyond the corner
    ((-1, 1, 2, 1), (0, 0, 1, 1), True),             # along the top edge
    ((-1, 1.0001, 2, 1.0001), (0, 0, 1, 1), False),  # parallel just above it
    ((-0.5, -1, -0.5, 2), (0, 0, 1, 1), False),      # parallel to the left edge, outside
    ((0, -1, 0, 2), (0, 0, 1, 1), True),             # on the left edge's line, overlapping
    ((0, 1.5, 0, 3), (0, 0, 1, 1), False),           # on that line, beyond the rectangle
    ((1.5, 0.5, 1.5, 0.5), (0, 0, 1, 1), False),     # a point outside
    ((0.5, 0.5, 0.5, 0.5), (0, 0, 1, 1), True),      # a point inside
    ((1, 0.5, 1, 0.5), (0, 0, 1, 1), True),          # a point on an edge
    ((3, 3, 5, 4), (0, 0, 1, 1), False),             # far away
    ((-2, -2, -1, -1), (0, 0, 1, 1), False),         # on the diagonal's line, before it
    ((-2, 0.5, -0.1, 0.5), (0, 0, 1, 1), False),     # stops short of the rectangle
]


@pytest.mark.parametrize("seg,rect,expected", HAND_CASES)
def test_segment_hits_rect_hand_made(seg, rect, expected):
    assert ref.segment_hits_rect(*seg, *rect) is expected
    assert segment_hits_rect(*map(float, seg), *map(float, rect)) is expected
    # the segment reversed is the same set
    assert segment_hits_rect(*map(float, seg[2:] + seg[:2]), *map(float, rect)) is expected


grid = st.integers(-40, 40).map(lambda k: k / 8.0)      # dyadic: the kernel's arithmetic is exact


@st.composite
def grid_rects(draw):
    x0, y0 = draw(grid), draw(grid)
    w = draw(st.integers(1, 30)) / 8.0
    h = draw(st.integers(1, 30)) / 8.0
    return (x0, y0, x0 + w, y0 + h)


@given(grid, grid, grid, grid, grid_rects())
def test_segment_hits_rect_equals_exact_reference_on_a_grid(x0, y0, x1, y1, rect):
    # On dyadic coordinates every difference is exact and every quotient correctly
    # rounded, so touching, corner and collinear cases must come out exactly right.
    assert segment_hits_rect(x0, y0, x1, y1, *rect) == ref.segment_hits_rect(x0, y0, x1, y1, *rect)


coord = st.floats(-3.0, 3.0, allow_nan=False)


@st.composite
def float_rects(draw):
    x0, y0 = draw(coord), draw(coord)
    w, h = draw(st.floats(1e-3, 3.0)), draw(st.floats(1e-3, 3.0))
    return (x0, y0, x0 + w, y0 + h)


@given(coord, coord, coord, coord, float_rects())
def test_segment_hits_rect_equals_exact_reference(x0, y0, x1, y1, rect):
    # Where the answer is not decided by a rounding error (it is the same for the
    # rectangle grown and shrunk by 1e-9), the kernel must give the exact answer.
    rx0, ry0, rx1, ry1 = rect
    m = 1e-9
    grown = ref.segment_hits_rect(x0, y0, x1, y1, rx0 - m, ry0 - m, rx1 + m, ry1 + m)
    shrunk = ref.segment_hits_rect(x0, y0, x1, y1, rx0 + m, ry0 + m, rx1 - m, ry1 - m)
    got = segment_hits_rect(x0, y0, x1, y1, *rect)
    if shrunk:
        assert got
    if not grown:
        assert not got
    if grown == shrunk:
        assert got == ref.segment_hits_rect(x0, y0, x1, y1, *rect)


def test_segment_hits_rect_random_sweep(rng):
    # Many random segments and rectangles, most of them not touching: same verdicts.
    S = rng.uniform(-3, 3, (3000, 4))
    R0 = rng.uniform(-2, 2, (3000, 2))
    R = np.hstack([R0, R0 + rng.uniform(0.05, 1.5, (3000, 2))])
    got = [segment_hits_rect(*s, *r) for s, r in zip(S, R)]
    exp = [ref.segment_hits_rect(*s, *r) for s, r in zip(S, R)]
    assert got == exp
    assert 0.1 < np.mean(got) < 0.9


@given(arm_and_posture(max_joints=5), st.lists(float_rects(), min_size=0, max_size=3))
def test_collides_equals_reference(arg, rects):
    arm, q = arg
    pts = arm.forward(q)
    got = arm.collides(q, [Obstacle(*r) for r in rects])
    exp = ref.arm_collides(pts, rects)
    if got != exp:
        # only a rounding-decided case may differ: then growing/shrinking flips the verdict
        m = 1e-9
        grown = ref.arm_collides(pts, [(a - m, b - m, c + m, d + m) for a, b, c, d in rects])
        shrunk = ref.arm_collides(pts, [(a + m, b + m, c - m, d - m) for a, b, c, d in rects])
        assert grown != shrunk


def test_collides_hand_made():
    arm = PlanarArm([1.0, 1.0], noise=0.0)
    q = [0.0, math.pi / 2]                     # elbow at (1, 0), hand at (1, 1)
    assert not arm.collides(q, [])
    assert arm.collides(q, [Obstacle(0.4, -0.1, 0.6, 0.1)])          # first segment
    assert arm.collides(q, [Obstacle(0.9, 0.4, 1.1, 0.6)])           # second segment
    assert arm.collides(q, [(1.0, 1.0, 2.0, 2.0)])                   # touches the hand
    assert not arm.collides(q, [Obstacle(1.1, 0.2, 1.5, 0.8), Obstacle(-1, 0.5, 0.5, 2)])
    with pytest.raises(SurereachError):
        arm.collides([0.0, 4.0], [Obstacle(0, 0, 1, 1)])


@pytest.mark.parametrize("lengths,limits", [((1.01, 0.42, 0.31), (-2.9, 2.9)), ((1.0, 0.8, 0.6), (-3.0, 3.0)),
                                            ((0.5, 0.9, 0.3), (-1.0, 2.0)), ((1.0, 0.5), (-2.0, 2.0)),
                                            ((0.6, 0.6), (0.5, 3.0))])
def test_the_inner_reach_is_a_tight_lower_bound_of_the_hands_distance(lengths, limits):
    arm = PlanarArm(list(lengths), joint_limits=limits)
    q = np.random.default_rng(0).uniform(*limits, (200_000, len(lengths)))
    q[:, 1:] = np.where(np.random.default_rng(1).random(q[:, 1:].shape) < 0.05, np.array(limits)[
        np.random.default_rng(2).integers(0, 2, q[:, 1:].shape)], q[:, 1:])      # the limits themselves too
    nearest = np.hypot(*arm.hand(q).T).min()
    assert arm.inner_reach <= nearest
    assert arm.inner_reach >= nearest - 0.03 and arm.inner_reach >= max(0.0, 2 * max(lengths) - sum(lengths))


def test_the_inner_reach_beyond_three_joints_and_for_one():
    assert PlanarArm([0.5]).inner_reach == 0.5
    assert PlanarArm([2.0, 0.3, 0.3, 0.3]).inner_reach == pytest.approx(1.1)
    assert PlanarArm([1.0, 1.0, 1.0, 1.0]).inner_reach == 0.0


def test_a_target_in_the_ring_around_the_base_is_refused_as_one_beyond_the_reach(small_model):
    import surereach as sr
    inner = small_model.arm.inner_reach
    assert inner > 0.25
    for target in ([0.0, 0.5 * inner], [0.1, 0.0]):
        with pytest.raises(sr.SurereachError, match="inside the ring around the base the arm cannot reach"):
            small_model.reach([0.3, 0.5, 0.5], target)
    assert small_model.reach([0.3, 0.5, 0.5], [0.0, inner + 0.05]).steps >= 0
