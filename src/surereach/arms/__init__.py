"""Bodies: the arm seam (:class:`Arm`) and its implementations.

:class:`PlanarArm` is the paper's planar chain, :class:`SerialArm` a chain of revolute
joints in 3-D (read from MuJoCo or URDF files by :func:`from_mujoco`; :func:`pusher` is
Gymnasium's Pusher arm), :class:`ObservedArm` a body known only by a recording of it; every module reads a body through the
interface of :class:`~surereach.arms.base.Arm` and every kernel through its
:class:`~surereach.arms.kinematics.ArmSpec`, so a new kind of body is one class here.
"""

from __future__ import annotations

from ..errors import SurereachError
from .base import Arm
from .kinematics import ArmSpec
from .obstacle import Obstacle, obstacles_array
from .mujoco import from_mujoco, pusher
from .observed import ObservedArm
from .planar import PlanarArm
from .serial import SerialArm

__all__ = ["Arm", "ArmSpec", "Obstacle", "ObservedArm", "PlanarArm", "SerialArm", "arm_from_dict", "from_mujoco", "named_arm",
           "obstacles_array", "pusher"]

KINDS = {"planar": PlanarArm, "serial": SerialArm, "observed": ObservedArm}
"""The kinds of arm a ``to_dict`` may name (its "kind"; a planar arm's dict names none)."""


def arm_from_dict(d: dict) -> Arm:
    """The arm a ``to_dict`` described (a planar arm's dict names no kind: files of 0.1 and 0.2)."""
    if not isinstance(d, dict):
        raise SurereachError(f"an arm is described by a dict, got {type(d).__name__}")
    kind = d.get("kind", "planar")
    if kind not in KINDS:
        raise SurereachError(f"unknown kind of arm {kind!r}: one of {', '.join(map(repr, KINDS))}")
    return KINDS[kind].from_dict(d)


def named_arm(name: str, max_step: float | None = None, noise: float | None = None) -> Arm:
    """The body a command line names: "planar" (the default planar arm), "pusher" (Gymnasium's
    Pusher arm, :func:`pusher`) or the path of an MJCF or URDF file (:func:`from_mujoco`, its
    whole chain of hinge joints); max_step and noise override the body's own."""
    from pathlib import Path
    kw = {k: v for k, v in (("max_step", max_step), ("noise", noise)) if v is not None}
    if name == "planar":
        return PlanarArm(**kw)
    if name == "pusher":
        return pusher(**kw)
    if Path(name).suffix.lower() in (".xml", ".mjcf", ".urdf") or Path(name).exists():
        return from_mujoco(name, **kw)
    raise SurereachError(f"unknown arm {name!r}: give 'planar', 'pusher' or an MJCF or URDF file (.xml, .urdf)")
