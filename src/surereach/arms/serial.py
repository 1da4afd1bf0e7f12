"""A chain of revolute joints in 3-D: :class:`SerialArm`.

Joint j's frame is joint j - 1's (the world's for j = 0) moved by a fixed transform
(``frame_pos[j]``, ``frame_rot[j]``) and then turned by the angle q[j] about ``axes[j]`` (in
joint j's own frame); each sensed point is fixed in one joint's frame. Any URDF or MJCF arm
is such a chain (:func:`surereach.arms.mujoco.from_mujoco` reads one).
"""

from __future__ import annotations

import numpy as np

from ..errors import SurereachError
from .base import DEFAULT_MAX_STEP, DEFAULT_NOISE, Arm, as_float_array as _as_float_array, joint_table, motor_limits
from .kinematics import SERIAL, ArmSpec, make_spec

__all__ = ["SerialArm"]


def _unit_rows(axes: np.ndarray) -> np.ndarray:
    """Each row divided by its norm, except rows already unit to a few ulps: normalising
    twice would move the last bits, and from_dict(to_dict(arm)) must equal arm."""
    norms = np.linalg.norm(axes, axis=1)
    keep = np.abs(norms - 1.0) <= 4 * np.finfo(np.float64).eps
    return np.where(keep[:, None], axes, axes / norms[:, None])


class SerialArm(Arm):
    """A chain of revolute joints in 3-D, sensing points fixed in its joints' frames.

    Parameters
    ----------
    frame_pos : array (n_joints, 3)
        Joint j's centre in joint j - 1's frame (in the world for j = 0).
    frame_rot : array (n_joints, 3, 3)
        Joint j's frame's orientation in joint j - 1's at angle 0: proper rotations
        (orthonormal, determinant +1, to 1e-9).
    axes : array (n_joints, 3)
        Each joint's axis in its own frame (nonzero; normalised here).
    joint_limits : sequence of n_joints (low, high) pairs
        Radians; None or (-inf, inf) for a continuous joint (no limits).
    points : sequence of (joint index, offset (3,)) pairs
        The sensed points, each fixed at `offset` in its joint's frame, joint indices
        non-decreasing; the last point is the hand.
    point_names : sequence of str, optional
        Unique names of the points, the last "hand" (default "point1", ..., "hand").
    max_step : float or sequence of float
        Largest change of each joint angle per step, radians (default every arm's,
        DEFAULT_MAX_STEP = 0.089).
    noise : float
        Standard deviation of the Gaussian motor noise, radians (default DEFAULT_NOISE = 0.008).
    joint_names : sequence of str, optional
        Unique names of the joints (default "joint1", ...).
    base : array (3,), optional
        Where the body's first collision segment starts (default the first joint's
        centre, ``frame_pos[0]``).
    """

    kind = "serial"

    def __init__(self, frame_pos, frame_rot, axes, joint_limits, points, point_names=None,
                 max_step=DEFAULT_MAX_STEP, noise: float = DEFAULT_NOISE, joint_names=None, base=None) -> None:
        fp = _as_float_array("frame_pos", frame_pos)
        if fp.ndim != 2 or fp.shape[1] != 3 or not 1 <= fp.shape[0] <= 64:
            raise SurereachError(f"frame_pos must have shape (n_joints, 3) with 1 to 64 joints, got shape {fp.shape}")
        n = fp.shape[0]
        fr = _as_float_array("frame_rot", frame_rot, (n, 3, 3))
        ortho = np.abs(np.einsum("jki,jkl->jil", fr, fr) - np.eye(3)).max(axis=(1, 2))
        det = np.linalg.det(fr)
        bad = np.flatnonzero((ortho > 1e-9) | (np.abs(det - 1.0) > 1e-9))
        if bad.size:
            j = int(bad[0])
            raise SurereachError(f"frame_rot[{j}] must be a rotation (orthonormal, determinant +1, to 1e-9), got "
                                 f"{np.round(fr[j], 6).tolist()} (determinant {det[j]:.6g})")
        ax = _as_float_array("axes", axes, (n, 3))
        zero = np.flatnonzero(np.linalg.norm(ax, axis=1) < 1e-12)
        if zero.size:
            raise SurereachError(f"axes[{int(zero[0])}] must be a nonzero vector, got {ax[zero[0]].tolist()}")
        lim = joint_table(joint_limits, n)
        pj, po = self._points(points, n)
        names = self._names("point_names", point_names, len(pj),
                            tuple(f"point{k + 1}" for k in range(len(pj) - 1)) + ("hand",))
        if names[-1] != "hand":
            raise SurereachError(f"the last of point_names must be 'hand' (the hand is the last point), got {names!r}")
        jnames = self._names("joint_names", joint_names, n, tuple(f"joint{j + 1}" for j in range(n)))
        step, noise_f = motor_limits(max_step, noise, n)
        base_a = fp[0].copy() if base is None else _as_float_array("base", base, (3,))
        self.frame_pos, self.frame_rot, self.axes = fp, fr, _unit_rows(ax)
        self.joint_limits, self.max_step, self.noise = lim, step, noise_f
        self.point_joint, self.point_offset = pj, po
        self._point_names, self._joint_names, self._base = names, jnames, base_a
        for a in (self.frame_pos, self.frame_rot, self.axes, self.joint_limits, self.max_step, self.point_joint,
                  self.point_offset, self._base):
            a.setflags(write=False)

    @staticmethod
    def _points(points, n: int) -> tuple[np.ndarray, np.ndarray]:
        hint = "give points as a list of (joint index, (x, y, z)) pairs"
        try:
            items = list(points)
        except TypeError:
            raise SurereachError(f"points must be a list, got {points!r}: {hint}") from None
        if not items:
            raise SurereachError(f"points must name at least the hand: {hint}")
        joint, offset = [], []
        for p in items:
            if isinstance(p, (str, bytes)) or not hasattr(p, "__len__") or len(p) != 2:
                raise SurereachError(f"point {p!r} is not a (joint index, (x, y, z)) pair: {hint}")
            j, o = p
            if isinstance(j, (bool, np.bool_)) or not isinstance(j, (int, np.integer)) or not 0 <= j < n:
                raise SurereachError(f"point {p!r}'s joint must be an index 0 to {n - 1}, got {j!r}")
            joint.append(int(j))
            offset.append(_as_float_array(f"point {p!r}'s offset", o, (3,)))
        if any(b < a for a, b in zip(joint, joint[1:])):
            raise SurereachError(f"points must be sorted by joint index (base to hand, the hand last), got joints "
                                 f"{joint}")
        return np.array(joint, dtype=np.int64), np.array(offset).reshape(-1, 3)

    @staticmethod
    def _names(what: str, names, count: int, default: tuple[str, ...]) -> tuple[str, ...]:
        if names is None:
            return default
        if isinstance(names, (str, bytes)) or not hasattr(names, "__iter__"):
            raise SurereachError(f"{what} must be a list of {count} names, got {names!r}")
        names = tuple(names)
        if len(names) != count or not all(isinstance(s, str) and s for s in names):
            raise SurereachError(f"{what} must be {count} non-empty strings, got {names!r}")
        if len(set(names)) != count:
            raise SurereachError(f"{what} must be unique, got {names!r}")
        return names

    # -- description -------------------------------------------------------------------
    @property
    def point_names(self) -> tuple[str, ...]:
        """Names of the sensed points, base to hand; the last is "hand"."""
        return self._point_names

    @property
    def joint_names(self) -> tuple[str, ...]:
        """Names of the joints, base to hand."""
        return self._joint_names

    @property
    def reach(self) -> float:
        """An upper bound of the hand's distance from `base`: the norms of ``frame_pos[1..h]``
        plus that of the hand's offset, h the hand's joint (each joint's centre is the previous
        one's moved by its frame_pos, turned but never stretched), plus the distance of `base`
        from the first joint's centre (0 by default)."""
        h = int(self.point_joint[-1])
        return float(np.linalg.norm(self.frame_pos[1:h + 1], axis=1).sum() + np.linalg.norm(self.point_offset[-1])
                     + np.linalg.norm(self._base - self.frame_pos[0]))

    def describe(self) -> str:
        return (f"{self.kind}, {self.n_joints} joints {list(self.joint_names)}, sensing {list(self.point_names)}, "
                f"joint limits {self.limit_rows}, max step {self.max_step.tolist()}, noise {self.noise}")

    def to_dict(self) -> dict:
        """Plain JSON data: every field, lists; a continuous joint's limits as None."""
        return {"kind": self.kind, "frame_pos": self.frame_pos.tolist(), "frame_rot": self.frame_rot.tolist(),
                "axes": self.axes.tolist(),
                "joint_limits": self.limit_rows,
                "points": [[int(j), o] for j, o in zip(self.point_joint, self.point_offset.tolist())],
                "point_names": list(self.point_names), "max_step": self.max_step.tolist(), "noise": self.noise,
                "joint_names": list(self.joint_names), "base": self._base.tolist()}

    _FIELDS = ("frame_pos", "frame_rot", "axes", "joint_limits", "points", "point_names", "max_step", "noise",
               "joint_names", "base")

    @classmethod
    def from_dict(cls, d: dict) -> "SerialArm":
        """The arm `to_dict` described."""
        if not isinstance(d, dict):
            raise SurereachError(f"a serial arm is described by a dict, got {type(d).__name__}")
        if d.get("kind", cls.kind) != cls.kind:
            raise SurereachError(f"this dict describes an arm of kind {d['kind']!r}, not 'serial'")
        missing = [k for k in cls._FIELDS if k not in d]
        if missing:
            raise SurereachError(f"a serial arm's dict lacks {', '.join(missing)}")
        return cls(**{k: d[k] for k in cls._FIELDS})

    def __repr__(self) -> str:
        return f"SerialArm(joints={list(self.joint_names)}, points={list(self.point_names)})"

    def _build_spec(self) -> ArmSpec:
        lim = self.joint_limits
        return make_spec(SERIAL, lo=lim[:, 0], hi=lim[:, 1], max_step=self.max_step, noise=self.noise, base=self._base,
                         frame_pos=self.frame_pos, frame_rot=self.frame_rot, axes=self.axes,
                         point_joint=self.point_joint, point_offset=self.point_offset)
