"""A kind of body of your own: an arm that pans, lifts its upper arm and bends its elbow in 3-D.

    python examples/elbow_arm.py

Importing this module registers it: its model files load (``BodyModel.load``), and on the
command line ``surereach --plugin elbow_arm learn --arm elbow`` learns it, ``reach`` and
``evaluate`` take its models, as they take the package's own bodies. The class gives what
only it knows (its joints, its points, its reach, how it describes itself) and the
kinematics as the kernels read them, an :class:`~surereach.arms.kinematics.ArmSpec` of a
serial chain; the base class does everything else.
"""

from __future__ import annotations

import numpy as np

from surereach.arms import Arm, joint_table, register
from surereach.arms.base import as_float_array, motor_limits
from surereach.arms.kinematics import SERIAL, make_spec
from surereach.errors import SurereachError


class ElbowArm(Arm):
    """Shoulder pan (about z), shoulder lift and elbow flex (about y), segments `upper` and
    `fore` metres; it senses its elbow and its hand, from a base at the origin."""

    kind = "elbow"

    def __init__(self, upper: float = 0.5, fore: float = 0.4,
                 joint_limits=((-2.9, 2.9), (-1.4, 1.4), (-2.6, 0.0)), max_step=0.089, noise: float = 0.008) -> None:
        self.upper, self.fore = (float(as_float_array(n, v, ())) for n, v in (("upper", upper), ("fore", fore)))
        if not (self.upper > 0 and self.fore > 0):
            raise SurereachError(f"segment lengths must be positive, got upper={upper!r}, fore={fore!r}")
        self.joint_limits = joint_table(joint_limits, 3, continuous=False)
        self.max_step, self.noise = motor_limits(max_step, noise, 3)

    @property
    def point_names(self) -> tuple[str, ...]:
        return ("elbow", "hand")

    @property
    def reach(self) -> float:
        return self.upper + self.fore

    def _build_spec(self):
        lim = self.joint_limits
        y = [0.0, 1.0, 0.0]
        return make_spec(SERIAL, lo=lim[:, 0], hi=lim[:, 1], max_step=self.max_step, noise=self.noise,
                         base=np.zeros(3), frame_pos=[[0, 0, 0], [0, 0, 0], [self.upper, 0, 0]],
                         frame_rot=np.tile(np.eye(3), (3, 1, 1)), axes=[[0, 0, 1], y, y],
                         point_joint=[1, 2], point_offset=[[self.upper, 0, 0], [self.fore, 0, 0]])

    def describe(self) -> str:
        return f"elbow arm, upper arm {self.upper} m, forearm {self.fore} m, joint limits {self.joint_limits.tolist()}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "upper": self.upper, "fore": self.fore,
                "joint_limits": self.joint_limits.tolist(), "max_step": self.max_step.tolist(), "noise": self.noise}

    @classmethod
    def from_dict(cls, d: dict) -> "ElbowArm":
        return cls(d["upper"], d["fore"], d["joint_limits"], d["max_step"], d["noise"])


register(ElbowArm, named={"elbow": ElbowArm})


if __name__ == "__main__":
    import surereach as sr

    arm = ElbowArm()
    model = sr.BodyModel(arm, sr.LearningParams.for_arm(arm), seed=0).learn_more(30_000)
    print(f"{arm.describe()}: {model.posture_net.n_nodes} posture nodes")
    result = sr.evaluate(model, params=sr.ReachParams.for_arm(arm, controller="straight"))
    print(f"straight controller: {result['reached']:.0f} of 702 reached, QoP {result['qop']:.2f}")
