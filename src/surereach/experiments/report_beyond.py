"""Reports of the experiments beyond the paper: the exploration strategies' learning curves,
a body that changes, SURE_REACH's flexibility, posture modules. From the results database alone, like every report (report.py)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from ..errors import SurereachError
from ..exploration import names as strategy_names
from .tables import stats, write_csv

__all__ = ["REPORTERS_BEYOND"]

COLOURS = {"random": "black", "goal": "blue", "curiosity": "vermillion", "scratch": "grey"}
RECOVERY_COLOURS = ("black", "blue", "vermillion", "green", "purple", "orange")


def _curve(runs: list[list[dict]], x: str, key: str) -> tuple[list[int], np.ndarray, np.ndarray, list[int]]:
    """Mean and sd over runs of metric `key` at each checkpoint (by its `x`), and the run counts."""
    at = defaultdict(list)
    for cps in runs:
        for c in cps:
            at[c[x]].append(c["location"][key] if key in c["location"] else c[key])
    xs = sorted(at)
    st = [stats(at[v]) for v in xs]
    return xs, np.array([s[0] for s in st]), np.array([s[1] for s in st]), [len(at[v]) for v in xs]


def _one_configuration_each(rows, key, what: str) -> None:
    """Refuse to pool runs of different configurations under one curve (for example two
    exploration experiments on different arms in one database)."""
    hashes = defaultdict(set)
    for r in rows:
        hashes[key(r)].add(r["config_hash"])
    mixed = [k for k, h in hashes.items() if len(h) > 1]
    if mixed:
        raise SurereachError(f"the database holds {what} runs of several configurations for {mixed[0]}; "
                             "run differing experiments into separate databases (--db)")


def _first_at(xs, mean, level) -> int | None:
    hit = [v for v, m in zip(xs, mean) if m >= level]
    return hit[0] if hit else None


def _report_exploration(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    _one_configuration_each(rows, lambda r: (r["config"]["joints"], r["config"]["strategy"]), "exploration")
    groups = defaultdict(list)
    for r in rows:
        groups[(r["config"]["joints"], r["config"]["strategy"])].append(r["result"]["checkpoints"])
    joints = sorted({j for j, _ in groups})
    found = {k[1] for k in groups}
    strategies = [s for s in strategy_names() if s in found] + sorted(found - set(strategy_names()))
    plt = pyplot()
    fig, axes = plt.subplots(len(joints), 2, figsize=(12, 4.2 * len(joints)), squeeze=False)
    lines, csv_rows = [], []
    for row, j in enumerate(joints):
        random_final = None
        if (j, "random") in groups:
            xs, m, _, _ = _curve(groups[(j, "random")], "steps", "reached")
            random_final = (xs[-1], m[-1])
        lines += [f"### Exploration strategies, {j} joints (STD, location goals; mean ± sd over runs)", "",
                  "| learning steps | " + " | ".join(f"{s}: reached | {s}: QoP | {s}: posture nodes" for s in strategies)
                  + " |", "|---|" + "---|---|---|" * len(strategies)]
        table = {}
        for s in strategies:
            if (j, s) not in groups:
                continue
            runs = groups[(j, s)]
            xs, m, sd, n = _curve(runs, "steps", "reached")
            _, qm, qsd, _ = _curve(runs, "steps", "qop")
            _, nodes, _, _ = _curve(runs, "steps", "posture_nodes")
            _, secs, _, _ = _curve(runs, "steps", "learn_seconds")
            colour = OKABE_ITO[COLOURS.get(s, RECOVERY_COLOURS[3 + strategies.index(s) % 3])]
            for ax, mean, spread in ((axes[row, 0], m, sd), (axes[row, 1], qm, qsd)):
                ax.plot(xs, mean, marker="o", color=colour, label=f"{s} ({max(n)} runs)")
                ax.fill_between(xs, mean - spread, mean + spread, color=colour, alpha=0.15)
            for k, x in enumerate(xs):
                table.setdefault(x, {})[s] = f"{m[k]:.1f} ± {sd[k]:.1f} | {qm[k]:.2f} ± {qsd[k]:.2f} | {nodes[k]:,.0f}"
                csv_rows.append([j, s, x, n[k], m[k], sd[k], qm[k], qsd[k], nodes[k], secs[k]])
        for x in sorted(table):
            lines.append(f"| {x:,} | " + " | ".join(table[x].get(s, "- | - | -") for s in strategies) + " |")
        if random_final is not None:
            at, level = random_final
            axes[row, 0].axhline(level, color=OKABE_ITO["grey"], ls="--", lw=1,
                                 label=f"random babbling after {at:,} steps")
            reach = []
            for s in strategies:
                if (j, s) in groups:
                    xs, m, _, _ = _curve(groups[(j, s)], "steps", "reached")
                    first = _first_at(xs, m, level)
                    reach.append(f"{s} {'at ' + format(first, ',') if first else 'not within ' + format(xs[-1], ',')}")
            lines += ["", f"Random babbling's mean after {at:,} steps, {level:.1f} goals reached, is first reached: "
                      + "; ".join(reach) + " steps (mean over runs, at the checkpoints)."]
        lines.append("")
        for col, label in ((0, "goals reached (of 702)"), (1, "quality of path (QoP)")):
            ax = axes[row, col]
            ax.set_xscale("log")
            ax.set_xlabel("learning steps")
            ax.set_ylabel(label)
            ax.set_title(f"{j} joints")
            ax.grid(alpha=0.3)
        axes[row, 0].legend(fontsize=8)
    fig.suptitle("Learning curves of the exploration strategies (STD, location goals; mean ± sd over runs)")
    fig.tight_layout(rect=(0, 0, 1, 0.97))
    files = [save_figure(fig, out / "exploration.png")]
    md = "\n".join(lines) + "\n"
    (out / "exploration.md").write_text(md)
    files += [out / "exploration.md",
              write_csv(out / "exploration.csv", ["joints", "strategy", "steps", "runs", "reached_mean", "reached_std",
                                                   "qop_mean", "qop_std", "posture_nodes_mean", "learn_seconds_mean"],
                         csv_rows)]
    return md, files


def _report_body_change(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    _one_configuration_each(rows, lambda r: (r["config"]["change"], r["config"]["scratch"],
                                             r["config"]["learning"]["alpha_recovery"]), "body-change")
    groups = defaultdict(list)
    before = defaultdict(list)
    for r in rows:
        c = r["config"]
        key = (c["change"], "scratch" if c["scratch"] else c["learning"]["alpha_recovery"])
        groups[key].append(r["result"]["checkpoints"])
        if not c["scratch"]:
            before[key].append(r["result"]["before"]["location"])
    changes = [c for c in ("tool", "shorter", "range") if any(k[0] == c for k in groups)]
    recoveries = sorted({k[1] for k in groups if k[1] != "scratch"})
    plt = pyplot()
    fig, axes = plt.subplots(1, len(changes), figsize=(6 * len(changes), 4.5), squeeze=False)
    lines, csv_rows = [], []
    for col, change in enumerate(changes):
        ax = axes[0, col]
        series = [(r, f"continued, alpha_recovery {r:g}") for r in recoveries if (change, r) in groups]
        if (change, "scratch") in groups:
            series.append(("scratch", "from scratch on the new body"))
        heads = [label for _, label in series]
        lines += [f"### Body change: {change} (STD, location goals; goals reached, mean ± sd over runs; QoP)", "",
                  "| steps after the change (from scratch: of learning) | " + " | ".join(heads) + " |",
                  "|---|" + "---|" * len(series)]
        cells, means = defaultdict(dict), defaultdict(dict)
        pre = {}
        for k, (key, label) in enumerate(series):
            runs = groups[(change, key)]
            xs, m, sd, n = _curve(runs, "after", "reached")
            _, qm, _, _ = _curve(runs, "after", "qop")
            colour = OKABE_ITO["grey" if key == "scratch" else RECOVERY_COLOURS[k % len(RECOVERY_COLOURS)]]
            shown = [(x, a, b) for x, a, b in zip(xs, m, sd) if x > 0]
            ax.plot([x for x, _, _ in shown], [a for _, a, _ in shown], marker="o", color=colour,
                    ls=":" if key == "scratch" else "-", label=f"{label} ({max(n)} runs)")
            for x, a, b, q, cnt in zip(xs, m, sd, qm, n):
                cells[x][label] = f"{a:.1f} ± {b:.1f} / {q:.2f}"
                means[x][label] = a
                csv_rows.append([change, key, x, cnt, a, b, q])
            if key != "scratch":
                bm, bsd = stats([b["reached"] for b in before[(change, key)]])
                bq, _ = stats([b["qop"] for b in before[(change, key)]])
                pre[label] = (bm, bsd, bq)
                csv_rows.append([change, key, "before", len(before[(change, key)]), bm, bsd, bq])
                ax.axhline(bm, color=colour, ls="--", lw=0.8)
                ax.axhline(0.95 * bm, color=colour, ls="-.", lw=0.6)
        lines.append("| before the change | " + " | ".join(
            f"{pre[label][0]:.1f} ± {pre[label][1]:.1f} / {pre[label][2]:.2f}" if label in pre else "-"
            for label in heads) + " |")
        for x in sorted(cells):
            lines.append(f"| {x:,} | " + " | ".join(cells[x].get(label, "-") for label in heads) + " |")
        lines.append("")
        for key, label in series:
            if key == "scratch" or label not in pre:
                continue
            xs, m, _, _ = _curve(groups[(change, key)], "after", "reached")
            first = _first_at([x for x in xs if x > 0], [a for x, a in zip(xs, m) if x > 0], 0.95 * pre[label][0])
            lines.append(f"- {label}: 95% of the count before the change ({0.95 * pre[label][0]:.1f}) "
                         + (f"first reached {first:,} steps after it." if first else "not reached at the checkpoints."))
        if (change, "scratch") in groups:
            xs, m, _, _ = _curve(groups[(change, "scratch")], "after", "reached")
            lines.append(f"- from scratch on the new body: {m[-1]:.1f} after {xs[-1]:,} steps; " + "; ".join(
                f"{label}: {means[xs[-1]][label]:.1f} ({means[xs[-1]][label] / m[-1]:.1%})"
                for key, label in series if key != "scratch" and label in means[xs[-1]]) + f" at {xs[-1]:,} after the change.")
        lines.append("")
        ax.set_xscale("log")
        ax.set_xlabel("steps after the change (from scratch: learning steps)")
        ax.set_ylabel("goals reached (of 702)")
        ax.set_title(f"{change} (dashed: before the change; dash-dot: 95% of it)")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("A body that changes: reaching after the change (STD; mean over runs)")
    files = [save_figure(fig, out / "body_change.png")]
    md = "\n".join(lines) + "\n"
    (out / "body_change.md").write_text(md)
    files += [out / "body_change.md",
              write_csv(out / "body_change.csv", ["change", "recovery", "after", "runs", "reached_mean",
                                                   "reached_std", "qop_mean"], csv_rows)]
    return md, files


PROTOCOLS = (("free", "no constraint"), ("frozen", "a frozen joint"), ("range", "a joint range"))


def _ms(values, fmt="{:.1f}") -> str:
    m, sd = stats(values)
    return f"{fmt.format(m)} ± {fmt.format(sd)}"


def _report_flexibility(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    _one_configuration_each(rows, lambda r: "flexibility", "flexibility")
    res = [r["result"] for r in rows]
    n = len(res)
    controllers = list(rows[0]["config"]["controllers"])
    lines = [f"### Constrained reaching (STD, location goals, 702 trials; mean ± sd over {n} runs)", "",
             "Frozen: each trial holds one joint at its start angle (drawn uniformly); feasible when the true arm "
             "can reach the target so (a grid of postures of the free joints). Range: one joint must end within "
             "1 rad centred on the goal posture's angle (every trial feasible). Honoured: reached trials whose "
             "held joint never moved and whose final posture lies inside its range.", "",
             "| controller | constraint | feasible | reached | reached of the feasible | QoP | mean steps | honoured "
             "| reported infeasible |", "|---|---|---|---|---|---|---|---|---|"]
    csv_rows = []
    share = {}
    for c in controllers:
        for key, label in PROTOCOLS:
            ev = [r["controllers"][c][key] for r in res]
            feasible = [e.get("feasible", 702.0) for e in ev]
            got = [e.get("reached_feasible", e["reached"]) for e in ev]
            frac = [g / f if f else float("nan") for g, f in zip(got, feasible)]
            share[(c, key)] = stats(frac)
            honoured = _ms([e["honoured"] for e in ev]) if key != "free" else "-"
            lines.append(f"| {c} | {label} | {_ms(feasible)} | {_ms([e['reached'] for e in ev])} | "
                         f"{_ms(got)} ({stats(frac)[0]:.1%}) | {_ms([e['qop'] for e in ev], '{:.2f}')} | "
                         f"{_ms([e['mean_steps'] for e in ev])} | {honoured} | "
                         f"{_ms([e['reasons'].get('infeasible', 0.0) for e in ev])} |")
            csv_rows.append([c, key, n, stats(feasible)[0], stats([e["reached"] for e in ev])[0], stats(got)[0],
                             stats(frac)[0], stats([e["qop"] for e in ev])[0], stats([e["mean_steps"] for e in ev])[0]])
    seq = [r["sequences"] for r in res]
    ceil = [r["ceiling"] for r in res]
    lines += ["", f"### Two-target sequences ({seq[0]['triples']} per run, STD, kappa {seq[0]['kappa']:g}; "
              f"mean ± sd over {n} runs)", "",
              "| | greedy | with anticipation |", "|---|---|---|"]
    for key, label, fmt in (("steps", "total steps", "{:.0f}"), ("path", "total hand path", "{:.1f}"),
                            ("reached", "targets reached", "{:.1f}")):
        lines.append(f"| {label} | {_ms([s['greedy'][key] for s in seq], fmt)} | "
                     f"{_ms([s['anticipation'][key] for s in seq], fmt)} |")
    saving = [s["step_saving"] for s in seq]
    lines += ["", f"Steps saved by anticipation: {_ms([100 * v for v in saving])}% (per run: "
              + ", ".join(f"{100 * v:+.1f}%" for v in saving) + "). The most any anticipation could save on these "
              f"triples with the true arm (the fewest steps of the bounded-step plant, goal manifolds from "
              f"{rows[0]['config']['ceiling_samples']:,} random postures): "
              f"{100 * stats([c['saving'] for c in ceil])[0]:.1f}% "
              f"({stats([c['greedy_steps'] for c in ceil])[0]:.0f} steps greedy, "
              f"{stats([c['best_steps'] for c in ceil])[0]:.0f} at best, without noise).", ""]
    near = [r["near"] for r in res]
    lines += ["### Final posture near the start (STD, no constraint)", "",
              "Joint-space distance from the start to the final posture "
              f"{_ms([v['final_from_start'] for v in near], '{:.2f}')} rad, against {_ms([v['manifold_from_start'] for v in near], '{:.2f}')} rad on average to the goal "
              f"manifold's postures; {100 * stats([v['nearer_share'] for v in near])[0]:.1f}% of the reached trials "
              "end nearer than that mean.", ""]
    plt = pyplot()
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(12, 4.5))
    width = 0.8 / len(PROTOCOLS)
    colours = (OKABE_ITO["grey"], OKABE_ITO["blue"], OKABE_ITO["vermillion"])
    for k, (key, label) in enumerate(PROTOCOLS):
        xs = np.arange(len(controllers)) + (k - 1) * width
        ax.bar(xs, [100 * share[(c, key)][0] for c in controllers], width,
               yerr=[100 * share[(c, key)][1] for c in controllers], color=colours[k], label=label, capsize=3)
    ax.axhline(95, color="black", ls="--", lw=1, label="95%")
    ax.set_xticks(np.arange(len(controllers)), controllers)
    ax.set_ylabel("reached, % of the feasible trials")
    ax.set_ylim(0, 105)
    ax.set_title("Constrained reaching (702 trials, STD)")
    ax.legend(fontsize=8, loc="lower right")
    runs = np.arange(n)
    bx.bar(runs - 0.2, [s["greedy"]["steps"] for s in seq], 0.4, color=OKABE_ITO["grey"], label="greedy")
    bx.bar(runs + 0.2, [s["anticipation"]["steps"] for s in seq], 0.4, color=OKABE_ITO["blue"],
           label="with anticipation")
    bx.set_xticks(runs, [str(r["seed"]) for r in rows])
    bx.set_xlabel("learning seed")
    bx.set_ylabel("total steps of the sequences")
    bx.set_title(f"Two-target sequences (true arm's ceiling: {100 * stats([c['saving'] for c in ceil])[0]:.1f}% fewer)")
    bx.legend(fontsize=8)
    fig.tight_layout()
    files = [save_figure(fig, out / "flexibility.png")]
    md = "\n".join(lines) + "\n"
    (out / "flexibility.md").write_text(md)
    files += [out / "flexibility.md",
              write_csv(out / "flexibility.csv", ["controller", "constraint", "runs", "feasible_mean", "reached_mean",
                                                   "reached_feasible_mean", "share_of_feasible", "qop_mean",
                                                   "mean_steps_mean"], csv_rows)]
    return md, files


MODEL_LABELS = {"none": "one posture space", "auto": "posture modules (auto)"}
MODEL_COLOURS = {"none": "black", "auto": "blue"}


def _report_modular(rows, out):
    """One posture space beside posture modules: per model, checkpoint and mode, reached, QoP,
    mean steps and the time of the 702 trials; posture nodes and learning time per checkpoint."""
    from ..plots import OKABE_ITO, pyplot, save_figure
    _one_configuration_each(rows, lambda r: r["config"]["modules"], "modular")
    groups = defaultdict(list)
    for r in rows:
        groups[r["config"]["modules"]].append(r["result"]["checkpoints"])
    models = [m for m in MODEL_LABELS if m in groups]
    modes = rows[0]["config"]["modes"] + (["straight"] if rows[0]["config"].get("straight") else [])
    arm = rows[0]["config"]["arm"]
    tol = rows[0]["config"]["reach"]["tolerance"]
    lines = [f"### One posture space beside posture modules ({len(arm.get('lengths', []))} planar joints, tolerance "
             f"{tol:g}; mean ± sd over runs)", "",
             "| model | learning steps | runs | posture nodes | learning, s | mode | reached of 702 | QoP | mean steps "
             "| 702 trials, s |", "|---|---|---|---|---|---|---|---|---|---|"]
    csv_rows = []
    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for model in models:
        at = defaultdict(list)
        for cps in groups[model]:
            for c in cps:
                at[c["steps"]].append(c)
        xs = sorted(at)
        curves = defaultdict(list)
        for x in xs:
            cs = at[x]
            nodes, learn = stats([c["posture_nodes"] for c in cs]), stats([c["learn_seconds"] for c in cs])
            curves["nodes"].append(nodes[0])
            for k, mode in enumerate(modes):
                ev = [c["modes"][mode] for c in cs]
                reached, qop = stats([e["reached"] for e in ev]), stats([e["qop"] for e in ev])
                steps, secs = stats([e["mean_steps"] for e in ev]), stats([e["seconds"] for e in ev])
                head = (f"| {MODEL_LABELS[model]} | {x:,} | {len(cs)} | {nodes[0]:,.0f} ± {nodes[1]:,.0f} | "
                        f"{learn[0]:.2f} |" if k == 0 else "| | | | | |")
                lines.append(f"{head} {mode} | {reached[0]:.1f} ± {reached[1]:.1f} | {qop[0]:.2f} ± {qop[1]:.2f} | "
                             f"{steps[0]:.1f} | {secs[0]:.2f} |")
                csv_rows.append([model, x, len(cs), nodes[0], learn[0], mode, reached[0], reached[1], qop[0], qop[1],
                                 steps[0], secs[0]])
                if mode == "STD":
                    curves["reached"].append(reached)
                    curves["qop"].append(qop)
        colour = OKABE_ITO[MODEL_COLOURS[model]]
        for ax, key in ((axes[0], "reached"), (axes[1], "qop")):
            if not curves[key]:
                continue
            v = np.array(curves[key])
            ax.plot(xs, v[:, 0], marker="o", color=colour, label=MODEL_LABELS[model])
            ax.fill_between(xs, v[:, 0] - v[:, 1], v[:, 0] + v[:, 1], color=colour, alpha=0.15)
        axes[2].plot(xs, curves["nodes"], marker="o", color=colour, label=MODEL_LABELS[model])
    marks = sorted({c["steps"] for runs in groups.values() for cps in runs for c in cps})
    for ax, label in zip(axes, ("goals reached (of 702, STD)", "quality of path (QoP, STD)", "posture nodes")):
        ax.set_xscale("log")
        ax.set_xticks(marks, [f"{m // 1000:,}k" if m >= 1000 else str(m) for m in marks])
        ax.minorticks_off()
        ax.set_xlabel("learning steps")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    axes[2].set_yscale("log")
    fig.suptitle("One posture space beside posture modules (mean ± sd over runs)")
    fig.tight_layout(rect=(0, 0, 1, 0.95))
    files = [save_figure(fig, out / "modular.png")]
    lines += ["", "Times are of one thread of a worker process; a run's first checkpoint includes compiling the "
              "kernels where the worker found them not yet cached."]
    md = "\n".join(lines) + "\n"
    (out / "modular.md").write_text(md)
    files += [out / "modular.md",
              write_csv(out / "modular.csv", ["model", "steps", "runs", "posture_nodes_mean", "learn_seconds_mean",
                                               "mode", "reached_mean", "reached_std", "qop_mean", "qop_std",
                                               "mean_steps_mean", "seconds_mean"], csv_rows)]
    return md, files


REPORTERS_BEYOND = {"exploration": _report_exploration, "body-change": _report_body_change,
                    "flexibility": _report_flexibility, "modular": _report_modular}
