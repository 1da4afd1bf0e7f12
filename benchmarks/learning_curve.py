"""Reached and QoP against learning steps, for the paper's graph controller (STD and its
best option) and the straight controller: how far each gets after 5,000 to 100,000 steps.

    python benchmarks/learning_curve.py --seeds 300 301 302 --md benchmarks/learning_curve.md --png docs/learning_curve.png

Learning seeds 300-302 were not used while any controller constant was chosen. One set of
702 trials per seed (the set drawn with the learning seed), location goals, tolerance 0.2
(and 0.05 for the straight controller).
"""

from __future__ import annotations

import argparse
import platform

import numpy as np

import surereach as sr
from bench_core import print_report  # noqa: E402  (benchmarks/ is the script's directory)

STEPS = (5_000, 10_000, 20_000, 50_000, 100_000)
SETTINGS = {
    "graph STD": dict(controller="graph"),
    "graph best (motor=node, approach 60)": dict(controller="approach", motor="node", approach_steps=60),
    "straight": dict(controller="straight"),
    "straight, tolerance 0.05": dict(controller="straight", tolerance=0.05),
}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[300, 301, 302])
    ap.add_argument("--md")
    ap.add_argument("--png")
    a = ap.parse_args()
    res = {name: np.zeros((len(STEPS), len(a.seeds), 2)) for name in SETTINGS}
    nodes = np.zeros((len(STEPS), len(a.seeds)))
    for k, seed in enumerate(a.seeds):
        m = sr.BodyModel(seed=seed)
        done = 0
        for i, steps in enumerate(STEPS):
            m.learn_more(steps - done, progress=False)     # one learning run, measured on the way
            done = steps
            nodes[i, k] = m.posture_net.n_nodes
            for name, kw in SETTINGS.items():
                r = sr.evaluate(m, "STD", sets=1, seed=seed, params=sr.ReachParams(**kw))
                res[name][i, k] = r["reached"], r["qop"]
        print(f"seed {seed} done", flush=True)
    lines = [f"{platform.processor() or platform.machine()}, Python {platform.python_version()}, NumPy {np.__version__}; "
             f"default arm, learning seeds {a.seeds}, one set of 702 trials each; mean ± sd over seeds "
             f"(`python benchmarks/learning_curve.py --seeds {' '.join(map(str, a.seeds))} --md {a.md} --png {a.png}`)",
             "", "| learning steps | posture nodes | " + " | ".join(f"{n}: reached / QoP" for n in SETTINGS) + " |",
             "|---" * (2 + len(SETTINGS)) + "|"]
    for i, steps in enumerate(STEPS):
        cells = [f"{res[n][i, :, 0].mean():.1f} ± {res[n][i, :, 0].std():.1f} / {res[n][i, :, 1].mean():.2f}"
                 for n in SETTINGS]
        lines.append(f"| {steps:,} | {nodes[i].mean():,.0f} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    print_report(text, a.md, "Learning curves: the graph and the straight controller")
    if a.png:
        import matplotlib
        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
        fig, ax = plt.subplots(1, 2, figsize=(10, 4))
        for name in SETTINGS:
            for j, label in enumerate(("reached of 702", "QoP (reached trials)")):
                v = res[name][:, :, j]
                ax[j].errorbar(STEPS, v.mean(1), yerr=v.std(1), marker="o", capsize=3, label=name)
                ax[j].set_xscale("log")
                ax[j].set_xlabel("learning steps")
                ax[j].set_ylabel(label)
        ax[1].axhline(1.0, color="grey", lw=0.8, ls=":")
        ax[0].legend(fontsize=8, loc="lower right")
        fig.suptitle("Learning curves (default arm, STD goal activation; tolerance 0.2 unless noted)")
        fig.tight_layout()
        fig.savefig(a.png, dpi=120)


if __name__ == "__main__":
    main()
