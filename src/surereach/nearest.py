"""Nearest-node search over a network's nodes (surereach.tgng keeps the index up to date
as nodes are inserted and move).

The index is a uniform grid (cell size theta where the grid stays small)
with linked lists of nodes per cell and exact ring-by-ring search: since nodes are
inserted at least theta apart, a query looks at a few cells whatever the network
size. Ties go to the lower node index, as numpy.argmin does, so the result equals a
brute-force scan bit for bit.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

__all__ = ["GridIndex", "index_nearest", "grid_nearest", "nearest_many", "cell_of", "grid_push", "grid_remove",
           "MAX_GRID_CELLS"]

MAX_GRID_CELLS = 1 << 21
"""Most cells a network's grid may have (coarser cells beyond)."""


@nb.njit(cache=True)
def cell_of(x, lo, cell, shape, strides):
    flat = 0
    for i in range(x.shape[0]):
        c = int(math.floor((x[i] - lo[i]) / cell))
        if c < 0:
            c = 0
        elif c >= shape[i]:
            c = shape[i] - 1
        flat += c * strides[i]
    return flat


@nb.njit(cache=True, inline="always")
def _scan_cell(j, nodes, node_next, x, best, best_d2):
    """The nearest so far (best, best_d2) after the nodes of one cell's list, from node j."""
    d = x.shape[0]
    while j >= 0:
        dist2 = 0.0
        for i in range(d):
            g = nodes[j, i] - x[i]
            dist2 += g * g
        if dist2 < best_d2 or (dist2 == best_d2 and j < best):
            best = j
            best_d2 = dist2
        j = node_next[j]
    return best, best_d2


@nb.njit(cache=True)
def grid_nearest(x, nodes, cell_head, node_next, lo, cell, shape, strides, radius2):
    """Nearest node to x: (index, squared distance); (-1, inf) for an empty network.

    `nodes` must hold exactly the network's nodes (rows beyond them are not nodes).

    If no node lies within sqrt(radius2) the search may stop early and return some
    node farther than that (pass np.inf for an exact nearest neighbour always).
    """
    d = x.shape[0]
    k = np.empty(d, np.int64)
    for i in range(d):
        c = int(math.floor((x[i] - lo[i]) / cell))
        k[i] = min(max(c, 0), shape[i] - 1)
    best = -1
    best_d2 = np.inf
    if d <= 3:
        # The common case: the 3**d cells around x settle it (explicit loops, no odometer).
        # The cell scan and the bound below repeat the general loop's on purpose: moved into
        # helper functions they were not inlined and learning ran 2x slower (measured).
        lo0 = max(k[0] - 1, 0)
        hi0 = min(k[0] + 1, shape[0] - 1)
        lo1 = max(k[1] - 1, 0) if d > 1 else 0
        hi1 = min(k[1] + 1, shape[1] - 1) if d > 1 else 0
        lo2 = max(k[2] - 1, 0) if d > 2 else 0
        hi2 = min(k[2] + 1, shape[2] - 1) if d > 2 else 0
        for c0 in range(lo0, hi0 + 1):
            for c1 in range(lo1, hi1 + 1):
                for c2 in range(lo2, hi2 + 1):
                    flat = c0 * strides[0]
                    if d > 1:
                        flat += c1 * strides[1]
                    if d > 2:
                        flat += c2 * strides[2]
                    best, best_d2 = _scan_cell(cell_head[flat], nodes, node_next, x, best, best_d2)
        covered = True
        bound = np.inf
        for i in range(d):
            if k[i] - 1 > 0:
                covered = False
                bound = min(bound, x[i] - (lo[i] + (k[i] - 1) * cell))
            if k[i] + 1 < shape[i] - 1:
                covered = False
                bound = min(bound, lo[i] + (k[i] + 2) * cell - x[i])
        if covered:
            return best, best_d2
        if bound > 0.0:
            b2 = bound * bound * (1.0 - 1e-12)
            if (best >= 0 and best_d2 < b2) or (b2 > radius2 and best_d2 > radius2):
                return best, best_d2
        best = -1
        best_d2 = np.inf
    off = np.empty(d, np.int64)
    n = nodes.shape[0]
    r = 0
    while True:
        # Far from every node (or in many dimensions) the box of cells outgrows the
        # network: then one scan of all nodes is cheaper, and just as exact.
        if r > 0 and float(2 * r + 1) ** d >= n:
            best = -1
            best_d2 = np.inf
            for j in range(n):
                dist2 = 0.0
                for i in range(d):
                    g = nodes[j, i] - x[i]
                    dist2 += g * g
                if dist2 < best_d2:
                    best = j
                    best_d2 = dist2
            return best, best_d2
        for i in range(d):
            off[i] = -r
        while True:
            valid = True
            cheb = 0
            lb2 = 0.0
            flat = 0
            for i in range(d):
                c = k[i] + off[i]
                if c < 0 or c >= shape[i]:
                    valid = False
                    break
                a = abs(off[i])
                if a > cheb:
                    cheb = a
                clo = lo[i] + c * cell
                if x[i] < clo:
                    g = clo - x[i]
                    lb2 += g * g
                elif x[i] > clo + cell:
                    g = x[i] - clo - cell
                    lb2 += g * g
                flat += c * strides[i]
            if valid and cheb == r and lb2 <= best_d2 * (1.0 + 1e-12):
                best, best_d2 = _scan_cell(cell_head[flat], nodes, node_next, x, best, best_d2)
            i = 0
            while i < d:
                off[i] += 1
                if off[i] <= r:
                    break
                off[i] = -r
                i += 1
            if i == d:
                break
        # Every node outside the searched box is at least `bound` away from x.
        covered = True
        bound = np.inf
        for i in range(d):
            if k[i] - r > 0:
                covered = False
                bound = min(bound, x[i] - (lo[i] + (k[i] - r) * cell))
            if k[i] + r < shape[i] - 1:
                covered = False
                bound = min(bound, lo[i] + (k[i] + r + 1) * cell - x[i])
        if covered:
            break
        if bound > 0.0:
            b2 = bound * bound * (1.0 - 1e-12)
            if best >= 0 and best_d2 < b2:
                break
            if b2 > radius2 and best_d2 > radius2:
                break
        r += 1
    return best, best_d2


@nb.njit(cache=True)
def grid_push(j, flat, cell_head, node_next, node_cell):
    node_next[j] = cell_head[flat]
    cell_head[flat] = j
    node_cell[j] = flat


@nb.njit(cache=True)
def grid_remove(j, cell_head, node_next, node_cell):
    flat = node_cell[j]
    i = cell_head[flat]
    if i == j:
        cell_head[flat] = node_next[j]
        return
    while i >= 0:
        if node_next[i] == j:
            node_next[i] = node_next[j]
            return
        i = node_next[i]


@nb.njit(cache=True)
def nearest_many(X, nodes, cell_head, node_next, lo, cell, shape, strides):
    out = np.empty(X.shape[0], np.int64)
    d2 = np.empty(X.shape[0])
    for t in range(X.shape[0]):
        out[t], d2[t] = grid_nearest(X[t], nodes, cell_head, node_next, lo, cell, shape, strides, np.inf)
    return out, d2


class GridIndex(NamedTuple):
    """A network's nodes and the grid that finds the nearest of them, as kernels read
    them (built by :meth:`TGNG.grid_index`; valid until the network learns again)."""

    nodes: np.ndarray
    """Node positions (n_nodes, dim), exactly the network's nodes."""
    cell_head: np.ndarray
    """First node of each grid cell (-1: none)."""
    node_next: np.ndarray
    """Next node in the same cell (-1: none)."""
    lo: np.ndarray
    """Lower corner of the grid (dim,)."""
    cell: float
    """Edge length of a grid cell."""
    shape: np.ndarray
    """Cells per dimension (dim,)."""
    strides: np.ndarray
    """Flat-index strides (dim,)."""


@nb.njit(cache=True, inline="always")
def index_nearest(x, index):
    """Nearest node of a GridIndex to x: (index, squared distance), exact."""
    return grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo, index.cell, index.shape,
                        index.strides, np.inf)
