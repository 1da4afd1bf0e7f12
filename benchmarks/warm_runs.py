"""Warm-run times of the paths a refactor of the arm seam touches, best of several repeats in
one process after a warm-up that compiles (so two checkouts can be compared: run it with
PYTHONPATH=<checkout>/src for each, in turns).

    python benchmarks/warm_runs.py [--repeats 5] [--json out.json]

Measures: learning 100,000 steps of the default planar arm; the 702-trial evaluation (STD)
with the graph and the straight controller; the frozen-joint evaluation (one run_trials call
per trial); learning 100,000 steps of Gymnasium's Pusher arm and its 702-trial evaluation
with the straight controller (3-D, if MuJoCo is installed).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

sys.path.insert(0, os.path.dirname(__file__))
from bench_core import best_of as _best_of  # noqa: E402  (benchmarks/ is the script's directory)


def best_of(fn, repeats: int) -> float:
    """The best of `repeats` timed calls after one that compiles and fills caches."""
    fn()
    return _best_of(fn, repeats)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--json", default=None)
    args = ap.parse_args()
    import surereach as sr
    out = {"surereach": sr.__file__}
    planar = sr.learn(steps=100_000, seed=0, progress=False)
    straight = sr.ReachParams(controller="straight")
    out["learn 100k, planar"] = best_of(lambda: sr.learn(steps=100_000, seed=0, progress=False), args.repeats)
    out["evaluate STD, graph"] = best_of(lambda: sr.evaluate(planar, "STD"), args.repeats)
    out["evaluate STD, straight"] = best_of(lambda: sr.evaluate(planar, "STD", params=straight), args.repeats)
    out["evaluate STD, straight, frozen"] = best_of(
        lambda: sr.evaluate(planar, "STD", params=straight, constraints="frozen", samples=4_000), args.repeats)
    try:
        arm = sr.arms.pusher()
    except sr.SurereachError:
        arm = None
    if arm is not None:
        lp = sr.LearningParams.for_arm(arm)
        pusher = sr.BodyModel(arm, lp, seed=0).learn_more(100_000)
        out["learn 100k, pusher"] = best_of(lambda: sr.BodyModel(arm, lp, seed=0).learn_more(100_000), args.repeats)
        rp = sr.ReachParams.for_arm(arm, controller="straight")
        out["evaluate STD, straight, pusher"] = best_of(lambda: sr.evaluate(pusher, "STD", params=rp), args.repeats)
    for k, v in out.items():
        print(f"{k}: {v if isinstance(v, str) else f'{v:.3f} s'}")
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2))


if __name__ == "__main__":
    main()
