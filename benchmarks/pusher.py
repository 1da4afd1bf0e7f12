"""The 7-joint arm of Gymnasium's Pusher-v5 in 3-D: a body model learned from 500,000 babbling
steps, reaching the 702-trial protocol, beside a resolved-rate controller with the true
kinematics (MuJoCo's mj_jac) and SAC (benchmarks/rl_baseline.py --arm pusher).

    python benchmarks/pusher.py --seeds 200 201 202 --md benchmarks/pusher.md --json benchmarks/pusher/pusher.json \
        --sac benchmarks/pusher/sac_seed300.json

Learning seeds and trial sets (trial seed = 100 + learning seed) are apart from those the
parameters were looked at with (learning seeds 3 and 11, trial seed 100). The parameters are
``LearningParams.for_arm(arm)`` and ``ReachParams.for_arm(arm, ...)``; the straight controller
is evaluated at tolerance 0.03 m, the others at for_arm's (0.106 m). Times: learning 500,000
steps (after a 2,000-step warm-up that compiles), one 702-trial evaluation (the second of
two, so compilation is not counted). The obstacle: a box of side 0.12 m at the median of the
trials' targets; trials whose start touches it or whose target lies in it are left out of both
counts, and every posture of every trial is checked against the box.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

import surereach as sr
from bench_core import machine, print_report  # noqa: E402  (benchmarks/ is the script's directory)
from surereach.arms import pusher
from surereach.control import run_batch
from surereach.arms.mujoco import PUSHER_JOINTS, pusher_path

STEPS = 500_000
STRAIGHT_TOL = 0.03


def true_resolved_rate(arm, starts, targets, tol, step_cap=2000, seed=0, damping=1e-4):
    """Damped least squares on the true hand Jacobian (MuJoCo's mj_jac at tips_arm's centre of
    mass), the joint step scaled into the arm's max step, a joint that would pass its limit held
    and the step solved again without it, executed by the arm's own plant (its motor noise
    included). Returns per-trial success, steps and hand path."""
    import mujoco
    m = mujoco.MjModel.from_xml_path(str(pusher_path()))
    d = mujoco.MjData(m)
    adr = [m.jnt_qposadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in PUSHER_JOINTS]
    dofs = [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, j)] for j in PUSHER_JOINTS]
    body = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "tips_arm")
    jacp = np.zeros((3, m.nv))
    rng = np.random.default_rng(seed)
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    out = {"success": np.zeros(len(starts), bool), "steps": np.zeros(len(starts), np.int64),
           "path": np.zeros(len(starts))}
    for i, (q, x) in enumerate(zip(starts, targets)):
        q = q.copy()
        hand = arm.hand(q)
        for s in range(step_cap + 1):
            e = x - hand
            if np.linalg.norm(e) <= tol:
                out["success"][i] = True
                break
            if s == step_cap:
                break
            d.qpos[adr] = q
            mujoco.mj_kinematics(m, d)
            mujoco.mj_comPos(m, d)
            mujoco.mj_jac(m, d, jacp, None, d.xipos[body], body)
            J = jacp[:, dofs].copy()
            free = np.ones(arm.n_joints, bool)
            for _ in range(arm.n_joints):      # a joint that would pass its limit is held, the rest solve again
                Jf = J * free
                dq = Jf.T @ np.linalg.solve(Jf @ Jf.T + damping * np.eye(3), e)
                dq *= min(1.0, float(np.min(arm.max_step / np.maximum(np.abs(dq), 1e-12))))
                out_of = free & ((q + dq > hi) | (q + dq < lo))
                if not out_of.any():
                    break
                free &= ~out_of
            q = arm.step(np.clip(q, lo, hi), dq, rng)
            h = arm.hand(q)
            out["path"][i] += np.linalg.norm(h - hand)
            hand = h
            out["steps"][i] = s + 1
    return out


def summary(ok, steps, path, straight) -> dict:
    return {"reached": int(ok.sum()), "qop": float(np.mean(path[ok] / straight[ok])) if ok.any() else float("nan"),
            "mean_steps": float(np.mean(steps[ok])) if ok.any() else float("nan")}


def run_seed(seed: int) -> dict:
    arm = pusher()
    lp = sr.LearningParams.for_arm(arm)
    sr.learn(arm, steps=2_000, params=lp, seed=seed, progress=False)
    t = time.perf_counter()
    model = sr.learn(arm, steps=STEPS, params=lp, seed=seed, progress=False)
    out = {"learn_seconds": time.perf_counter() - t, "posture_nodes": model.posture_net.n_nodes,
           "hand_nodes": model.location_net.n_nodes}
    trial_seed = 100 + seed
    starts, goals = sr.start_goal_set(arm, trial_seed)
    targets = arm.hand(goals)
    straight = np.linalg.norm(arm.hand(starts) - targets, axis=1)
    runs = {"straight": ("STD", sr.ReachParams.for_arm(arm, controller="straight", tolerance=STRAIGHT_TOL)),
            "straight, the model's Jacobian": ("STD", sr.ReachParams.for_arm(arm, controller="straight",
                                                                            tolerance=STRAIGHT_TOL, jacobian="model"))}
    for mode in sr.MODES:
        runs[f"graph {mode}"] = (mode, sr.ReachParams.for_arm(arm))
    runs["approach STD"] = ("STD", sr.ReachParams.for_arm(arm, controller="approach"))
    for name, (mode, rp) in runs.items():
        run_batch(model, starts[:20], targets[:20], "location", mode, params=rp)
        t = time.perf_counter()
        r = run_batch(model, starts, targets, "location", mode, params=rp, seed=trial_seed)
        seconds = time.perf_counter() - t
        ok = r["reason"] == 0
        out[name] = {**summary(ok, r["steps"], r["path"], r["straight"]), "seconds": seconds,
                     "tolerance": rp.tolerance}
    # one box at the targets' median
    centre = np.median(targets, axis=0)
    box = sr.Obstacle.box(centre - 0.06, centre + 0.06)
    keep = np.array([not arm.collides(q, [box]) and not (np.all(x >= box.lo) and np.all(x <= box.hi))
                     for q, x in zip(starts, targets)])
    rp = runs["straight"][1]
    free = run_batch(model, starts[keep], targets[keep], "location", "STD", params=rp, seed=trial_seed)
    blocked_trials = []
    reached = 0
    entered = 0
    for k, i in enumerate(np.flatnonzero(keep)):
        t = model.reach(starts[i], targets[i], obstacles=[box], params=rp, seed=trial_seed + k)
        reached += t.success
        entered += sum(arm.collides(q, [box]) for q in t.postures)
        blocked_trials.append(t.reason)
    reasons = {r: blocked_trials.count(r) for r in sorted(set(blocked_trials))}
    # what the controller avoids against what the box takes: the posture nodes it inhibits (their
    # predicted arm near the box) and those whose true arm meets it
    inhibited = sr.controllers.get("straight").inhibit(model, model.planning_graph(), arm.obstacles([box]), rp)
    true_hit = np.array([arm.collides(q, [box]) for q in model.posture_net.nodes])
    out["obstacle"] = {"trials": int(keep.sum()), "free_reached": int((free["reason"] == 0).sum()),
                       "reached": int(reached), "postures_in_box": int(entered), "reasons": reasons,
                       "box": [list(box.lo), list(box.hi)],
                       "box_from_base": float(np.linalg.norm(centre - arm.base)),
                       "nodes_inhibited": float(inhibited.mean()), "nodes_meeting_box": float(true_hit.mean())}
    t = time.perf_counter()
    rr = true_resolved_rate(arm, starts, targets, STRAIGHT_TOL, seed=trial_seed)
    out["true resolved rate"] = {**summary(rr["success"], rr["steps"], rr["path"], straight),
                                 "seconds": time.perf_counter() - t, "tolerance": STRAIGHT_TOL}
    return out


def mean_sd(values) -> str:
    v = np.asarray(values, float)
    return f"{v.mean():.3g} ± {v.std():.2g}" if len(v) > 1 else f"{v[0]:.3g}"


def report(results: dict, sac: dict | None) -> str:
    seeds = sorted(results)
    first = results[seeds[0]]
    names = [k for k in first if isinstance(first[k], dict) and "reached" in first[k] and k != "obstacle"]
    lines = [f"Machine: {machine().get('cpu', '?')}, {machine()['cores']} cores. Learning seeds {seeds}, "
             f"trial seeds {[100 + s for s in seeds]}, {STEPS:,} learning steps, mean ± sd over seeds.", "",
             "| controller | tolerance (m) | reached of 702 | QoP | mean steps | 702 trials (s) |",
             "|---|---|---|---|---|---|"]
    for n in names:
        col = lambda k: mean_sd([results[s][n][k] for s in seeds])
        lines.append(f"| {n} | {first[n]['tolerance']:g} | {col('reached')} | {col('qop')} | {col('mean_steps')} | "
                     f"{col('seconds')} |")
    if sac:
        c = sac["config"]
        trials = c["trial_seed"] if c.get("trial_seed") is not None else c["seed"]
        for tol, ev in sac.get("sac", {}).get("by_tolerance", {}).items():
            lines.append(f"| SAC, {c['timesteps']:,} env steps (agent seed {c['seed']}; trial set {trials} only) | "
                         f"{tol} | {ev['reached']:.0f} | {ev['qop']:.3g} | {ev['mean_steps']:.3g} | |")
        lines += ["", f"SAC trained {sac['sac']['train_seconds']:.0f} s on `surereach/Reach-v0` with the Pusher arm "
                  f"(episodes of {c['train_episode']} steps, a random start and target each, trained at tolerance "
                  f"{c['tolerances'][0]}), evaluated deterministically on trial set {trials} for at most "
                  f"{c['eval_steps']} steps a trial (`benchmarks/rl_baseline.py --arm pusher --algo sac --timesteps "
                  f"{c['timesteps']} --seed {c['seed']} --tolerances {' '.join(map(str, c['tolerances']))} "
                  f"--no-policy --eval-steps {c['eval_steps']}`)."]
        if trials - 100 in results:
            r = results[trials - 100]
            lines.append(f"On that trial set the body model's straight controller (learning seed {trials - 100}) "
                         f"reached {r['straight']['reached']} at 0.03 m, QoP {r['straight']['qop']:.3g}.")
    lines += ["", "Learning 500,000 steps: " + mean_sd([results[s]["learn_seconds"] for s in seeds]) + " s; posture "
              "nodes " + mean_sd([results[s]["posture_nodes"] for s in seeds]) + ", hand nodes " +
              mean_sd([results[s]["hand_nodes"] for s in seeds]) + ".", "",
              "One box obstacle (straight controller, tolerance 0.03 m), per seed: trials kept, reached without "
              "and with the box, postures inside the box:", ""]
    for s in seeds:
        o = results[s]["obstacle"]
        lines.append(f"- seed {s}: {o['trials']} trials, {o['free_reached']} reached without, {o['reached']} with "
                     f"({o['reached'] / max(o['free_reached'], 1):.1%}), {o['postures_in_box']} postures in the box; "
                     f"endings {o['reasons']}; the box {o['box_from_base']:.2f} m from the base, posture nodes "
                     f"inhibited {o['nodes_inhibited']:.0%} (whose true arm meets it: {o['nodes_meeting_box']:.0%})")
    return "\n".join(lines) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[200, 201, 202])
    ap.add_argument("--md", help="write the report as Markdown here")
    ap.add_argument("--json", help="write the raw results as JSON here")
    ap.add_argument("--sac", help="results of benchmarks/rl_baseline.py --arm pusher (JSON) to show beside")
    ap.add_argument("--from-json", help="report the results of an earlier run (its --json) without running")
    a = ap.parse_args()
    results = {}
    if a.from_json:
        results = {int(k): v for k, v in json.load(open(a.from_json)).items()}
    for s in ([] if a.from_json else a.seeds):
        results[s] = run_seed(s)
        print(json.dumps({s: results[s]}), flush=True)
    if a.json and not a.from_json:
        with open(a.json, "w") as f:
            json.dump(results, f, indent=1)
    sac = json.load(open(a.sac)) if a.sac else None
    print_report(report(results, sac), a.md, "The Pusher arm in 3-D: learned body model, true kinematics, SAC")


if __name__ == "__main__":
    main()
