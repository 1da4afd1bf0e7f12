"""Random babbling's redraw rate on the 7-joint arm: how fast the graph controller's reach count
grows with learning steps for the default (calibrated on 3 joints) and other redraw rates.

The exploration experiment (`surereach experiment exploration`) compares strategies at the
default babbling; this asks whether random babbling itself, with commands redrawn more often,
learns the 7-joint body faster. The arm and theta_P are the exploration experiment's 7-joint
ones (surereach.experiments.config.jointed_arm); STD, location goals, one set of 702 trials.

    python benchmarks/babbling_7joints.py --runs 10 --md benchmarks/babbling_7joints.md
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import platform
import time

import numpy as np

REDRAWS = (0.082, 0.2, 0.4)
MARKS = (20_000, 50_000, 100_000, 500_000)


def one_run(job):
    redraw, seed = job
    import surereach as sr
    from surereach.evaluation import evaluate
    from surereach.experiments.config import jointed_arm
    with sr.threads(1):
        arm, params = jointed_arm(7, sr.PlanarArm(), sr.LearningParams(babble_redraw=redraw))
        model = sr.BodyModel(arm, params, seed=seed)
        out = []
        for m in MARKS:
            model.learn_more(m - model.steps)
            r = evaluate(model, "STD")
            out.append((m, r["reached"], r["qop"], model.posture_net.n_nodes))
        return redraw, seed, out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--md", default=None)
    args = ap.parse_args()
    t0 = time.perf_counter()
    jobs = [(r, s) for r in REDRAWS for s in range(args.runs)]
    with mp.get_context("spawn").Pool(2) as pool:
        results = pool.map(one_run, jobs)
    lines = [f"# Random babbling's redraw rate, 7 joints ({args.runs} learning runs, seeds 0-{args.runs - 1}; "
             "STD, location goals, trial set 0)", "",
             f"`python benchmarks/babbling_7joints.py --runs {args.runs}`; {platform.machine()}, {os.cpu_count()} cores, "
             f"2 processes, {time.perf_counter() - t0:.0f} s in all.", "",
             "| babble_redraw | " + " | ".join(f"{m:,} steps: reached | QoP | posture nodes" for m in MARKS) + " |",
             "|---|" + "---|---|---|" * len(MARKS)]
    for redraw in REDRAWS:
        runs = [out for r, _, out in results if r == redraw]
        cells = []
        for k in range(len(MARKS)):
            reached = np.array([run[k][1] for run in runs])
            qop = np.array([run[k][2] for run in runs])
            nodes = np.array([run[k][3] for run in runs])
            cells.append(f"{reached.mean():.1f} ± {reached.std():.1f} | {qop.mean():.2f} ± {qop.std():.2f} | "
                         f"{nodes.mean():,.0f}")
        label = f"{redraw:g}" + (" (default)" if redraw == 0.082 else "")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    md = "\n".join(lines) + "\n"
    print(md)
    if args.md:
        with open(args.md, "w") as f:
            f.write(md)


if __name__ == "__main__":
    main()
