"""SURE_REACH's flexibility, measured: the final posture near the start, reaching with a frozen
joint or a joint range beside the target, and two-target sequences with and without
anticipation (surereach.constraints, control.reach_sequence).

    python benchmarks/constraints.py --seeds 300 301 --steps 100000 --json benchmarks/constraints/report.json \
        --md benchmarks/constraints.md

On each learning seed's model (default arm, `--steps` babbling steps), one 702-trial set
(`start_goal_set(arm, seed)`):

- *posture near the start* (STD, no constraint): for every reached trial, the joint-space
  distance from the start to the final posture, and the mean distance from the start to the
  postures of the target's goal manifold (the nodes STD's goal activation activates).
- *frozen*: trial i freezes one joint, drawn uniformly by a generator seeded with the set's
  seed, at its start angle. Whether the target can be reached that way is decided with the
  true arm by dense sampling (`constraints.reachable`: a regular grid of `--samples` postures
  over the free joints within their limits; feasible when a grid posture puts the hand within
  tolerance). Per controller: reached of the feasible trials, reported infeasible, and
  whether the held joint moved at any step (it must not: the plant zeroes its command and its
  noise).
- *range*: trial i restricts one joint (drawn as above) to a 1-rad range centred on the goal
  posture's own angle (clipped to the limits), so every trial is feasible (the goal posture is a
  witness). Per controller: reached, and every reached final posture inside its range.
- *sequences*: `--sequences` triples (start, target 1, target 2) of the set's 27 postures,
  drawn by the set's seed; total steps, total hand path and targets reached with and without
  anticipation (kappa `--kappa`, chosen on the tuning seeds named below, not on the report's).
"""

from __future__ import annotations

import argparse
import json
import platform
import time
from pathlib import Path

import numpy as np

import surereach as sr
from surereach.constraints import reachable
from surereach.control import goal_set

TUNING_SEEDS = (0, 1)
"""Learning seeds on which anticipation's kappa was chosen (sets 0, 1)."""
CONTROLLERS = ("graph", "approach", "straight")


def _posture_near_start(m, starts, goals):
    out = sr.control.run_batch(m, starts, goals, "location")
    near, manifold = [], []
    for t in np.flatnonzero(out["reason"] == 0):
        traj = m.reach(starts[t], goals[t], seed=int(t))
        gs = goal_set(m, goals[t])
        nodes = m.posture_net.nodes[gs.nodes]
        near.append(float(np.linalg.norm(traj.postures[-1] - starts[t])))
        manifold.append(float(np.mean(np.linalg.norm(nodes - starts[t], axis=1))))
    return {"trials": len(near), "final_from_start": float(np.mean(near)),
            "manifold_from_start": float(np.mean(manifold)),
            "nearer_share": float(np.mean(np.array(near) < np.array(manifold)))}


def _frozen(m, starts, goals, set_seed, samples, tol):
    rng = np.random.default_rng(set_seed)
    joints = rng.integers(0, m.arm.n_joints, len(starts))
    feasible = np.array([reachable(m.arm, starts[t], goals[t], [sr.Frozen(int(joints[t]))], tol, samples)
                         for t in range(len(starts))])
    res = {"feasible": int(feasible.sum()), "trials": len(starts)}
    for ctrl in CONTROLLERS:
        p = sr.ReachParams(controller=ctrl)
        ok = np.zeros(len(starts), bool)
        infeasible = moved = 0
        steps = []
        for t in range(len(starts)):
            traj = m.reach(starts[t], goals[t], params=p, seed=t, constraints=[sr.Frozen(int(joints[t]))])
            ok[t] = traj.success
            infeasible += traj.reason == "infeasible"
            moved += bool(np.any(traj.postures[:, joints[t]] != starts[t][joints[t]]))
            if traj.success:
                steps.append(traj.steps)
        res[ctrl] = {"reached_feasible": int((ok & feasible).sum()), "reached_infeasible": int((ok & ~feasible).sum()),
                     "reported_infeasible": int(infeasible), "held_moved": int(moved),
                     "share": float((ok & feasible).sum() / max(1, feasible.sum())),
                     "mean_steps": float(np.mean(steps)) if steps else float("nan")}
    return res


def _ranges(m, starts, goals, goal_postures, set_seed):
    rng = np.random.default_rng(set_seed + 1)
    joints = rng.integers(0, m.arm.n_joints, len(starts))
    lim = m.arm.joint_limits
    res = {"trials": len(starts)}
    for ctrl in CONTROLLERS:
        p = sr.ReachParams(controller=ctrl)
        free = sr.control.run_batch(m, starts, goals, "location", params=p)
        reached = inside = 0
        steps = []
        for t in range(len(starts)):
            j = int(joints[t])
            c = float(goal_postures[t, j])
            lo, hi = max(lim[j, 0], c - 0.5), min(lim[j, 1], c + 0.5)
            traj = m.reach(starts[t], goals[t], params=p, seed=t, constraints=[sr.JointRange(j, lo, hi)])
            if traj.success:
                reached += 1
                inside += lo <= traj.postures[-1, j] <= hi
                steps.append(traj.steps)
        ok = free["reason"] == 0
        res[ctrl] = {"reached": reached, "inside": inside, "unconstrained_reached": int(ok.sum()),
                     "mean_steps": float(np.mean(steps)), "unconstrained_mean_steps": float(np.mean(free["steps"][ok])),
                     "unconstrained_qop": float(np.nanmean(free["qop"][ok]))}
    return res


def sequences(m, set_seed, n, kappa, params=None):
    """Totals over n two-target sequences of the set's postures, with and without anticipation."""
    P = sr.start_goal_set(m.arm, set_seed)[0][::26]          # the 27 postures
    rng = np.random.default_rng(set_seed + 2)
    triples = [rng.choice(len(P), 3, replace=False) for _ in range(n)]
    hands = m.arm.hand(P)
    out = {}
    for anticipate in (False, True):
        steps = path = reached = 0
        for k, (a, b, c) in enumerate(triples):
            seq = m.reach_sequence(P[a], [hands[b], hands[c]], params=params, seed=k, anticipate=anticipate,
                                   kappa=kappa)
            steps += sum(t.steps for t in seq)
            path += sum(t.path_length for t in seq)
            reached += sum(t.success for t in seq)
        out["anticipation" if anticipate else "greedy"] = {"steps": steps, "path": path, "reached": reached}
    out["step_saving"] = 1.0 - out["anticipation"]["steps"] / out["greedy"]["steps"]
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[300, 301])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--samples", type=int, default=100_000)
    ap.add_argument("--sequences", type=int, default=200)
    ap.add_argument("--kappa", type=float, default=sr.control.ANTICIPATION)
    ap.add_argument("--parts", nargs="+", default=["near", "frozen", "range", "sequences"])
    ap.add_argument("--json", type=Path, required=True)
    args = ap.parse_args(argv)
    report = {"machine": platform.processor() or platform.machine(), "args": vars(args) | {"json": str(args.json)},
              "seeds": {}}
    for seed in args.seeds:
        t0 = time.time()
        m = sr.learn(steps=args.steps, seed=seed, progress=False)
        starts, goal_postures = sr.start_goal_set(m.arm, seed)
        goals = m.arm.hand(goal_postures)
        r = report["seeds"][str(seed)] = {}
        parts = {"near": lambda: _posture_near_start(m, starts, goals),
                 "frozen": lambda: _frozen(m, starts, goals, seed, args.samples, sr.ReachParams().tolerance),
                 "range": lambda: _ranges(m, starts, goals, goal_postures, seed),
                 "sequences": lambda: sequences(m, seed, args.sequences, args.kappa)}
        for part in args.parts:
            r[part] = parts[part]()
            r["seconds"] = time.time() - t0
            print(seed, part, json.dumps(r[part], default=_plain), flush=True)
            # written after every part: a crash loses at most the part that was running
            args.json.parent.mkdir(parents=True, exist_ok=True)
            args.json.write_text(json.dumps(report, indent=1, default=_plain) + "\n")


def _plain(x):
    """NumPy scalars as plain numbers, for JSON."""
    return x.item()


if __name__ == "__main__":
    main()
