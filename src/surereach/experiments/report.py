"""Tables and figures of every experiment in a results database, from the database alone.

One reporter per experiment kind (Table 1, sweeps, obstacles, the large run, the calibration and
the readings search; those of the experiments beyond the paper are in report_beyond.py),
sharing the statistics and table helpers at the top; at about 600 lines they stay together
so that a report reads the same for every experiment.
"""

from __future__ import annotations

import json
from collections import defaultdict
from pathlib import Path

import numpy as np

from ..arms import arm_from_dict
from ..control import Trajectory
from ..errors import SurereachError
from ..evaluation import PAPER_TABLE1, TABLE1_METRICS, reason_names
from .config import SWEEP_FIELDS, config_hash
from .report_beyond import REPORTERS_BEYOND
from .store import ResultStore
from .tables import stats, write_csv

__all__ = ["report"]

LABELS = {"reached": "Successfully reached (of 702)", "qop": "Quality of path (QoP)",
          "mean_steps": "Average #steps needed", "median_steps": "Median #steps",
          "std_steps": "Standard deviation #steps"}
FORMATS = {"reached": "{:.1f}", "qop": "{:.2f}", "mean_steps": "{:.1f}", "median_steps": "{:.1f}",
           "std_steps": "{:.1f}"}


def _metric_table(per_mode: dict[str, list[dict]], paper: dict | None, title: str, out: Path, stem: str):
    """Markdown (mean ± sd over runs, beside the paper) and CSV of Table-1 metrics."""
    modes = list(per_mode)
    head = "| Measurement | " + " | ".join(f"{m}" + (" | paper" if paper and m in paper else "") for m in modes) + " |"
    cols = sum(2 if paper and m in paper else 1 for m in modes)
    lines = [f"### {title}", "", head, "|---|" + "---|" * cols]
    csv_rows = []
    for key in TABLE1_METRICS:
        cells = []
        for m in modes:
            mean, sd = stats([r[key] for r in per_mode[m]])
            fmt = FORMATS[key]
            cells.append(f"{fmt.format(mean)} ± {fmt.format(sd)}")
            if paper and m in paper:
                cells.append(fmt.format(paper[m][key]))
            csv_rows.append([m, key, mean, sd, len(per_mode[m]), paper[m][key] if paper and m in paper else ""])
        lines.append(f"| {LABELS[key]} | " + " | ".join(cells) + " |")
    reasons = {m: {k: round(stats([r["reasons"].get(k, 0.0) for r in per_mode[m]])[0], 1)
                   for k in reason_names(per_mode[m])} for m in modes}
    lines += ["", f"Runs: {', '.join(f'{m} {len(per_mode[m])}' for m in modes)}. Ending reasons, mean per 702: "
              + "; ".join(f"{m}: " + ", ".join(f"{k} {v:g}" for k, v in r.items()) for m, r in reasons.items()), ""]
    md = "\n".join(lines)
    (out / f"{stem}.md").write_text(md + "\n")
    write_csv(out / f"{stem}.csv", ["mode", "metric", "mean", "std", "runs", "paper"], csv_rows)
    return md, [out / f"{stem}.md", out / f"{stem}.csv"]


def _report_table1(rows, out):
    per_mode = defaultdict(list)
    for r in rows:
        for m, metrics in r["result"]["modes"].items():
            per_mode[m].append(metrics)
    return _metric_table(dict(per_mode), PAPER_TABLE1, "Table 1: location goals", out, "table1")


def _report_sweep(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    by_param = defaultdict(lambda: defaultdict(list))
    for r in rows:
        by_param[r["config"]["param"]][r["config"]["value"]].append(r["result"]["modes"]["STD"])
    texts, files = [], []
    for param, by_value in by_param.items():
        values = sorted(by_value)
        per_value = {k: [stats([m[k] for m in by_value[v]]) for v in values] for k in ("reached", "qop")}
        lines = [f"### Fig. 2: {param}", "", f"| {param} | runs | reached (of 702) | QoP |", "|---|---|---|---|"]
        csv_rows = []
        for i, v in enumerate(values):
            (rm, rs), (qm, qs) = per_value["reached"][i], per_value["qop"][i]
            lines.append(f"| {v:g} | {len(by_value[v])} | {rm:.1f} ± {rs:.1f} | {qm:.2f} ± {qs:.2f} |")
            csv_rows.append([param, v, len(by_value[v]), rm, rs, qm, qs])
        plt = pyplot()
        fig, axes = plt.subplots(1, 2, figsize=(11, 4))
        for ax, key, colour, label in ((axes[0], "reached", OKABE_ITO["blue"], "goals reached (of 702)"),
                                       (axes[1], "qop", OKABE_ITO["vermillion"], "quality of path (QoP)")):
            mean = np.array([s[0] for s in per_value[key]])
            sd = np.array([s[1] for s in per_value[key]])
            ax.errorbar(values, mean, yerr=sd, color=colour, marker="o", capsize=3)
            ax.set_xlabel(param)
            ax.set_ylabel(label)
            ax.grid(alpha=0.3)
        fig.suptitle(f"Influence of {param} (STD, location goals; mean ± sd over runs)")
        files.append(save_figure(fig, out / f"fig2_{param}.png"))
        files.append(write_csv(out / f"fig2_{param}.csv",
                                ["param", "value", "runs", "reached_mean", "reached_std", "qop_mean", "qop_std"],
                                csv_rows))
        texts.append("\n".join(lines) + "\n")
    (out / "fig2.md").write_text("\n".join(texts))
    return "\n".join(texts), files + [out / "fig2.md"]


def _report_obstacles(rows, out):
    from ..plots import plot_trajectories
    free = [r["result"]["modes"]["STD"] for r in rows]
    blocked = [r["result"]["with_obstacles"]["STD"] for r in rows]
    md, files = _metric_table({"STD": free, "STD with obstacles": blocked}, None,
                              "Obstacles: 702 trials without and with two obstacles", out, "obstacles")
    first = min(rows, key=lambda r: r["seed"])
    cfg = first["config"]
    arm = arm_from_dict(cfg["arm"])
    trajs = []
    for name, rects in (("free", np.zeros((0, 4))), ("obstacles", np.array(cfg["obstacles"], float))):
        e = first["result"]["example"][name]
        P = np.array(e["postures"])
        H = arm.hand(P)
        trajs.append(Trajectory(P, H, e["success"], e["reason"], e["steps"],
                                float(np.sum(np.linalg.norm(np.diff(H, axis=0), axis=1))), e["qop"],
                                np.array(cfg["target"]), "location", "STD", rects))

    class _M:  # plot_trajectories needs only the arm
        pass
    m = _M()
    m.arm = arm
    files.append(plot_trajectories(m, trajs, ["(a) without obstacles", "(b) with two obstacles"],
                                   out / "fig3_obstacles.png",
                                   suptitle=f"Fig. 3: the same reaching movement (learning seed {first['seed']})"))
    return md, files


def _report_large(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    steps = [c["steps"] for c in rows[0]["result"]["checkpoints"]]
    series = defaultdict(list)
    for k in range(len(steps)):
        cps = [r["result"]["checkpoints"][k] for r in rows if len(r["result"]["checkpoints"]) > k]
        for key, path in (("location", ("location", "reached")), ("location_0.1", ("location_tolerance_0.1", "reached")),
                          ("posture", ("posture", "reached")), ("qop_location", ("location", "qop")),
                          ("qop_posture", ("posture", "qop"))):
            series[key].append(stats([c[path[0]][path[1]] for c in cps]))
        for key in ("posture_nodes", "hand_nodes"):
            series[key].append(stats([c[key] for c in cps]))
    plt = pyplot()
    fig, (a1, a2) = plt.subplots(1, 2, figsize=(12, 4.5))
    for key, colour, label in (("location", OKABE_ITO["blue"], "location goals, tolerance 0.2"),
                               ("location_0.1", OKABE_ITO["sky"], "location goals, tolerance 0.1"),
                               ("posture", OKABE_ITO["vermillion"], "posture goals")):
        m = np.array([s[0] for s in series[key]]) / 702 * 100
        sd = np.array([s[1] for s in series[key]]) / 702 * 100
        a1.errorbar(steps, m, yerr=sd, marker="o", color=colour, capsize=3, label=label)
    a1.set_xlabel("learning steps")
    a1.set_ylabel("goals reached (%)")
    a1.legend()
    a1.grid(alpha=0.3)
    for key, colour, label in (("posture_nodes", OKABE_ITO["green"], "posture nodes"),
                               ("hand_nodes", OKABE_ITO["orange"], "hand location nodes")):
        a2.plot(steps, [s[0] for s in series[key]], marker="s", color=colour, label=label)
    a2.set_xlabel("learning steps")
    a2.set_ylabel("nodes")
    a2.legend()
    a2.grid(alpha=0.3)
    fig.suptitle(f"Fig. 4: theta_P 0.2, theta_L 0.05 ({len(rows)} run(s), mean ± sd)")
    files = [save_figure(fig, out / "fig4_large.png")]
    fig, ax = plt.subplots(figsize=(6.5, 4.5))
    for key, colour, label in (("qop_location", OKABE_ITO["blue"], "location goals (hand space)"),
                               ("qop_posture", OKABE_ITO["vermillion"], "posture goals (joint space)")):
        ax.errorbar(steps, [s[0] for s in series[key]], yerr=[s[1] for s in series[key]], marker="o",
                    color=colour, capsize=3, label=label)
    ax.set_xlabel("learning steps")
    ax.set_ylabel("quality of path (QoP)")
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("Fig. 5: path quality during learning (STD)")
    files.append(save_figure(fig, out / "fig5_large.png"))
    lines = ["### Figs. 4-5: the large run", "",
             "| steps | posture nodes | hand nodes | location reached (0.2) | location reached (0.1) | "
             "posture reached | QoP location | QoP posture |", "|---|---|---|---|---|---|---|---|"]
    csv_rows = []
    for k, s in enumerate(steps):
        vals = [series[key][k] for key in ("posture_nodes", "hand_nodes", "location", "location_0.1", "posture",
                                           "qop_location", "qop_posture")]
        lines.append(f"| {s:,} | {vals[0][0]:.0f} | {vals[1][0]:.0f} | {vals[2][0]:.1f} ± {vals[2][1]:.1f} | "
                     f"{vals[3][0]:.1f} ± {vals[3][1]:.1f} | {vals[4][0]:.1f} ± {vals[4][1]:.1f} | "
                     f"{vals[5][0]:.2f} | {vals[6][0]:.2f} |")
        csv_rows.append([s] + [x for v in vals for x in v])
    md = "\n".join(lines) + "\n"
    (out / "large.md").write_text(md)
    header = ["steps"] + [f"{k}_{s}" for k in ("posture_nodes", "hand_nodes", "location", "location_0.1", "posture",
                                               "qop_location", "qop_posture") for s in ("mean", "std")]
    files += [out / "large.md", write_csv(out / "large.csv", header, csv_rows)]
    return md, files


def _setting_cells(result: dict) -> list[str]:
    arm, p = result["arm"], result["params"]
    lim = arm["joint_limits"]
    return [" / ".join(f"{v:.3f}" for v in arm["lengths"]),
            ", ".join(f"[{a:.2f}, {b:.2f}]" for a, b in lim),
            f"{p['babble_amplitude']:.3f} / {p['babble_redraw']:.3f}", f"{p['max_step']:.3f}", f"{p['noise']:.4f}",
            f"{result['tolerance_fraction']:.3f}", f"{result['theta_l_fraction']:.3f}",
            f"{result['nodes']['0.4']:.0f} / {result['nodes']['0.3']:.0f}"]


def _run_stats(runs: list[dict], key: str, fmt: str) -> str:
    m, sd = stats(runs)
    return f"{fmt.format(m)} ± {fmt.format(sd)}"


def _std_cells(per_run: list[dict]) -> list[str]:
    return [_run_stats([r[k] for r in per_run], k, FORMATS[k]) for k in TABLE1_METRICS]


def _report_calibrate(rows, out):
    from ..plots import OKABE_ITO, pyplot, save_figure
    from .calibrate import PAPER_NODES, SPACE, best_trials, feasible, objective
    search = defaultdict(dict)
    sensitivity = defaultdict(dict)
    validation = defaultdict(list)
    for r in rows:
        if r["experiment"] == "calibrate-validate":
            validation[(r["config"]["trial"], r["config"]["rounded"])].append(r)
        elif r["config"]["phase"] == "search":
            search[r["config_hash"]][r["seed"]] = r["result"]
        else:
            sensitivity[r["config_hash"]][r["seed"]] = r["result"]
    paper = PAPER_TABLE1["STD"]
    lines, files = [], []
    head = ("| trial | segments | joint limits (rad) | babble amplitude / redraw | max step | noise | tolerance / reach "
            "| theta_L / reach | posture nodes 0.4 / 0.3 | STD reached | QoP | mean steps | median | sd | objective |")
    for h, history in search.items():
        ranked = best_trials(history)
        n_feasible = len(ranked)
        lines += [f"### Calibration search ({h[:8]}): {len(history)} settings, {n_feasible} within the node-count "
                  f"constraints", "",
                  "Fit: learning seeds and trial sets of their own (mean ± sd over runs). Objective: RMS of log "
                  "ratios to the paper's STD row (failures and QoP only where worse than the paper); constraints: "
                  f"posture nodes within 15% of {PAPER_NODES[0.4]:.0f} (theta_P 0.4) and {PAPER_NODES[0.3]:.0f} "
                  "(0.3). Ten best feasible settings:", "", head, "|---" * 15 + "|"]
        for n, r in ranked[:10]:
            lines.append(f"| {n} | " + " | ".join(_setting_cells(r) + _std_cells([x["std"] for x in r["runs"]]))
                         + f" | {r['objective']:.3f} |")
        lines.append(f"| paper | | | | | | | | ~{PAPER_NODES[0.4]:.0f} / ~{PAPER_NODES[0.3]:.0f} | "
                     + " | ".join(FORMATS[k].format(paper[k]) for k in TABLE1_METRICS) + " | 0 |")
        lines.append("")
        csv_rows = [[n, json.dumps(r["params"]), r["nodes"]["0.4"], r["nodes"]["0.3"]]
                    + [r["std"][k] for k in TABLE1_METRICS] + [r["objective"], feasible(r)]
                    for n, r in sorted(history.items())]
        files.append(write_csv(out / "calibration.csv", ["trial", "setting", "posture_nodes_0.4",
                                                          "posture_nodes_0.3"] + list(TABLE1_METRICS)
                                + ["objective", "feasible"], csv_rows))
        plt = pyplot()
        fig, ax = plt.subplots(figsize=(7, 4))
        ns = sorted(history)
        ok = [feasible(history[n]) for n in ns]
        obj = [history[n]["objective"] for n in ns]
        ax.scatter([n for n, f in zip(ns, ok) if f], [o for o, f in zip(obj, ok) if f], s=12,
                   color=OKABE_ITO["blue"], label="within the node-count constraints")
        ax.scatter([n for n, f in zip(ns, ok) if not f], [o for o, f in zip(obj, ok) if not f], s=12, marker="x",
                   color=OKABE_ITO["vermillion"], label="outside them")
        best, curve = float("inf"), []
        for n, f, o in zip(ns, ok, obj):
            best = min(best, o) if f else best
            curve.append(best)
        ax.step(ns, curve, where="post", color="k", label="best feasible so far")
        ax.set_yscale("log")
        ax.set_xlabel("trial")
        ax.set_ylabel("distance to the paper's STD row")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        ax.set_title("Calibration search (TPE)")
        files.append(save_figure(fig, out / "calibration_search.png"))

        if validation:
            lines += ["#### Fit and validation side by side", "",
                      "Validation: held-out learning seeds and trial sets, every configuration (mean ± sd over runs; "
                      "STD: reached / QoP / mean / median / sd of steps; the others: reached / QoP). Each of the best "
                      "settings is validated as found and rounded to the numbers a default is written in; trial 0 is "
                      "surereach 0.1's defaults.", "",
                      "| setting | segments | joint limits | babble amplitude / redraw | max step | noise | posture "
                      "nodes | runs | fit STD | validation STD | 1ACT | ALLACT | NNEM | objective (validation) |",
                      "|---" * 14 + "|"]
            order = [n for n, _ in ranked if n != 0]
            keys = sorted(validation, key=lambda k: (k[0] != 0, order.index(k[0]) if k[0] in order else -1, k[1]))
            for n, rounded in keys:
                vs = validation[(n, rounded)]
                cfg = vs[0]["config"]
                arm, lp = cfg["arm"], cfg["learning"]
                v = [x["result"]["modes"] for x in vs]
                fit = history.get(n) if not rounded else None
                cells = [" / ".join(f"{x:g}" for x in arm["lengths"]) if rounded
                         else " / ".join(f"{x:.3f}" for x in arm["lengths"]),
                         ", ".join(f"[{a:.3g}, {b:.3g}]" for a, b in arm["joint_limits"]),
                         f"{lp['babble_amplitude']:.3g} / {lp['babble_redraw']:.3g}", f"{arm['max_step'][0]:.3g}",
                         f"{arm['noise']:.3g}",
                         _run_stats([x["result"]["posture_nodes"] for x in vs], "", "{:.0f}"), str(len(v)),
                         " / ".join(c.split(" ±")[0] for c in _std_cells([x["std"] for x in fit["runs"]]))
                         if fit else "",
                         " / ".join(_std_cells([x["STD"] for x in v]))]
                for m in ("1ACT", "ALLACT", "NNEM"):
                    cells.append(" / ".join(_run_stats([x[m][k] for x in v], k, FORMATS[k]) for k in ("reached", "qop")))
                cells.append(f"{objective({k: stats([x['STD'][k] for x in v])[0] for k in TABLE1_METRICS}):.3f}")
                label = f"trial {n}" + (", rounded" if rounded else "") + (" (surereach 0.1)" if n == 0 else "")
                lines.append(f"| {label} | " + " | ".join(cells) + " |")
            lines.append("| paper | | | | | | ~2000 | 100 | | " + " / ".join(FORMATS[k].format(paper[k])
                                                                      for k in TABLE1_METRICS) + " | "
                         + " | ".join(f"{PAPER_TABLE1[m]['reached']:.1f} / {PAPER_TABLE1[m]['qop']:.2f}"
                                      for m in ("1ACT", "ALLACT", "NNEM")) + " | 0 |")
            lines.append("")

    for h, results in sensitivity.items():
        by_key = defaultdict(list)
        for n, r in sorted(results.items()):
            by_key[r["varied"]].append(r)
        lines += [f"### Sensitivity ({h[:8]}): each unknown over its range, the others at the best setting", "",
                  "| unknown | values | STD reached (min - max) | QoP (min - max) | mean steps (min - max) | "
                  "posture nodes 0.4 (min - max) |", "|---|---|---|---|---|---|"]
        plt = pyplot()
        keys = [k for k in SPACE if k in by_key]
        fig, axes = plt.subplots(4, len(keys), figsize=(2.3 * len(keys), 9), squeeze=False)
        for j, key in enumerate(keys):
            rs = by_key[key]
            xs = [r["params"][key] for r in rs]
            cat = SPACE[key][0] == "choice"
            pos = list(range(len(xs))) if cat else xs
            for i, (metric, label) in enumerate((("reached", "STD reached"), ("qop", "QoP"),
                                                 ("mean_steps", "mean steps"), ("nodes", "posture nodes"))):
                ax = axes[i, j]
                if metric == "nodes":
                    ys = [r["nodes"]["0.4"] for r in rs]
                    ax.axhspan(PAPER_NODES[0.4] * 0.85, PAPER_NODES[0.4] * 1.15, color="0.9")
                else:
                    ys = [r["std"][metric] for r in rs]
                    ax.axhline(paper[metric], color="0.5", ls="--", lw=1)
                ax.plot(pos, ys, marker="o", color=OKABE_ITO["blue"])
                if cat:
                    ax.set_xticks(pos, [str(x) for x in xs], fontsize=7)
                if j == 0:
                    ax.set_ylabel(label)
                ax.tick_params(labelsize=7)
                ax.grid(alpha=0.3)
            axes[0, j].set_title(key, fontsize=9)
            rng_ = {m: (min(r["std"][m] for r in rs), max(r["std"][m] for r in rs))
                    for m in ("reached", "qop", "mean_steps")}
            nodes = (min(r["nodes"]["0.4"] for r in rs), max(r["nodes"]["0.4"] for r in rs))
            vals = ", ".join(str(x) if cat else f"{x:.3g}" for x in xs)
            lines.append(f"| {key} | {vals} | {rng_['reached'][0]:.1f} - {rng_['reached'][1]:.1f} | "
                         f"{rng_['qop'][0]:.2f} - {rng_['qop'][1]:.2f} | {rng_['mean_steps'][0]:.1f} - "
                         f"{rng_['mean_steps'][1]:.1f} | {nodes[0]:.0f} - {nodes[1]:.0f} |")
        fig.suptitle("How each unknown moves the STD row (dashed: the paper; grey band: the node-count constraint)")
        files.append(save_figure(fig, out / "calibration_sensitivity.png"))
        lines.append("")
    md = "\n".join(lines) + "\n"
    (out / "calibration.md").write_text(md)
    return md, files + [out / "calibration.md"]


def _mode_cells(per_run: list[dict], modes) -> list[str]:
    return [" / ".join(_run_stats([x[m][k] for x in per_run], k, FORMATS[k]) for k in ("reached", "qop", "mean_steps"))
            for m in modes]


def _reading_cells(r: dict) -> list[str]:
    from .readings import DEFAULT_READING
    r = {**DEFAULT_READING, **r}
    return [r["transition_distance"], f"{r['distance_scale']:g}", f"{r['inhibition']:g}", r["inhibition_rule"],
            str(r["max_edge_steps"])]


def _report_readings(rows, out):
    """The readings search: the best readings on the fit seeds, the trade-off figure, the guard
    and the validation beside the defaults with the adoption verdict."""
    from ..params import MODES
    from ..plots import OKABE_ITO, pyplot, save_figure
    from .readings import DEFAULT_READING, adoptable, ranked, readings_objective
    grid, guard, validation = defaultdict(dict), defaultdict(dict), defaultdict(list)
    for r in rows:
        if r["experiment"] == "calibrate-readings-validate":
            validation[r["config"]["trial"]].append(r)
        elif r["config"]["phase"] == "grid":
            grid[r["config_hash"]][r["seed"]] = r["result"]
        else:
            guard[r["config_hash"]][r["seed"]] = r["result"]
    head = ("| trial | d | d scale | inhibition | rule | max edge steps | "
            + " | ".join(f"{m} reached / QoP / steps" for m in MODES) + " | objective |")
    paper = "| paper | | | | | | " + " | ".join(
        " / ".join(FORMATS[k].format(PAPER_TABLE1[m][k]) for k in ("reached", "qop", "mean_steps"))
        for m in MODES) + " | 0 |"
    from .readings import GRID
    defaults = {k: DEFAULT_READING[k] for k in GRID}
    lines, files = [], []
    for h, history in grid.items():
        order = ranked(history)
        lines += [f"### Controller readings ({h[:8]}): {len(history)} readings of Sec. 2.2 on the fit seeds", "",
                  "Fit: learning seeds and trial sets of their own (mean ± sd over runs), the physical settings at "
                  "the defaults. Objective: RMS of log ratios to the paper's Table 1 (failures and QoP of every "
                  "mode where worse than the paper, STD's mean steps either way). d: how the distance d is "
                  "estimated (edge: between the nodes; aim: from the edge's start posture to the aimed node). "
                  "Ten best readings, and the defaults:", "", head, "|---" * (7 + len(MODES)) + "|"]
        shown = order[:10] + [(n, r) for n, r in order[10:] if r["params"] == defaults]
        for n, r in shown:
            label = f"{n} (defaults)" if r["params"] == defaults else str(n)
            lines.append(f"| {label} | " + " | ".join(_reading_cells(r["params"]) + _mode_cells(r["runs"], MODES))
                         + f" | {r['objective']:.3f} |")
        lines += [paper, ""]
        files.append(write_csv(out / "readings.csv", ["trial", "reading"] + [f"{m}_{k}" for m in MODES
                                                                             for k in TABLE1_METRICS] + ["objective"],
                               [[n, json.dumps(r["params"])] + [r["modes"][m][k] for m in MODES
                                                                for k in TABLE1_METRICS] + [r["objective"]]
                                for n, r in sorted(history.items())]))
        plt = pyplot()
        from matplotlib.lines import Line2D
        fig, axes = plt.subplots(1, len(MODES), figsize=(4.2 * len(MODES), 5), squeeze=False)
        scales = sorted({r["params"]["distance_scale"] for r in history.values()})
        colours = [OKABE_ITO[c] for c in ("vermillion", "orange", "black", "sky", "blue", "green", "purple")]
        kinds = {(d, rule): marker for (d, rule), marker in zip([(a, b) for a in ("edge", "aim")
                                                                 for b in ("visits", "once")], "os^D")}
        for ax, m in zip(axes[0], MODES):
            for r in history.values():
                p = r["params"]
                ax.scatter([r["modes"][m]["reached"]], [r["modes"][m]["qop"]], s=14, alpha=0.8,
                           marker=kinds[(p["transition_distance"], p["inhibition_rule"])],
                           color=colours[scales.index(p["distance_scale"]) % len(colours)])
            d = [r["modes"][m] for r in history.values() if r["params"] == defaults]
            if d:
                ax.scatter([d[0]["reached"]], [d[0]["qop"]], s=120, facecolors="none", edgecolors="k", lw=1.5)
            ax.scatter([PAPER_TABLE1[m]["reached"]], [PAPER_TABLE1[m]["qop"]], s=120, marker="*", color="k")
            ax.set_title(m)
            ax.set_xlabel("reached (of 702)")
            ax.grid(alpha=0.3)
        axes[0, 0].set_ylabel("QoP (lower is straighter)")
        handles = [Line2D([], [], ls="", marker="o", color=colours[k % len(colours)], label=f"d x {sc:g}")
                   for k, sc in enumerate(scales)]
        handles += [Line2D([], [], ls="", marker=mk, color="0.4", label=f"d {d}, " + ("inhibited per visit" if rule == "visits" else "inhibited once"))
                    for (d, rule), mk in kinds.items()]
        handles += [Line2D([], [], ls="", marker="o", mfc="none", mec="k", ms=10, label="defaults"),
                    Line2D([], [], ls="", marker="*", color="k", ms=12, label="paper")]
        fig.legend(handles=handles, fontsize=8, ncol=6, loc="lower center")
        fig.suptitle("Every reading of Sec. 2.2: goals reached against path quality (fit seeds)")
        fig.tight_layout(rect=(0, 0.12, 1, 1))
        files.append(save_figure(fig, out / "readings.png"))

    for h, results in guard.items():
        lines += [f"### Guard ({h[:8]}): max_edge_steps around the best reading", "", head, "|---" * (7 + len(MODES))
                  + "|"]
        for n, r in sorted(results.items()):
            lines.append(f"| {n} | " + " | ".join(_reading_cells(r["params"]) + _mode_cells(r["runs"], MODES))
                         + f" | {r['objective']:.3f} |")
        lines.append("")

    if validation:
        lines += ["#### Validation beside the defaults", "",
                  "Held-out learning seeds and trial sets, every configuration (mean ± sd over runs). A reading is "
                  "adopted only where its objective is lower than the defaults' and no configuration loses more "
                  "than one reached goal or gains more than one mean step.", "",
                  "| reading | runs | " + " | ".join(f"{m} reached / QoP / steps" for m in MODES)
                  + " | objective | adoptable |", "|---" * (4 + len(MODES)) + "|"]
        means = {n: {m: {k: stats([x["result"]["modes"][m][k] for x in vs])[0] for k in TABLE1_METRICS}
                     for m in MODES} for n, vs in validation.items()}
        for n in sorted(validation, key=lambda t: (t != -1, t)):
            vs = validation[n]
            reading = vs[0]["config"]["reading"]
            verdict = ""
            if n != -1 and -1 in means:
                ok, why = adoptable(means[n], means[-1])
                verdict = "yes" if ok else "no: " + "; ".join(why)
            label = "defaults" if n == -1 else f"trial {n}: " + ", ".join(_reading_cells(reading))
            lines.append(f"| {label} | {len(vs)} | " + " | ".join(_mode_cells([x["result"]["modes"] for x in vs], MODES))
                         + f" | {readings_objective(means[n]):.3f} | {verdict} |")
        lines += [paper.replace("| paper | | | | | | ", "| paper | 100 | "), ""]
    md = "\n".join(lines) + "\n"
    (out / "readings.md").write_text(md)
    return md, files + [out / "readings.md"]


REPORTERS = {"table1": _report_table1, "sweep": _report_sweep, "obstacles": _report_obstacles,
             "large": _report_large, "calibrate": _report_calibrate, "calibrate-readings": _report_readings}

VALIDATES = {"calibrate-validate": "calibrate", "calibrate-readings-validate": "calibrate-readings"}
"""Validation experiments, reported beside the search they validate."""


POOLED = {"exploration": ("strategy", "joints", "arm", "steps", "checkpoints"),
          "body-change": ("change", "new_arm", "scratch", "arm"), "modular": ("modules",)}
"""Configuration fields in which the settings of one experiment differ (reported together)."""


def _pool_key(row: dict) -> str:
    """Rows with equal keys may be pooled in one table: equal configurations, except that a
    sweep's rows differ in the swept value (one table, a row per value)."""
    cfg = dict(row["config"])
    for k in POOLED.get(row["experiment"], ()):
        cfg.pop(k, None)
    if row["experiment"] in ("exploration", "body-change"):
        cfg["learning"] = {k: v for k, v in cfg["learning"].items() if k not in ("exploration", "theta_p",
                                                                                 "alpha_recovery")}
    if row["experiment"] == "modular":
        cfg["learning"] = {k: v for k, v in cfg["learning"].items() if k != "posture_modules"}
    if row["experiment"] == "sweep":
        cfg.pop("value", None)
        cfg["learning"] = {k: v for k, v in cfg["learning"].items() if k != SWEEP_FIELDS[cfg["param"]]}
    return config_hash(cfg)


def _flatten(d, prefix: str = "") -> dict:
    if isinstance(d, dict):
        out = {}
        for k, v in d.items():
            out.update(_flatten(v, f"{prefix}{k}."))
        return out
    return {prefix[:-1]: json.dumps(d)}


def _differences(configs: list[dict]) -> list[str]:
    flat = [_flatten(c) for c in configs]
    keys = sorted(set().union(*flat))
    return [k for k in keys if len({f.get(k) for f in flat}) > 1]


def _rekeyed(rows: list[dict]) -> list[dict]:
    """The rows keyed by today's hash of their configuration, in memory (what `surereach db
    upgrade` writes into the file): a configuration stored under an older hashing rule
    joins its equal of today; where both hold a seed, the row already under today's hash is
    kept (as the upgrade keeps it), else the first."""
    keyed = [((r["experiment"], config_hash(r["config"]), r["seed"]), r) for r in rows]
    kept: dict = {}
    for key, r in keyed:
        if key not in kept or (r["config_hash"] == key[1] and kept[key]["config_hash"] != key[1]):
            kept[key] = r
    return [{**r, "config_hash": key[1]} for key, r in keyed if kept[key] is r]


def report(db, out, experiment: str | None = None) -> tuple[str, list[Path]]:
    """Rebuild the tables (Markdown, CSV) and figures of every experiment in `db` (or of
    one) into directory `out`; returns the Markdown and the files written."""
    if not Path(db).is_file():
        raise SurereachError(f"results database {db} does not exist")
    out = Path(out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SurereachError(f"cannot create output directory {out}: {exc.strerror}") from exc
    store = ResultStore(db, readonly=True)
    try:
        rows = store.results(experiment)
        rows += [r for v, of in VALIDATES.items() if experiment == of for r in store.results(v)]
    finally:
        store.close()
    rows = _rekeyed(rows)
    if not rows:
        raise SurereachError(f"{db} holds no finished runs" + (f" of experiment {experiment!r}" if experiment else ""))
    by_exp = defaultdict(list)
    for r in rows:
        # a calibration's validation runs are reported beside its search
        by_exp[VALIDATES.get(r["experiment"], r["experiment"])].append(r)
    reporters = {**REPORTERS, **REPORTERS_BEYOND}
    texts, files = [], []
    for name, exp_rows in by_exp.items():
        if name in VALIDATES.values():
            md, f = reporters[name](exp_rows, out)
            texts.append(md)
            files += f
            continue
        # never pool runs of different configurations: a sweep's parameters are reported
        # together, but where one table would mix configurations each gets its own report
        by_label = defaultdict(lambda: defaultdict(list))
        for r in exp_rows:
            by_label[r["config"].get("param", "")][_pool_key(r)].append(r)
        single = [r for groups in by_label.values() if len(groups) == 1 for g in groups.values() for r in g]
        if single:
            md, f = reporters[name](single, out)
            texts.append(md)
            files += f
        for label, groups in by_label.items():
            if len(groups) == 1:
                continue
            differ = _differences([g[0]["config"] for g in groups.values()])
            texts.append(f"## {name}{' ' + label if label else ''}: {len(groups)} configurations in {db}, reported "
                         f"apart (they differ in {', '.join(differ[:8])}{' ...' if len(differ) > 8 else ''})\n")
            for key, g in groups.items():
                sub = out / f"{name}-{key[:8]}"
                sub.mkdir(exist_ok=True)
                values = _flatten(g[0]["config"])
                md, f = reporters[name](g, sub)
                texts.append(f"#### configuration {key[:8]} ({len(g)} run(s); "
                             + ", ".join(f"{k} = {values.get(k, '-')}" for k in differ[:8]) + f"), in {sub}\n\n"
                             + md)
                files += f
    return "\n".join(texts), files

