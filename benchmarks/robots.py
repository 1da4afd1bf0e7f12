"""A real robot arm from its own URDF: the body model learned by babbling and its controllers
beside damped least squares on the true model (pinocchio), on the same start/target pairs.

    pip install -r benchmarks/requirements-robots.txt
    python benchmarks/robots.py [--robot panda|ur5] [--steps 500000 1000000] [--pairs 200] [--md benchmarks/robots.md]

The Franka Panda of example-robot-data (default): its 7 joints, sensing panda_link4, panda_link6
and the flange panda_link8 (the hand); the UR5: its 6 joints, forearm_link, wrist_2_link and
tool0. `--pairs` start postures and targets (the hand of another
posture), uniform within the joint limits, seed 11 (the learning seed is 0). For each
controller (the straight one as for_arm sets it, the near slopes' Jacobian refined by the
executed steps; in a corridor, line="corridor"; and with the model's Jacobian alone): reached
at 1 cm and at 3 cm, QoP (hand path / straight line, median over the reached), wander (the hand's largest distance from the start-target line; the share of
trials beyond 0.1 m), the time per reach. The anchor moves the true arm by damped least
squares on pinocchio's Jacobian, under the same step bound (the arm's max_step per joint)
and joint limits, so its QoP is a movement's too; ikpy solves for an end posture only (from
the start posture, its chain read from the same file and cut at the flange).
"""

from __future__ import annotations

import argparse
import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(__file__))
from bench_core import machine, print_report  # noqa: E402
from robot_files import robots_dir  # noqa: E402

ROBOTS = {
    # file, joints, sensed points (the hand last), ikpy's base link and the joint its chain ends with
    "panda": ("panda_description/urdf/panda.urdf", [f"panda_joint{i}" for i in range(1, 8)],
              {"elbow": "panda_link4", "wrist": "panda_link6", "hand": "panda_link8"}, "panda_link0",
              "panda_joint8"),
    # ikpy's chain follows ee_link, which lies where tool0 does (a turned frame at the same point)
    "ur5": ("ur_description/urdf/ur5_robot.urdf", ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint",
                                                   "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"],
            {"elbow": "forearm_link", "wrist": "wrist_2_link", "hand": "tool0"}, "base_link", "ee_fixed_joint"),
}
CAP = 400
"""Steps a reach may take (every controller)."""


def wander(hands: np.ndarray, target: np.ndarray) -> float:
    """The hand's largest distance from the segment start hand -> target."""
    a, b = hands[0], target
    ab = b - a
    t = np.clip(((hands - a) @ ab) / max(float(ab @ ab), 1e-12), 0.0, 1.0)
    return float(np.linalg.norm(hands - (a + t[:, None] * ab), axis=1).max())


def summary(name: str, rows: list[tuple[bool, float, float, float]], tol: float) -> str:
    """One table row; QoP and wander "-" where no movement is executed (NaN)."""
    ok = np.array([r[0] for r in rows])
    qop = np.array([r[1] for r in rows])
    wand = np.array([r[2] for r in rows])
    ms = 1000 * np.mean([r[3] for r in rows])
    moved = not np.all(np.isnan(wand))
    q = f"{np.median(qop[ok]):.2f}" if ok.any() and moved else "-"
    w = (f"{np.median(wand):.3f} | {100 * np.mean(wand > 0.1):.1f}%") if moved else "- | -"
    return f"| {name} | {100 * tol:g} cm | {int(ok.sum())}/{len(rows)} | {q} | {w} | {ms:.1f} |"


def ours(model, starts, targets, params) -> list:
    model.reach(starts[0], targets[0], params=params)      # compiles: not timed
    out = []
    for q0, x in zip(starts, targets):
        t0 = time.perf_counter()
        t = model.reach(q0, x, params=params)
        dt = time.perf_counter() - t0
        out.append((t.success, t.qop, wander(t.hands, x), dt))
    return out


def dls(path: str, arm, starts, targets, tol: float, hand: str) -> list:
    """Damped least squares on pinocchio's model of the same file (`hand` the frame), stepping
    as the plant does."""
    import pinocchio as pin
    model = pin.buildModelFromUrdf(path)
    data = model.createData()
    fid = model.getFrameId(hand)
    idx = [model.joints[model.getJointId(n)].idx_q for n in arm.joint_names]
    lo, hi, step = arm.joint_limits[:, 0], arm.joint_limits[:, 1], arm.max_step

    def hand_and_jacobian(q):
        qp = pin.neutral(model)
        qp[idx] = q
        pin.forwardKinematics(model, data, qp)
        pin.updateFramePlacements(model, data)
        J = pin.computeFrameJacobian(model, data, qp, fid, pin.LOCAL_WORLD_ALIGNED)[:3][:, idx]
        return data.oMf[fid].translation.copy(), J

    out = []
    for q0, x in zip(starts, targets):
        t0 = time.perf_counter()
        q = q0.copy()
        h, J = hand_and_jacobian(q)
        hands = [h]
        for _ in range(CAP):
            e = x - h
            if np.linalg.norm(e) <= tol:
                break
            dq = J.T @ np.linalg.solve(J @ J.T + 1e-4 * np.eye(3), e)
            dq /= max(1.0, float(np.max(np.abs(dq) / step)))
            q = np.clip(q + dq, lo, hi)
            h, J = hand_and_jacobian(q)
            hands.append(h)
        hands = np.array(hands)
        ok = np.linalg.norm(x - h) <= tol
        path = float(np.sum(np.linalg.norm(np.diff(hands, axis=0), axis=1)))
        out.append((bool(ok), path / float(np.linalg.norm(x - hands[0])), wander(hands, x), time.perf_counter() - t0))
    return out


def ikpy_solve(path: str, arm, starts, targets, tol: float, base: str, end: str) -> list:
    """ikpy's inverse kinematics of the same file (its chain from link `base` cut after joint
    `end`, the hand's), from each start posture: an end posture only, no movement (QoP and
    wander not defined); judged by the arm's own kinematics of the solution within the joint
    limits."""
    import warnings
    from ikpy.chain import Chain
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")                   # its notes on the fixed links it keeps inactive
        full = Chain.from_urdf_file(path, base_elements=[base])
    cut = [link.name for link in full.links].index(end) + 1
    nj = arm.n_joints
    chain = Chain(full.links[:cut], active_links_mask=[False] + [True] * nj + [False] * (cut - nj - 1))
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    out = []
    for q0, x in zip(starts, targets):
        t0 = time.perf_counter()
        sol = chain.inverse_kinematics(x, initial_position=np.r_[0.0, q0, np.zeros(cut - nj - 1)])
        dt = time.perf_counter() - t0
        q = np.clip(sol[1:1 + nj], lo, hi)
        out.append((bool(np.linalg.norm(arm.hand(q[None])[0] - x) <= tol), np.nan, np.nan, dt))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[500_000, 1_000_000])
    ap.add_argument("--pairs", type=int, default=200)
    ap.add_argument("--robot", choices=sorted(ROBOTS), default="panda")
    ap.add_argument("--md", default=None)
    args = ap.parse_args()
    import surereach as sr
    from surereach.arms import from_mujoco
    file, joints, points, ik_base, ik_end = ROBOTS[args.robot]
    path = os.path.join(robots_dir(), file)
    arm = from_mujoco(path, joints, points)
    rng = np.random.default_rng(11)
    starts = arm.random_postures(args.pairs, rng)
    targets = arm.hand(arm.random_postures(args.pairs, rng))
    rows = []
    for tol in (0.01, 0.03):
        rows.append(summary("damped least squares, true model (pinocchio)",
                            dls(path, arm, starts, targets, tol, points["hand"]), tol))
    for tol in (0.01, 0.03):
        rows.append(summary("ikpy, true model (an end posture only)",
                            ikpy_solve(path, arm, starts, targets, tol, ik_base, ik_end), tol))
    sr.BodyModel(arm, sr.LearningParams.for_arm(arm), seed=0).learn_more(2_000)      # compiles: not timed
    for steps in args.steps:
        t0 = time.perf_counter()
        model = sr.BodyModel(arm, sr.LearningParams.for_arm(arm), seed=0).learn_more(steps)
        learned = time.perf_counter() - t0
        label = f"{steps:,} steps ({model.posture_net.n_nodes:,} posture nodes, learned in {learned:.1f} s)"
        before = len(rows)
        for kw, name in (({}, "straight"), ({"line": "corridor"}, "straight (corridor)"),
                         ({"jacobian": "model"}, "straight (the model's Jacobian)")):
            for tol in (0.01, 0.03):
                p = sr.ReachParams.for_arm(arm, controller="straight", tolerance=tol, step_cap=CAP, **kw)
                rows.append(summary(f"{name}, {label}", ours(model, starts, targets, p), tol))
        p = sr.ReachParams.for_arm(arm, step_cap=CAP)
        rows.append(summary(f"graph (STD), {label}", ours(model, starts, targets, p), p.tolerance))
        print("\n".join(rows[before:]), flush=True)
    m = machine()
    text = (f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, NumPy {m['numpy']}. Command: "
            f"`python benchmarks/robots.py --robot {args.robot} --steps {' '.join(map(str, args.steps))} "
            f"--pairs {args.pairs}`.\n\n"
            f"{file} (example-robot-data), joints {', '.join(joints)}, hand {points['hand']}; {args.pairs} "
            f"start/target pairs (seed 11); at most {CAP} steps a reach.\n\n"
            "| controller | tolerance | reached | QoP (median) | wander (median, m) | wander > 0.1 m | ms per reach |\n"
            "|---|---:|---:|---:|---:|---:|---:|\n" + "\n".join(rows) + "\n")
    print_report(text, args.md, "robots.py")


if __name__ == "__main__":
    main()
