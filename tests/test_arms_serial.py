"""SerialArm (a chain of revolute joints in 3-D) and the MuJoCo reader: forward kinematics
against MuJoCo's own (mj_kinematics), the arm's description, its plant step, its limits and
its collisions, and the one-line errors of both."""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, strategies as st

from surereach import Obstacle, SurereachError
from surereach.arms import SerialArm, arm_from_dict, from_mujoco, pusher
from surereach.arms.mujoco import PUSHER_JOINTS, pusher_path
from surereach.geometry import wrap_angles

mujoco = pytest.importorskip("mujoco")

# A 4-joint URDF arm: rpy origins everywhere, mixed (non-unit) axes, a continuous joint and a
# fixed link (bracket) between j2 and j3; links' centres of mass off their origins.
URDF = """<?xml version="1.0"?>
<robot name="arm4">{mujoco}
  <link name="base_link">
    <inertial><origin xyz="0 0 0.05"/><mass value="2"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link1">
    <inertial><origin xyz="0.02 0 0.1" rpy="0.1 0 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.02" izz="0.03" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link2">
    <inertial><origin xyz="0.15 0.01 0"/><mass value="1"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="bracket">
    <inertial><origin xyz="0.02 0 0"/><mass value="0.2"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link3">
    <inertial><origin xyz="0.1 0 0.02"/><mass value="0.5"/><inertia ixx="0.01" iyy="0.01" izz="0.01" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <link name="link4">
    <inertial><origin xyz="0.05 -0.02 0.01"/><mass value="0.3"/><inertia ixx="0.001" iyy="0.001" izz="0.001" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base_link"/><child link="link1"/>
    <origin xyz="0.1 -0.2 0.3" rpy="0.3 -0.2 0.5"/><axis xyz="0 0 1"/>
    <limit lower="-2.5" upper="2.0" effort="10" velocity="1"/>
  </joint>
  <joint name="j2" type="revolute">
    <parent link="link1"/><child link="link2"/>
    <origin xyz="0 0.05 0.2" rpy="1.2 0.4 -0.7"/><axis xyz="0 1 1"/>
    <limit lower="-1.0" upper="1.5" effort="10" velocity="1"/>
  </joint>
  <joint name="fix" type="fixed">
    <parent link="link2"/><child link="bracket"/>
    <origin xyz="0.3 0 0.02" rpy="-0.6 0.25 0.9"/>
  </joint>
  <joint name="j3" type="continuous">
    <parent link="bracket"/><child link="link3"/>
    <origin xyz="0.05 0.01 0" rpy="0 0.8 0"/><axis xyz="1 0 0"/>
  </joint>
  <joint name="j4" type="revolute">
    <parent link="link3"/><child link="link4"/>
    <origin xyz="0.25 0 0.03" rpy="0.2 0.3 0.4"/><axis xyz="0.3 -0.5 0.8"/>
    <limit lower="-2.0" upper="0.5" effort="10" velocity="1"/>
  </joint>
</robot>
"""
# MuJoCo fuses fixed links into their parents by default; this keeps them as bodies
KEEP_FIXED = '\n  <mujoco><compiler fusestatic="false"/></mujoco>'

# An MJCF chain with what a URDF cannot say: fixed bodies above the first joint, joint
# references (qpos0), joint anchors off the body origin, and a free puck elsewhere.
MJCF = """<mujoco model="chain">
  <compiler angle="radian"/>
  <worldbody>
    <body name="mount" pos="0.2 0.1 0.5" euler="0.3 0.2 -0.1">{mount_joint}
      <geom type="box" size=".05 .05 .05"/>
      <body name="a" pos="0 0 0.1" quat="0.9 0.1 0.2 0.3">
        <joint name="ja" type="hinge" pos="0.01 0.02 0.03" axis="0 0.6 0.8" range="-1 1" ref="0.3"/>{extra_joint}
        <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.02"/>
        <body name="spacer" pos="0.3 0 0" euler="0 0.5 0">
          <geom type="sphere" pos="0.02 0 0" size="0.03"/>
          <body name="b" pos="0.05 0 0">
            <joint name="jb" type="hinge" axis="1 1 0" ref="-0.4"/>
            <geom type="capsule" fromto="0 0 0 0.2 0.05 0" size="0.02"/>
            <body name="c" pos="0.2 0 0.01" euler="0.1 0.2 0.3">
              <joint name="jc" type="hinge" pos="-0.02 0 0" axis="0 0 -1" range="-2 0.5"/>
              <geom type="capsule" fromto="0 0 0 0.15 0 0" size="0.02"/>
              <body name="finger1" pos="0.15 0.02 0"><geom type="sphere" pos="0.03 0 0" size="0.01"/></body>
              <body name="finger2" pos="0.15 -0.02 0"><geom type="sphere" pos="0.03 0 0" size="0.01"/></body>
            </body>
          </body>
        </body>
      </body>
    </body>
    <body name="puck" pos="1 0 0">
      <joint name="px" type="slide" axis="1 0 0"/>
      <geom type="cylinder" size="0.05 0.02"/>
    </body>{branch}
  </worldbody>
</mujoco>
"""
BRANCH = """
    <body name="other" pos="-1 0 0">
      <joint name="jo" type="hinge" axis="0 0 1"/>
      <geom type="sphere" size="0.05"/>
    </body>"""


def write(tmp_path: Path, text: str, name: str) -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def mjcf(tmp_path: Path, **parts) -> Path:
    fields = {"mount_joint": "", "extra_joint": "", "branch": ""} | parts
    return write(tmp_path, MJCF.format(**fields), "chain.xml")


def mujoco_points(path: Path, arm: SerialArm, specs: list[str], q: np.ndarray) -> np.ndarray:
    """MuJoCo's own positions of the point bodies (xpos, or xipos for "body:com") in postures q."""
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[m.joint(name).id] for name in arm.joint_names]
    ids = [(m.body(s.partition(":")[0]).id, s.endswith(":com")) for s in specs]
    out = np.empty((q.shape[0], len(specs), 3))
    for i in range(q.shape[0]):
        d.qpos[adr] = q[i]
        mujoco.mj_kinematics(m, d)
        for k, (b, com) in enumerate(ids):
            out[i, k] = d.xipos[b] if com else d.xpos[b]
    return out


def assert_matches_mujoco(path, arm, specs, n=10_000, seed=0):
    q = arm.random_postures(n, np.random.default_rng(seed))
    np.testing.assert_allclose(arm.forward(q), mujoco_points(path, arm, specs, q), rtol=0, atol=1e-9)


@pytest.fixture(scope="module")
def arm7():
    return pusher()


# -- forward kinematics against MuJoCo's ---------------------------------------------------

def test_pusher_matches_mujoco(arm7):
    assert arm7.joint_names == PUSHER_JOINTS
    assert arm7.point_names == ("shoulder", "elbow", "wrist", "hand")
    assert_matches_mujoco(pusher_path(), arm7, ["r_upper_arm_link", "r_elbow_flex_link", "r_wrist_flex_link",
                                                "tips_arm:com"])


def test_pusher_geometry(arm7):
    """The hand (Pusher's fingertip) is 0.1 m beyond the wrist; the base is the shoulder's pan
    joint; the defaults are the planar arm's."""
    pts = arm7.forward(arm7.random_postures(500, np.random.default_rng(1)))
    np.testing.assert_allclose(np.linalg.norm(pts[:, 3] - pts[:, 2], axis=1), 0.1, atol=1e-12)
    np.testing.assert_allclose(arm7.base, [0.0, -0.6, 0.0])
    assert arm7.max_step.tolist() == [0.089] * 7 and arm7.noise == 0.008 and arm7.dim == 3
    assert not arm7.continuous.any()


@pytest.mark.parametrize("keep_fixed", [False, True], ids=["fused", "fixed-body"])
def test_urdf_matches_mujoco(tmp_path, keep_fixed):
    path = write(tmp_path, URDF.format(mujoco=KEEP_FIXED if keep_fixed else ""), "arm.urdf")
    specs = ["link2", "link3", "link3:com", "link4:com"]
    arm = from_mujoco(path, points=specs)
    assert arm.joint_names == ("j1", "j2", "j3", "j4")
    assert arm.continuous.tolist() == [False, False, True, False]
    assert arm.joint_limits[3].tolist() == [-2.0, 0.5]
    assert arm.point_names == ("link2", "link3", "link3:com", "hand")
    assert_matches_mujoco(path, arm, specs)
    if keep_fixed:   # a point on the fixed link moves with j2
        arm = from_mujoco(path, points={"bracket": "bracket:com", "hand": "link4"})
        assert arm.point_joint.tolist() == [1, 3]
        assert_matches_mujoco(path, arm, ["bracket:com", "link4"], n=2_000)


def test_urdf_default_points(tmp_path):
    path = write(tmp_path, URDF.format(mujoco=""), "arm.urdf")
    arm = from_mujoco(path)
    assert arm.point_names == ("link2", "link3", "link4", "hand")
    assert_matches_mujoco(path, arm, ["link2", "link3", "link4", "link4:com"], n=2_000)


def test_mjcf_references_and_anchors_match_mujoco(tmp_path):
    """Joint references (MuJoCo turns by qpos - qpos0), anchors off the body origins, fixed
    bodies above and between the joints: our angles are MuJoCo's qpos."""
    path = mjcf(tmp_path)
    arm = from_mujoco(path, points={"a": "a", "finger": "finger1", "hand": "finger2:com"})
    assert arm.continuous.tolist() == [False, True, False]
    assert_matches_mujoco(path, arm, ["a", "finger1", "finger2:com"])
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    mujoco.mj_kinematics(m, d)
    np.testing.assert_allclose(arm.base, d.xanchor[m.joint("ja").id], atol=1e-12)
    # c has two children: the default hand is c's centre of mass; b's origin coincides with no other point
    arm = from_mujoco(path)
    assert arm.point_names == ("b", "c", "hand")
    assert_matches_mujoco(path, arm, ["b", "c", "c:com"], n=2_000)


def test_default_points_skip_coinciding_bodies():
    """Pusher's roll joints' bodies sit where the previous joints' do: one point each."""
    arm = from_mujoco(pusher_path())
    assert arm.joint_names == PUSHER_JOINTS   # the object's and goal's slides are not hinges
    assert arm.point_names == ("r_shoulder_lift_link", "r_elbow_flex_link", "r_wrist_flex_link", "hand")
    assert_matches_mujoco(pusher_path(), arm, ["r_shoulder_lift_link", "r_elbow_flex_link", "r_wrist_flex_link",
                                               "tips_arm:com"], n=1_000)


def test_the_kinematics_check_has_teeth(arm7):
    """The comparison with MuJoCo notices one flipped axis."""
    d = arm7.to_dict()
    d["axes"][3] = (-arm7.axes[3]).tolist()
    with pytest.raises(AssertionError):
        assert_matches_mujoco(pusher_path(), SerialArm.from_dict(d), ["r_upper_arm_link", "r_elbow_flex_link",
                                                                      "r_wrist_flex_link", "tips_arm:com"], n=200)


# -- the arm's description -----------------------------------------------------------------

def chain_reference(arm: SerialArm, q: np.ndarray) -> np.ndarray:
    """The chain convention in plain NumPy (Rodrigues), one posture: points (n_points, 3)."""
    R, x, frames = np.eye(3), np.zeros(3), []
    for j in range(arm.n_joints):
        a = arm.axes[j]
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        x = x + R @ arm.frame_pos[j]
        R = R @ arm.frame_rot[j] @ (np.eye(3) + math.sin(q[j]) * K + (1 - math.cos(q[j])) * K @ K)
        frames.append((x, R))
    return np.array([frames[j][0] + frames[j][1] @ o for j, o in zip(arm.point_joint, arm.point_offset)])


def rotation(quat) -> np.ndarray:
    w, x, y, z = np.asarray(quat) / np.linalg.norm(quat)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


coord = st.floats(-1.0, 1.0, allow_nan=False)
vec = st.tuples(coord, coord, coord)
quat = st.tuples(coord, coord, coord, coord).filter(lambda v: np.linalg.norm(v) > 0.1)
axis = vec.filter(lambda v: np.linalg.norm(v) > 0.1)


@st.composite
def serial_arms(draw):
    n = draw(st.integers(1, 6))
    limits = []
    for _ in range(n):
        if draw(st.booleans()) and draw(st.booleans()):
            limits.append(None)
        else:
            lo = draw(st.floats(-3.0, 2.9))
            limits.append((lo, draw(st.floats(lo + 0.05, 3.1))))
    joints = sorted(draw(st.lists(st.integers(0, n - 1), min_size=1, max_size=5)))
    return SerialArm([draw(vec) for _ in range(n)], [rotation(draw(quat)) for _ in range(n)],
                     [draw(axis) for _ in range(n)], limits, [(j, draw(vec)) for j in joints],
                     max_step=draw(st.floats(0.01, 0.5)), noise=draw(st.floats(0.0, 0.1)))


@given(serial_arms(), st.integers(0, 2 ** 32 - 1))
def test_forward_follows_the_chain_convention(arm, seed):
    q = arm.random_postures(20, np.random.default_rng(seed))
    pts = arm.forward(q)
    for i in range(q.shape[0]):
        np.testing.assert_allclose(pts[i], chain_reference(arm, q[i]), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(arm.hand(q), pts[:, -1])


@given(serial_arms(), st.integers(0, 2 ** 32 - 1))
def test_reach_bounds_the_hand(arm, seed):
    q = arm.random_postures(500, np.random.default_rng(seed))
    assert np.linalg.norm(arm.hand(q) - arm.base, axis=1).max() <= arm.reach + 1e-12


def test_reach_bounds_pusher_and_urdf(tmp_path, arm7):
    urdf = from_mujoco(write(tmp_path, URDF.format(mujoco=""), "arm.urdf"), points=["link2", "link4:com"])
    for arm in (arm7, urdf):
        q = arm.random_postures(20_000, np.random.default_rng(2))
        far = np.linalg.norm(arm.hand(q) - arm.base, axis=1).max()
        assert far <= arm.reach and far > 0.8 * arm.reach   # a bound, and not a loose one
    assert arm7.reach == pytest.approx(0.1 + 0.4 + 0.321 + 0.1)


@given(serial_arms())
def test_round_trip(arm):
    d = json.loads(json.dumps(arm.to_dict(), allow_nan=False))   # plain JSON: no inf
    again = SerialArm.from_dict(d)
    assert again == arm and hash(again) == hash(arm) and again.to_dict() == arm.to_dict()
    assert again.continuous.tolist() == arm.continuous.tolist()
    assert d["kind"] == "serial" and SerialArm.kind == "serial"


def test_round_trip_pusher_and_equality(arm7):
    d = arm7.to_dict()
    assert set(d) == {"kind", "frame_pos", "frame_rot", "axes", "joint_limits", "points", "point_names",
                      "max_step", "noise", "joint_names", "base"}
    assert SerialArm.from_dict(json.loads(json.dumps(d))) == arm7 == pusher() == arm_from_dict(d)
    assert pusher(noise=0.01) != arm7 and arm7 != 3
    assert repr(arm7).startswith("SerialArm(joints=['r_shoulder_pan_joint'") and "'hand'" in repr(arm7)
    for a in (arm7.frame_pos, arm7.frame_rot, arm7.axes, arm7.joint_limits, arm7.max_step, arm7.point_offset):
        with pytest.raises(ValueError):
            a[0] = 1.0


def test_axes_are_normalised_and_names_default():
    arm = SerialArm([[0, 0, 0], [1, 0, 0]], [np.eye(3)] * 2, [[0, 0, 2], [0, 3, 4]], [(-1, 1), (None, None)],
                    [(1, [0.5, 0, 0])])
    np.testing.assert_allclose(arm.axes, [[0, 0, 1], [0, 0.6, 0.8]])
    assert arm.point_names == ("hand",) and arm.joint_names == ("joint1", "joint2")
    assert arm.continuous.tolist() == [False, True] and arm.joint_limits[1].tolist() == [-math.inf, math.inf]
    assert arm.to_dict()["joint_limits"] == [[-1.0, 1.0], None] and arm.reach == pytest.approx(1.5)
    moved = SerialArm.from_dict(arm.to_dict() | {"base": [0.0, 0.0, -0.5]})   # the bound counts the base's offset
    assert moved.reach == pytest.approx(2.0) and moved != arm


# -- the plant -------------------------------------------------------------------------------

@given(serial_arms(), st.integers(0, 2 ** 32 - 1))
def test_step_keeps_limits_and_max_step(arm, seed):
    rng = np.random.default_rng(seed)
    lim = arm.joint_limits
    for q in arm.random_postures(10, rng):
        cmd = rng.normal(0.0, 1.0, arm.n_joints)
        for noise_rng in (None, rng):
            q2 = arm.step(q, cmd, noise_rng)
            assert np.all(q2 >= lim[:, 0]) and np.all(q2 <= lim[:, 1])
            moved = np.where(arm.continuous, wrap_angles(q2 - q), q2 - q)
            assert np.all(np.abs(moved) <= arm.max_step + 1e-12)
        # a continuous joint moves by the clipped command, never clipped to a range, and stays in [-pi, pi)
        free = arm.step(q, cmd)
        c = arm.continuous
        np.testing.assert_allclose(free[c], wrap_angles(q[c] + np.clip(cmd, -arm.max_step, arm.max_step)[c]),
                                   atol=1e-12)
        assert np.all(free[c] >= -np.pi) and np.all(free[c] < np.pi)


@given(serial_arms(), st.integers(0, 2 ** 32 - 1))
def test_random_postures_within_limits(arm, seed):
    q = arm.random_postures(300, np.random.default_rng(seed))
    assert q.shape == (300, arm.n_joints)
    c = arm.continuous
    lo = np.where(c, -math.pi, arm.joint_limits[:, 0])
    hi = np.where(c, math.pi, arm.joint_limits[:, 1])
    assert np.all(q >= lo) and np.all(q <= hi)
    arm.check_postures(q)
    if c.any():   # any finite angle of a continuous joint is a posture
        far = q[0].copy()
        far[c] = 100.0
        arm.check_postures(far)


# -- collisions ------------------------------------------------------------------------------

def box_distance(p: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Distance of points p (..., 3) from the box [lo, hi] (0 inside)."""
    return np.linalg.norm(np.maximum(np.maximum(lo - p, 0.0), p - hi), axis=-1)


def test_collides_agrees_with_dense_sampling(arm7):
    """Dense samples along the segments (base, shoulder, ..., hand): a sample inside the box
    is a hit; every sample farther than the spacing from it is a miss (a segment meeting the
    box has a sample within half the spacing); cases in between are not decided here."""
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, 1.0, 2001)[:, None]
    hits = misses = 0
    for q in arm7.random_postures(400, rng):
        pts = np.vstack([arm7.base, arm7.forward(q)])
        samples = np.concatenate([a + t * (b - a) for a, b in zip(pts[:-1], pts[1:])])
        spacing = max(np.linalg.norm(b - a) for a, b in zip(pts[:-1], pts[1:])) / 2000
        for _ in range(5):
            centre = samples[rng.integers(samples.shape[0])] + rng.uniform(-0.3, 0.3, 3)   # near the arm
            half = rng.uniform(0.02, 0.3, 3)
            lo, hi = centre - half, centre + half
            d = box_distance(samples, lo, hi)
            got = arm7.collides(q, [Obstacle.box(lo, hi)])
            if (d == 0.0).any():
                assert got
                hits += 1
            elif d.min() > spacing:
                assert not got
                misses += 1
    assert hits > 100 and misses > 100


# -- one-line errors ---------------------------------------------------------------------------

def one_line(exc_info) -> str:
    msg = str(exc_info.value)
    assert "\n" not in msg and msg
    return msg


def test_without_mujoco(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)   # import mujoco then raises ImportError
    for read in (pusher, lambda: from_mujoco(pusher_path())):
        with pytest.raises(SurereachError, match=r"needs the mujoco package: pip install 'surereach\[mujoco\]'") as e:
            read()
        one_line(e)


def test_missing_file(tmp_path):
    with pytest.raises(SurereachError, match="does not exist") as e:
        from_mujoco(tmp_path / "nope.xml")
    assert "nope.xml" in one_line(e)


@pytest.mark.parametrize("text, message", [
    ("<mujoco><worldbody><body><geom size='.1'/></body></worldbody>", "XML parse error .* Line number=1"),
    ("<mujoco><worldbody><body><joint type='hinge' axis='0 0 0'/><geom size='.1'/></body></worldbody></mujoco>",
     "axis too small in joint$"),
], ids=["unclosed", "compile"])
def test_model_errors(tmp_path, text, message):
    with pytest.raises(SurereachError, match="MuJoCo cannot read .*broken.xml.*: " + message) as e:
        from_mujoco(write(tmp_path, text, "broken.xml"))
    one_line(e)


def test_unknown_joint_lists_hinges():
    with pytest.raises(SurereachError, match="no joint 'r_elbow'") as e:
        from_mujoco(pusher_path(), joints=["r_shoulder_pan_joint", "r_elbow"])
    assert all(name in one_line(e) for name in PUSHER_JOINTS) and "obj_slidex" not in str(e.value)


def test_slide_joint_refused():
    with pytest.raises(SurereachError, match=r"'obj_slidex' .* is a prismatic \(slide\) joint, not a hinge: .*locked=") as e:
        from_mujoco(pusher_path(), joints=["obj_slidex"])
    one_line(e)


def test_unknown_body_in_points():
    with pytest.raises(SurereachError, match="no body 'tip'") as e:
        from_mujoco(pusher_path(), PUSHER_JOINTS, ["r_elbow_flex_link", "tip"])
    assert "tips_arm" in one_line(e)
    with pytest.raises(SurereachError, match=r"a point is a body name, 'body:com' or \(body, \(x, y, z\)\)") as e:
        from_mujoco(pusher_path(), PUSHER_JOINTS, ["tips_arm:centre"])
    one_line(e)


def test_points_dict_must_end_in_hand():
    with pytest.raises(SurereachError, match="last name of points must be 'hand'") as e:
        from_mujoco(pusher_path(), PUSHER_JOINTS, {"hand": "tips_arm:com", "elbow": "r_elbow_flex_link"})
    one_line(e)


def test_hand_must_be_last():
    with pytest.raises(SurereachError, match="the hand must be the last point") as e:
        from_mujoco(pusher_path(), PUSHER_JOINTS, {"wrist": "r_wrist_flex_link", "hand": "r_elbow_flex_link"})
    one_line(e)


def test_point_above_the_chain_refused(tmp_path):
    with pytest.raises(SurereachError, match="'mount' is not below the first joint 'ja', so it never moves") as e:
        from_mujoco(mjcf(tmp_path), points=["mount", "c"])
    one_line(e)


def test_non_chain_joints(tmp_path):
    with pytest.raises(SurereachError, match="do not form one chain") as e:
        from_mujoco(pusher_path(), joints=["r_elbow_flex_joint", "r_shoulder_pan_joint"])
    one_line(e)
    with pytest.raises(SurereachError, match="pass joints=") as e:   # every hinge: two branches
        from_mujoco(mjcf(tmp_path, branch=BRANCH))
    assert "jo" in one_line(e)
    arm = from_mujoco(mjcf(tmp_path, branch=BRANCH), joints=["ja", "jb", "jc"])
    assert arm.n_joints == 3


def test_two_joints_on_one_body(tmp_path):
    path = mjcf(tmp_path, extra_joint='\n        <joint name="jx" type="hinge" axis="1 0 0"/>')
    with pytest.raises(SurereachError, match="not supported yet") as e:
        from_mujoco(path, joints=["ja", "jx", "jb"])
    one_line(e)
    with pytest.raises(SurereachError, match="'jx' .* is not in the chain") as e:
        from_mujoco(path, joints=["ja", "jb"])
    one_line(e)


def test_other_joint_above_the_chain_refused(tmp_path):
    path = mjcf(tmp_path, mount_joint='\n      <joint name="lift" type="slide" axis="0 0 1"/>')
    with pytest.raises(SurereachError, match="'lift' .* is not in the chain") as e:
        from_mujoco(path)
    one_line(e)


PLAIN = dict(frame_pos=[[0, 0, 0], [1, 0, 0]], frame_rot=[np.eye(3), np.eye(3)], axes=[[0, 0, 1], [0, 1, 0]],
             joint_limits=[(-1, 1), (-2, 2)], points=[(0, [1, 0, 0]), (1, [0.5, 0, 0])])


@pytest.mark.parametrize("change, message", [
    ({"frame_rot": [np.diag([1.0, 1.0, -1.0]), np.eye(3)]}, r"frame_rot\[0\] must be a rotation"),
    ({"frame_rot": [np.eye(3), np.eye(3) * 1.001]}, r"frame_rot\[1\] must be a rotation"),
    ({"frame_rot": [np.eye(3)]}, "frame_rot must have shape"),
    ({"axes": [[0, 0, 0], [0, 1, 0]]}, r"axes\[0\] must be a nonzero vector"),
    ({"joint_limits": [(1, -1), (-2, 2)]}, "low < high"),
    ({"joint_limits": [(-math.inf, 1), (-2, 2)]}, "continuous"),
    ({"joint_limits": [(-1, 1)]}, r"joint_limits must have shape \(2, 2\)"),
    ({"points": [(1, [0, 0, 0]), (0, [1, 0, 0])]}, "sorted by joint index"),
    ({"points": [(2, [0, 0, 0])]}, "joint must be an index 0 to 1"),
    ({"points": []}, "at least the hand"),
    ({"point_names": ["hand", "elbow"]}, "last of point_names must be 'hand'"),
    ({"point_names": ["hand", "hand"]}, "unique"),
    ({"joint_names": ["a"]}, "joint_names must be 2"),
    ({"max_step": -0.1}, "max_step must be a positive number"),
    ({"noise": -1.0}, "noise must be a non-negative number"),
    ({"base": [0, 0]}, "base must have shape"),
])
def test_serial_arm_refuses(change, message):
    with pytest.raises(SurereachError, match=message) as e:
        SerialArm(**(PLAIN | change))
    one_line(e)


def test_from_dict_refuses_bad_dicts(arm7):
    d = arm7.to_dict()
    for bad, message in [(3, "described by a dict"), (d | {"kind": "planar"}, "kind 'planar'"),
                         ({k: v for k, v in d.items() if k != "axes"}, "lacks axes"),
                         (d | {"noise": "x"}, "noise must be numbers")]:
        with pytest.raises(SurereachError, match=message) as e:
            SerialArm.from_dict(bad)
        one_line(e)
