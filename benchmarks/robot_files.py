"""Robot files as they are shipped, judged by an independent reader: every URDF of the
`example-robot-data` package opened by surereach.arms.from_mujoco with its defaults, and the
arms among them (one chain from the root) checked against pinocchio's forward kinematics of
the same file, on random postures.

    pip install -r benchmarks/requirements-robots.txt
    python benchmarks/robot_files.py [--postures 1000] [--md benchmarks/robot_files.md]

For each URDF: whether it opens with every default (and else the one-line reason), its
number of joints; for the arms named in ARMS, the largest distance between surereach's and
pinocchio's position of the named frame (the flange or tool frame as the hand), over
`--postures` uniform random postures.
"""

from __future__ import annotations

import argparse
import glob
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_core import machine, print_report  # noqa: E402

ARMS = {
    "panda_description/urdf/panda.urdf": ([f"panda_joint{i}" for i in range(1, 8)], "panda_link8"),
    "ur_description/urdf/ur5_robot.urdf": (None, "tool0"),
    "ur_description/urdf/ur3_robot.urdf": (None, "tool0"),
    "ur_description/urdf/ur10_robot.urdf": (None, "tool0"),
    "xarm_description/urdf/xarm7.urdf": (None, "link7"),
    "z1_description/urdf/z1.urdf": (None, "link06"),
}
"""Arms checked against pinocchio: file -> (chain joints or None for the file's hinges, the hand's frame)."""


def robots_dir() -> str:
    """The robots folder the example-robot-data wheel installs (cmeel.prefix/share/...)."""
    for entry in sys.path:
        d = os.path.join(entry, "cmeel.prefix", "share", "example-robot-data", "robots")
        if os.path.isdir(d):
            return d
    raise SystemExit("example-robot-data is not installed: pip install -r benchmarks/requirements-robots.txt, "
                     "or give --robots DIR")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--postures", type=int, default=1000)
    ap.add_argument("--md", default=None)
    ap.add_argument("--robots", default=None, help="the robots folder (default: the installed example-robot-data's)")
    args = ap.parse_args()
    import pinocchio as pin
    import surereach as sr
    from surereach.arms import from_mujoco
    root = args.robots or robots_dir()
    files = sorted(glob.glob(os.path.join(root, "**", "*.urdf"), recursive=True))
    rows, opened = [], 0
    for f in files:
        short = os.path.relpath(f, root)
        try:
            arm = from_mujoco(f)
            opened += 1
            rows.append(f"| {short} | opens | {arm.n_joints} | |")
        except sr.SurereachError as exc:
            rows.append(f"| {short} | refused | | {str(exc).replace(f, os.path.basename(f))[:110]} |")
    judged = []
    for short, (joints, frame) in ARMS.items():
        path = os.path.join(root, short)
        if not os.path.exists(path):
            continue
        arm = from_mujoco(path, joints, points=[frame])
        model = pin.buildModelFromUrdf(path)
        data = model.createData()
        fid = model.getFrameId(frame)
        q = arm.random_postures(args.postures, np.random.default_rng(0))
        ours = arm.hand(q)
        err = 0.0
        for k in range(q.shape[0]):
            qp = pin.neutral(model)
            for j, name in enumerate(arm.joint_names):
                jid = model.getJointId(name)
                qp[model.joints[jid].idx_q] = q[k, j]
            pin.forwardKinematics(model, data, qp)
            pin.updateFramePlacements(model, data)
            err = max(err, float(np.abs(data.oMf[fid].translation - ours[k]).max()))
        judged.append(f"| {short} | {frame} | {arm.n_joints} | {err:.1e} |")
    m = machine()
    text = (f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, NumPy {m['numpy']}; pinocchio "
            f"{pin.__version__}. Command: `python benchmarks/robot_files.py --postures {args.postures}`.\n\n"
            f"## Every URDF of example-robot-data, every default\n\n{opened} of {len(files)} open.\n\n"
            "| file | with every default | joints | reason |\n|---|---|---:|---|\n" + "\n".join(rows) +
            f"\n\n## Arms against pinocchio ({args.postures} random postures)\n\n"
            "| file | hand (frame) | joints | largest distance from pinocchio's (m) |\n|---|---|---:|---:|\n"
            + "\n".join(judged) + "\n")
    print_report(text, args.md, "robot_files.py")


if __name__ == "__main__":
    main()
