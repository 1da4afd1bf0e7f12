"""ALLACT under the readings of the mapping that could make its goal set "hardly anywhere close".

    python benchmarks/allact_readings.py [--runs 5] [--sets 2] [--seed 20000] [--out allact_readings.md]

The paper: ALLACT activates "all posture nodes that are connected to the goal location
neuron"; its QoP is 10.5 against STD's 2.46, "because neurons in joint space are activated
that are hardly anywhere close to the goal location". Which posture nodes count as connected
depends on readings the paper leaves open: where the activity trace is cut, whether small
weights are dropped, how many a posture node keeps, what a_l is. Each reading below is
learned on the same held-out seeds (default 20000...) at the library's defaults otherwise and
evaluated on the same trial sets; beside Table 1's columns it reports how broad the ALLACT
goal set is: its mean size as a share of the posture network, and how far the hands of its
postures are from the goal location node (true kinematics of each posture node).
"""

from __future__ import annotations

import argparse
import platform
import time

import numpy as np

import surereach as sr

READINGS = {
    "defaults (trace cut at 1e-2, weights < 1e-3 dropped, 48 per node)": {},
    "weights never dropped (floor 0, 1000 per node)": dict(weight_floor=0.0, max_weights=1000),
    "exact trace (cut at 1e-300), floor 0, 1000 per node": dict(trace_cutoff=1e-300, weight_floor=0.0,
                                                                max_weights=1000),
    "location trace (a_l by Eq. 4)": dict(location_activity="trace"),
    "long trace (lambda 0.1), floor 0, 1000 per node": dict(lam=0.1, weight_floor=0.0, max_weights=1000),
}
"""(An exact trace with a location trace, or with lambda 0.1, would update hundreds of thousands
of weights per step, hours per run here, so they are left out.)"""


def goal_set_breadth(model) -> tuple[float, float]:
    """Mean ALLACT goal-set size over hand location nodes (share of posture nodes) and the
    mean distance of its postures' hands from the location node."""
    cols = model.planning_graph().cols["hand"]
    indptr, col_p = cols[0], cols[1]
    hands = model.arm.hand(model.posture_net.nodes)
    loc = model.location_net.nodes
    sizes, dists = [], []
    for l in range(loc.shape[0]):
        p = col_p[indptr[l]:indptr[l + 1]]
        if p.size:
            sizes.append(p.size)
            dists.append(float(np.mean(np.linalg.norm(hands[p] - loc[l], axis=1))))
    return float(np.mean(sizes)) / model.posture_net.n_nodes, float(np.mean(dists))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--sets", type=int, default=2)
    ap.add_argument("--seed", type=int, default=20_000)
    ap.add_argument("--out", default=None, help="also write the Markdown here")
    args = ap.parse_args()
    lines = [f"ALLACT readings: {args.runs} learning runs (seeds {args.seed}...), {args.sets} trial sets each "
             f"(seeds {args.seed}...), 100,000 steps, defaults otherwise; mean over runs. "
             f"Machine: {platform.processor() or platform.machine()}, Python {platform.python_version()}.", "",
             "| reading | ALLACT reached | QoP | mean steps | sd steps | goal set (share of posture nodes) | "
             "hand distance of goal postures | STD reached | STD QoP |", "|---|---|---|---|---|---|---|---|---|"]
    for name, changes in READINGS.items():
        t0 = time.perf_counter()
        params = sr.LearningParams(**changes)
        rows = []
        for k in range(args.runs):
            model = sr.learn(steps=100_000, params=params, seed=args.seed + k, progress=False)
            allact = sr.evaluate(model, "ALLACT", sets=args.sets, seed=args.seed)
            std = sr.evaluate(model, "STD", sets=args.sets, seed=args.seed)
            share, dist = goal_set_breadth(model)
            rows.append([allact["reached"], allact["qop"], allact["mean_steps"], allact["std_steps"], share, dist,
                         std["reached"], std["qop"]])
        m = np.nanmean(np.array(rows), axis=0)
        lines.append(f"| {name} | {m[0]:.1f} | {m[1]:.2f} | {m[2]:.1f} | {m[3]:.1f} | {m[4]:.3f} | {m[5]:.2f} | "
                     f"{m[6]:.1f} | {m[7]:.2f} |")
        print(lines[-1], f"({time.perf_counter() - t0:.0f} s)", flush=True)
    lines.append("| paper | 679.0 | 10.50 | 246.2 | 336.8 | | | 676.7 | 2.46 |")
    md = "\n".join(lines) + "\n"
    print(md)
    if args.out:
        with open(args.out, "w") as f:
            f.write(md)


if __name__ == "__main__":
    main()
