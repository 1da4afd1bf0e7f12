"""Bodies: the arm seam (:class:`Arm`) and its implementations.

:class:`PlanarArm` is the paper's planar chain, :class:`SerialArm` a chain of revolute
joints in 3-D (read from MuJoCo or URDF files by :func:`from_mujoco`; :func:`pusher` is
Gymnasium's Pusher arm); every module reads a body through the
interface of :class:`~surereach.arms.base.Arm` and every kernel through its
:class:`~surereach.arms.kinematics.ArmSpec`, so a new kind of body is one class here.
"""

from __future__ import annotations

from ..errors import SurereachError
from .base import Arm
from .kinematics import ArmSpec
from .obstacle import Obstacle, obstacles_array
from .mujoco import from_mujoco, pusher
from .planar import PlanarArm
from .serial import SerialArm

__all__ = ["Arm", "ArmSpec", "Obstacle", "PlanarArm", "SerialArm", "arm_from_dict", "from_mujoco", "obstacles_array",
           "pusher"]

KINDS = {"planar": PlanarArm, "serial": SerialArm}
"""The kinds of arm a ``to_dict`` may name (its "kind"; a planar arm's dict names none)."""


def arm_from_dict(d: dict) -> Arm:
    """The arm a ``to_dict`` described (a planar arm's dict names no kind: files of 0.1 and 0.2)."""
    if not isinstance(d, dict):
        raise SurereachError(f"an arm is described by a dict, got {type(d).__name__}")
    kind = d.get("kind", "planar")
    if kind not in KINDS:
        raise SurereachError(f"unknown kind of arm {kind!r}: one of {', '.join(map(repr, KINDS))}")
    return KINDS[kind].from_dict(d)
