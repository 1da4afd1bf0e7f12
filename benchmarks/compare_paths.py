"""The same start and target under the paper's graph controller, the straight controller and
a model-free agent (SAC): a figure of their hand paths.

    python benchmarks/compare_paths.py --paths benchmarks/rl_paths/sac_100000_seed200_paths.npz \
        --out docs/compare_paths.png

The agent's paths come from benchmarks/rl_baseline.py (`--paths DIR`, its first trial set at its
first tolerance), so this script needs no torch. The body model is learned here with the same
seed and budget as the agent (`--seed`, `--steps`), and both of its controllers reach every trial
of that set. Shown are two trials that all three reach: the one at the median of the graph
controller's QoP and the one at its 90th percentile (a typical trial and a hard one), chosen
among trials whose target is at least 1.0 from the hand.
"""

from __future__ import annotations

import argparse
import re

import numpy as np

import surereach as sr
from surereach.plots import OKABE_ITO, _workspace, pyplot, save_figure

CONTROLLERS = {"graph (the paper's, STD)": sr.ReachParams(),
               "straight (learned forward model)": sr.ReachParams(controller="straight")}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--paths", required=True, help="an agent's paths .npz from rl_baseline.py --paths")
    ap.add_argument("--seed", type=int, default=None, help="learning seed (default: from the file name)")
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--out", default="docs/compare_paths.png")
    a = ap.parse_args()
    name = re.match(r"([a-z]+)_(\d+)_seed(\d+)_paths", a.paths.rsplit("/", 1)[-1])
    agent = name.group(1).upper() if name else "agent"
    budget = f"{int(name.group(2)):,} env steps, " if name else ""
    seed = a.seed if a.seed is not None else int(name.group(3))
    rl = np.load(a.paths, allow_pickle=False)
    starts, targets, ok_rl = rl["starts"].astype(float), rl["targets"].astype(float), rl["success"]
    agent_hands = [rl["hands"][rl["offsets"][i]:rl["offsets"][i + 1]] for i in range(len(starts))]

    model = sr.learn(steps=a.steps, seed=seed, progress=False)
    trajs = {c: [model.reach(s, t, params=p, seed=i) for i, (s, t) in enumerate(zip(starts, targets))]
             for c, p in CONTROLLERS.items()}
    graph, straight = trajs.values()
    far = np.linalg.norm(model.arm.hand(starts) - targets, axis=1) >= 1.0
    both = np.flatnonzero(ok_rl & far & np.array([g.success and s.success for g, s in zip(graph, straight)]))
    q = np.array([graph[i].qop for i in both])
    order = both[np.argsort(q, kind="stable")]
    picks = [order[len(order) // 2], order[int(0.9 * (len(order) - 1))]]

    plt = pyplot()
    fig, axes = plt.subplots(len(picks), 3, figsize=(15, 5 * len(picks)), squeeze=False)
    for row, i in zip(axes, picks):
        chain = np.concatenate([[[0.0, 0.0]], model.arm.forward(starts[i])])
        agent_h = agent_hands[i]
        agent_qop = np.sum(np.linalg.norm(np.diff(agent_h, axis=0), axis=1)) / np.linalg.norm(agent_h[0] - targets[i])
        paths = [(c, trajs[c][i].hands, trajs[c][i].qop) for c in CONTROLLERS]
        paths.append((f"{agent} ({budget}model-free)", agent_h, agent_qop))
        for ax, (title, hands, qop) in zip(row, paths):
            _workspace(ax, model.arm)
            ax.plot(chain[:, 0], chain[:, 1], "o-", color=OKABE_ITO["orange"], lw=2.5, ms=4, label="start posture")
            ax.plot([agent_h[0, 0], targets[i, 0]], [agent_h[0, 1], targets[i, 1]], ":", color=OKABE_ITO["grey"],
                    label="straight line")
            ax.plot(hands[:, 0], hands[:, 1], "-", color=OKABE_ITO["black"], lw=1.5, label="hand path")
            ax.plot(*targets[i], "o", color=OKABE_ITO["vermillion"], ms=8, label="target")
            r = model.arm.reach * 1.05
            ax.set_xlim(-r, r)
            ax.set_ylim(-r, r)
            ax.set_title(f"{title}\ntrial {i}: {len(hands) - 1} steps, QoP {qop:.2f}", fontsize=10)
    fig.legend(*axes[0, 0].get_legend_handles_labels(), loc="lower center", ncol=6, fontsize=9)
    fig.suptitle(f"The same start and target, three controllers (learning seed {seed}; rows: the median and "
                 f"90th-percentile trial by the graph controller's QoP)")
    print(f"wrote {save_figure(fig, a.out)} (trials {picks})")


if __name__ == "__main__":
    main()
