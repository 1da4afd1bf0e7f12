"""Serial arms read from MuJoCo models (MJCF or URDF): :func:`from_mujoco`, :func:`pusher`.

The chain is read once from the compiled model's constants (body_pos, body_quat, jnt_pos,
jnt_axis, jnt_range, qpos0, body_ipos) and then runs on surereach's own kernels: MuJoCo is
needed to read a model, never to move the arm. Our joint angles are MuJoCo's qpos. A URDF is
read as it is shipped (surereach.arms.robot_files): ``package://`` names resolved, geometry
MuJoCo cannot read dropped, fixed links kept as bodies.
"""

from __future__ import annotations

import importlib.util
import math
import warnings
from pathlib import Path

import numpy as np

from ..errors import SurereachError
from .base import DEFAULT_MAX_STEP, DEFAULT_NOISE, as_float_array
from .robot_files import prepare_urdf
from .serial import SerialArm

__all__ = ["from_mujoco", "pusher", "PUSHER_JOINTS", "PUSHER_POINTS"]

PUSHER_JOINTS = ("r_shoulder_pan_joint", "r_shoulder_lift_joint", "r_upper_arm_roll_joint", "r_elbow_flex_joint",
                 "r_forearm_roll_joint", "r_wrist_flex_joint", "r_wrist_roll_joint")
"""The 7 hinge joints of Gymnasium's Pusher arm, base to hand."""
PUSHER_POINTS = {"shoulder": "r_upper_arm_link", "elbow": "r_elbow_flex_link", "wrist": "r_wrist_flex_link",
                 "hand": "tips_arm:com"}
"""Pusher's sensed points; the hand is tips_arm's centre of mass, where Pusher's reward reads
the fingertip (get_body_com("tips_arm")), 0.1 m beyond the wrist."""


def _mujoco():
    try:
        import mujoco
    except ImportError:
        raise SurereachError("reading MuJoCo models needs the mujoco package: pip install 'surereach[mujoco]'") \
            from None
    return mujoco


def _quat_mat(q: np.ndarray) -> np.ndarray:
    """The rotation matrix of a unit quaternion (w, x, y, z), MuJoCo's convention."""
    w, x, y, z = q / np.linalg.norm(q)
    return np.array([[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                     [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                     [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]])


def _axis_mat(a: np.ndarray, angle: float) -> np.ndarray:
    """The rotation by `angle` about the unit axis a (Rodrigues)."""
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + math.sin(angle) * k + (1.0 - math.cos(angle)) * (k @ k)


def from_mujoco(path, joints=None, points=None, max_step=DEFAULT_MAX_STEP, noise: float = DEFAULT_NOISE, *,
                locked=None, tool=None, package_dirs=(), meshes: bool = True) -> SerialArm:
    """The serial arm of a MuJoCo model's chain of hinge joints.

    Parameters
    ----------
    path : str or Path
        An MJCF or URDF file (MuJoCo compiles both; a URDF as it is shipped, see
        surereach.arms.robot_files).
    joints : sequence of str, optional
        Names of the hinge joints of the chain, base to hand (each joint's body above the
        next one's). Default: every hinge joint of the model not `locked`, which must form
        one chain.
    points : sequence or dict {name: point}, optional
        The sensed points, base to hand. A point is a body name (its origin, MuJoCo's xpos;
        a URDF's fixed links are bodies too), "body:com" (its centre of mass, xipos) or a
        pair (body, (x, y, z)): the point fixed at that offset in the body's frame. A list
        names them by their bodies, the last "hand"; a dict's last name must be "hand".
        Default: the origins of the joints' bodies after the first joint's (those that do
        not coincide with the previous point) and the hand. The hand's body: from the last
        joint's body down through the bodies no joint moves, as long as those below a body
        sit at one point (a flange, then a tool frame; moving fingers are passed by); on it
        the hand is its site if it has one (the last), else its centre of mass if it has
        mass, else its origin (a frame).
    max_step, noise : float
        As :class:`~surereach.arms.serial.SerialArm`'s (radians; the same defaults as every
        arm's, surereach.arms.base.DEFAULT_MAX_STEP and DEFAULT_NOISE).
    locked : dict {joint name: value}, optional
        Joints outside the chain (hinge or slide, e.g. a mobile base's or a torso's) held at
        these positions (their qpos: radians or metres); any other joint that moves the
        chain is refused.
    tool : (x, y, z), optional
        A tool offset: the hand is moved by it in its body's frame (a tool centre point).
    package_dirs : sequence of folders, optional
        Where a URDF's ``package://NAME/...`` files are looked for first.
    meshes : bool
        Whether a URDF's collision meshes are kept where found and readable (True) or every
        mesh is dropped (False); the kinematics read the same either way.

    Returns
    -------
    SerialArm
        In the model's world coordinates; its joint angles are MuJoCo's qpos of the joints,
        its limits their ranges (continuous where a joint is not limited). A warning says
        when the file was likely read otherwise than meant: an MJCF file's ranges all within
        2 pi degrees (radians written, degrees read), or a reach outside 1 mm to 100 m.
    """
    mujoco = _mujoco()
    path = Path(path)
    tree = _Tree(_compile(mujoco, path, package_dirs, meshes), path.name, mujoco.mjtJoint)
    held = _locked_joints(tree, locked)
    chain = _Chain(tree, _chain_joints(tree, joints, held), held)
    frame_pos, frame_rot, axes = _fixed_transforms(chain)
    frames = (axes, frame_pos, frame_rot)
    tool = None if tool is None else _offset("tool", tool)
    pts, names = _default_points(chain, frames, tool) if points is None else _named_points(chain, points, tool)
    m = tree.m
    lim = [tuple(m.jnt_range[i]) if m.jnt_limited[i] else None for i in chain.joints]
    arm = SerialArm(frame_pos, frame_rot, axes, lim, pts, point_names=names, max_step=max_step, noise=noise,
                    joint_names=[tree.jname[i] for i in chain.joints])
    _warn_if_implausible(path, chain, arm)
    return arm


def _mjcf_angle(path: Path) -> str:
    """The angle unit an MJCF file declares (its last <compiler angle=...>; MuJoCo's default
    for MJCF is degree)."""
    import xml.etree.ElementTree as ET
    try:
        units = [c.get("angle") for c in ET.parse(path).getroot().iter("compiler") if c.get("angle")]
    except ET.ParseError:
        return "degree"
    return units[-1] if units else "degree"


def _warn_if_implausible(path: Path, chain: _Chain, arm: SerialArm) -> None:
    """Warn where a file was likely read otherwise than meant: joint ranges written in radians
    in an MJCF file that reads degrees (every range within 2 pi degrees), or a reach far from
    any arm's (lengths not in metres)."""
    m = chain.tree.m
    ranges = [abs(float(v)) for i in chain.joints if m.jnt_limited[i] for v in m.jnt_range[i]]
    if path.suffix.lower() != ".urdf" and ranges and max(ranges) <= math.radians(2 * math.pi) + 1e-12 \
            and _mjcf_angle(path) == "degree":
        warnings.warn(f"{path.name}: every joint range of the chain is within +-{max(ranges):.3g} rad: written in "
                      "radians but read as degrees? An MJCF file's angles are degrees unless it says <compiler "
                      "angle=\"radian\"/>", stacklevel=3)
    if not 1e-3 <= arm.reach <= 100.0:
        warnings.warn(f"{path.name}: the arm's reach comes out at {arm.reach:.3g} m (the hand's largest distance from "
                      "the base): are its lengths in metres?", stacklevel=3)


def _compile(mujoco, path: Path, package_dirs=(), meshes: bool = True):
    """The compiled model of an MJCF or URDF file (MuJoCo parses it; a URDF prepared by
    robot_files.prepare_urdf), or a one-line error."""
    if not path.is_file():
        raise SurereachError(f"MuJoCo model file {str(path)!r} does not exist")
    if isinstance(package_dirs, (str, Path)):
        package_dirs = [package_dirs]
    urdf = prepare_urdf(path, package_dirs, meshes) if path.suffix.lower() == ".urdf" else None
    try:
        try:
            return mujoco.MjModel.from_xml_path(str(path)) if urdf is None else mujoco.MjModel.from_xml_string(urdf)
        except Exception as exc:
            if urdf is None or not meshes:
                raise
            # a mesh MuJoCo reads but cannot use (too thin for its inertia): the kinematics
            # are the same without the file's meshes
            model = mujoco.MjModel.from_xml_string(prepare_urdf(path, package_dirs, False))
            warnings.warn(f"{path.name}: read without its meshes, which MuJoCo could not use ({_first_line(exc)})",
                          stacklevel=3)
            return model
    except Exception as exc:   # MuJoCo raises ValueError with its compiler's message
        raise SurereachError(f"MuJoCo cannot read {str(path)!r}: {_first_line(exc)}") from None


def _first_line(exc: Exception) -> str:
    """MuJoCo's message in one line: the first, and the next when the first only announces it
    ("XML parse error 15:")."""
    lines = [ln.strip() for ln in str(exc).strip().splitlines()] or [type(exc).__name__]
    return " ".join(lines[:2]) if lines[0].endswith(":") else lines[0]


class _Tree:
    """A compiled model's body tree and joints, by index and name (body 0 is the world)."""

    def __init__(self, m, file: str, joint_types) -> None:
        self.m, self.file = m, file
        self.jname = [m.joint(i).name for i in range(m.njnt)]
        self.bname = [m.body(i).name for i in range(m.nbody)]
        self.hinge, self.slide = int(joint_types.mjJNT_HINGE), int(joint_types.mjJNT_SLIDE)
        self.hinges = [i for i in range(m.njnt) if int(m.jnt_type[i]) == self.hinge]
        self.listed = ", ".join(self.jname[i] or f"#{i}" for i in self.hinges) or "none"
        """The hinge joints' names, for messages."""

    def kind_of(self, i: int) -> str:
        """A joint's kind, in words."""
        t = int(self.m.jnt_type[i])
        return {self.hinge: "hinge", self.slide: "prismatic (slide)"}.get(t, "free or ball")

    def body_named(self, name: str) -> int:
        """The body of that name (names may hold colons: "robot0:elbow_flex_link"), or -1."""
        return self.bname.index(name) if name and name in self.bname[1:] else -1

    def ancestry(self, b: int) -> list[int]:
        """Bodies from b's child of the world down to b."""
        path = []
        while b != 0:
            path.append(b)
            b = int(self.m.body_parentid[b])
        return path[::-1]

    def children(self, b: int) -> list[int]:
        return [c for c in range(1, self.m.nbody) if self.m.body_parentid[c] == b]


def _locked_joints(tree: _Tree, locked) -> dict[int, float]:
    """`locked` as {joint index: position}, checked: named joints, hinge or slide, finite."""
    if locked is None:
        return {}
    if not isinstance(locked, dict):
        raise SurereachError(f"locked must be a dict {{joint name: position}}, got {locked!r}")
    out = {}
    for name, value in locked.items():
        if not isinstance(name, str) or name not in tree.jname:
            raise SurereachError(f"locked: {tree.file} has no joint {name!r}")
        i = tree.jname.index(name)
        if int(tree.m.jnt_type[i]) not in (tree.hinge, tree.slide):
            raise SurereachError(f"locked: joint {name!r} of {tree.file} is a {tree.kind_of(i)} joint; hinge and "
                                 "prismatic (slide) joints can be locked")
        if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)) \
                or not math.isfinite(float(value)):
            raise SurereachError(f"locked: joint {name!r} must be held at a finite number, got {value!r}")
        out[i] = float(value)
    return out


def _chain_joints(tree: _Tree, joints, held: dict[int, float]) -> list[int]:
    """The chain's joints base to hand: the named hinge joints, or every hinge joint not held
    (MuJoCo numbers joints depth first, so ancestors come first); checked to form one chain."""
    m, file = tree.m, tree.file
    if joints is None:
        chain = [i for i in tree.hinges if i not in held]
        if not chain:
            raise SurereachError(f"{file} has no hinge joints" + (" not locked" if held else ""))
    else:
        if isinstance(joints, str) or not hasattr(joints, "__iter__"):
            raise SurereachError(f"joints must be a list of hinge joint names, got {joints!r}")
        chain = []
        for name in joints:
            if not isinstance(name, str) or name not in tree.jname:
                raise SurereachError(f"{file} has no joint {name!r}; its hinge joints: {tree.listed}")
            i = tree.jname.index(name)
            if int(m.jnt_type[i]) != tree.hinge:
                raise SurereachError(f"joint {name!r} of {file} is a {tree.kind_of(i)} joint, not a hinge: a chain is "
                                     f"of hinge joints (lock others with locked={{{name!r}: position}}); its hinge "
                                     f"joints: {tree.listed}")
            if i in held:
                raise SurereachError(f"joint {name!r} is both in the chain and locked")
            chain.append(i)
        if not chain:
            raise SurereachError(f"joints must name at least one hinge joint of {file}: {tree.listed}")
    if len(set(chain)) != len(chain):
        raise SurereachError(f"joints must not repeat, got {[tree.jname[i] for i in chain]!r}")
    bodies = [int(m.jnt_bodyid[i]) for i in chain]
    for a, b, ia, ib in zip(bodies, bodies[1:], chain, chain[1:]):
        if a == b:
            raise SurereachError(f"joints {tree.jname[ia]!r} and {tree.jname[ib]!r} sit on one body "
                                 f"({tree.bname[a]!r}): two joints on one body are not supported yet")
        if a not in tree.ancestry(b):
            hint = "pass joints= naming one chain" if joints is None else "name them base to hand, along one chain"
            raise SurereachError(f"the joints do not form one chain: {tree.jname[ib]!r} is not below "
                                 f"{tree.jname[ia]!r} ({file}'s hinge joints: {tree.listed}); {hint}")
    return chain


class _Chain:
    """The chain's joints in the tree: where a body sits in a joint's frame, and which
    joints move it."""

    def __init__(self, tree: _Tree, joints: list[int], held: dict[int, float] | None = None) -> None:
        self.tree, self.joints, self.held = tree, joints, dict(held or {})
        self.bodies = [int(tree.m.jnt_bodyid[i]) for i in joints]
        self.depth = {b: j for j, b in enumerate(self.bodies)}
        for i in self.held:
            b = int(tree.m.jnt_bodyid[i])
            if b in self.depth:
                raise SurereachError(f"locked joint {tree.jname[i]!r} sits on the body of chain joint "
                                     f"{tree.jname[self.joints[self.depth[b]]]!r}: two joints on one body are not "
                                     "supported yet")
        for i, b in zip(joints, self.bodies):
            self.check_moved_only_by_chain(b, f"the body of joint {tree.jname[i]!r}")

    def frame_of(self, b: int) -> int:
        """The deepest chain joint at or above body b, -1 for none."""
        for c in self.tree.ancestry(b)[::-1]:
            if c in self.depth:
                return self.depth[c]
        return -1

    def walk(self, top: int, b: int) -> tuple[np.ndarray, np.ndarray]:
        """Body b's origin and orientation in chain joint `top`'s frame (the world's for -1),
        folding in the fixed bodies between: xpos = xpos_parent + xmat_parent body_pos,
        xmat = xmat_parent quat(body_quat); a joint's body sits at -jnt_pos of its anchor."""
        m = self.tree.m
        below = self.tree.ancestry(b)
        if top < 0:
            pos, rot = np.zeros(3), np.eye(3)
        else:
            pos, rot = np.zeros(3) - m.jnt_pos[self.joints[top]], np.eye(3)
            below = below[below.index(self.bodies[top]) + 1:]
        for c in below:
            pos = pos + rot @ m.body_pos[c]
            rot = rot @ _quat_mat(m.body_quat[c])
            for i in range(m.body_jntadr[c], m.body_jntadr[c] + m.body_jntnum[c]):
                if i in self.held:      # a locked joint: its turn or shift, at its position
                    pos, rot = self._held_at(i, pos, rot)
        return pos, rot

    def _held_at(self, i: int, pos: np.ndarray, rot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """A body's frame (pos, rot) moved by its locked joint i, as MuJoCo moves it by qpos
        - qpos0: a hinge turns it about the joint's anchor, a slide shifts it along the axis."""
        m = self.tree.m
        axis = m.jnt_axis[i] / np.linalg.norm(m.jnt_axis[i])
        d = self.held[i] - float(m.qpos0[m.jnt_qposadr[i]])
        if int(m.jnt_type[i]) == self.tree.slide:
            return pos + rot @ (axis * d), rot
        turn, anchor = _axis_mat(axis, d), m.jnt_pos[i]
        return pos + rot @ (anchor - turn @ anchor), rot @ turn

    def check_moved_only_by_chain(self, b: int, what: str) -> None:
        """Refuse a body another joint moves: the chain would not be what MuJoCo computes."""
        m, tree = self.tree.m, self.tree
        for c in tree.ancestry(b):
            for i in range(m.body_jntadr[c], m.body_jntadr[c] + m.body_jntnum[c]):
                if i not in self.joints and i not in self.held:
                    name = tree.jname[i] or f"#{i}"
                    hint = (f"name it in joints= or lock it (locked={{{name!r}: position}})"
                            if int(m.jnt_type[i]) == tree.hinge else
                            f"lock it (locked={{{name!r}: position}})" if int(m.jnt_type[i]) == tree.slide else
                            "choose another chain")
                    raise SurereachError(f"{tree.kind_of(i)} joint {name!r} of {tree.file} moves {what} but is not in "
                                         f"the chain: {hint}")

    def locate(self, b: int, com: bool, what: str, offset=None) -> tuple[int, np.ndarray]:
        """Body b's origin (or centre of mass), moved by `offset` in its frame, as (chain
        joint, offset in the joint's frame)."""
        tree = self.tree
        if self.bodies[0] not in tree.ancestry(b):
            raise SurereachError(f"{what}: body {tree.bname[b] or b!r} is not below the first joint "
                                 f"{tree.jname[self.joints[0]]!r}, so it never moves")
        self.check_moved_only_by_chain(b, what)
        j = self.frame_of(b)
        pos, rot = self.walk(j, b)
        point = pos + rot @ tree.m.body_ipos[b] if com else pos
        return (j, point if offset is None else point + rot @ offset)


def _fixed_transforms(chain: _Chain) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frame_pos, frame_rot, axes): the anchor of joint j in joint j - 1's frame, its frame's
    turn there, and its axis."""
    m = chain.tree.m
    n = len(chain.joints)
    frame_pos, frame_rot, axes = np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, 3))
    for j, (i, b) in enumerate(zip(chain.joints, chain.bodies)):
        pos, rot = chain.walk(j - 1, b)
        frame_pos[j] = pos + rot @ m.jnt_pos[i]
        axes[j] = m.jnt_axis[i] / np.linalg.norm(m.jnt_axis[i])
        # MuJoCo turns the body by qpos - qpos0: fold the reference turn into the fixed one
        # so that our angle is MuJoCo's qpos
        frame_rot[j] = rot @ _axis_mat(axes[j], -float(m.qpos0[m.jnt_qposadr[i]]))
    return frame_pos, frame_rot, axes


def _offset(what: str, value) -> np.ndarray:
    return as_float_array(what, value, (3,))


MASSLESS = 1e-6
"""A body lighter than this (kg) has no centre of mass that means anything (a frame)."""


def _tip(chain: _Chain) -> int:
    """The body the default hand is on: from the last joint's body down through the bodies no
    joint moves, as long as those below a body sit at one point (a flange, then a tool frame;
    a gripper's moving fingers are passed by)."""
    tree, m = chain.tree, chain.tree.m
    tip = chain.bodies[-1]
    while True:
        fixed = [c for c in tree.children(tip) if m.body_jntnum[c] == 0]
        if not fixed or any(np.abs(m.body_pos[c] - m.body_pos[fixed[0]]).max() > 1e-12 for c in fixed):
            return tip
        tip = fixed[0]


def _default_points(chain: _Chain, frames, tool=None) -> tuple[list, list[str]]:
    """The origins of the joints' bodies after the first's (those not on the previous point)
    and the hand (moved by `tool` in its body's frame), on the body `_tip` finds: its site if
    it has one (the last), else its centre of mass if it has mass, else its origin."""
    tree = chain.tree
    pts, names = [], []
    for j in range(1, len(chain.joints)):
        p = (j, np.zeros(3) - tree.m.jnt_pos[chain.joints[j]])
        if not _same(p, pts[-1] if pts else None, *frames):
            pts.append(p)
            names.append(tree.bname[chain.bodies[j]] or f"body{chain.bodies[j]}")
    m, tip = tree.m, _tip(chain)
    sites = [s for s in range(m.nsite) if m.site_bodyid[s] == tip]
    if sites:
        site = np.array(m.site_pos[sites[-1]], dtype=np.float64)
        j, off = chain.locate(tip, False, "the hand", site if tool is None else site + tool)
    else:
        j, off = chain.locate(tip, bool(m.body_mass[tip] > MASSLESS), "the hand", tool)
    if pts and _same((j, off), pts[-1], *frames):
        pts.pop(), names.pop()   # the hand is the point there
    pts.append((j, off))
    names.append("hand")
    return pts, names


def _named_points(chain: _Chain, points, tool=None) -> tuple[list, list[str]]:
    """The points `points` names (a list of points, the last the hand; or a dict {name:
    point}), base to hand; a point is a body name, "body:com" for its centre of mass, or
    (body, (x, y, z)) for an offset in its frame. The hand is moved by `tool` in its body's
    frame."""
    tree = chain.tree
    if isinstance(points, dict):
        names, specs = list(points), list(points.values())
        if not names or names[-1] != "hand":
            raise SurereachError(f"the last name of points must be 'hand' (the hand is the last point), got "
                                 f"{names!r}")
    elif isinstance(points, str) or not hasattr(points, "__iter__"):
        raise SurereachError(f"points must be a list of body names or a dict {{name: body}}, got {points!r}")
    else:
        specs = list(points)
        if not specs:
            raise SurereachError("points must name at least the hand")
        names = [s[0] if isinstance(s, (tuple, list)) and s and isinstance(s[0], str) else str(s)
                 for s in specs[:-1]] + ["hand"]

    def point(spec, extra=None) -> tuple[int, np.ndarray]:
        offset = None
        if isinstance(spec, (tuple, list)) and len(spec) == 2 and isinstance(spec[0], str):
            spec, offset = spec[0], _offset(f"point {spec[0]!r}'s offset", spec[1])
        b, com = (tree.body_named(spec), False) if isinstance(spec, str) else (-1, False)
        if b < 0 and isinstance(spec, str) and spec.endswith(":com"):
            b, com = tree.body_named(spec[:-4]), True
        if b < 0:
            raise SurereachError(f"point {spec!r}: {tree.file} has no body {spec!r} (a point is a body name, "
                                 f"'body:com' or (body, (x, y, z))); its bodies: "
                                 f"{', '.join(x for x in tree.bname[1:] if x)}")
        if extra is not None:
            offset = extra if offset is None else offset + extra
        return chain.locate(b, com, f"point {spec!r}", offset)

    found = [point(s, tool if k == len(specs) - 1 else None) for k, s in enumerate(specs)]
    # base to hand; the hand after any point moving with its joint
    order = sorted(range(len(found)), key=lambda k: (found[k][0], k == len(found) - 1))
    if order[-1] != len(found) - 1:
        raise SurereachError(f"point {names[order[-1]]!r} moves with a joint beyond the hand's: the hand must be the "
                             f"last point")
    return [found[k] for k in order], [names[k] for k in order]


def _canonical(p, axes, frame_pos, frame_rot):
    """A point (joint, offset) moved to the earliest joint frame it is fixed in: a point on
    joint j's axis does not turn with q[j], so it sits at frame_pos[j] + frame_rot[j] offset
    in joint j - 1's frame."""
    j, off = p
    while j > 0 and np.linalg.norm(np.cross(axes[j], off)) <= 1e-12:
        off = frame_pos[j] + frame_rot[j] @ off
        j -= 1
    return j, off


def _same(p, q, axes, frame_pos, frame_rot) -> bool:
    """Whether points p and q (or the base, for q None) coincide in every posture, to 1e-12."""
    j, a = _canonical(p, axes, frame_pos, frame_rot)
    if q is None:   # the base never moves: a point fixed on the first joint's axis is there
        return j == 0 and np.linalg.norm(np.cross(axes[0], a)) <= 1e-12
    k, b = _canonical(q, axes, frame_pos, frame_rot)
    return j == k and np.linalg.norm(a - b) <= 1e-12


def pusher_path() -> Path:
    """Gymnasium's Pusher-v5 model file (installed with gymnasium, nothing downloaded)."""
    # found without importing gymnasium.envs.mujoco, which needs its rendering's packages
    spec = importlib.util.find_spec("gymnasium")
    path = None if spec is None or not spec.submodule_search_locations else \
        Path(list(spec.submodule_search_locations)[0]) / "envs" / "mujoco" / "assets" / "pusher_v5.xml"
    if path is None or not path.is_file():
        raise SurereachError("the Pusher arm is read from gymnasium's envs/mujoco/assets/pusher_v5.xml, not found: "
                             "pip install 'gymnasium>=1.0'")
    return path


def pusher(max_step=DEFAULT_MAX_STEP, noise: float = DEFAULT_NOISE) -> SerialArm:
    """Gymnasium's Pusher-v5 arm: its 7 joints (:data:`PUSHER_JOINTS`), sensing shoulder,
    elbow, wrist and hand (:data:`PUSHER_POINTS`) in the model's world coordinates.

    The defaults of max_step and noise are the planar default arm's (0.089 and 0.008 rad):
    Pusher's joint ranges (1.1 to 4 rad) are of the planar arm's order (5.8 rad).
    """
    _mujoco()
    return from_mujoco(pusher_path(), PUSHER_JOINTS, PUSHER_POINTS, max_step=max_step, noise=noise)
