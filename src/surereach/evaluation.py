"""The paper's evaluation protocol (Sec. 3): 702 start-goal combinations, Table 1 metrics.

702 = 27 x 26: we read it as 27 random postures and every ordered pair of two of them,
the first the start posture, the second giving the goal (its hand location for a
location goal, the posture itself for a posture goal). "20 sets" are 20 such draws.
A posture is valid when it lies within the joint limits; the 27 are drawn so that
their hand positions are at least `min_separation` apart (the paper's arm's 0.4 for a
body that takes the paper's numbers as they are, Arm.scaled_defaults False; for the others a
fixed fraction of the reach: SEPARATION_OF_REACH), so that no trial starts
already at its goal (and QoP's straight-line distance is never tiny).
"""

from __future__ import annotations

import numpy as np

from .constraints import PROTOCOL_RULES, honoured, protocol_constraints, reachable
from .control import REASONS, run_batch
from .errors import SurereachError
from .geometry import distances
from .params import MODES, TOLERANCE, ReachParams, check_mode
from .validation import check_int

__all__ = ["learning_curve", "start_goal_set", "evaluate", "evaluate_all", "table1", "summarize_runs", "markdown_table1",
           "reason_names", "posture_near_start", "sequence_triples", "sequences", "sequence_ceiling", "N_POSTURES",
           "SEPARATION_OF_REACH", "PAPER_TABLE1", "FIG3_START", "FIG3_TARGET", "FIG3_OBSTACLES"]

N_POSTURES = 27
SEPARATION_OF_REACH = 0.23
"""The hands' least distance apart in the 702-trial protocol of an arm that scales its
defaults (Arm.scaled_defaults), as a fraction of its reach: 0.4 of the default planar arm's
1.74, the planar protocol's separation."""
SEPARATION = 0.4
"""The hands' least distance apart for the paper's planar arm (and any arm that takes the
paper's numbers as they are)."""

FIG3_START = (1.15, -1.93, -0.62)
"""Start posture of the Fig. 3 scene (one reaching movement without and with two obstacles)."""
FIG3_TARGET = (-0.83, 0.86)
"""Location target of the Fig. 3 scene, for the default arm."""
FIG3_OBSTACLES = ((-0.6, 0.0, -0.4, 0.2), (-1.0, 0.2, -0.8, 0.4))
"""The two square obstacles (x0, y0, x1, y1; side 0.2) of the Fig. 3 scene, for the default
arm: where the arm passes on its way without them, leaving a way around (the paper's figure
shows "two obstacles (red squares)" but gives no coordinates). Chosen so that with them 7
of 8 models (seeds 0-7) still reach the target, on another path."""

PAPER_TABLE1 = {
    "STD": {"reached": 676.7, "qop": 2.46, "mean_steps": 44.7, "median_steps": 36.5, "std_steps": 52.1},
    "1ACT": {"reached": 597.5, "qop": 4.09, "mean_steps": 65.8, "median_steps": 61.8, "std_steps": 43.8},
    "ALLACT": {"reached": 679.0, "qop": 10.50, "mean_steps": 246.2, "median_steps": 126.0, "std_steps": 336.8},
    "NNEM": {"reached": 628.1, "qop": 3.10, "mean_steps": 56.6, "median_steps": 38.3, "std_steps": 128.3},
}
"""Table 1 of the paper: location goals, mean over 100 runs x 20 sets of 702 trials."""


def _candidates(arm, rng: np.random.Generator, n: int, batch: int = 256):
    """n random postures and their sensed points in batches (postures, points): the same
    numbers as drawing them one at a time (Generator.random fills its output in order)."""
    for done in range(0, n, batch):
        Q = arm.random_postures(min(batch, n - done), rng)
        yield Q, arm.forward(Q)


def start_goal_set(arm, seed: int = 0, min_separation: float | None = None,
                   obstacles=()) -> tuple[np.ndarray, np.ndarray]:
    """27 random valid postures and all 702 ordered pairs of them.

    Returns (starts, goal_postures), each (702, n_joints); the location goal of a pair
    is arm.hand(goal_postures). With obstacles, postures touching one are redrawn.
    """
    from .arms.kinematics import arm_hits
    if min_separation is None:
        min_separation = SEPARATION_OF_REACH * arm.reach if arm.scaled_defaults else SEPARATION
    rng = np.random.default_rng(seed)
    rects = arm.obstacles(obstacles)
    base = arm.base
    chosen: list[np.ndarray] = []
    hands = np.empty((N_POSTURES, arm.dim))
    blocked, attempt = 0, -1
    for Q, points in _candidates(arm, rng, 20_000):
        # a hand nearer than min_separation to one chosen before this batch, by a margin far
        # above rounding, is refused below anyway: skip the exact test for it
        d2 = ((points[:, None, -1, :] - hands[None, :len(chosen)]) ** 2).sum(axis=-1)
        near = np.any(d2 < (max(min_separation, 0.0) * (1.0 - 1e-9)) ** 2, axis=1)
        for q, pts, skip in zip(Q, points, near):
            attempt += 1
            if rects.shape[0] and arm_hits(pts, base, rects):
                blocked += 1
                if attempt >= 1000 and blocked > 0.99 * (attempt + 1):
                    raise SurereachError(f"the obstacles touch {blocked} of {attempt + 1} random postures: "
                                         "there is no room for start and goal postures; make them smaller "
                                         "or move them away from the arm's base")
                continue
            if skip:
                continue
            apart = distances(hands[: len(chosen)], pts[-1])
            if np.all(apart >= min_separation):
                hands[len(chosen)] = pts[-1]
                chosen.append(q)
                if len(chosen) == N_POSTURES:
                    break
        if len(chosen) == N_POSTURES:
            break
    else:
        raise SurereachError(f"could not draw {N_POSTURES} postures with hands {min_separation:g} apart; "
                             "lower min_separation")
    P = np.array(chosen)
    i, j = np.nonzero(~np.eye(N_POSTURES, dtype=bool))
    return P[i], P[j]


def evaluate(model, mode: str = "STD", sets: int = 1, seed: int = 0, goal: str = "location",
             obstacles=(), params: ReachParams | None = None, constraints: str | None = None,
             samples: int = 40_000) -> dict:
    """Run `sets` draws of the 702 start-goal trials and summarise them as Table 1 does.

    Returns reached (successful trials per set of 702, mean over sets), qop, mean_steps,
    median_steps, std_steps (over successful trials, all sets pooled), the count of each
    ending reason per set, fallbacks per set (STD goal sets that were empty at tau), and
    mean_final_distance (location: hand to target; posture: joint space).

    constraints: a constrained protocol (location goals), "frozen" or "range": every trial
    gets a constraint beside its goal by the rule of
    :func:`surereach.constraints.protocol_constraints` (seeded with the set's seed), trial t's
    motor noise seeded with ``trial_seeds(set seed, 702)[t]``. It adds, per set: feasible (the
    trials the true arm can reach under their constraint: for "frozen" decided by
    :func:`~surereach.constraints.reachable` on about `samples` postures, for "range" every
    trial), reached_feasible, reached_infeasible, and honoured (reached trials whose held joint
    never moved and whose final posture lies inside its range).
    """
    mode = check_mode(mode)
    if goal not in ("location", "posture"):
        raise SurereachError(f"goal must be 'location' or 'posture', got {goal!r}")
    if constraints is not None:
        if constraints not in PROTOCOL_RULES:
            raise SurereachError(f"constraints must be one of {', '.join(PROTOCOL_RULES)} or None, got {constraints!r}")
        if goal != "location":
            raise SurereachError("the constrained protocols are for location goals (a goal posture decides every "
                                 "joint itself)")
    sets, seed = check_int("sets", sets, 1), check_int("seed", seed)
    samples = check_int("samples", samples, 1)
    runs = []
    for k in range(int(sets)):
        starts, goal_postures = start_goal_set(model.arm, seed + k, obstacles=obstacles)
        goals = model.arm.hand(goal_postures) if goal == "location" else goal_postures
        if constraints is None:
            runs.append(run_batch(model, starts, goals, goal, mode, obstacles, params, seed=seed + k))
        else:
            runs.append(_constrained_set(model, starts, goals, goal_postures, constraints, mode, obstacles, params,
                                         seed + k, samples))
    r = {key: np.concatenate([x[key] for x in runs]) for key in runs[0]}
    ok = r["reason"] == 0
    steps = r["steps"][ok]
    out = {
        "mode": mode, "goal": goal, "sets": int(sets), "trials_per_set": len(runs[0]["steps"]),
        "reached": float(ok.sum()) / sets,
        "qop": float(np.mean(r["qop"][ok])) if ok.any() else float("nan"),
        "mean_steps": float(np.mean(steps)) if ok.any() else float("nan"),
        "median_steps": float(np.median(steps)) if ok.any() else float("nan"),
        "std_steps": float(np.std(steps)) if ok.any() else float("nan"),
        "reasons": {name: float(np.sum(r["reason"] == code)) / sets for code, name in enumerate(REASONS)},
        "fallbacks": float(r["fallback"].sum()) / sets,
        "mean_final_distance": float(np.mean(r["final_distance"])),
    }
    if constraints is not None:
        out["constraints"] = constraints
        out["feasible"] = float(r["feasible"].sum()) / sets
        out["reached_feasible"] = float((ok & r["feasible"]).sum()) / sets
        out["reached_infeasible"] = float((ok & ~r["feasible"]).sum()) / sets
        out["honoured"] = float((ok & r["honoured"]).sum()) / sets
    return out


def _constrained_set(model, starts, goals, goal_postures, rule, mode, obstacles, params, seed, samples) -> dict:
    """One set of evaluate's constrained protocol: run_batch's arrays plus feasible and honoured."""
    from .control import GoalKind, _reach, prepare, trial_seeds
    arm = model.arm
    per_trial = protocol_constraints(arm, rule, starts, goal_postures, seed)
    su = prepare(model, mode, obstacles, params)
    seeds = trial_seeds(seed, len(starts))
    T = len(starts)
    out = {"steps": np.zeros(T, np.int64), "reason": np.zeros(T, np.int64), "path": np.zeros(T),
           "straight": np.zeros(T), "fallback": np.zeros(T, np.bool_), "final_distance": np.zeros(T),
           "qop": np.full(T, np.nan), "feasible": np.ones(T, np.bool_), "honoured": np.zeros(T, np.bool_)}
    codes = {name: code for code, name in enumerate(REASONS)}
    for t in range(T):
        if rule == "frozen":
            out["feasible"][t] = reachable(arm, starts[t], goals[t], per_trial[t], su.params.tolerance, samples)
        traj = _reach(model, starts[t], goals[t], GoalKind.LOCATION, mode, obstacles, params, int(seeds[t]),
                      per_trial[t], None, su)
        out["steps"][t], out["reason"][t], out["path"][t] = traj.steps, codes[traj.reason], traj.path_length
        out["straight"][t] = float(np.linalg.norm(traj.hands[0] - goals[t]))
        out["final_distance"][t] = float(np.linalg.norm(traj.hands[-1] - goals[t]))
        out["qop"][t], out["fallback"][t] = traj.qop, traj.fallback
        out["honoured"][t] = honoured(arm, per_trial[t], traj.postures)
    return out


def evaluate_all(model, sets: int = 1, seed: int = 0, params: ReachParams | None = None) -> dict[str, dict]:
    """Table 1: every configuration on the same start-goal sets."""
    return {m: evaluate(model, m, sets=sets, seed=seed, params=params) for m in MODES}


TABLE1_METRICS = ("reached", "qop", "mean_steps", "median_steps", "std_steps")


def reason_names(rows) -> list[str]:
    """The ending reasons any of these evaluate() results counts, in REASONS order (results
    stored before a reason existed lack it: they count it 0)."""
    return [k for k in REASONS if any(k in row["reasons"] for row in rows)]


def summarize_runs(per_run: list[dict[str, dict]]) -> dict[str, dict[str, dict[str, float]]]:
    """Mean and standard deviation over learning runs of each mode's Table 1 metrics
    (and of each ending reason and the fallbacks)."""
    out: dict[str, dict[str, dict[str, float]]] = {}
    for mode in per_run[0]:
        rows = [r[mode] for r in per_run]
        stats = {}
        values = {k: [row[k] for row in rows] for k in TABLE1_METRICS + ("fallbacks",)}
        values.update({f"reason:{k}": [row["reasons"].get(k, 0.0) for row in rows] for k in reason_names(rows)})
        for k, v in values.items():
            a = np.array(v, dtype=float)
            stats[k] = {"mean": float(np.nanmean(a)) if np.any(np.isfinite(a)) else float("nan"),
                        "std": float(np.nanstd(a)) if np.any(np.isfinite(a)) else float("nan")}
        out[mode] = stats
    return out


def table1(runs: int = 10, steps: int = 100_000, sets: int = 1, seed: int = 0, arm=None,
           learning=None, reach=None, modes=MODES, progress: bool = True) -> dict:
    """Table 1 averaged over `runs` independent learning runs (seeds seed, seed + 1, ...),
    each evaluated on the same `sets` sets of 702 trials. Returns {"runs": [per-run
    results], "summary": summarize_runs(...)}. (Serial; the experiments runner
    distributes the same work.)"""
    from .body import learn
    runs = check_int("runs", runs, 1)
    modes = [check_mode(m) for m in modes]
    per_run = []
    it = range(int(runs))
    if progress:
        from tqdm.auto import tqdm
        it = tqdm(it, desc="learning runs", unit="run", leave=False)
    for k in it:
        model = learn(arm, steps, learning, seed=seed + k, progress=False)
        per_run.append({m: evaluate(model, m, sets=sets, seed=seed, params=reach) for m in modes})
    return {"runs": per_run, "summary": summarize_runs(per_run)}


TABLE_ROWS = (("Successfully reached (of 702)", "reached", "{:.1f}"), ("Quality of path (QoP)", "qop", "{:.2f}"),
              ("Average #steps needed", "mean_steps", "{:.1f}"), ("Median #steps", "median_steps", "{:.1f}"),
              ("Standard deviation #steps", "std_steps", "{:.1f}"))


def markdown_table1(results: dict, paper: dict | None = None) -> str:
    """A Markdown Table 1: results[mode][metric] is a number or {"mean", "std"}; with
    `paper`, each mode's column is followed by the paper's."""
    def cell(v, fmt):
        if isinstance(v, dict):
            return f"{fmt.format(v['mean'])} ± {fmt.format(v['std'])}"
        return fmt.format(v)

    modes = list(results)
    head = "| Measurement | " + " | ".join(f"{m} ours" + (f" | {m} paper" if paper else "") for m in modes) + " |"
    lines = [head, "|---|" + "---|" * (len(modes) * (2 if paper else 1))]
    for label, key, fmt in TABLE_ROWS:
        cells = []
        for m in modes:
            cells.append(cell(results[m][key], fmt))
            if paper:
                cells.append(fmt.format(paper[m][key]) if m in paper else "")
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def learning_curve(steps: int = 100_000, every: int | None = None, seed: int = 0, arm=None, params=None,
                   evaluate_every: int = 0, mode: str = "STD", reach_params=None, progress: bool = False) -> dict:
    """Learn a body model in chunks of `every` steps and record the network sizes after
    each; every `evaluate_every` steps (0: never) also the 702-trial evaluation in `mode`.

    Learning in chunks gives the model learning in one go gives, bit for bit. Returns
    lists: steps, nodes and edges of each network ("posture", "hand", ...), and, if
    evaluated, eval_steps, reached, qop; plus the final model under "model".
    """
    from .body import BodyModel

    steps = check_int("steps", steps)
    if steps == 0:
        raise SurereachError("steps must be positive for a learning curve")
    every = max(1, steps // 25) if every is None else check_int("every", every)
    if every == 0:
        raise SurereachError("every must be a positive number of steps")
    evaluate_every = check_int("evaluate_every", evaluate_every)
    model = BodyModel(arm, params, seed)
    names = ("posture",) + tuple(model.arm.point_names)
    out = {"steps": [0], "nodes": {n: [0] for n in names}, "edges": {n: [0] for n in names},
           "eval_steps": [], "reached": [], "qop": [], "mode": mode, "seed": seed}
    done, next_eval = 0, evaluate_every
    it = None
    if progress:
        from tqdm.auto import tqdm
        it = tqdm(total=steps, unit="step", unit_scale=True, desc="learning curve", leave=False)
    while done < steps:
        n = min(every, steps - done)
        if evaluate_every:
            n = min(n, next_eval - done)
        model.learn_more(n)
        done += n
        if it is not None:
            it.update(n)
        out["steps"].append(done)
        for name in names:
            net = model.posture_net if name == "posture" else model.location_nets[name]
            out["nodes"][name].append(net.n_nodes)
            out["edges"][name].append(net.n_edges)
        if evaluate_every and (done == next_eval or done == steps):
            r = evaluate(model, mode, seed=seed, params=reach_params)
            out["eval_steps"].append(done)
            out["reached"].append(r["reached"])
            out["qop"].append(r["qop"])
            next_eval = done + evaluate_every
    if it is not None:
        it.close()
    out["model"] = model
    return out


def posture_near_start(model, seed: int = 0, mode: str = "STD", params: ReachParams | None = None) -> dict:
    """How near the start a reach ends in joint space (SURE_REACH: redundancy is resolved toward
    the start posture), over the reached trials of the 702-trial set of `seed`: the mean
    distance from the start to the final posture, the mean distance from the start to the
    postures of the target's goal manifold (the posture nodes its goal activation activates,
    :func:`surereach.control.goal_set`), and the share of trials that end nearer than that mean.
    Trial t's motor noise is seeded with ``trial_seeds(seed, 702)[t]``, as in the constrained protocols."""
    from .control import goal_set, reach, trial_seeds
    starts, goal_postures = start_goal_set(model.arm, seed)
    goals = model.arm.hand(goal_postures)
    seeds = trial_seeds(seed, len(starts))
    near, manifold = [], []
    for t in range(len(starts)):
        traj = reach(model, starts[t], goals[t], mode, params=params, seed=int(seeds[t]))
        if not traj.success:
            continue
        nodes = model.posture_net.nodes[goal_set(model, goals[t], mode, params=params).nodes]
        near.append(float(np.linalg.norm(traj.postures[-1] - starts[t])))
        manifold.append(float(np.mean(np.linalg.norm(nodes - starts[t], axis=1))))
    near, manifold = np.array(near), np.array(manifold)
    return {"trials": int(near.size), "final_from_start": float(np.mean(near)) if near.size else float("nan"),
            "manifold_from_start": float(np.mean(manifold)) if near.size else float("nan"),
            "nearer_share": float(np.mean(near < manifold)) if near.size else float("nan")}


def sequence_triples(arm, seed: int = 0, n: int = 100) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """n two-target sequences (start posture, target 1, target 2) of three different postures of
    the 702-trial set of `seed` (its 27 postures), drawn by ``default_rng(seed + 2)``; the
    targets are their hands."""
    n = check_int("n", n, 1)
    P = start_goal_set(arm, seed)[0][:: N_POSTURES - 1]
    rng = np.random.default_rng(seed + 2)
    idx = np.array([rng.choice(len(P), 3, replace=False) for _ in range(n)])
    hands = arm.hand(P)
    return P[idx[:, 0]], hands[idx[:, 1]], hands[idx[:, 2]]


def sequences(model, seed: int = 0, n: int = 100, mode: str = "STD", params: ReachParams | None = None,
              kappa: float | None = None) -> dict:
    """Two-target sequences with and without anticipation (control.reach_sequence) on the
    triples of :func:`sequence_triples`; sequence i's movements have noise seeds i and i + 1.
    Returns, for "greedy" and "anticipation", the total steps, total hand path and targets
    reached (of 2 n), and step_saving = 1 - anticipation's steps / greedy's."""
    from .control import ANTICIPATION, reach_sequence
    kappa = ANTICIPATION if kappa is None else kappa
    starts, first, second = sequence_triples(model.arm, seed, n)
    out = {"triples": len(starts), "kappa": float(kappa)}
    for anticipate in (False, True):
        steps = reached = 0
        path = 0.0
        for i in range(len(starts)):
            seq = reach_sequence(model, starts[i], [first[i], second[i]], mode, params=params, seed=i,
                                 anticipate=anticipate, kappa=kappa)
            steps += sum(t.steps for t in seq)
            path += sum(t.path_length for t in seq)
            reached += sum(t.success for t in seq)
        out["anticipation" if anticipate else "greedy"] = {"steps": int(steps), "path": float(path),
                                                           "reached": int(reached)}
    out["step_saving"] = 1.0 - out["anticipation"]["steps"] / max(1, out["greedy"]["steps"])
    return out


def sequence_ceiling(arm, seed: int = 0, n: int = 100, tolerance: float = TOLERANCE, samples: int = 60_000) -> dict:
    """The most any anticipation could save on :func:`sequence_triples`, with the true arm: of
    about `samples` uniform random postures, those whose hand is within `tolerance` of each
    target stand for its goal manifold, and the fewest steps between two postures is
    ``max_j abs(dq_j) / max_step_j`` (the plant's bounded step per joint; continuous joints the near way
    round). Greedy ends movement 1 at the manifold posture fewest steps from the start; the best
    ends it where the two movements' steps sum least. Returns both totals (steps, without noise)
    and saving = 1 - best / greedy."""
    samples = check_int("samples", samples, 1)
    starts, first, second = sequence_triples(arm, seed, n)
    rng = np.random.default_rng(seed + 3)
    Q = arm.random_postures(samples, rng)
    H = arm.hand(Q)
    lim = arm.joint_limits
    cont = ~np.isfinite(lim[:, 0]) & ~np.isfinite(lim[:, 1])
    step = np.asarray(arm.max_step, np.float64)

    def steps(a, B):
        d = np.abs(B - a)
        d[:, cont] = np.minimum(d[:, cont], 2 * np.pi - d[:, cont])
        return np.max(d / step, axis=1)

    greedy = best = 0.0
    used = 0
    for s, t1, t2 in zip(starts, first, second):
        m1 = Q[np.linalg.norm(H - t1, axis=1) <= tolerance]
        m2 = Q[np.linalg.norm(H - t2, axis=1) <= tolerance]
        if len(m1) == 0 or len(m2) == 0:
            continue
        d1 = steps(s, m1)
        d2 = np.array([steps(e, m2).min() for e in m1])
        nearest = int(np.argmin(d1))
        greedy += d1[nearest] + d2[nearest]
        best += float(np.min(d1 + d2))
        used += 1
    return {"triples": used, "greedy_steps": float(greedy), "best_steps": float(best),
            "saving": 1.0 - best / greedy if greedy > 0 else float("nan")}
