"""Nearest-node search over a network's nodes (surereach.tgng keeps the index up to date
as nodes are inserted and move).

Two exact indexes; either way ties go to the lower node index, as numpy.argmin does, so
the result equals a brute-force scan bit for bit.

- Up to TREE_MIN_DIM - 1 dimensions (the hand spaces, a 3-joint posture space): a uniform
  grid (cell size theta where the grid stays small) with linked lists of nodes per cell and
  exact ring-by-ring search: since nodes are inserted at least theta apart, a query looks
  at a few cells whatever the network size.
- From TREE_MIN_DIM dimensions, where the grid's first ring alone has 3**dim cells: a box
  tree (`BoxTree`), a k-d tree grown by splitting leaves of more than LEAF_SIZE nodes at
  the median of their widest coordinate, whose every tree node keeps a box holding all
  nodes below it. A node that moves widens the boxes on its way to the root (boxes never
  shrink, so they always hold their nodes), and a query descends nearer box first and
  skips every box farther than the best node so far. Babbling is a walk: the previous
  winner, passed as a hint, bounds the search from its first step.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

__all__ = ["NodeIndex", "BoxTree", "index_nearest", "grid_nearest", "tree_nearest", "nearest_many", "cell_of",
           "grid_push", "grid_remove", "tree_insert", "tree_move", "new_tree", "MAX_GRID_CELLS", "TREE_MIN_DIM",
           "LEAF_SIZE"]

MAX_GRID_CELLS = 1 << 21
"""Most cells a network's grid may have (coarser cells beyond)."""

TREE_MIN_DIM = 4
"""Networks of at least this dimension use the box tree instead of the grid."""

LEAF_SIZE = 32
"""Nodes a box tree leaf holds before it splits."""

MAX_DEPTH = 120
"""Leaves this deep never split (the query's stack is sized by it)."""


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


class BoxTree(NamedTuple):
    """A box tree's arrays (m tree nodes of capacity; the network's node capacity n)."""

    lo: np.ndarray
    """Lower corner of each tree node's box (m, dim); +inf where the box is empty."""
    hi: np.ndarray
    """Upper corner of each box (m, dim); -inf where it is empty."""
    child: np.ndarray
    """Children of each tree node (m, 2); -1 for a leaf."""
    parent: np.ndarray
    """Parent of each tree node (m,); -1 for the root (tree node 0)."""
    split_dim: np.ndarray
    """Coordinate an inner tree node splits (m,)."""
    split_at: np.ndarray
    """Value it splits at (m,): below goes to child 0, the rest to child 1."""
    head: np.ndarray
    """First network node of each leaf (m,); -1: none."""
    count: np.ndarray
    """Network nodes in each leaf (m,)."""
    depth: np.ndarray
    """Depth of each tree node (m,); the root's is 0."""
    next: np.ndarray
    """Next network node in the same leaf (n,); -1: none."""
    leaf: np.ndarray
    """Leaf of each network node (n,)."""
    size: np.ndarray
    """Tree nodes in use (1,)."""


def new_tree(dim: int, capacity: int, node_capacity: int) -> BoxTree:
    """An empty box tree (its root an empty leaf); capacity 0 gives the placeholder that
    grid-indexed networks pass where kernels take a tree."""
    m = int(capacity)
    t = BoxTree(np.full((m, dim), np.inf), np.full((m, dim), -np.inf), np.full((m, 2), -1, np.int32),
                np.full(m, -1, np.int32), np.zeros(m, np.int32), np.zeros(m), np.full(m, -1, np.int32),
                np.zeros(m, np.int32), np.zeros(m, np.int32), np.full(int(node_capacity), -1, np.int32),
                np.zeros(int(node_capacity), np.int32), np.array([1 if m else 0], np.int64))
    return t


def grown_tree(tree: BoxTree, capacity: int, node_capacity: int) -> BoxTree:
    """The same tree in larger arrays."""
    out = new_tree(tree.lo.shape[1], capacity, node_capacity)
    m, n = tree.lo.shape[0], tree.next.shape[0]
    for a, b in zip(tree[:9], out[:9]):
        b[:m] = a
    out.next[:n], out.leaf[:n] = tree.next, tree.leaf
    out.size[0] = tree.size[0]
    return out


@nb.njit(cache=True, inline="always")
def _box_lb2(x, lo, hi, t):
    """Squared distance from x to box t (0 inside it); never more than the squared
    distance to any point the box holds, in floating point too (rounding is monotonic)."""
    s = 0.0
    for i in range(x.shape[0]):
        if x[i] < lo[t, i]:
            g = lo[t, i] - x[i]
            s += g * g
        elif x[i] > hi[t, i]:
            g = x[i] - hi[t, i]
            s += g * g
    return s


@nb.njit(cache=True)
def tree_nearest(x, nodes, tree, hint, radius2):
    """Nearest node to x by the box tree: (index, squared distance); (-1, inf) for an
    empty network.

    `hint`, a node index or -1, only bounds the search early (the result is exact either
    way). As grid_nearest: with no node within sqrt(radius2) the search may stop early and
    return some node farther than that (np.inf: always exact).
    """
    best = -1
    best_d2 = np.inf
    d = x.shape[0]
    if hint >= 0:
        best = hint
        best_d2 = 0.0
        for i in range(d):
            g = nodes[hint, i] - x[i]
            best_d2 += g * g
    stack = np.empty(2 * MAX_DEPTH + 4, np.int64)
    stack_lb = np.empty(2 * MAX_DEPTH + 4)
    stack[0] = 0
    stack_lb[0] = _box_lb2(x, tree.lo, tree.hi, 0)
    sp = 1
    while sp > 0:
        sp -= 1
        t = stack[sp]
        lim = best_d2 if best_d2 < radius2 else radius2
        if stack_lb[sp] > lim:
            continue
        c0 = tree.child[t, 0]
        if c0 < 0:
            j = tree.head[t]
            while j >= 0:
                dist2 = 0.0
                for i in range(d):
                    g = nodes[j, i] - x[i]
                    dist2 += g * g
                if dist2 < best_d2 or (dist2 == best_d2 and j < best):
                    best = j
                    best_d2 = dist2
                j = tree.next[j]
            continue
        c1 = tree.child[t, 1]
        l0 = _box_lb2(x, tree.lo, tree.hi, c0)
        l1 = _box_lb2(x, tree.lo, tree.hi, c1)
        if l1 < l0:
            c0, c1, l0, l1 = c1, c0, l1, l0
        if l1 <= lim:          # the farther child first, so the nearer is searched first
            stack[sp] = c1
            stack_lb[sp] = l1
            sp += 1
        if l0 <= lim:
            stack[sp] = c0
            stack_lb[sp] = l0
            sp += 1
    return best, best_d2


@nb.njit(cache=True, inline="always")
def _widen(tree, t, x):
    for i in range(x.shape[0]):
        if x[i] < tree.lo[t, i]:
            tree.lo[t, i] = x[i]
        if x[i] > tree.hi[t, i]:
            tree.hi[t, i] = x[i]


@nb.njit(cache=True)
def _split(tree, t, nodes):
    """Split leaf t at the median of its nodes' widest coordinate (nothing if they coincide)."""
    d = nodes.shape[1]
    cnt = tree.count[t]
    dim = -1
    ext = 0.0
    for i in range(d):
        mn = np.inf
        mx = -np.inf
        j = tree.head[t]
        while j >= 0:
            v = nodes[j, i]
            mn = min(mn, v)
            mx = max(mx, v)
            j = tree.next[j]
        if mx - mn > ext:
            ext = mx - mn
            dim = i
    if dim < 0:
        return
    vals = np.empty(cnt)
    j = tree.head[t]
    k = 0
    while j >= 0:
        vals[k] = nodes[j, dim]
        k += 1
        j = tree.next[j]
    vals.sort()
    # the split between two distinct values nearest the middle, so neither side is empty
    m = cnt // 2
    for off in range(cnt):
        k = m + (off + 1) // 2 if off % 2 else m - off // 2
        if 0 < k < cnt and vals[k - 1] < vals[k]:
            break
    at = 0.5 * (vals[k - 1] + vals[k])
    if not at > vals[k - 1]:
        at = vals[k]
    c0 = tree.size[0]
    tree.size[0] = c0 + 2
    for c in (c0, c0 + 1):
        tree.child[c, 0] = -1
        tree.child[c, 1] = -1
        tree.parent[c] = t
        tree.head[c] = -1
        tree.count[c] = 0
        tree.depth[c] = tree.depth[t] + 1
        for i in range(d):
            tree.lo[c, i] = np.inf
            tree.hi[c, i] = -np.inf
    j = tree.head[t]
    while j >= 0:
        nxt = tree.next[j]
        c = c0 if nodes[j, dim] < at else c0 + 1
        tree.next[j] = tree.head[c]
        tree.head[c] = j
        tree.count[c] += 1
        tree.leaf[j] = c
        _widen(tree, c, nodes[j])
        j = nxt
    tree.child[t, 0] = c0
    tree.child[t, 1] = c0 + 1
    tree.split_dim[t] = dim
    tree.split_at[t] = at
    tree.head[t] = -1
    tree.count[t] = 0


@nb.njit(cache=True)
def tree_insert(j, nodes, tree):
    """Add network node j (at nodes[j]); its leaf splits if it is full and the tree has room."""
    x = nodes[j]
    t = 0
    while True:
        _widen(tree, t, x)
        if tree.child[t, 0] < 0:
            break
        t = tree.child[t, 0] if x[tree.split_dim[t]] < tree.split_at[t] else tree.child[t, 1]
    tree.next[j] = tree.head[t]
    tree.head[t] = j
    tree.count[t] += 1
    tree.leaf[j] = t
    if tree.count[t] > LEAF_SIZE and tree.depth[t] < MAX_DEPTH and tree.size[0] + 2 <= tree.lo.shape[0]:
        _split(tree, t, nodes)


@nb.njit(cache=True)
def tree_move(j, nodes, tree):
    """Network node j has moved to nodes[j]: widen the boxes that no longer hold it."""
    x = nodes[j]
    t = tree.leaf[j]
    while t >= 0:
        inside = True
        for i in range(x.shape[0]):
            if x[i] < tree.lo[t, i] or x[i] > tree.hi[t, i]:
                inside = False
                break
        if inside:
            return
        _widen(tree, t, x)
        t = tree.parent[t]


class NodeIndex(NamedTuple):
    """A network's nodes and the index that finds the nearest of them (grid or box tree),
    as kernels read them (built by :meth:`TGNG.node_index`; valid until the network
    learns again)."""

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
    tree: BoxTree
    """The box tree (capacity 0 where the grid is used)."""


@nb.njit(cache=True)
def index_nearest(x, index):
    """Nearest node of a NodeIndex to x: (index, squared distance), exact."""
    if index.tree.lo.shape[0] > 0:
        return tree_nearest(x, index.nodes, index.tree, -1, np.inf)
    return grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo, index.cell, index.shape,
                        index.strides, np.inf)


@nb.njit(cache=True)
def nearest_many(X, index):
    out = np.empty(X.shape[0], np.int64)
    d2 = np.empty(X.shape[0])
    for t in range(X.shape[0]):
        out[t], d2[t] = index_nearest(X[t], index)
    return out, d2
