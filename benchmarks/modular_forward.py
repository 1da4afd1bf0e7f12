"""Does a forward model composed from the posture modules predict the hand better than one 7-D
model? 7 planar joints (the arm of benchmarks/modular.py), 500,000 learning steps, 2,000
random postures within the limits per learning seed.

    python benchmarks/modular_forward.py --seeds 0 1 2 --md benchmarks/modular_forward.md

- one posture space: BodyModel.predict (the nearest posture node's local linear model, hinge
  slopes, as the straight controller reads it);
- one posture space, nearest node: the nearest posture node's mean hand (no slopes);
- posture modules, mapping composed: each module's nearest posture node, the limb frame node its
  mapping weighs most (Hebbian, Eq. 3), the limb frames composed base to hand; no slopes;
- posture modules, local forward models composed: ModularBodyModel.predict (each module's nearest
  node's local linear model of its limb frame, fitted slopes, composed base to hand: MMF's local
  kinematic mappings chained).
"""

from __future__ import annotations

import argparse
import math
import platform

import numpy as np

import surereach as sr
from surereach import modular as md
from modular import arm7  # noqa: E402  (benchmarks/ is the script's directory)
from bench_core import print_report  # noqa: E402


def composed_hand(model: md.ModularBodyModel, q: np.ndarray) -> np.ndarray:
    """The hand the modules' mappings put each posture's limbs at, composed base to hand."""
    frame = np.zeros((q.shape[0], 3))
    for m, mod in enumerate(model.modules):
        nodes, _ = mod.posture.nearest(np.ascontiguousarray(q[:, mod.joints]))
        best, has = mod.mapping.strongest(mod.posture.n_nodes)
        local = mod.frame.nodes[best[nodes]]
        if m == 0:
            frame = local.copy()
            frame[:, 2] /= model.levers[0]
        else:
            frame = md.compose_frames(frame, local, model.levers[m] if local.shape[1] == 3 else 1.0)
    return frame[:, :2]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    ap.add_argument("--steps", type=int, default=500_000)
    ap.add_argument("--md")
    a = ap.parse_args()
    arm = arm7()
    rows = {"one posture space, local linear model (hinge slopes)": [], "one posture space, nearest node's mean": [],
            "posture modules, the mappings' limb frames composed": [],
            "posture modules, local forward models composed (ModularBodyModel.predict)": []}
    for seed in a.seeds:
        lp = sr.LearningParams(theta_p=0.4 * math.sqrt(7 / 3))
        single = sr.learn(arm, steps=a.steps, params=lp, seed=seed, progress=False)
        modular = sr.learn(arm, steps=a.steps, params=lp.replace(posture_modules="auto"), seed=seed, progress=False)
        q = arm.random_postures(2_000, np.random.default_rng(1000 + seed))
        true = arm.hand(q)
        pred = single.predict(q)[:, -1]
        lm = single.local_models()
        c, _ = single.posture_net.nearest(q)
        mean = lm.mean_x[c].reshape(len(q), arm.n_points, 2)[:, -1]
        for name, p in zip(rows, (pred, mean, composed_hand(modular, q), modular.predict(q)[:, -1])):
            err = np.linalg.norm(p - true, axis=1)
            err = err[np.isfinite(err)]
            rows[name].append((np.median(err), np.percentile(err, 90)))
            print(seed, name, round(float(np.median(err)), 4), flush=True)
    lines = [f"{platform.processor() or platform.machine()}, Python {platform.python_version()}; 7 planar joints "
             f"(reach 1.74), {a.steps:,} learning steps, learning seeds {a.seeds}, 2,000 random postures each "
             f"(`python benchmarks/modular_forward.py --seeds {' '.join(map(str, a.seeds))} --md {a.md}`)", "",
             "| prediction of the hand | median error | 90th percentile |", "|---|---|---|"]
    for name, v in rows.items():
        v = np.array(v)
        lines.append(f"| {name} | {v[:, 0].mean():.4f} ± {v[:, 0].std():.4f} | {v[:, 1].mean():.4f} ± "
                     f"{v[:, 1].std():.4f} |")
    print_report("\n".join(lines) + "\n", a.md, "A forward model composed from the posture modules, 7 planar joints")


if __name__ == "__main__":
    main()
