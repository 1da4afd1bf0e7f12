"""Table 1 and its variants over several learning runs, as Markdown.

    python benchmarks/reaching_report.py [--runs 10] [--out reaching_report.md]

Every variant uses the same learning runs (seeds 0..runs-1, 100,000 steps, paper
defaults) and the same set of 702 start-goal trials (seed 0):
- the paper's configurations with our defaults (global stop rule, tolerance 0.2);
- the local reading of the stop rule; tolerance 0.1; hard inhibition (inhibition=0);
- the best option inside the architecture (motor="node", extra_transitions=10);
- posture goals; location goals with two obstacles.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import surereach as sr
from surereach.evaluation import markdown_table1
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
from surereach.evaluation import summarize_runs

OBSTACLES = FIG3_OBSTACLES

VARIANTS = {
    "defaults (global stop rule, tolerance 0.2)": dict(modes=sr.MODES),
    "stop_rule='local'": dict(modes=sr.MODES, params=sr.ReachParams(stop_rule="local")),
    "tolerance 0.1": dict(modes=sr.MODES, params=sr.ReachParams(tolerance=0.1)),
    "inhibition=0 (visited nodes never chosen again)": dict(modes=sr.MODES, params=sr.ReachParams(inhibition=0.0)),
    "motor='node', extra_transitions=10": dict(modes=("STD",), params=sr.ReachParams(motor="node", extra_transitions=10)),
    "motor='node', extra_transitions=10, tolerance 0.1": dict(
        modes=("STD",), params=sr.ReachParams(motor="node", extra_transitions=10, tolerance=0.1)),
    "posture goals": dict(modes=("STD", "NNEM"), goal="posture"),
    "posture goals, motor='node'": dict(modes=("STD",), goal="posture", params=sr.ReachParams(motor="node")),
    "motor='node', approach_steps=60": dict(
        modes=("STD",), params=sr.ReachParams(controller="approach", motor="node", approach_steps=60)),
    "motor='node', approach_steps=60, tolerance 0.1": dict(
        modes=("STD",), params=sr.ReachParams(controller="approach", motor="node", approach_steps=60, tolerance=0.1)),
    "two obstacles": dict(modes=("STD",), obstacles=OBSTACLES),
    "two obstacles, motor='node', extra_transitions=10": dict(
        modes=("STD",), obstacles=OBSTACLES, params=sr.ReachParams(motor="node", extra_transitions=10)),
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--runs", type=int, default=10)
    ap.add_argument("--out", default="reaching_report.md")
    ap.add_argument("--first-seed", type=int, default=10,
                    help="learning seeds first-seed .. first-seed + runs - 1 (default 10: options were chosen "
                         "on seeds 0-2 and set 0, so the report uses others)")
    ap.add_argument("--eval-seed", type=int, default=1, help="seed of the 702-trial set (default 1)")
    args = ap.parse_args()
    t0 = time.perf_counter()
    seeds = range(args.first_seed, args.first_seed + args.runs)
    models = [sr.learn(steps=100_000, seed=s, progress=False) for s in seeds]
    lines = [f"# Reaching report: {args.runs} learning runs of 100,000 steps (seeds {seeds[0]}-{seeds[-1]}), "
             f"702 trials each (set {args.eval_seed})\n"]
    summary = ["## Summary (the first configuration of each variant: STD unless named)", "",
               "| variant | reached of 702 | QoP | mean steps |", "|---|---|---|---|"]
    for name, v in VARIANTS.items():
        per_run = [{m: sr.evaluate(model, m, seed=args.eval_seed, goal=v.get("goal", "location"),
                                   obstacles=v.get("obstacles", ()), params=v.get("params")) for m in v["modes"]}
                   for model in models]
        summ = summarize_runs(per_run)
        first = summ[v["modes"][0]]
        summary.append(f"| {name} | {first['reached']['mean']:.1f} ± {first['reached']['std']:.1f} | "
                       f"{first['qop']['mean']:.2f} ± {first['qop']['std']:.2f} | {first['mean_steps']['mean']:.1f} |")
        lines.append(f"## {name}\n")
        lines.append(markdown_table1(summ, sr.PAPER_TABLE1 if v.get("goal", "location") == "location" else None))
        reasons = {m: {k[7:]: round(s["mean"], 1) for k, s in summ[m].items() if k.startswith("reason:")}
                   for m in summ}
        lines.append(f"\nending reasons (mean per 702): {reasons}; fallbacks: "
                     f"{ {m: round(summ[m]['fallbacks']['mean'], 1) for m in summ} }\n")
        print(f"{name}: done ({time.perf_counter() - t0:.0f} s)", flush=True)
    lines[1:1] = summary + [""]
    lines.append(f"\n(whole report: {time.perf_counter() - t0:.0f} s; numpy {np.__version__})\n")
    with open(args.out, "w") as f:
        f.write("\n".join(lines))
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
