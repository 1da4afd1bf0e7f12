"""The straight controller beside the paper's graph controller: reached and QoP at three
tolerances, posture goals and the Fig. 3 obstacles, on held-out learning seeds, and the
time of a 702-trial evaluation (compilation excluded, best of 5).

    python benchmarks/straight_report.py --seeds 200 201 202 203 --sets 3 --md benchmarks/straight_report.md \
        [--rl rl_seed200.json rl_seed201.json ...]

Beside the learned controllers: a resolved-rate controller given the arm's true kinematics
(`true_kinematics_reach`, the physical-limit anchor: what a straight line alone can do within
the joint limits), and, from the JSON files of benchmarks/rl_baseline.py run on the same seeds
and trial sets (`--seed S --trial-seed 10*S --sets N --tolerances 0.2 0.1 0.05`), the model-free
agents.

Reached: successes per set of 702, mean ± sd over learning seeds (each the mean of its sets);
QoP: the mean over reached trials, mean ± sd over seeds. Learning seeds 0, 1 and 100-101 were
used while the controller's constants were chosen; the report's seeds (default 200-203) are others.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

import surereach as sr
from surereach.evaluation import FIG3_OBSTACLES
from bench_core import print_report  # noqa: E402  (benchmarks/ is the script's directory)

TUNING_SEEDS = (0, 1, 100, 101)
"""Learning seeds used while the straight controller's constants were chosen."""
REPORT_SEEDS = (200, 201, 202, 203)
"""The report's learning seeds by default: held out from the tuning."""


def true_kinematics_reach(arm, starts, targets, tol, rng, hand_step=0.05, damping=0.05,
                          step_cap=2000, patience=100):
    """The physical-limit anchor: resolved-rate control given the arm's true kinematics.

    Each step moves the hand `hand_step` straight toward the target by damped least squares on
    the analytic Jacobian; joints at a limit that the step would push further are frozen and
    the step solved again; the joint step is scaled into the arm's bounded step; the arm adds
    its motor noise. A trial ends reached, at `step_cap`, or when its best distance has not
    improved for `patience` steps. Vectorised over trials. Returns success, hand path length,
    straight distance and steps per trial.
    """
    q = np.array(starts, float)
    n, nj = q.shape
    lo, hi, ms = arm.joint_limits[:, 0], arm.joint_limits[:, 1], arm.max_step
    hand = arm.hand(q)
    straight = np.linalg.norm(targets - hand, axis=1)
    path, steps = np.zeros(n), np.zeros(n, int)
    best, since = straight.copy(), np.zeros(n, int)
    live, ok = straight >= tol, straight < tol
    eye = np.eye(2) * damping ** 2
    for _ in range(step_cap):
        idx = np.flatnonzero(live)
        if not idx.size:
            break
        pts = arm.forward(q[idx])                       # (m, nj, 2)
        h = pts[:, -1]
        base = np.concatenate([np.zeros((idx.size, 1, 2)), pts[:, :-1]], axis=1)
        r = h[:, None, :] - base
        J = np.stack([-r[..., 1], r[..., 0]], axis=1)   # (m, 2, nj)
        e = targets[idx] - h
        d = np.linalg.norm(e, axis=1, keepdims=True)
        v = e * np.minimum(1.0, hand_step / d)
        free = np.ones((idx.size, nj))
        for _pass in range(2):
            Jf = J * free[:, None, :]
            dq = np.einsum("mji,mj->mi", Jf, np.linalg.solve(Jf @ Jf.transpose(0, 2, 1) + eye, v[..., None])[..., 0])
            qi = q[idx]
            free = np.where(((qi <= lo + 1e-9) & (dq < 0)) | ((qi >= hi - 1e-9) & (dq > 0)), 0.0, free)
        dq *= np.minimum(1.0, 1.0 / np.max(np.abs(dq) / ms, axis=1, keepdims=True).clip(1e-12))
        noise = rng.standard_normal((idx.size, nj)) * arm.noise
        q[idx] = np.clip(q[idx] + np.clip(dq + noise, -ms, ms), lo, hi)
        h2 = arm.hand(q[idx])
        path[idx] += np.linalg.norm(h2 - h, axis=1)
        steps[idx] += 1
        dist = np.linalg.norm(targets[idx] - h2, axis=1)
        better = dist < best[idx] - 1e-6
        best[idx] = np.where(better, dist, best[idx])
        since[idx] = np.where(better, 0, since[idx] + 1)
        ok[idx] = dist < tol
        live[idx] = ~ok[idx] & (since[idx] < patience)
    return {"success": ok, "path": path, "straight": straight, "steps": steps}


def anchor_rows(arm, seeds, sets, tolerances=(0.2, 0.1, 0.05)):
    """The true-kinematics anchor on the report's trial sets (needs no learned model)."""
    rows = {}
    for seed in seeds:
        for tol in tolerances:
            per = []
            for k in range(sets):
                starts, goals = sr.start_goal_set(arm, 10 * seed + k)
                r = true_kinematics_reach(arm, starts, arm.hand(goals), tol, np.random.default_rng(10 * seed + k))
                okk = r["success"]
                per.append((okk.sum(), np.mean(r["path"][okk] / r["straight"][okk]), r["steps"][okk].mean()))
            rows.setdefault(f"location, tolerance {tol}", []).append(tuple(np.mean(per, axis=0)))
    return rows


ORDER = ["graph STD", "graph best", "straight", "true kinematics", "SAC", "PPO"]

SETTINGS = {
    "graph STD": dict(controller="graph"),
    "graph best (motor=node, approach 60)": dict(controller="approach", motor="node", approach_steps=60),
    "straight": dict(controller="straight"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=list(REPORT_SEEDS),
                    help="learning seeds (default 200-203: none of the seeds the controller was tuned on)")
    ap.add_argument("--sets", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--rl", nargs="*", default=[], help="rl_baseline.py JSON files, one per learning seed")
    ap.add_argument("--json")
    ap.add_argument("--md", help="write the report as Markdown here")
    a = ap.parse_args()
    rows = {}
    for seed in a.seeds:
        m = sr.learn(steps=a.steps, seed=seed, progress=False)
        for name, kw in SETTINGS.items():
            for tol in (0.2, 0.1, 0.05):
                r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, params=sr.ReachParams(tolerance=tol, **kw))
                rows.setdefault((name, f"location, tolerance {tol}"), []).append((r["reached"], r["qop"],
                                                                                  r["mean_steps"]))
            r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, goal="posture", params=sr.ReachParams(**kw))
            rows.setdefault((name, "posture goals"), []).append((r["reached"], r["qop"], r["mean_steps"]))
            r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, obstacles=FIG3_OBSTACLES,
                            params=sr.ReachParams(**kw))
            rows.setdefault((name, "Fig. 3 obstacles, tolerance 0.2"), []).append((r["reached"], r["qop"],
                                                                                   r["mean_steps"]))
        print(f"seed {seed} done", flush=True)
    arm = sr.PlanarArm()
    t = time.perf_counter()
    for what, v in anchor_rows(arm, a.seeds, a.sets).items():
        rows[("true kinematics (DLS, anchor)", what)] = v
    anchor_s = (time.perf_counter() - t) / (3 * len(a.seeds) * a.sets)
    rl_timing = {}
    for path in a.rl:
        with open(path) as f:
            rl = json.load(f)
        c = rl["config"]
        if c["trial_seed"] != 10 * c["seed"] or c["seed"] not in a.seeds or c["sets"] != a.sets:
            raise SystemExit(f"{path}: not run on this report's seeds and trial sets (--trial-seed 10*seed, --sets {a.sets})")
        for algo in rl["config"]["algos"]:
            name = f"{algo.upper()} ({rl['config']['timesteps']:,} env steps)"
            for tol, r in rl[algo]["by_tolerance"].items():
                rows.setdefault((name, f"location, tolerance {float(tol)}"), []).append(
                    (r["reached"], r["qop"], r["mean_steps"]))
                rl_timing.setdefault(name, []).append(r["eval_seconds"] / rl["config"]["sets"])
    m = sr.learn(steps=a.steps, seed=a.seeds[0], progress=False)
    timing = {}
    for name, kw in SETTINGS.items():
        p = sr.ReachParams(**kw)
        sr.evaluate(m, "STD", params=p)
        best = np.inf
        for _ in range(5):
            t = time.perf_counter()
            sr.evaluate(m, "STD", params=p)
            best = min(best, time.perf_counter() - t)
        timing[name] = best
    lines = [f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, "
             f"NumPy {np.__version__}; {a.steps:,} learning steps, learning seeds {a.seeds}, {a.sets} trial "
             f"sets of 702 each (`python benchmarks/straight_report.py --seeds {' '.join(map(str, a.seeds))} "
             f"--sets {a.sets} --steps {a.steps} --md {a.md}`)", "",
             "| controller | trials | reached of 702 | QoP | mean steps |", "|---|---|---|---|---|"]
    out = []
    for (name, what), v in sorted(rows.items(), key=lambda kv: ORDER.index(kv[0][0].split(" (")[0])):
        v = np.array(v)
        lines.append(f"| {name} | {what} | {v[:, 0].mean():.1f} ± {v[:, 0].std():.1f} | "
                     f"{v[:, 1].mean():.3f} ± {v[:, 1].std():.3f} | {v[:, 2].mean():.1f} |")
        out.append({"controller": name, "trials": what, "reached": v[:, 0].tolist(), "qop": v[:, 1].tolist(),
                    "mean_steps": v[:, 2].tolist()})
    lines += ["", "| controller | 702-trial evaluation, s (best of 5, compilation excluded) |", "|---|---|"]
    lines += [f"| {name} | {t:.3f} |" for name, t in timing.items()]
    lines += [f"| true kinematics (DLS, anchor), vectorised NumPy | {anchor_s:.3f} (mean) |"]
    lines += [f"| {name}, policy network in the Gymnasium loop | {np.mean(t):.1f} (mean) |"
              for name, t in rl_timing.items()]
    text = "\n".join(lines) + "\n"
    print_report(text, a.md, "The straight controller beside the graph controller")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": out, "timing": timing, "seeds": a.seeds, "sets": a.sets, "steps": a.steps}, f, indent=1)


if __name__ == "__main__":
    main()
