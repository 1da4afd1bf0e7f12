"""Robot files as they are shipped (surereach.arms.robot_files, from_mujoco's robot options):
package:// meshes resolved or dropped, fixed links kept as points, tool offsets, names with
colons, joints outside the chain locked; each judged by MuJoCo's own kinematics of the file."""

from __future__ import annotations

import struct
from pathlib import Path

import numpy as np
import pytest

import surereach as sr
from surereach.arms import from_mujoco

mujoco = pytest.importorskip("mujoco")
from surereach.arms.robot_files import package_roots, prepare_urdf, resolve_uri  # noqa: E402

def _stl() -> bytes:
    """A small tetrahedron as a binary STL (the form MuJoCo reads)."""
    v = [(0, 0, 0), (0.05, 0, 0), (0, 0.05, 0), (0, 0, 0.05)]
    faces = [(0, 2, 1), (0, 1, 3), (0, 3, 2), (1, 2, 3)]
    out = b"\0" * 80 + struct.pack("<I", len(faces))
    for f in faces:
        out += struct.pack("<3f", 0, 0, 0) + b"".join(struct.pack("<3f", *v[k]) for k in f) + b"\0\0"
    return out


# A 3-joint arm as a vendor ships it: meshes named package://, one COLLADA file MuJoCo cannot
# read, one missing, fixed links (a flange and a tool frame with a colon in its name) and a
# prismatic gripper finger.
URDF = """<?xml version="1.0"?>
<robot name="shipped">
  <link name="base">
    <visual><geometry><mesh filename="package://shipped_description/meshes/base.dae"/></geometry></visual>
    <collision><geometry><mesh filename="package://shipped_description/meshes/base.stl"/></geometry></collision>
    <inertial><mass value="1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="upper">
    <collision><geometry><mesh filename="package://shipped_description/meshes/upper.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.2"/><mass value="1"/><inertia ixx="0.01" ixy="0.02" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="fore">
    <collision><geometry><mesh filename="package://shipped_description/meshes/gone.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.15"/><mass value="0.5"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>
  </link>
  <link name="wrist">
    <collision><geometry><mesh filename="../meshes/upper.stl"/></geometry></collision>
    <inertial><origin xyz="0 0 0.02"/><mass value="0.2"/><inertia ixx="0.001" ixy="0" ixz="0" iyy="0.001" iyz="0" izz="0.001"/></inertial>
  </link>
  <link name="flange"><inertial><mass value="0"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial></link>
  <link name="robot0:tool"/>
  <link name="finger"><inertial><mass value="0.05"/><inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.0001" iyz="0" izz="0.0001"/></inertial></link>
  <joint name="shoulder" type="revolute"><parent link="base"/><child link="upper"/>
    <origin xyz="0 0 0.1"/><axis xyz="0 0 1"/><limit lower="-2.5" upper="2.5" effort="1" velocity="1"/></joint>
  <joint name="elbow" type="revolute"><parent link="upper"/><child link="fore"/>
    <origin xyz="0 0 0.4" rpy="0.3 0 0"/><axis xyz="0 1 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="wrist_joint" type="revolute"><parent link="fore"/><child link="wrist"/>
    <origin xyz="0 0.05 0.3"/><axis xyz="1 0 0"/><limit lower="-2" upper="2" effort="1" velocity="1"/></joint>
  <joint name="flange_joint" type="fixed"><parent link="wrist"/><child link="flange"/><origin xyz="0 0 0.08" rpy="0 0.5 0"/></joint>
  <joint name="tool_joint" type="fixed"><parent link="flange"/><child link="robot0:tool"/><origin xyz="0.01 0 0.1"/></joint>
  <joint name="finger_joint" type="prismatic"><parent link="flange"/><child link="finger"/>
    <axis xyz="0 1 0"/><limit lower="0" upper="0.04" effort="1" velocity="1"/></joint>
</robot>
"""

# An MJCF arm under a mobile base (two slides and a turn) and a torso lift, names with colons,
# a head beside the arm (as Gymnasium-robotics' Fetch).
MJCF = """<mujoco>
  <compiler angle="radian"/>
  <worldbody>
    <body name="robot0:base" pos="0.5 0 0" euler="0 0.3 0.4">
      <joint name="robot0:slide0" type="slide" axis="1 0 0" ref="0.1"/>
      <joint name="robot0:slide1" type="slide" axis="0 1 0"/>
      <joint name="robot0:turn" type="hinge" axis="0 0 1" pos="0.1 0 0" ref="0.2"/>
      <geom type="box" size="0.2 0.2 0.1"/>
      <body name="robot0:torso" pos="0.1 0 0.3" euler="0.2 0 0">
        <joint name="robot0:torso_lift" type="slide" axis="0 0 1" range="0 0.4"/>
        <geom type="box" size="0.1 0.1 0.1"/>
        <body name="robot0:head" pos="0 0 0.3">
          <joint name="robot0:head_pan" type="hinge" axis="0 0 1"/>
          <geom type="sphere" size="0.05"/>
        </body>
        <body name="robot0:shoulder_link" pos="0.2 0 0.1">
          <joint name="robot0:shoulder_pan" type="hinge" axis="0 0 1" range="-1.6 1.6"/>
          <geom type="capsule" fromto="0 0 0 0.3 0 0" size="0.03"/>
          <body name="robot0:elbow_flex_link" pos="0.3 0 0">
            <joint name="robot0:elbow_flex" type="hinge" axis="0 1 0" range="-2.2 2.2"/>
            <geom type="capsule" fromto="0 0 0 0.25 0 0" size="0.03"/>
            <body name="robot0:gripper_link" pos="0.25 0 0">
              <geom type="sphere" size="0.02" mass="0.1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _shipped(tmp_path: Path) -> Path:
    """The URDF in a package layout: <share>/shipped_description/{urdf,meshes}."""
    pkg = tmp_path / "share" / "shipped_description"
    (pkg / "urdf").mkdir(parents=True)
    (pkg / "meshes").mkdir()
    for name in ("base.stl", "upper.stl"):
        (pkg / "meshes" / name).write_bytes(_stl())
    (pkg / "meshes" / "base.dae").write_text("<COLLADA/>")
    path = pkg / "urdf" / "arm.urdf"
    path.write_text(URDF)
    return path


def _mujoco_points(m, arm, joints, bodies, q, held=None, offset=None):
    """The bodies' origins by MuJoCo's own kinematics at posture q (locked joints at `held`)."""
    d = mujoco.MjData(m)
    for name, value in (held or {}).items():
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = value
    for name, v in zip(joints, q):
        d.qpos[m.jnt_qposadr[m.joint(name).id]] = v
    mujoco.mj_kinematics(m, d)
    out = np.array([d.xpos[m.body(b).id] for b in bodies])
    if offset is not None:
        out[-1] += d.xmat[m.body(bodies[-1]).id].reshape(3, 3) @ offset
    return out


def test_a_shipped_urdf_opens_with_its_fixed_links_as_points_as_mujoco_computes_them(tmp_path):
    path = _shipped(tmp_path)
    arm = from_mujoco(path, points={"elbow": "fore", "flange": "flange", "hand": "robot0:tool"})
    assert arm.joint_names == ("shoulder", "elbow", "wrist_joint")        # the prismatic finger is not a hinge
    m = mujoco.MjModel.from_xml_string(prepare_urdf(path))
    rng = np.random.default_rng(0)
    for q in arm.random_postures(50, rng):
        expected = _mujoco_points(m, arm, arm.joint_names, ["fore", "flange", "robot0:tool"], q)
        np.testing.assert_allclose(arm.forward(q), expected, rtol=0, atol=1e-12)
    assert arm.noise == sr.arms.base.DEFAULT_NOISE and arm.max_step[0] == sr.arms.base.DEFAULT_MAX_STEP


def test_a_tool_offset_moves_the_hand_in_its_bodys_frame(tmp_path):
    path = _shipped(tmp_path)
    offset = np.array([0.0, 0.02, 0.1])
    arm = from_mujoco(path, points=["fore", "flange"], tool=offset)
    plain = from_mujoco(path, points=["fore", "flange"])
    m = mujoco.MjModel.from_xml_string(prepare_urdf(path))
    for q in arm.random_postures(20, np.random.default_rng(1)):
        expected = _mujoco_points(m, arm, arm.joint_names, ["fore", "flange"], q, offset=offset)
        np.testing.assert_allclose(arm.forward(q), expected, atol=1e-12)
        assert abs(np.linalg.norm(arm.hand(q) - plain.hand(q)) - np.linalg.norm(offset)) < 1e-12
    pair = from_mujoco(path, points=["fore", ("flange", offset)])          # the same, as a point's offset
    np.testing.assert_allclose(pair.forward(np.zeros(3)), arm.forward(np.zeros(3)), atol=1e-15)


def test_packages_are_found_in_the_given_folders_the_ros_path_and_the_files_ancestors(tmp_path, monkeypatch):
    path = _shipped(tmp_path)
    share = tmp_path / "share"
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    assert package_roots("shipped_description", path) == [share / "shipped_description"]
    other = tmp_path / "elsewhere" / "shipped_description"
    other.mkdir(parents=True)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "elsewhere"))
    given = tmp_path / "given"
    (given / "shipped_description").mkdir(parents=True)
    assert package_roots("shipped_description", path, [given]) == [given / "shipped_description", other,
                                                                    share / "shipped_description"]
    # a file is taken from the first folder that holds it
    assert resolve_uri("package://shipped_description/meshes/base.stl", path, [given]) == \
        (share / "shipped_description" / "meshes" / "base.stl").resolve()
    assert resolve_uri("package://shipped_description/meshes/gone.stl", path) is None
    assert resolve_uri("../meshes/upper.stl", path) == (share / "shipped_description" / "meshes" / "upper.stl").resolve()


def test_readable_meshes_are_kept_the_others_dropped_and_none_on_request(tmp_path):
    path = _shipped(tmp_path)

    def meshes(text):
        m = mujoco.MjModel.from_xml_string(text)
        return m.nmesh, m.ngeom
    kept, dropped = meshes(prepare_urdf(path)), meshes(prepare_urdf(path, meshes=False))
    assert kept == (2, 3) and dropped == (0, 0)       # base.stl, upper.stl (twice); not .dae, not gone.stl
    a, b = from_mujoco(path, meshes=False), from_mujoco(path)
    assert a == b                                      # the kinematics do not read geometry


def test_a_chain_under_slides_and_a_turn_reads_with_them_locked_and_colons_in_names(tmp_path):
    path = tmp_path / "fetch.xml"
    path.write_text(MJCF)
    held = {"robot0:slide0": 0.3, "robot0:slide1": -0.2, "robot0:turn": 0.7, "robot0:torso_lift": 0.25}
    joints = ["robot0:shoulder_pan", "robot0:elbow_flex"]
    arm = from_mujoco(path, joints, ["robot0:elbow_flex_link", "robot0:gripper_link"], locked=held)
    m = mujoco.MjModel.from_xml_path(str(path))
    for q in arm.random_postures(30, np.random.default_rng(2)):
        expected = _mujoco_points(m, arm, joints, ["robot0:elbow_flex_link", "robot0:gripper_link"], q, held)
        np.testing.assert_allclose(arm.forward(q), expected, atol=1e-12)
    com = from_mujoco(path, joints, ["robot0:elbow_flex_link", "robot0:gripper_link:com"], locked=held)
    np.testing.assert_allclose(com.forward(np.zeros(2)), arm.forward(np.zeros(2)), atol=1e-12)  # a sphere's centre
    # the head beside the arm needs no lock; the base's joints do, each named in one line
    with pytest.raises(sr.SurereachError, match=r"prismatic \(slide\) joint 'robot0:slide0' .* lock it") as e:
        from_mujoco(path, joints, ["robot0:gripper_link"])
    assert len(str(e.value).splitlines()) == 1
    with pytest.raises(sr.SurereachError, match="is a prismatic .slide. joint, not a hinge"):
        from_mujoco(path, ["robot0:torso_lift", "robot0:shoulder_pan"], locked=held)
    with pytest.raises(sr.SurereachError, match="locked: .* has no joint 'robot0:nope'"):
        from_mujoco(path, joints, locked={**held, "robot0:nope": 0.0})
    with pytest.raises(sr.SurereachError, match="must be held at a finite number"):
        from_mujoco(path, joints, locked={**held, "robot0:turn": float("nan")})
    with pytest.raises(sr.SurereachError, match="both in the chain and locked"):
        from_mujoco(path, joints, locked={**held, "robot0:elbow_flex": 0.0})


def test_the_command_line_reads_a_shipped_file_with_its_points_tool_and_locks(tmp_path, capsys):
    from surereach.cli import main
    path = _shipped(tmp_path)
    out = tmp_path / "m.npz"
    assert main(["learn", "--arm", str(path), "--points", "elbow=fore", "flange", "--tool", "0", "0", "0.1",
                 "--steps", "2000", "--out", str(out), "--quiet"]) == 0
    model = sr.BodyModel.load(out)
    assert model.arm == from_mujoco(path, points={"elbow": "fore", "hand": "flange"}, tool=(0, 0, 0.1))
    fetch = tmp_path / "fetch.xml"
    fetch.write_text(MJCF)
    assert main(["learn", "--arm", str(fetch), "--joints", "robot0:shoulder_pan", "robot0:elbow_flex",
                 "--points", "robot0:gripper_link", "--locked", "robot0:slide0=0.3", "robot0:slide1=0",
                 "robot0:turn=0", "robot0:torso_lift=0.1", "--steps", "2000", "--out", str(out), "--quiet"]) == 0
    assert sr.BodyModel.load(out).arm.joint_names == ("robot0:shoulder_pan", "robot0:elbow_flex")
    capsys.readouterr()
    assert main(["learn", "--points", "hand=flange", "--steps", "10", "--out", str(out)]) == 2
    assert "--points shape an arm read from a file (--arm FILE), not the planar arm" in capsys.readouterr().err
    assert main(["learn", "--arm", str(fetch), "--locked", "robot0:slide0", "--out", str(out)]) == 2
    assert "--locked takes JOINT=POSITION" in capsys.readouterr().err
    assert main(["learn", "--arm", str(path), "--points", "hand=flange", "fore", "--out", str(out)]) == 2
    assert "the last point is the hand" in capsys.readouterr().err


def test_an_experiment_on_a_file_arm_takes_its_chain_by_joints(tmp_path):
    from surereach.cli import _experiment_from_args, build_parser
    fetch = tmp_path / "fetch.xml"
    fetch.write_text(MJCF)
    args = build_parser().parse_args(["experiment", "table1", "--arm", str(fetch), "--joints", "robot0:shoulder_pan",
                                      "robot0:elbow_flex", "--locked", "robot0:slide0=0", "robot0:slide1=0",
                                      "robot0:turn=0", "robot0:torso_lift=0"])
    assert _experiment_from_args(args).arm.joint_names == ("robot0:shoulder_pan", "robot0:elbow_flex")
    args = build_parser().parse_args(["experiment", "exploration", "--joints", "3"])
    assert _experiment_from_args(args).joints == (3,)


def test_meshes_mujoco_cannot_use_are_left_out_with_a_warning(tmp_path):
    path = _shipped(tmp_path)
    flat = b"\0" * 80 + struct.pack("<I", 1) + struct.pack("<12f", 0, 0, 1, 0, 0, 0, 0.05, 0, 0, 0, 0.05, 0) + b"\0\0"
    (path.parent.parent / "meshes" / "flat.stl").write_bytes(flat)
    text = path.read_text().replace('<link name="robot0:tool"/>', '<link name="robot0:tool"><collision><geometry>'
                                    '<mesh filename="package://shipped_description/meshes/flat.stl"/></geometry>'
                                    '</collision></link>')
    path.write_text(text)
    with pytest.warns(UserWarning, match="read without its meshes, which MuJoCo could not use"):
        arm = from_mujoco(path, points=["fore", "robot0:tool"])
    assert arm == from_mujoco(path, points=["fore", "robot0:tool"], meshes=False)


TIP = """<mujoco>{compiler}
  <worldbody>
    <body name="a">
      <joint name="j1" type="hinge" axis="0 0 1" range="{lo} {hi}"/>
      <geom type="capsule" fromto="0 0 0 {l} 0 0" size="0.03"/>
      <body name="b" pos="{l} 0 0">
        <joint name="j2" type="hinge" axis="0 1 0" range="{lo} {hi}"/>
        <geom type="capsule" fromto="0 0 0 {l} 0 0" size="0.03"/>
        <body name="tip" pos="{l} 0 0">{tip}</body>
      </body>
    </body>
  </worldbody>
</mujoco>
"""


def _tip_file(tmp_path, tip="", compiler='<compiler angle="radian"/>', lo=-2.5, hi=2.5, length=0.3):
    path = tmp_path / "tip.xml"
    path.write_text(TIP.format(compiler=compiler, tip=tip, lo=lo, hi=hi, l=length))
    return path


@pytest.mark.parametrize("tip, where", [
    ('<site name="tcp" pos="0.05 0 0.01"/><geom type="sphere" size="0.02"/>', "site"),   # a site: the tip's
    ('<geom type="sphere" size="0.02" pos="0.04 0 0"/>', "com"),                          # a mass: its centre
    ("", "origin"),                                                                        # a frame: its origin
])
def test_the_default_hand_is_the_tips_site_else_its_centre_of_mass_else_its_origin(tmp_path, tip, where):
    path = _tip_file(tmp_path, tip)
    arm = from_mujoco(path)
    m = mujoco.MjModel.from_xml_path(str(path))
    d = mujoco.MjData(m)
    for q in arm.random_postures(10, np.random.default_rng(3)):
        d.qpos[:] = q
        mujoco.mj_kinematics(m, d)
        expected = {"site": d.site_xpos[0] if m.nsite else None, "com": d.xipos[m.body("tip").id],
                    "origin": d.xpos[m.body("tip").id]}[where]
        np.testing.assert_allclose(arm.hand(q), expected, atol=1e-12)


def test_the_default_hand_of_a_urdf_is_its_last_fixed_frame_past_the_moving_fingers(tmp_path):
    path = _shipped(tmp_path)
    arm = from_mujoco(path)
    m = mujoco.MjModel.from_xml_string(prepare_urdf(path))
    expected = _mujoco_points(m, arm, arm.joint_names, ["robot0:tool"], np.array([0.3, -0.4, 0.5]))
    np.testing.assert_allclose(arm.hand([0.3, -0.4, 0.5]), expected[0], atol=1e-12)


def test_ranges_read_as_degrees_and_an_implausible_reach_are_warned_of(tmp_path):
    with pytest.warns(UserWarning, match="written in radians but read as degrees"):
        arm = from_mujoco(_tip_file(tmp_path, compiler=""))
    assert np.abs(arm.joint_limits).max() < 0.05                # what MuJoCo made of "-2.5 2.5"
    with pytest.warns(UserWarning, match="reach comes out at 600 m"):
        from_mujoco(_tip_file(tmp_path, length=300.0))
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        from_mujoco(_tip_file(tmp_path))                         # radians said, metres: no warning
        from_mujoco(_tip_file(tmp_path, compiler="", lo=-150, hi=150))   # degrees meant


def test_info_describes_a_file_arm_before_learning_and_errors_name_the_options(tmp_path, capsys):
    from surereach.cli import main
    path = _shipped(tmp_path)
    assert main(["info", "--arm", str(path), "--points", "elbow=fore", "flange", "--json"]) == 0
    info = __import__("json").loads(capsys.readouterr().out)
    arm = from_mujoco(path, points={"elbow": "fore", "hand": "flange"})
    assert info["joints"] == list(arm.joint_names) and info["points"] == ["elbow", "hand"]
    assert info["reach"] == arm.reach and info["points_at"]["hand"] == np.round(arm.hand(np.zeros(3)), 6).tolist()
    assert main(["info", "--arm", str(path)]) == 0
    assert "reach: " in capsys.readouterr().out
    assert main(["info"]) == 2
    assert "one of them" in capsys.readouterr().err
    fetch = tmp_path / "fetch.xml"
    fetch.write_text(MJCF)
    assert main(["info", "--arm", str(fetch), "--joints", "robot0:shoulder_pan", "robot0:elbow_flex"]) == 2
    err = capsys.readouterr().err
    assert "lock it (--locked robot0:slide0=POSITION)" in err and "locked=" not in err
