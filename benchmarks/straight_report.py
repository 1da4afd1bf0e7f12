"""The straight controller beside the paper's graph controller: reached and QoP at three
tolerances, posture goals and the Fig. 3 obstacles, on held-out learning seeds, and the
time of a 702-trial evaluation (compilation excluded, best of 5).

    python benchmarks/straight_report.py --seeds 100 101 102 --sets 3 --md benchmarks/straight_report.md

Reached: successes per set of 702, mean ± sd over learning seeds (each the mean of its sets);
QoP: the mean over reached trials, mean ± sd over seeds. Learning seeds 0, 1 and 100-101 were
used while the controller's constants were chosen; the report's seeds should be others.
"""

from __future__ import annotations

import argparse
import json
import platform
import time

import numpy as np

import surereach as sr
from surereach.evaluation import FIG3_OBSTACLES

SETTINGS = {
    "graph STD": dict(controller="graph"),
    "graph best (motor=node, approach 60)": dict(controller="graph", motor="node", approach_steps=60),
    "straight": dict(controller="straight"),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102])
    ap.add_argument("--sets", type=int, default=3)
    ap.add_argument("--steps", type=int, default=100_000)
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
    for (name, what), v in rows.items():
        v = np.array(v)
        lines.append(f"| {name} | {what} | {v[:, 0].mean():.1f} ± {v[:, 0].std():.1f} | "
                     f"{v[:, 1].mean():.3f} ± {v[:, 1].std():.3f} | {v[:, 2].mean():.1f} |")
        out.append({"controller": name, "trials": what, "reached": v[:, 0].tolist(), "qop": v[:, 1].tolist(),
                    "mean_steps": v[:, 2].tolist()})
    lines += ["", "| controller | 702-trial evaluation, s (best of 5, compilation excluded) |", "|---|---|"]
    lines += [f"| {name} | {t:.3f} |" for name, t in timing.items()]
    text = "\n".join(lines) + "\n"
    print(text)
    if a.md:
        with open(a.md, "w") as f:
            f.write("# The straight controller beside the graph controller\n\n" + text)
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": out, "timing": timing, "seeds": a.seeds, "sets": a.sets, "steps": a.steps}, f, indent=1)


if __name__ == "__main__":
    main()
