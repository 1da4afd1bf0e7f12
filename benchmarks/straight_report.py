"""The straight controller beside the paper's graph controller: reached and QoP at three
tolerances, posture goals and the Fig. 3 obstacles, on held-out learning seeds, and the
time of a 702-trial evaluation (compilation excluded, best of 5).

    python benchmarks/straight_report.py --seeds 100 101 102 --sets 3 --json straight.json

Numbers are means over seeds x sets of the per-set counts (of 702) and of the per-trial QoP
of reached trials. The seeds used while the controller's constants were chosen were 0 and 1.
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
    a = ap.parse_args()
    rows = {}
    for seed in a.seeds:
        m = sr.learn(steps=a.steps, seed=seed, progress=False)
        for name, kw in SETTINGS.items():
            for tol in (0.2, 0.1, 0.05):
                r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, params=sr.ReachParams(tolerance=tol, **kw))
                rows.setdefault((name, f"location, tolerance {tol}"), []).append((r["reached"], r["qop"]))
            r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, goal="posture", params=sr.ReachParams(**kw))
            rows.setdefault((name, "posture goals"), []).append((r["reached"], r["qop"]))
            r = sr.evaluate(m, "STD", sets=a.sets, seed=10 * seed, obstacles=FIG3_OBSTACLES,
                            params=sr.ReachParams(**kw))
            rows.setdefault((name, "Fig. 3 obstacles, tolerance 0.2"), []).append((r["reached"], r["qop"]))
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
    print(f"\n{platform.processor() or platform.machine()}, Python {platform.python_version()}; "
          f"{a.steps:,} learning steps, seeds {a.seeds}, {a.sets} sets each\n")
    print("| controller | trials | reached of 702 (min-max over seeds) | QoP |")
    print("|---|---|---|---|")
    out = []
    for (name, what), v in rows.items():
        v = np.array(v)
        print(f"| {name} | {what} | {v[:, 0].mean():.1f} ({v[:, 0].min():.1f}-{v[:, 0].max():.1f}) | {v[:, 1].mean():.3f} |")
        out.append({"controller": name, "trials": what, "reached": v[:, 0].tolist(), "qop": v[:, 1].tolist()})
    print("\n| controller | 702-trial evaluation, s (best of 5) |\n|---|---|")
    for name, t in timing.items():
        print(f"| {name} | {t:.3f} |")
    if a.json:
        with open(a.json, "w") as f:
            json.dump({"rows": out, "timing": timing, "seeds": a.seeds, "sets": a.sets, "steps": a.steps}, f, indent=1)


if __name__ == "__main__":
    main()
