"""How the cost of learning and reaching grows with the networks, and where reaching time goes.

    python benchmarks/scaling.py [--quick] [--json scaling.json] [--plot benchmarks/scaling.png]
    python benchmarks/scaling.py --joints 2 3 4 5 6 7 8 9 10 [--joint-steps 500000] \
        [--md benchmarks/joints.md] [--plot benchmarks/joints.png] [--json joints.json]

--joints runs only the joints sweep: planar arms of 2 to 10 equal segments summing to 2.4
(the default arm's length), limits +-2 rad, at matched node density (theta_P = 0.4 *
sqrt(joints / 3)), each learned in a child process after one that fills the Numba cache:
learning time per step, peak memory (VmHWM) and node counts; then, on that model, the
nearest-node query (random postures), and 702-trial evaluations (best of --repeats,
compilation excluded): the graph controller in each mode at tolerance 0.2 and the straight
controller at tolerance 0.1, with reached and QoP.

Measures, in one process (child processes where said), compilation excluded, best of
--repeats runs of each timing:

1. Scaling sweep, theta_P = 0.6 ... 0.15, 100,000 babbling steps each, in two series:
   theta_L fixed at the paper's 0.2 (so only the posture network grows), and theta_L =
   theta_P / 2 (the paper's ratio, so the location networks grow too). Per point:
   posture nodes and edges; learning cost per step over the whole run and at the final
   size (20,000 more steps on a copy of the model); one 702-trial evaluation (STD, run_batch)
   per trial; the same with step_cap=1 (planning, which run_batch shares between the
   trials of one goal, plus each trial's start and first movement); propagation alone
   (surereach.planning.propagate on the model's PlanningGraph, per call, over the 27
   distinct goals of the set); a nearest-node query (TGNG.nearest, random postures).
2. Defaults (theta_P 0.4, theta_L 0.2, 100,000 steps) and the large setting (theta_P 0.2,
   theta_L 0.05, 500,000 steps; learned in child processes that report their peak memory
   and save the model for the parent): learning steps/s; 702-trial evaluation per mode;
   whole trial (batched, and one model.reach call); the profiles below. Peak memory is
   the child's VmHWM; its ru_maxrss is reported too, but on Linux a child's ru_maxrss
   starts at its parent's RSS at the fork (here the whole sweep's), so it overstates.
3. Nearest-node queries (TGNG.nearest, 100,000 random postures) against the posture
   networks of both settings (about 2,000 and 16,000 nodes).
4. Our NumPy reference implementation (tests/reference.py) against the Numba path.
5. A second process with a warm Numba cache: import + first learn(steps=1).

Profile of learning (both settings): each stage of one 20,000-step chunk (babbling,
forward kinematics, posture TGNG, trace, location TGNGs, Hebbian mappings), in us per step.

Profile of the 702-trial evaluation (per mode, both settings): evaluate() against its
parts: start_goal_set (Python), run_batch (all Numba), run_batch with step_cap=1
(planning), plan() alone and propagate() alone per distinct goal, the stepping that is left
(per trial and per arm step), and building the PlanningGraph (cached per model).
"""

from __future__ import annotations

import argparse
import copy
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numba as nb
import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from bench_core import best_of, machine, print_report  # noqa: E402

import surereach as sr  # noqa: E402
from surereach.control import prepare, run_batch  # noqa: E402
from surereach.evaluation import start_goal_set  # noqa: E402
from surereach.planning import PlanningGraph, activate_location, plan, propagate  # noqa: E402
from surereach.nearest import index_nearest  # noqa: E402

THETAS = (0.6, 0.5, 0.4, 0.3, 0.25, 0.2, 0.15)
LARGE = dict(theta_p=0.2, theta_l=0.05)
LARGE_STEPS = 500_000

# Okabe-Ito colours (safe for the common colour-vision deficiencies).
OI = {"orange": "#E69F00", "sky": "#56B4E9", "green": "#009E73", "yellow": "#F0E442",
      "blue": "#0072B2", "vermillion": "#D55E00", "purple": "#CC79A7", "black": "#000000"}


# -- Numba loops over the 702 goals -------------------------------------------------------------

@nb.njit
def _goal_ext(goals, planner, out):
    """External activity (Eq. 1) of each location goal into out (T, n_posture)."""
    cols = planner.cols
    for t in range(goals.shape[0]):
        l, _ = index_nearest(goals[t], planner.hand_index)
        a, b = cols.indptr[l], cols.indptr[l + 1]
        activate_location(cols.posture[a:b], cols.weight[a:b], planner.activation, planner.tau, planner.xi, out[t])


@nb.njit
def _count_active(act):
    k = 0
    for p in range(act.shape[0]):
        if act[p] > 0.0:
            k += 1
    return k


@nb.njit
def _plan_loop(goals, planner, graph, index, act):
    fallbacks = 0
    for t in range(goals.shape[0]):
        _, fb = plan(goals[t], 0, planner, graph, index, act)
        fallbacks += fb
    return fallbacks


# -- measurements -------------------------------------------------------------------------------

def best_cpu(fn, repeats: int) -> tuple[float, float]:
    """Best of `repeats` runs: (wall seconds, CPU seconds of this process). On a busy machine
    the CPU time is the better estimate of what a quiet machine's wall clock would show."""
    wall, cpu = np.inf, np.inf
    for _ in range(repeats):
        t, c = time.perf_counter(), time.process_time()
        fn()
        cpu = min(cpu, time.process_time() - c)
        wall = min(wall, time.perf_counter() - t)
    return wall, cpu


def source_state() -> dict:
    """The commit measured, and whether src/ differed from it."""
    root = HERE.parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=root, capture_output=True, text=True,
                              check=True).stdout.strip()
        dirty = subprocess.run(["git", "status", "--porcelain", "src"], cwd=root, capture_output=True, text=True,
                               check=True).stdout.split("\n")
        return {"commit": head, "src_changes": [x for x in dirty if x]}
    except (OSError, subprocess.CalledProcessError):
        return {}


def _goals(model, seed: int = 0):
    starts, goal_postures = start_goal_set(model.arm, seed)
    return starts, np.ascontiguousarray(model.arm.hand(goal_postures))


def planning_parts(model, mode: str, repeats: int) -> dict:
    """plan() and propagate() for each distinct goal of evaluation set 0 (27 targets, each the
    goal of 26 trials), in seconds per goal (each goal best of several calls, so that a busy
    machine disturbs little; plan() is called through a Numba loop of one goal, the cost of
    calling the loop at all subtracted)."""
    p = sr.ReachParams()
    g = model.planning_graph()
    _, goals = _goals(model)
    goals = np.ascontiguousarray(np.unique(goals, axis=0))
    n = g.n_nodes
    act = np.zeros(n)
    su = prepare(model, mode, (), p)  # the Planner plan() reads, as run_batch gathers it
    rest = (su.planner, su.body.graph, su.body.index, act)
    _plan_loop(goals, *rest)
    reps = max(repeats, 10)
    # Per goal, less the cost of calling the loop at all (unboxing its arguments).
    overhead = best_of(lambda: _plan_loop(goals[:0], *rest), reps)
    t_plan = sum(max(best_of(lambda: _plan_loop(goals[k:k + 1], *rest), reps) - overhead, 0.0)
                 for k in range(goals.shape[0]))
    ext = np.zeros((goals.shape[0], n))
    _goal_ext(goals, su.planner, ext)
    inhibited = np.zeros(n, np.bool_)
    pg = g.arrays
    propagate(ext[0], inhibited, pg.in_indptr, pg.in_src, p.gamma, act)
    t_prop, active = [], []
    for k in range(goals.shape[0]):
        t_prop.append(best_of(lambda: propagate(ext[k], inhibited, pg.in_indptr, pg.in_src, p.gamma, act), reps))
        active.append(_count_active(act))
    return {"distinct_goals": int(goals.shape[0]), "plan_s_per_goal": t_plan / goals.shape[0],
            "propagate_s_per_goal": float(np.mean(t_prop)),
            "mean_goal_nodes": int(np.count_nonzero(ext)) / goals.shape[0],
            "mean_active_after_propagation": float(np.mean(active))}


def evaluation_profile(model, mode: str, repeats: int) -> dict:
    """Where the 702-trial evaluation's time goes (seconds)."""
    out: dict = {}
    sr.evaluate(model, mode)  # warm: compile, PlanningGraph cached
    out["evaluate_s"], out["evaluate_cpu_s"] = best_cpu(lambda: sr.evaluate(model, mode), repeats)
    out["start_goal_set_s"] = best_of(lambda: start_goal_set(model.arm, 0), repeats)
    starts, goals = _goals(model)
    capped = sr.ReachParams(step_cap=1)
    out["run_batch_s"] = best_of(lambda: run_batch(model, starts, goals, "location", mode), repeats)
    run_batch(model, starts, goals, "location", mode, params=capped)
    out["run_batch_step_cap_1_s"] = best_of(
        lambda: run_batch(model, starts, goals, "location", mode, params=capped), repeats)
    r = run_batch(model, starts, goals, "location", mode)
    steps = int(r["steps"].sum())
    out["arm_steps_total"] = steps
    out["reached"] = int(np.sum(r["reason"] == 0))
    out.update(planning_parts(model, mode, repeats))
    T = starts.shape[0]
    out["trials"] = T
    out["stepping_s"] = out["run_batch_s"] - out["run_batch_step_cap_1_s"]
    # What a step_cap=1 batch spends besides the (shared) plans: Python setup, per-trial
    # controller start (O(N) resets and scans), the first step, per-trial bookkeeping.
    out["capped_minus_plans_s"] = out["run_batch_step_cap_1_s"] - out["distinct_goals"] * out["plan_s_per_goal"]
    out["stepping_us_per_arm_step"] = 1e6 * out["stepping_s"] / max(steps - T, 1)
    out["us_per_trial"] = {k: 1e6 * out[k] / T for k in ("evaluate_s", "run_batch_s", "run_batch_step_cap_1_s",
                                                          "stepping_s", "start_goal_set_s", "capped_minus_plans_s")}
    out["us_per_trial"]["plan"] = 1e6 * out["plan_s_per_goal"]  # per call (per distinct goal)
    out["us_per_trial"]["propagate"] = 1e6 * out["propagate_s_per_goal"]  # per call
    return out


def learning_profile(model, repeats: int, n: int = 20_000) -> dict:
    """Time each stage of one learning chunk of n steps (as BodyModel._learn_chunk runs them),
    on copies of a learned model: microseconds per step per stage."""
    best: dict = {}
    for _ in range(repeats):
        m = copy.deepcopy(model)
        t: dict = {}
        c = time.perf_counter()
        postures, commands = m._babbler.run(n)
        t["babbling"] = time.perf_counter() - c
        c = time.perf_counter()
        points = m.arm.forward(postures)
        t["forward kinematics"] = time.perf_counter() - c
        c = time.perf_counter()
        wp = m.posture_net.partial_fit(postures, commands)
        t["posture TGNG"] = time.perf_counter() - c
        c = time.perf_counter()
        trace = m._trace.run(wp)
        t["posture trace"] = time.perf_counter() - c
        n_p = m.posture_net.n_nodes
        t["location TGNGs (3)"] = t["location activity"] = t["Hebbian mappings (3)"] = 0.0
        for s_, name in enumerate(m.arm.point_names):
            c = time.perf_counter()
            wl = m.location_nets[name].partial_fit(points[:, s_], commands)
            t["location TGNGs (3)"] += time.perf_counter() - c
            c = time.perf_counter()
            if m.params.location_activity == "winner":
                loc = (wl.astype(np.int64)[:, None], np.ones((n, 1)), np.ones(n, np.int64))
            else:
                loc = m._location_traces[name].run(wl)
            t["location activity"] += time.perf_counter() - c
            c = time.perf_counter()
            mp = m.mappings[name]
            mp.ensure_rows(n_p)
            mp.update(trace, loc)
            t["Hebbian mappings (3)"] += time.perf_counter() - c
        for k, v in t.items():
            best[k] = min(best.get(k, np.inf), v)
    whole = []
    for _ in range(repeats):
        m = copy.deepcopy(model)
        c = time.perf_counter()
        m.learn_more(n)
        whole.append(time.perf_counter() - c)
    out = {k: 1e6 * v / n for k, v in best.items()}
    out["sum of stages"] = sum(out.values())
    out["learn_more (whole chunk)"] = 1e6 * min(whole) / n
    return out


def planning_graph_build(model, repeats: int) -> float:
    return best_of(lambda: PlanningGraph(model), repeats)


def nearest_query(net, repeats: int, n: int = 100_000, seed: int = 1) -> dict:
    rng = np.random.default_rng(seed)
    lo, hi = net.bounds[:, 0], net.bounds[:, 1]
    Q = lo + (hi - lo) * rng.random((n, net.dim))
    net.nearest(Q[:10])
    t = best_of(lambda: net.nearest(Q), repeats)
    q1 = Q[0]
    k = 2000
    t1 = best_of(lambda: [net.nearest(q1) for _ in range(k)], repeats) / k
    return {"nodes": net.n_nodes, "queries": n, "batch_us_per_query": 1e6 * t / n,
            "single_call_us": 1e6 * t1}


def learning_point(theta_p: float, theta_l: float, steps: int, repeats: int, more: int = 20_000) -> tuple:
    params = sr.LearningParams(theta_p=theta_p, theta_l=theta_l)
    box: dict = {}

    def whole():
        box["model"] = sr.learn(steps=steps, params=params, progress=False)
    w, c = best_cpu(whole, repeats)
    model = box["model"]
    wm, cm = np.inf, np.inf
    for _ in range(repeats):
        m = copy.deepcopy(model)
        a, b = best_cpu(lambda: m.learn_more(more), 1)
        wm, cm = min(wm, a), min(cm, b)
    pn = model.posture_net
    row = {"theta_p": theta_p, "theta_l": theta_l, "steps": steps,
           "posture_nodes": pn.n_nodes, "posture_edges": pn.n_edges,
           "hand_nodes": model.location_net.n_nodes,
           "location_nodes_total": sum(n.n_nodes for n in model.location_nets.values()),
           "learn_s": w, "learn_us_per_step": 1e6 * w / steps, "learn_cpu_us_per_step": 1e6 * c / steps,
           "marginal_us_per_step": 1e6 * wm / more, "marginal_cpu_us_per_step": 1e6 * cm / more}
    return row, model


def sweep(series: str, steps: int, repeats: int, thetas) -> list[dict]:
    """Times here are CPU times of this process (best of `repeats`); wall times are kept too."""
    rows = []
    for tp in thetas:
        tl = 0.2 if series == "theta_L fixed 0.2" else tp / 2
        row, model = learning_point(tp, tl, steps, repeats)
        starts, goals = _goals(model)
        run_batch(model, starts, goals, "location", "STD")
        w, c = best_cpu(lambda: run_batch(model, starts, goals, "location", "STD"), repeats)
        row["trial_wall_us"], row["trial_us"] = 1e6 * w / 702, 1e6 * c / 702
        capped = sr.ReachParams(step_cap=1)
        run_batch(model, starts, goals, "location", "STD", params=capped)
        w, c = best_cpu(lambda: run_batch(model, starts, goals, "location", "STD", params=capped), repeats)
        row["planning_wall_us"], row["planning_us"] = 1e6 * w / 702, 1e6 * c / 702
        parts = planning_parts(model, "STD", repeats)
        row["propagate_us"] = 1e6 * parts["propagate_s_per_goal"]
        row["plan_us"] = 1e6 * parts["plan_s_per_goal"]
        row["nearest_ns"] = 1e3 * nearest_query(model.posture_net, repeats, n=50_000)["batch_us_per_query"]
        n, e = row["posture_nodes"], row["posture_edges"]
        row["propagate_ns_per_edge_log2n"] = 1e3 * row["propagate_us"] / (e * math.log2(n))
        row["propagate_ns_per_node_plus_edge"] = 1e3 * row["propagate_us"] / (n + e)
        row["propagate_ns_per_node"] = 1e3 * row["propagate_us"] / n
        r = run_batch(model, starts, goals, "location", "STD")
        row["reached"] = int(np.sum(r["reason"] == 0))
        row["mean_steps"] = float(r["steps"].mean())
        rows.append(row)
        print(f"  theta_P {tp:<5} theta_L {tl:<6} {n:>6} posture nodes {e:>7} edges | learning (CPU) "
              f"{row['learn_cpu_us_per_step']:.2f} us/step (at final size {row['marginal_cpu_us_per_step']:.2f}) | "
              f"trial {row['trial_us']:.0f} us, step_cap=1 {row['planning_us']:.0f} us, propagate "
              f"{row['propagate_us']:.0f} us ({row['propagate_ns_per_node']:.1f} ns per node, "
              f"{row['propagate_ns_per_node_plus_edge']:.2f} per node+edge), nearest {row['nearest_ns']:.0f} ns",
              flush=True)
    return rows


LARGE_CHILD = """
import json, resource, sys, time
def hwm():  # this process's own peak RSS (MB); ru_maxrss also counts the parent's RSS at fork
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM"):
            return int(line.split()[1]) / 1024
t0 = time.perf_counter()
import surereach as sr
p = sr.LearningParams(theta_p={theta_p}, theta_l={theta_l})
sr.learn(steps=2000, params=p, progress=False)
warm = time.perf_counter() - t0
base = hwm()
t, c = time.perf_counter(), time.process_time()
m = sr.learn(steps={steps}, params=p, progress=False)
dt, cpu = time.perf_counter() - t, time.process_time() - c
peak = hwm()
maxrss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
arrays_mb = sum(a.nbytes for a in m._arrays().values()) / 2 ** 20
if sys.argv[1] != "-":
    m.save(sys.argv[1])
print(json.dumps({{"seconds": dt, "cpu_seconds": cpu, "peak_rss_mb": peak, "rss_before_mb": base,
                  "ru_maxrss_mb": maxrss, "import_and_warmup_s": warm, "model_arrays_mb": arrays_mb,
                  "posture_nodes": m.posture_net.n_nodes, "posture_edges": m.posture_net.n_edges,
                  "hand_nodes": m.location_net.n_nodes}}))
"""


def large_run(steps: int, repeats: int, save_to: str) -> dict:
    """Learn the large setting in child processes (after one that fills the Numba cache, so
    that compilation neither takes time nor memory in the measured ones)."""
    code = LARGE_CHILD.format(steps=steps, **LARGE)
    subprocess.run([sys.executable, "-c", LARGE_CHILD.format(steps=1000, **LARGE), "-"], capture_output=True,
                   check=True)
    runs = []
    for i in range(repeats):
        out = subprocess.run([sys.executable, "-c", code, save_to if i == 0 else "-"],
                             capture_output=True, text=True, check=True)
        runs.append(json.loads(out.stdout.strip().splitlines()[-1]))
    best = dict(min(runs, key=lambda r: r["seconds"]))
    best["all_seconds"] = [r["seconds"] for r in runs]
    best["cpu_seconds_best"] = min(r["cpu_seconds"] for r in runs)
    best["all_peak_rss_mb"] = [r["peak_rss_mb"] for r in runs]
    best["all_import_and_warmup_s"] = [r["import_and_warmup_s"] for r in runs]
    best["steps_per_s"] = steps / best["seconds"]
    return best


WARM_CHILD = """
import json, time
t0 = time.perf_counter()
import surereach as sr
t1 = time.perf_counter()
sr.learn(steps=1, progress=False)
t2 = time.perf_counter()
print(json.dumps({"import_s": t1 - t0, "first_learn_s": t2 - t1, "total_s": t2 - t0}))
"""


JOINTS_CHILD = """
import json, math, sys, time
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM"):
            return int(line.split()[1]) / 1024
import surereach as sr
n = {joints}
arm = sr.PlanarArm([2.4 / n] * n, joint_limits=(-2.0, 2.0))
p = sr.LearningParams(theta_p=0.4 * math.sqrt(n / 3))
sr.learn(arm, steps=2000, params=p, progress=False)
base = hwm()
t = time.perf_counter()
m = sr.learn(arm, steps={steps}, params=p, seed={seed}, progress=False)
dt = time.perf_counter() - t
out = {{"seconds": dt, "peak_rss_mb": hwm(), "rss_before_mb": base, "posture_nodes": m.posture_net.n_nodes,
       "posture_edges": m.posture_net.n_edges, "hand_nodes": m.location_net.n_nodes}}
m.save(sys.argv[1])
print(json.dumps(out))
"""


def joints_point(joints: int, steps: int, repeats: int, seed: int = 0) -> dict:
    """One arm of the joints sweep (see the module docstring)."""
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "m.npz")
        code = JOINTS_CHILD.format(joints=joints, steps=steps, seed=seed)
        subprocess.run([sys.executable, "-c", JOINTS_CHILD.format(joints=joints, steps=1000, seed=seed), path],
                       capture_output=True, check=True)
        out = subprocess.run([sys.executable, "-c", code, path], capture_output=True, text=True, check=True)
        res = json.loads(out.stdout.strip().splitlines()[-1])
        model = sr.BodyModel.load(path)
    res.update(joints=joints, steps=steps, theta_p=model.params.theta_p, us_per_learning_step=1e6 * res["seconds"] / steps)
    net = model.posture_net
    q = model.arm.random_postures(20_000, np.random.default_rng(1))
    net.nearest(q[:10])
    res["nearest_us_per_query"] = 1e6 * best_of(lambda: net.nearest(q), repeats) / len(q)
    res["evaluation"] = {}
    for name, p in [(mode, sr.ReachParams()) for mode in sr.MODES] + [
            ("straight, tolerance 0.1", sr.ReachParams(controller="straight", tolerance=0.1))]:
        mode = name if name in sr.MODES else "STD"
        r = sr.evaluate(model, mode, params=p)        # compiles, and builds the cached PlanningGraph
        res["evaluation"][name] = {"seconds": best_of(lambda: sr.evaluate(model, mode, params=p), repeats),
                                   "reached": r["reached"], "qop": r["qop"], "mean_steps": r["mean_steps"]}
    return res


def joints_report(points: list[dict], command: str) -> str:
    names = list(points[0]["evaluation"])
    lines = [f"{machine().get('cpu', 'x86_64')}, {machine()['cores']} cores; `{command}`", "",
             "| joints | theta_P | learning steps | posture nodes | learning, s | us per step | peak memory, MB | "
             "nearest query, us | " + " | ".join(f"{n}: s / reached / QoP" for n in names) + " |",
             "|---" * (8 + len(names)) + "|"]
    for r in points:
        ev = r["evaluation"]
        lines.append(f"| {r['joints']} | {r['theta_p']:.3f} | {r['steps']:,} | {r['posture_nodes']:,} | "
                     f"{r['seconds']:.2f} | {r['us_per_learning_step']:.2f} | {r['peak_rss_mb']:.0f} | "
                     f"{r['nearest_us_per_query']:.2f} | "
                     + " | ".join(f"{ev[n]['seconds']:.3f} / {ev[n]['reached']:.0f} / {ev[n]['qop']:.2f}" for n in names)
                     + " |")
    return "\n".join(lines) + "\n"


def plot_joints(points: list[dict], path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    J = [r["joints"] for r in points]
    fig, ax = plt.subplots(1, 4, figsize=(19, 4.5))
    ax[0].plot(J, [r["us_per_learning_step"] for r in points], "o-", color=OI["blue"], label="learning, us per step")
    ax[0].plot(J, [r["nearest_us_per_query"] for r in points], "s--", color=OI["orange"],
               label="nearest-node query, us")
    ax[0].set_xlabel("joints")
    ax[0].set_ylabel("microseconds")
    ax[0].legend()
    ax[0].set_title("learning and nearest-node search")
    for name, c in zip(points[0]["evaluation"], [OI["blue"], OI["sky"], OI["green"], OI["purple"], OI["vermillion"]]):
        ax[1].plot(J, [r["evaluation"][name]["seconds"] for r in points], "o-", color=c, label=name)
        ax[2].plot(J, [r["evaluation"][name]["reached"] for r in points], "o-", color=c, label=name)
    ax[1].set_yscale("log")
    ax[1].set_xlabel("joints")
    ax[1].set_ylabel("702-trial evaluation, s")
    ax[1].set_title("reaching")
    ax[1].legend(fontsize=8)
    ax[2].set_xlabel("joints")
    ax[2].set_ylabel("reached of 702")
    ax[2].set_title("reached")
    ax[3].plot(J, [r["posture_nodes"] for r in points], "^-", color=OI["black"], label="posture nodes")
    ax[3].plot(J, [r["peak_rss_mb"] for r in points], "s--", color=OI["vermillion"], label="peak memory, MB")
    ax[3].set_yscale("log")
    ax[3].set_xlabel("joints")
    ax[3].set_title(f"size ({points[0]['steps']:,} learning steps)")
    ax[3].legend()
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def warm_cache(repeats: int) -> dict:
    subprocess.run([sys.executable, "-c", WARM_CHILD], capture_output=True, check=True)  # populate
    runs = []
    for _ in range(repeats):
        t = time.perf_counter()
        out = subprocess.run([sys.executable, "-c", WARM_CHILD], capture_output=True, text=True, check=True)
        wall = time.perf_counter() - t
        r = json.loads(out.stdout.strip().splitlines()[-1])
        r["process_wall_s"] = wall
        runs.append(r)
    best = min(runs, key=lambda r: r["total_s"])
    best["all_total_s"] = [r["total_s"] for r in runs]
    return best


def reference_ratio(steps: int, repeats: int) -> dict:
    sys.path.insert(0, str(HERE.parent / "tests"))
    from reference import reference_learn
    arm, params = sr.PlanarArm(), sr.LearningParams()
    t_ref = best_of(lambda: reference_learn(arm, params, 0, steps), max(1, min(repeats, 2)))
    sr.learn(steps=steps, progress=False)
    t_nb = best_of(lambda: sr.learn(steps=steps, progress=False), repeats)
    t_nb100 = best_of(lambda: sr.learn(steps=100_000, progress=False), max(1, min(repeats, 3)))
    return {"steps": steps, "reference_s": t_ref, "numba_s": t_nb, "ratio": t_ref / t_nb,
            "reference_us_per_step": 1e6 * t_ref / steps, "numba_us_per_step": 1e6 * t_nb / steps,
            "numba_100k_us_per_step": 1e6 * t_nb100 / 100_000,
            "ratio_per_step_vs_numba_100k": (t_ref / steps) / (t_nb100 / 100_000)}


def setting(name: str, model, learn: dict, repeats: int) -> dict:
    out = {"learn": learn, "posture_nodes": model.posture_net.n_nodes, "posture_edges": model.posture_net.n_edges,
           "hand_nodes": model.location_net.n_nodes}
    out["planning_graph_build_s"] = planning_graph_build(model, repeats)
    try:
        out["learning_profile_us_per_step"] = prof = learning_profile(model, repeats)
        print(f"  {name} learning, us per step by stage (20,000-step chunk on the learned model): "
              + ", ".join(f"{k} {v:.2f}" for k, v in prof.items()), flush=True)
    except (AttributeError, TypeError) as exc:  # the model's internals changed
        print(f"  {name} learning profile unavailable: {exc}")
    out["nearest"] = nearest_query(model.posture_net, repeats)
    out["modes"] = {}
    for mode in sr.MODES:
        prof = evaluation_profile(model, mode, repeats)
        out["modes"][mode] = prof
        u = prof["us_per_trial"]
        print(f"  {name} {mode:<6} evaluate {prof['evaluate_s']:.3f} s (CPU {prof['evaluate_cpu_s']:.3f} s) | "
              f"per trial: run_batch {u['run_batch_s']:.0f} us = step_cap=1 run {u['run_batch_step_cap_1_s']:.0f} us "
              f"[{prof['distinct_goals']} plans of {u['plan']:.0f} us (propagate() {u['propagate']:.0f} us) shared "
              f"by 702 trials; the rest {u['capped_minus_plans_s']:.0f} us/trial] "
              f"+ stepping {u['stepping_s']:.0f} us ({prof['stepping_us_per_arm_step']:.2f} us "
              f"per arm step, {prof['arm_steps_total'] / 702:.1f} steps/trial) | start_goal_set "
              f"{prof['start_goal_set_s'] * 1e3:.1f} ms | reached {prof['reached']}", flush=True)
    starts, goals = _goals(model)
    model.reach(starts[0], goals[0])
    k = 50
    t = best_of(lambda: [model.reach(starts[i], goals[i]) for i in range(k)], repeats)
    out["reach_call_us"] = 1e6 * t / k
    return out


# -- plot ---------------------------------------------------------------------------------------

def plot(res: dict, path: str) -> None:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(2, 2, figsize=(12, 9.5))
    styles = {"theta_L fixed 0.2": dict(marker="o", linestyle="-"),
              "theta_L = theta_P / 2": dict(marker="s", linestyle="--")}
    large = res.get("large")

    ax = axes[0, 0]
    for series, rows in res["sweep"].items():
        n = [r["posture_nodes"] for r in rows]
        st = styles[series]
        ax.plot(n, [r["learn_cpu_us_per_step"] for r in rows], color=OI["blue"], label=f"whole run, {series}", **st)
        ax.plot(n, [r["marginal_cpu_us_per_step"] for r in rows], color=OI["orange"],
                label=f"at final size, {series}", **st)
    if large:
        ax.plot([large["posture_nodes"]], [1e6 * large["learn"]["cpu_seconds_best"] / LARGE_STEPS], marker="*",
                markersize=14, color=OI["vermillion"], linestyle="none",
                label="large setting (theta_P 0.2, theta_L 0.05), whole 500k-step run")
    ax.axhline(2.0, color=OI["black"], linewidth=0.8, linestyle=":")
    ax.text(0.02, 2.0, " target: 2 µs/step (500,000 steps/s)", color=OI["black"],
            fontsize=8, va="bottom", transform=ax.get_yaxis_transform())
    ax.set_xscale("log")
    ax.set_ylim(bottom=0)
    ax.set_xlabel("posture nodes")
    ax.set_ylabel("learning cost (CPU µs per babbling step)")
    ax.set_title("Learning: cost per step vs network size")
    ax.legend(fontsize=7)

    ax = axes[0, 1]
    rows = res["sweep"]["theta_L fixed 0.2"]
    n = np.array([r["posture_nodes"] for r in rows], float)
    e = np.array([r["posture_edges"] for r in rows], float)
    ax.plot(n, [r["trial_us"] for r in rows], marker="o", color=OI["blue"],
            label="whole trial (702-trial run_batch, STD)")
    ax.plot(n, [r["planning_us"] for r in rows], marker="^", color=OI["green"],
            label="run_batch with step_cap=1 (shared plans + trial start)")
    ax.plot(n, [r["propagate_us"] for r in rows], marker="v", color=OI["vermillion"],
            label="propagate(), per call (one per distinct goal)")
    ref = e * np.log2(n)
    scale = rows[0]["propagate_us"] / ref[0]
    ax.plot(n, ref * scale, color=OI["black"], linestyle=":", label="E log2 N (scaled to the first point)")
    ax.plot(n, n * rows[0]["propagate_us"] / n[0], color=OI["black"], linestyle="--", linewidth=0.8,
            label="N (scaled to the first point)")
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.set_xlabel("posture nodes (theta_L fixed 0.2)")
    ax.set_ylabel("CPU time per trial or call (µs)")
    ax.set_title("Reaching: cost per trial vs network size")
    ax.legend(fontsize=7)

    ax = axes[1, 0]
    for series, rows in res["sweep"].items():
        th = [r["theta_p"] for r in rows]
        st = styles[series]
        ax.plot(th, [r["posture_nodes"] for r in rows], color=OI["blue"], label=f"posture nodes, {series}", **st)
        ax.plot(th, [r["posture_edges"] for r in rows], color=OI["purple"], label=f"posture edges, {series}", **st)
        ax.plot(th, [r["location_nodes_total"] for r in rows], color=OI["green"],
                label=f"location nodes (3 spaces), {series}", **st)
    ax.set_yscale("log")
    ax.invert_xaxis()
    ax.set_xlabel("theta_P (100,000 steps)")
    ax.set_ylabel("count")
    ax.set_title("Network sizes")
    ax.legend(fontsize=7)

    ax = axes[1, 1]
    for series, rows in res["sweep"].items():
        n = [r["posture_nodes"] for r in rows]
        st = styles[series]
        ax.plot(n, [r["propagate_ns_per_node"] / 10 for r in rows], color=OI["vermillion"],
                label=f"propagate, 10 ns per node, {series}", **st)
        ax.plot(n, [r["propagate_ns_per_edge_log2n"] for r in rows], color=OI["sky"],
                label=f"propagate, ns per (E log2 N), {series}", **st)
        ax.plot(n, [r["nearest_ns"] / 1000 for r in rows], color=OI["orange"],
                label=f"nearest-node query, µs per query, {series}", **st)
    ax.set_xscale("log")
    ax.set_ylim(0, ax.get_ylim()[1] * 2.0)
    ax.set_xlabel("posture nodes")
    ax.set_ylabel("normalised cost")
    ax.set_title("Normalised: flat means linear (or better) scaling")
    ax.legend(fontsize=7, loc="upper right", framealpha=0.9)

    fig.suptitle("surereach scaling, " + res["machine"].get("cpu", "") + f", {res['machine']['cores']} cores")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


# -- main ---------------------------------------------------------------------------------------

def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="3 sweep points, 100,000-step large run, 2 repeats")
    ap.add_argument("--repeats", type=int, default=None, help="runs per timing (best of; default 5, quick 2)")
    ap.add_argument("--json", default=None, help="write all results here")
    ap.add_argument("--plot", default=None, help="figure (default benchmarks/scaling.png; --joints: benchmarks/joints.png)")
    ap.add_argument("--reference-steps", type=int, default=3000)
    ap.add_argument("--replot", metavar="JSON", help="only redraw the figure from a results file of --json")
    ap.add_argument("--joints", type=int, nargs="+", help="only the joints sweep, for these numbers of joints")
    ap.add_argument("--joint-steps", type=int, default=500_000, help="joints sweep: learning steps (default 500,000)")
    ap.add_argument("--md", default=None, help="joints sweep: write the table here")
    args = ap.parse_args()
    if args.joints:
        rep = args.repeats or 3
        points = []
        for n in args.joints:
            points.append(joints_point(n, args.joint_steps, rep))
            print(json.dumps(points[-1]), flush=True)
        command = " ".join(["python"] + sys.argv)
        text = joints_report(points, command)
        print_report(text, args.md, "Scaling with the number of joints")
        plot_joints(points, args.plot or str(HERE / "joints.png"))
        if args.json:
            with open(args.json, "w") as f:
                json.dump({"machine": machine(), "source": source_state(), "points": points}, f, indent=2)
        return
    if args.replot:
        args.plot = args.plot or str(HERE / "scaling.png")
        with open(args.replot) as f:
            plot(json.load(f), args.plot)
        print(f"wrote {args.plot}")
        return
    rep = args.repeats or (2 if args.quick else 5)
    thetas = (0.6, 0.4, 0.2) if args.quick else THETAS
    large_steps = 100_000 if args.quick else LARGE_STEPS

    res: dict = {"machine": machine(), "repeats": rep, "command": " ".join(["python"] + sys.argv),
                 "source": source_state()}
    print("machine:", json.dumps(res["machine"]))
    print("source:", json.dumps(res["source"]))
    sr.learn(steps=2000, progress=False)  # compile / load cache

    print("scaling sweep (100,000 steps per point):", flush=True)
    res["sweep"] = {}
    for series in ("theta_L fixed 0.2", "theta_L = theta_P / 2"):
        print(f" {series}")
        res["sweep"][series] = sweep(series, 100_000, rep, thetas)

    print("defaults (theta_P 0.4, theta_L 0.2, 100,000 steps):", flush=True)
    t, c = best_cpu(lambda: sr.learn(steps=100_000, progress=False), max(rep, 7))
    model = sr.learn(steps=100_000, progress=False)
    print(f"  learning: {t:.3f} s ({100_000 / t:,.0f} steps/s; CPU {c:.3f} s, {100_000 / c:,.0f} steps/s)")
    res["defaults"] = setting("defaults", model, {"seconds": t, "steps_per_s": 100_000 / t, "cpu_seconds": c,
                                                  "cpu_steps_per_s": 100_000 / c}, rep)

    print(f"large (theta_P 0.2, theta_L 0.05, {large_steps:,} steps, child processes):", flush=True)
    with tempfile.TemporaryDirectory() as d:
        path = os.path.join(d, "large.npz")
        L = large_run(large_steps, 3 if not args.quick else 1, path)
        big = sr.BodyModel.load(path)
    print(f"  learning: {L['seconds']:.2f} s ({L['steps_per_s']:,.0f} steps/s; CPU {L['cpu_seconds_best']:.2f} s), "
          f"peak RSS {L['peak_rss_mb']:.0f} MB "
          f"(VmHWM; before learning, after import and a 2,000-step warm-up: {L['rss_before_mb']:.0f} MB; the model's "
          f"arrays {L['model_arrays_mb']:.0f} MB; ru_maxrss {L['ru_maxrss_mb']:.0f} MB, which includes the parent's "
          f"RSS at the fork), {L['posture_nodes']} posture / "
          f"{L['hand_nodes']} hand nodes", flush=True)
    res["large"] = setting("large", big, L, rep)

    for name in ("defaults", "large"):
        q = res[name]["nearest"]
        print(f"nearest-node query, {q['nodes']} nodes: {q['batch_us_per_query'] * 1e3:.0f} ns per query in a batch "
              f"of {q['queries']:,}; {q['single_call_us']:.1f} us per single-query TGNG.nearest call")
        print(f"whole trial, {name}: {res[name]['modes']['STD']['us_per_trial']['run_batch_s']:.0f} us batched (STD), "
              f"{res[name]['reach_call_us']:.0f} us per model.reach call; PlanningGraph build "
              f"{res[name]['planning_graph_build_s'] * 1e3:.1f} ms")

    print("NumPy reference vs Numba:", flush=True)
    r = reference_ratio(args.reference_steps, rep)
    res["reference"] = r
    print(f"  {r['steps']:,} steps: reference {r['reference_s']:.2f} s, Numba {r['numba_s'] * 1e3:.1f} ms: "
          f"{r['ratio']:,.0f}x ({r['reference_us_per_step']:.0f} vs {r['numba_us_per_step']:.2f} us/step; per step "
          f"against Numba's 100,000-step run: {r['ratio_per_step_vs_numba_100k']:,.0f}x)")

    w = warm_cache(rep)
    res["warm_cache"] = w
    print(f"second process, warm Numba cache: import {w['import_s']:.2f} s + first learn(steps=1) "
          f"{w['first_learn_s']:.2f} s = {w['total_s']:.2f} s (process wall time with interpreter start "
          f"{w['process_wall_s']:.2f} s)")

    args.plot = args.plot or str(HERE / "scaling.png")
    plot(res, args.plot)
    print(f"wrote {args.plot}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)
        print(f"wrote {args.json}")


if __name__ == "__main__":
    main()
