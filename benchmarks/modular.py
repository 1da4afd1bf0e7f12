"""The modular body model (posture modules, surereach.modular) beside one posture space on a
7-joint planar arm: equal segments summing to the default arm's length, limits +-2 rad,
theta_P = 0.4 * sqrt(7 / 3), 500,000 learning steps, tolerance 0.1, one 702-trial set per
learning seed (the set's seed = the learning seed).

    python benchmarks/modular.py --seeds 0 1 2 --md benchmarks/modular.md
    python benchmarks/modular.py --tune            # the tuning seed (100) and the variants tried

Reported per model and mode (and for the straight controller: on one posture space its hinge
slopes and the graph's routes where the line fails; on modules the composed local forward
models and the modules' graph controller from where the line stalls): posture nodes, learning time, reached of 702, QoP (mean over
reached trials), mean steps and the time of one 702-trial evaluation (best of two), mean ±
sd over learning seeds; compilation excluded. Seeds 100 and up were used to
choose the design (the tuning notes in surereach/modular.py and docs/modular.md); the
seeds reported here are apart from them.
"""

from __future__ import annotations

import argparse
import math
import platform
import time

import numpy as np

import surereach as sr
from surereach.arms.planar import DEFAULT_LENGTHS
from bench_core import print_report  # noqa: E402  (benchmarks/ is the script's directory)

MODES = ("STD", "1ACT", "ALLACT", "NNEM")


def arm7() -> sr.PlanarArm:
    nj = 7
    return sr.PlanarArm(lengths=[sum(DEFAULT_LENGTHS) / nj] * nj, joint_limits=[(-2.0, 2.0)] * nj)


def run(seed: int, steps: int, modules, modes, tolerance: float) -> dict:
    arm = arm7()
    lp = sr.LearningParams(theta_p=0.4 * math.sqrt(7 / 3), posture_modules=modules)
    t = time.perf_counter()
    m = sr.learn(arm, steps=steps, params=lp, seed=seed, progress=False)
    out = {"learn_s": time.perf_counter() - t, "nodes": m.posture_nodes}
    for mode in list(modes) + ["straight"]:
        rp = sr.ReachParams(tolerance=tolerance, **({"controller": "straight"} if mode == "straight" else {}))
        times = []
        for _ in range(2):
            t = time.perf_counter()
            r = sr.evaluate(m, "STD" if mode == "straight" else mode, sets=1, seed=seed, params=rp)
            times.append(time.perf_counter() - t)
        out[mode] = (r["reached"], r["qop"], r["mean_steps"], min(times))
        print(seed, modules, mode, r["reached"], round(r["qop"], 3), round(r["mean_steps"], 1),
              round(min(times), 2), flush=True)
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=500_000)
    ap.add_argument("--tolerance", type=float, default=0.1)
    ap.add_argument("--modes", nargs="+", default=list(MODES))
    ap.add_argument("--tune", action="store_true", help="run the tuning seed (100) only")
    ap.add_argument("--md", help="write the report as Markdown here")
    a = ap.parse_args()
    seeds = [100] if a.tune else a.seeds
    rows = {"one posture space": [], "posture modules (auto: joints 1-3, 4-5, 6-7)": []}
    for modules in (None, "auto"):      # compile first, so learning times are the learning's
        lp = sr.LearningParams(theta_p=0.4 * math.sqrt(7 / 3), posture_modules=modules)
        sr.learn(arm7(), steps=20_000, params=lp, seed=999, progress=False)
    for seed in seeds:
        for name, modules in zip(rows, (None, "auto")):
            rows[name].append(run(seed, a.steps, modules, a.modes, a.tolerance))
    lines = [f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, NumPy "
             f"{np.__version__}, 2 threads; 7 planar joints, {a.steps:,} learning steps, learning seeds {seeds} "
             f"(each with its own 702-trial set), tolerance {a.tolerance} "
             f"(`python benchmarks/modular.py --seeds {' '.join(map(str, seeds))} --md {a.md}`)", "",
             "| model | posture nodes | learning, s | mode | reached of 702 | QoP | mean steps | 702 trials, s |",
             "|---|---|---|---|---|---|---|---|"]
    for name, runs in rows.items():
        nodes = np.array([r["nodes"] for r in runs])
        learn = np.array([r["learn_s"] for r in runs])
        for i, mode in enumerate(list(a.modes) + ["straight"]):
            v = np.array([r[mode] for r in runs])
            head = (f"| {name} | {nodes.mean():,.0f} ± {nodes.std():,.0f} | {learn.mean():.2f} |" if i == 0
                    else "| | | |")
            lines.append(f"{head} {mode} | {v[:, 0].mean():.1f} ± {v[:, 0].std():.1f} | {v[:, 1].mean():.2f} ± "
                         f"{v[:, 1].std():.2f} | {v[:, 2].mean():.1f} | {v[:, 3].mean():.2f} |")
    lines += ["", "Learning times exclude compilation (a short warm-up learning runs first); evaluation times are "
              "the best of two runs."]
    print_report("\n".join(lines) + "\n", a.md, "Posture modules beside one posture space, 7 planar joints")


if __name__ == "__main__":
    main()
