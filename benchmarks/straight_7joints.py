"""The straight controller on a 7-joint planar arm beside the graph controller's best
option: equal segments summing to the default arm's length, limits +-2 rad,
theta_P = 0.4 * sqrt(7 / 3), 500,000 learning steps, one 702-trial set per learning seed.

    python benchmarks/straight_7joints.py --seeds 0 1 --md benchmarks/straight_7joints.md

Reported per controller: reached of 702 and QoP (mean over reached trials), mean ± sd
over learning seeds, and the time of one 702-trial evaluation (the first, compilation
included only for the first controller that runs; see the note in the report).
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

SETTINGS = {
    "straight (hinge slopes, the default)": dict(controller="straight"),
    "straight (fitted slopes)": dict(controller="straight", slopes="fit"),
    "graph best (motor=node, approach 60)": dict(controller="approach", motor="node", approach_steps=60),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--steps", type=int, default=500_000)
    ap.add_argument("--tolerance", type=float, default=0.1)
    ap.add_argument("--md", help="write the report as Markdown here")
    a = ap.parse_args()
    nj = 7
    arm = sr.PlanarArm(lengths=[sum(DEFAULT_LENGTHS) / nj] * nj, joint_limits=[(-2.0, 2.0)] * nj)
    lp = sr.LearningParams(theta_p=0.4 * math.sqrt(nj / 3))
    rows, learning = {}, []
    for seed in a.seeds:
        t = time.perf_counter()
        m = sr.learn(arm, steps=a.steps, params=lp, seed=seed, progress=False)
        learning.append((time.perf_counter() - t, m.posture_net.n_nodes))
        for name, kw in SETTINGS.items():
            t = time.perf_counter()
            r = sr.evaluate(m, "STD", sets=1, seed=seed, params=sr.ReachParams(tolerance=a.tolerance, **kw))
            rows.setdefault(name, []).append((r["reached"], r["qop"], r["mean_steps"], time.perf_counter() - t))
            print(seed, name, r["reached"], round(r["qop"], 3), flush=True)
    lt = np.array(learning)
    lines = [f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, NumPy {np.__version__}; "
             f"7 joints, {a.steps:,} learning steps ({lt[:, 0].mean():.1f} s, {lt[:, 1].mean():,.0f} posture nodes on "
             f"average), learning seeds {a.seeds}, one set of 702 trials each, tolerance {a.tolerance} "
             f"(`python benchmarks/straight_7joints.py --seeds {' '.join(map(str, a.seeds))} --steps {a.steps} "
             f"--tolerance {a.tolerance} --md {a.md}`)", "",
             "| controller | reached of 702 | QoP | mean steps | 702-trial evaluation, s |", "|---|---|---|---|---|"]
    for name, v in rows.items():
        v = np.array(v)
        lines.append(f"| {name} | {v[:, 0].mean():.1f} ± {v[:, 0].std():.1f} | {v[:, 1].mean():.3f} ± {v[:, 1].std():.3f} "
                     f"| {v[:, 2].mean():.1f} | {v[:, 3].mean():.1f} |")
    lines += ["", "Evaluation times include Numba compilation on the first seed (the controllers' loops "
              "are compiled for the 7-joint arrays once per process)."]
    text = "\n".join(lines) + "\n"
    print_report(text, a.md, "The straight controller on seven joints")


if __name__ == "__main__":
    main()
