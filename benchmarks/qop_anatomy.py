"""Where the STD path's length comes from: the executed hand path against the routes the
posture graph offers, per reached trial of the 702-trial protocol.

    python benchmarks/qop_anatomy.py --seeds 40000 40001 40002 40003 40004 --md benchmarks/qop_anatomy.md

For each reached STD trial (the defaults, learning seed s, trial set s) three path lengths over
the straight hand distance (the paper's QoP):

- executed: the hand path the arm moved (Table 1's QoP);
- fewest-hop route: a route through the posture graph with the fewest edges from the start's
  node to a node whose hand is within the tolerance of the target (the shortest hand path
  among those), which is what activity propagated with a constant discount gamma favours;
- shortest route: the graph route with the shortest hand path to such a node.

Node hands are the true arm's at the node postures (the route, not the learned mapping, is
in question). benchmarks/geodesic_bound.md gives the arm's own bound (about 1 at tolerance 0.2).
Beside them, how often the posture node nearest the arm changes along the executed path,
against the fewest edges a route needs.
"""

from __future__ import annotations

import argparse
import platform
import time

import heapq

import numpy as np

import surereach as sr


def dijkstra(indptr: np.ndarray, dst: np.ndarray, cost: np.ndarray, source: int) -> np.ndarray:
    """Least total cost from source to every node over the directed CSR graph (inf: unreachable)."""
    dist = np.full(indptr.size - 1, np.inf)
    dist[source] = 0.0
    heap = [(0.0, source)]
    while heap:
        d, v = heapq.heappop(heap)
        if d > dist[v]:
            continue
        for k in range(indptr[v], indptr[v + 1]):
            w, dw = dst[k], d + cost[k]
            if dw < dist[w]:
                dist[w] = dw
                heapq.heappush(heap, (dw, w))
    return dist


def routes(model, seed: int, params: sr.ReachParams) -> dict[str, np.ndarray]:
    """Per reached trial whose target the graph can route to: executed, fewest-hop and
    shortest-route QoP, and the nearest-node changes against the fewest hops."""
    arm, net = model.arm, model.posture_net
    nodes = net.nodes
    hands = arm.hand(nodes)
    g = model.planning_graph().arrays
    src_of = np.repeat(np.arange(g.out_indptr.size - 1), np.diff(g.out_indptr))
    hand_len = np.linalg.norm(hands[g.out_dst] - hands[src_of], axis=1)
    indptr, dst = g.out_indptr, g.out_dst.tolist()
    # fewest hops first, the hand path among those second (a route is < 1000 hops long)
    by_hops = (1e3 + hand_len).tolist()
    by_length = hand_len.tolist()
    starts, goal_postures = sr.start_goal_set(arm, seed)
    goals = arm.hand(goal_postures)
    seeds = sr.control.trial_seeds(seed, len(starts))
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    out = {k: [] for k in ("executed", "fewest_hops", "shortest", "transitions", "min_hops")}
    for t, (q0, goal) in enumerate(zip(starts, goals)):
        tr = model.reach(q0, goal, "STD", params=params, seed=int(seeds[t]))
        if tr.reason != "reached":
            continue
        near = np.array([int(np.argmin(((nodes - q) ** 2).sum(axis=1))) for q in tr.postures])
        seq = near[np.r_[True, near[1:] != near[:-1]]]
        h0 = arm.hand(tr.postures[0])
        straight = float(np.linalg.norm(goal - h0))
        s = int(seq[0])
        if s not in cache:
            cache[s] = (dijkstra(indptr, dst, by_length, s), dijkstra(indptr, dst, by_hops, s))
        d_len, d_hops = cache[s]
        target = np.linalg.norm(hands - goal, axis=1) <= params.tolerance
        lead = float(np.linalg.norm(hands[s] - h0))
        if not np.isfinite(d_len[target]).any():
            continue
        out["executed"].append(tr.qop)
        out["shortest"].append((lead + float(d_len[target].min())) / straight)
        best = d_hops[target].min()
        out["fewest_hops"].append((lead + float(best % 1e3)) / straight)
        out["min_hops"].append(float(best // 1e3))
        out["transitions"].append(float(len(seq) - 1))
    return {k: np.array(v) for k, v in out.items()}


def markdown(rows: dict[int, dict], command: str, seconds: float) -> str:
    keys = (("executed", "executed (Table 1's QoP)"), ("fewest_hops", "fewest-hop route"),
            ("shortest", "shortest route"))
    lines = ["# Where the STD path's length comes from (benchmarks/qop_anatomy.py)", "", f"`{command}`", "",
             f"Defaults, 100,000 babbling steps, STD, learning seed s on trial set s; reached trials only; machine: "
             f"{platform.machine()}, {seconds:.0f} s. Mean over a seed's reached trials of each path over the "
             "straight hand distance, then mean ± sd over seeds.", "",
             "| path | " + " | ".join(f"seed {s}" for s in rows) + " | mean ± sd |", "|---" * (len(rows) + 2) + "|"]
    for key, label in keys:
        per = [float(np.mean(r[key])) for r in rows.values()]
        lines.append(f"| {label} | " + " | ".join(f"{v:.2f}" for v in per)
                     + f" | {np.mean(per):.2f} ± {np.std(per, ddof=1) if len(per) > 1 else 0.0:.2f} |")
    per_t = [float(np.mean(r["transitions"])) for r in rows.values()]
    per_h = [float(np.mean(r["min_hops"])) for r in rows.values()]
    lines.append("| nearest-node changes along the path / fewest hops | " + " | ".join(
        f"{a:.1f} / {b:.1f}" for a, b in zip(per_t, per_h)) + f" | {np.mean(per_t):.1f} / {np.mean(per_h):.1f} |")
    lines.append("")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[40_000, 40_001, 40_002, 40_003, 40_004])
    ap.add_argument("--steps", type=int, default=100_000)
    ap.add_argument("--md", default=None, help="write the Markdown report here")
    args = ap.parse_args()
    t0 = time.perf_counter()
    params = sr.ReachParams()
    rows = {s: routes(sr.learn(steps=args.steps, seed=s, progress=False), s, params) for s in args.seeds}
    command = "python benchmarks/qop_anatomy.py --seeds " + " ".join(map(str, args.seeds)) + (
        f" --md {args.md}" if args.md else "")
    md = markdown(rows, command, time.perf_counter() - t0)
    print(md)
    if args.md:
        with open(args.md, "w") as f:
            f.write(md)


if __name__ == "__main__":
    main()
