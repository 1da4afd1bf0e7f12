"""SURE_REACH's flexibility, timed: the constrained 702-trial protocols per controller, the final
posture near the start, two-target sequences with and without anticipation and their ceiling,
on one learning seed, with the seconds each part takes.

    python benchmarks/constraints.py --seeds 300 --json benchmarks/constraints/report.json \
        --md benchmarks/constraints.md

Every part is the library's own (the `flexibility` experiment runs the same functions on five
seeds into results/flexibility.db): `evaluate(model, constraints="frozen"|"range")`,
`evaluation.posture_near_start`, `evaluation.sequences`, `evaluation.sequence_ceiling`. Seed 300
is the experiment's first run, so its numbers here and there must agree.
"""

from __future__ import annotations

import argparse
import json
import platform
import sys
import time
from pathlib import Path

import surereach as sr
from surereach import evaluation
from surereach.constraints import PROTOCOL_RULES

CONTROLLERS = ("graph", "approach", "straight")


def run_seed(seed: int, steps: int, samples: int, sequences: int, ceiling_samples: int) -> dict:
    """Every part on the model of one learning seed (its own 702-trial set), each timed."""
    out: dict = {"seconds": {}}
    t = time.perf_counter()
    m = sr.learn(steps=steps, seed=seed, progress=False)
    out["seconds"]["learn"] = time.perf_counter() - t
    for ctrl in CONTROLLERS:
        p = sr.ReachParams(controller=ctrl)
        for rule in (None,) + PROTOCOL_RULES:
            t = time.perf_counter()
            r = sr.evaluate(m, seed=seed, params=p, constraints=rule, **({"samples": samples} if rule else {}))
            key = f"{ctrl}/{rule or 'free'}"
            out["seconds"][key] = time.perf_counter() - t
            out[key] = {k: r[k] for k in ("reached", "qop", "mean_steps", "feasible", "reached_feasible", "honoured")
                        if k in r} | {"reported_infeasible": r["reasons"].get("infeasible", 0.0)}
    for name, fn in (("near", lambda: evaluation.posture_near_start(m, seed)),
                     ("sequences", lambda: evaluation.sequences(m, seed, sequences)),
                     ("ceiling", lambda: evaluation.sequence_ceiling(m.arm, seed, sequences, samples=ceiling_samples))):
        t = time.perf_counter()
        out[name] = fn()
        out["seconds"][name] = time.perf_counter() - t
    return out


def markdown(report: dict, command: str) -> str:
    lines = ["# SURE_REACH's flexibility, timed (benchmarks/constraints.py)", "", f"`{command}`", "",
             f"Default arm, {report['args']['steps']:,} babbling steps; machine: {report['machine']} "
             "(2-core AMD EPYC VM). Seconds include nothing compiled (a warm Numba cache).", ""]
    for seed, r in report["seeds"].items():
        lines += [f"## Learning seed {seed} (trial set {seed})", "",
                  "| controller | constraint | feasible | reached | honoured | QoP | mean steps | reported infeasible "
                  "| seconds |", "|---|---|---|---|---|---|---|---|---|"]
        for ctrl in CONTROLLERS:
            for rule in ("free",) + PROTOCOL_RULES:
                e = r[f"{ctrl}/{rule}"]
                honoured = f"{e['honoured']:.0f}" if "honoured" in e else "-"
                lines.append(f"| {ctrl} | {rule} | {e.get('feasible', 702.0):.0f} | {e['reached']:.0f} | {honoured} | "
                             f"{e['qop']:.2f} | {e['mean_steps']:.1f} | {e['reported_infeasible']:.0f} | "
                             f"{r['seconds'][f'{ctrl}/{rule}']:.1f} |")
        s, c, n = r["sequences"], r["ceiling"], r["near"]
        lines += ["", f"Two-target sequences ({s['triples']}, STD, kappa {s['kappa']:g}): greedy "
                  f"{s['greedy']['steps']} steps ({s['greedy']['reached']} targets reached), with anticipation "
                  f"{s['anticipation']['steps']} ({s['anticipation']['reached']}): {100 * s['step_saving']:+.1f}% "
                  f"saved, in {r['seconds']['sequences']:.1f} s. The true arm's ceiling: {100 * c['saving']:.1f}% "
                  f"({c['greedy_steps']:.0f} -> {c['best_steps']:.0f} steps), in {r['seconds']['ceiling']:.1f} s.",
                  "", f"Final posture near the start: {n['final_from_start']:.2f} rad from the start against "
                  f"{n['manifold_from_start']:.2f} to the goal manifold's postures; {100 * n['nearer_share']:.1f}% "
                  f"of {n['trials']} reached trials nearer; {r['seconds']['near']:.1f} s. Learning: "
                  f"{r['seconds']['learn']:.1f} s.", ""]
    return "\n".join(lines)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[300])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--samples", type=int, default=40_000)
    ap.add_argument("--sequences", type=int, default=100)
    ap.add_argument("--ceiling-samples", type=int, default=60_000)
    ap.add_argument("--json", type=Path, required=True)
    ap.add_argument("--md", type=Path)
    args = ap.parse_args(argv)
    report = {"machine": platform.processor() or platform.machine(),
              "args": {k: str(v) if isinstance(v, Path) else v for k, v in vars(args).items()}, "seeds": {}}
    for seed in args.seeds:
        report["seeds"][str(seed)] = run_seed(seed, args.steps, args.samples, args.sequences, args.ceiling_samples)
        # written after every seed: a crash loses at most the seed that was running
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=1, default=float) + "\n")
    if args.md:
        command = "python benchmarks/constraints.py " + " ".join(argv if argv is not None else sys.argv[1:])
        args.md.write_text(markdown(report, command) + "\n")


if __name__ == "__main__":
    main()
