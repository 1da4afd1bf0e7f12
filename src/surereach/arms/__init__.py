"""Bodies: the arm seam (:class:`Arm`), its implementations and the registry of their kinds.

:class:`PlanarArm` is the paper's planar chain, :class:`SerialArm` a chain of revolute
joints in 3-D (read from MuJoCo or URDF files by :func:`from_mujoco`; :func:`pusher` is
Gymnasium's Pusher arm), :class:`ObservedArm` a body known only by a recording of it. Every
module reads a body through the interface of :class:`~surereach.arms.base.Arm` (its
capabilities: ``has_kinematics``, ``planar_chain``, ``scaled_defaults``, ``in_plane``, the
joints' ``continuous``) and every kernel through its
:class:`~surereach.arms.kinematics.ArmSpec`, so a new kind of body is one class and one
:func:`register` line (here, or from a plugin).
"""

from __future__ import annotations

from .base import Arm, joint_table
from .kinematics import ArmSpec
from .kinds import ArmKind, arm_from_dict, get, named_arm, names, register
from .obstacle import Obstacle, obstacles_array
from .mujoco import from_mujoco, pusher
from .observed import ObservedArm
from .planar import PlanarArm
from .serial import SerialArm

__all__ = ["Arm", "ArmKind", "ArmSpec", "Obstacle", "ObservedArm", "PlanarArm", "SerialArm", "arm_from_dict",
           "from_mujoco", "get", "joint_table", "named_arm", "names", "obstacles_array", "pusher", "register"]

register(PlanarArm, named={"planar": PlanarArm})
register(SerialArm, named={"pusher": pusher}, files={".xml": from_mujoco, ".mjcf": from_mujoco, ".urdf": from_mujoco})
register(ObservedArm)
