"""How one posture space's learned forward model scales with the joint space: posture nodes,
the graph's edges per node, the nearest node's distance and the forward model's hand error on
random postures, for a robot arm (default the Franka Panda of example-robot-data) and the
Pusher arm, over the posture network's spacing theta_P and the babbling steps.

    pip install -r benchmarks/requirements-robots.txt
    python benchmarks/forward_scaling.py [--steps 500000 1000000] [--theta 0.61 ...] [--slopes near] [--md out.md]

The hand error is the distance of the hand the learned forward model predicts (the nearest
posture node's local model, `--slopes`: "pooled" by default, or "near") from the true hand, median and 90th percentile
over 2,000 uniform random postures (seed 7, apart from the learning seed 0). Everything else
is LearningParams.for_arm's.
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

PANDA = "panda_description/urdf/panda.urdf"


def bodies(root):
    import surereach as sr
    from surereach.arms import from_mujoco
    panda = from_mujoco(os.path.join(root, PANDA), [f"panda_joint{i}" for i in range(1, 8)],
                        {"elbow": "panda_link4", "wrist": "panda_link6", "hand": "panda_link8"})
    return {"Panda": panda, "Pusher": sr.arms.pusher()}


def measure(arm, theta_p: float | None, steps: int, slopes: str = "pooled") -> dict:
    import surereach as sr
    kw = {} if theta_p is None else {"theta_p": theta_p}
    params = sr.LearningParams.for_arm(arm, **kw)
    t0 = time.perf_counter()
    model = sr.BodyModel(arm, params, seed=0).learn_more(steps)
    seconds = time.perf_counter() - t0
    q = arm.random_postures(2000, np.random.default_rng(7))
    pred = model.predict(q, slopes)[:, -1]
    err = np.linalg.norm(pred - arm.hand(q), axis=1)
    err = err[np.isfinite(err)]
    _, d = model.posture_net.nearest(q)
    net = model.posture_net
    return {"theta_p": params.theta_p, "steps": steps, "nodes": net.n_nodes, "edges_per_node": net.n_edges / net.n_nodes,
            "nearest_median": float(np.median(d)), "error_median": float(np.median(err)),
            "error_p90": float(np.percentile(err, 90)), "seconds": seconds}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--steps", type=int, nargs="+", default=[500_000, 1_000_000])
    ap.add_argument("--theta", type=float, nargs="+", default=None, help="theta_P values (default for_arm's)")
    ap.add_argument("--bodies", nargs="+", default=["Panda", "Pusher"])
    ap.add_argument("--slopes", default="pooled", choices=["pooled", "near", "fit"])
    ap.add_argument("--md", default=None)
    args = ap.parse_args()
    arms = bodies(robots_dir())
    rows = []
    for name in args.bodies:
        arm = arms[name]
        volume = float(np.prod(np.diff(arm.joint_limits, axis=1)))
        for theta in args.theta or [None]:
            for steps in args.steps:
                r = measure(arm, theta, steps, args.slopes)
                row = (f"| {name} | {volume:,.0f} | {r['theta_p']:.3g} | {steps:,} | {r['nodes']:,} | "
                       f"{r['edges_per_node']:.2f} | {r['nearest_median']:.2f} | {100 * r['error_median']:.1f} | "
                       f"{100 * r['error_p90']:.1f} | {r['seconds']:.1f} |")
                print(row, flush=True)
                rows.append(row)
    m = machine()
    text = (f"Machine: {m['cpu']}, {m['cores']} cores, Python {m['python']}, NumPy {m['numpy']}. Command: "
            f"`python benchmarks/forward_scaling.py --steps {' '.join(map(str, args.steps))}"
            + (f" --theta {' '.join(map(str, args.theta))}" if args.theta else "")
            + (f" --slopes {args.slopes}" if args.slopes != "pooled" else "") + "`.\n\n"
            "| body | joint-space volume (rad^n) | theta_P | steps | posture nodes | edges per node | nearest node "
            "(median, rad) | hand error median (cm) | hand error p90 (cm) | learning (s) |\n"
            "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|\n" + "\n".join(rows) + "\n")
    print_report(text, args.md, "forward_scaling.py")


if __name__ == "__main__":
    main()
