"""The arm seam's kernels (surereach.arms.kinematics): serial chains, boxes in 3-D, obstacles."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

import reference as ref
from surereach import Obstacle, PlanarArm, SurereachError
from surereach.arms import obstacles_array
from surereach.arms.kinematics import (SERIAL, arm_hits, arm_points, arm_points_many, chain_points, forward_one,
                                       make_spec, segment_hits_box)


# -- a NumPy twin of the serial chain ---------------------------------------------------------

def rotation(axis, angle):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


def twin_chain(q, frame_pos, frame_rot, axes, point_joint, point_offset):
    """Homogeneous 4 x 4 transforms composed with NumPy, base to hand."""
    T = np.eye(4)
    frames = []
    for j in range(len(q)):
        F = np.eye(4)
        F[:3, :3], F[:3, 3] = frame_rot[j], frame_pos[j]
        G = np.eye(4)
        G[:3, :3] = rotation(axes[j], q[j])
        T = T @ F @ G
        frames.append(T)
    return np.array([frames[k][:3, :3] @ o + frames[k][:3, 3] for k, o in zip(point_joint, point_offset)])


def random_chain(rng, n, n_points):
    frame_pos = rng.normal(0, 0.4, (n, 3))
    frame_rot = np.array([rotation(rng.normal(size=3), rng.uniform(-np.pi, np.pi)) for _ in range(n)])
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    point_joint = np.sort(rng.integers(0, n, n_points))
    point_joint[-1] = n - 1
    point_offset = rng.normal(0, 0.3, (n_points, 3))
    return frame_pos, frame_rot, axes, point_joint, point_offset


def serial_spec(frame_pos, frame_rot, axes, point_joint, point_offset):
    n = len(axes)
    return make_spec(SERIAL, lo=np.full(n, -np.inf), hi=np.full(n, np.inf), max_step=np.full(n, 0.1),
                     base=frame_pos[0], frame_pos=frame_pos, frame_rot=frame_rot, axes=axes, point_joint=point_joint,
                     point_offset=point_offset)


@pytest.mark.parametrize("n,n_points", [(1, 1), (3, 2), (7, 4), (5, 7)])
def test_chain_points_equals_its_numpy_twin(n, n_points):
    rng = np.random.default_rng(n * 10 + n_points)
    chain = random_chain(rng, n, n_points)
    spec = serial_spec(*chain)
    q = rng.uniform(-np.pi, np.pi, (50, n))
    out = np.empty((50, n_points, 3))
    arm_points_many(q, spec, out)
    for i in range(50):
        assert np.allclose(out[i], twin_chain(q[i], *chain), atol=1e-12, rtol=0)
        one = np.empty((n_points, 3))
        chain_points(q[i], spec, one)
        assert np.array_equal(one, out[i])


def test_chain_points_turns_about_the_axis_through_the_joint_centre():
    # one joint at (1, 0, 0) turning about z: a point 1 along x of it circles that centre
    spec = serial_spec(np.array([[1.0, 0, 0]]), np.eye(3)[None], np.array([[0, 0, 1.0]]), np.array([0]),
                       np.array([[1.0, 0, 0]]))
    out = np.empty((1, 3))
    chain_points(np.array([np.pi / 2]), spec, out)
    assert np.allclose(out[0], [1.0, 1.0, 0.0], atol=1e-15)


def test_arm_points_of_a_planar_arm_is_its_planar_kinematics_bit_for_bit():
    arm = PlanarArm([0.7, 0.5, 0.3, 0.2])
    q = arm.random_postures(100, np.random.default_rng(0))
    a, b = np.empty((4, 2)), np.empty((4, 2))
    for x in q:
        arm_points(x, arm.spec(), a)
        forward_one(x, arm.lengths, b)
        assert np.array_equal(a, b)
    assert np.array_equal(arm.forward(q)[:, -1], arm.hand(q))


# -- segments against boxes ---------------------------------------------------------------------

exact_segment_hits_box = ref.exact_segment_hits_box


grid = st.integers(-24, 24).map(lambda k: k / 8.0)     # dyadic: differences exact, quotients well apart
point3 = st.tuples(grid, grid, grid)


@st.composite
def boxes3(draw):
    lo = draw(point3)
    size = draw(st.tuples(*(st.integers(1, 16).map(lambda k: k / 8.0),) * 3))
    return lo, tuple(a + s for a, s in zip(lo, size))


@given(point3, point3, boxes3())
def test_segment_hits_box_equals_an_exact_reference_in_3d(p0, p1, box):
    lo, hi = box
    got = segment_hits_box(np.array(p0), np.array(p1), np.array(lo + hi))
    assert got == exact_segment_hits_box(p0, p1, lo, hi)
    assert segment_hits_box(np.array(p1), np.array(p0), np.array(lo + hi)) == got     # the same set reversed


def test_arm_hits_starts_at_the_base():
    box = np.array([[0.9, 0.9, 0.9, 1.1, 1.1, 1.1]])
    points = np.array([[3.0, 3.0, 3.0]])
    assert not arm_hits(points, np.array([2.0, 2.0, 2.0]), box)       # base (2,2,2) -> (3,3,3) misses
    assert arm_hits(points, np.zeros(3), box)                           # from the origin it passes (1,1,1)


# -- obstacles ----------------------------------------------------------------------------------

def test_obstacles_are_rectangles_or_boxes_as_the_arm_moves():
    box = Obstacle.box((0, 0, 0), (1, 2, 3))
    assert box.dim == 3 and box.lo == (0.0, 0.0, 0.0) and box.hi == (1.0, 2.0, 3.0)
    assert np.array_equal(obstacles_array([box], 3), [[0, 0, 0, 1, 2, 3]])
    assert np.array_equal(obstacles_array([(0, 0, 0, 1, 1, 1)], 3), [[0, 0, 0, 1, 1, 1]])
    rect = Obstacle(0, 0, 1, 1)
    assert rect == Obstacle.box((0, 0), (1, 1)) and hash(rect) == hash(Obstacle(0.0, 0.0, 1.0, 1.0))
    with pytest.raises(SurereachError, match="is a rectangle, but the arm moves in 3-D"):
        obstacles_array([rect], 3)
    with pytest.raises(SurereachError, match="is a box in 3-D, but the arm moves in 2-D"):
        obstacles_array([box], 2)
    with pytest.raises(SurereachError, match="degenerate"):
        Obstacle.box((0, 0, 1), (1, 1, 1))
    with pytest.raises(SurereachError, match="X0 Y0 X1 Y1 .* or X0 Y0 Z0 X1 Y1 Z1"):
        Obstacle(0, 0, 1)
    with pytest.raises(SurereachError, match="has 4 numbers, not 6"):
        obstacles_array([(0, 0, 1, 1)], 3)
    with pytest.raises(AttributeError):
        rect.lo = (2.0, 2.0)
