"""What the joint limits leave of a straight line: the shortest hand path to each target
of the 702-trial sets, with the true kinematics, for the default (3-joint) arm.

A posture grid of n^3 points within the joint limits, 26 neighbours each, edge cost the
hand's displacement; a Dijkstra search from every grid posture whose hand is within the
tolerance of the target gives each posture its shortest hand path there. Per trial the
bound on QoP is (that path from the start's grid posture + the hand's offset to it) /
the straight distance: the QoP no controller can beat (up to the grid's resolution, which
over-estimates the path slightly: on set 0 at tolerance 0.05 the mean is 1.118 at 80^3 and
1.109 at 110^3). Uses the arm's true kinematics: a physical limit, not a controller.

    python benchmarks/geodesic_bound.py --sets 2000 2001 --grid 80 --md benchmarks/geodesic_bound.md
"""

from __future__ import annotations

import argparse
import time

import numba as nb
import numpy as np

import surereach as sr
from bench_core import print_report  # noqa: E402  (benchmarks/ is the script's directory)


@nb.njit(cache=True)
def shortest_hand_paths(hand, dist, n, offsets):
    """dist <- shortest hand path from each grid posture to one with dist 0 (Dijkstra)."""
    size = 0
    cap = n ** 3 * 27 + 1
    keys = np.empty(cap)
    vals = np.empty(cap, np.int64)
    for i in range(n ** 3):
        if dist[i] == 0.0:
            keys[size] = 0.0
            vals[size] = i
            size += 1
    while size > 0:
        d = keys[0]
        u = vals[0]
        size -= 1
        keys[0] = keys[size]
        vals[0] = vals[size]
        k = 0
        while True:
            left = 2 * k + 1
            if left >= size:
                break
            c = left
            if left + 1 < size and keys[left + 1] < keys[left]:
                c = left + 1
            if keys[k] <= keys[c]:
                break
            keys[k], keys[c] = keys[c], keys[k]
            vals[k], vals[c] = vals[c], vals[k]
            k = c
        if d > dist[u]:
            continue
        a, b, c0 = u // (n * n), (u // n) % n, u % n
        for o in range(offsets.shape[0]):
            A, B, C = a + offsets[o, 0], b + offsets[o, 1], c0 + offsets[o, 2]
            if A < 0 or A >= n or B < 0 or B >= n or C < 0 or C >= n:
                continue
            v = (A * n + B) * n + C
            nd = d + np.sqrt((hand[v, 0] - hand[u, 0]) ** 2 + (hand[v, 1] - hand[u, 1]) ** 2)
            if nd < dist[v]:
                dist[v] = nd
                k = size
                keys[k] = nd
                vals[k] = v
                size += 1
                while k > 0:
                    p = (k - 1) // 2
                    if keys[p] <= keys[k]:
                        break
                    keys[p], keys[k] = keys[k], keys[p]
                    vals[p], vals[k] = vals[k], vals[p]
                    k = p


def bounds(arm, trial_set: int, tol: float, n: int) -> np.ndarray:
    """The per-trial QoP bound of one 702-trial set."""
    lo, hi = arm.joint_limits[:, 0], arm.joint_limits[:, 1]
    axes = [np.linspace(lo[j], hi[j], n) for j in range(3)]
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    hand = np.ascontiguousarray(arm.hand(grid))
    offsets = np.array([(a, b, c) for a in (-1, 0, 1) for b in (-1, 0, 1) for c in (-1, 0, 1)
                        if (a, b, c) != (0, 0, 0)])
    starts, goal_postures = sr.start_goal_set(arm, trial_set)
    goals = arm.hand(goal_postures)
    out = np.empty(len(starts))
    fields = {}
    for t, (q0, g) in enumerate(zip(starts, goals)):
        key = tuple(g)
        if key not in fields:
            dist = np.where(np.hypot(*(hand - g).T) <= tol, 0.0, np.inf)
            shortest_hand_paths(hand, dist, n, offsets)
            fields[key] = dist
        idx = [int(np.argmin(np.abs(axes[j] - q0[j]))) for j in range(3)]
        u = (idx[0] * n + idx[1]) * n + idx[2]
        h0 = arm.hand(q0)
        out[t] = (fields[key][u] + np.hypot(*(hand[u] - h0))) / np.hypot(*(g - h0))
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sets", type=int, nargs="+", default=[0])
    ap.add_argument("--grid", type=int, default=80)
    ap.add_argument("--md")
    a = ap.parse_args()
    arm = sr.PlanarArm()
    t0 = time.perf_counter()
    lines = [f"Default arm, {a.grid}^3 posture grid, trial sets {a.sets} "
             f"(`python benchmarks/geodesic_bound.py --sets {' '.join(map(str, a.sets))} --grid {a.grid}`)", "",
             "| tolerance | mean QoP bound | trials whose bound exceeds 1.05 (of 702) | exceeds 1.2 |",
             "|---|---|---|---|"]
    for tol in (0.2, 0.1, 0.05):
        b = np.concatenate([bounds(arm, s, tol, a.grid) for s in a.sets])
        lines.append(f"| {tol} | {b.mean():.3f} | {np.mean(b > 1.05) * 702:.1f} | {np.mean(b > 1.2) * 702:.1f} |")
    text = "\n".join(lines) + f"\n\n({time.perf_counter() - t0:.0f} s)\n"
    print_report(text, a.md, "The shortest hand paths the joint limits allow")


if __name__ == "__main__":
    main()
