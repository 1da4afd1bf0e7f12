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
- A reaching walk that searches after every step (NNEM, the straight controller) keeps a
  `Walk` list of the nodes around it on the box tree (a Verlet list): while its best node
  is nearer than what the list covers, no other node can be nearer, and a step costs a
  few distances; otherwise the list is made anew around the arm.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from ._inline import inlined

__all__ = ["NodeIndex", "TreeIndex", "BoxTree", "Walk", "index_nearest", "index_nearest_from", "index_nearest_walk",
           "grid_nearest", "tree_nearest", "tree_within", "tree_k_nearest", "brute_k_nearest", "walk_nearest", "new_walk", "nearest_many", "cell_of",
           "grid_push", "grid_remove", "tree_insert", "tree_build", "tree_move", "new_tree", "MAX_GRID_CELLS", "TREE_MIN_DIM",
           "LEAF_SIZE", "WALK_CAPACITY", "WALK_SKIN"]

MAX_GRID_CELLS = 1 << 21
"""Most cells a network's grid may have (coarser cells beyond)."""

TREE_MIN_DIM = 4
"""Networks of at least this dimension use the box tree instead of the grid."""

LEAF_SIZE = 32
"""Nodes a box tree leaf holds before it splits."""

WALK_CAPACITY = 256
"""Most nodes a Walk lists (a fuller neighbourhood is not listed: the tree answers)."""

WALK_SKIN = 0.5
"""A walk list reaches this many theta (the network's insertion distance) beyond the
nearest node: the fastest of 0.3 - 1.3 theta for walks of 7-joint reaching (measured)."""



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
    """A box tree's arrays: m tree nodes of capacity, the network's node capacity n.

    Tree nodes are allocated in pairs of siblings (children c and c + 1), so a query reads
    both children's boxes from one stretch of memory; a leaf keeps copies of its nodes'
    coordinates side by side, so scanning it reads no scattered rows of the network."""

    box: np.ndarray
    """Each tree node's box (m, 2, dim): lower and upper corner; +inf / -inf where empty."""
    child: np.ndarray
    """First child of each tree node (m,); the second is child + 1; -1 for a leaf."""
    parent: np.ndarray
    """Parent of each tree node (m,); -1 for the root (tree node 0)."""
    split_dim: np.ndarray
    """Coordinate an inner tree node splits (m,); -1: its first child is full of equal nodes
    and every later node goes to the second."""
    split_at: np.ndarray
    """Value it splits at (m,): below goes to the first child, the rest to the second."""
    count: np.ndarray
    """Network nodes in each leaf (m,), at most LEAF_SIZE."""
    ids: np.ndarray
    """Network nodes of each leaf (m, LEAF_SIZE)."""
    pts: np.ndarray
    """Their coordinates (m, LEAF_SIZE, dim), kept equal to the network's."""
    leaf: np.ndarray
    """Leaf of each network node (n,)."""
    slot: np.ndarray
    """Its place in the leaf (n,)."""
    size: np.ndarray
    """(tree nodes in use, greatest depth) (2,)."""


def new_tree(dim: int, capacity: int, node_capacity: int) -> BoxTree:
    """An empty box tree (its root an empty leaf); capacity 0 gives the placeholder that
    grid-indexed networks pass where kernels take a tree."""
    m, n = int(capacity), int(node_capacity)
    box = np.empty((m, 2, dim))
    box[:, 0], box[:, 1] = np.inf, -np.inf
    return BoxTree(box, np.full(m, -1, np.int32), np.full(m, -1, np.int32), np.zeros(m, np.int32), np.zeros(m),
                   np.zeros(m, np.int32), np.full((m, LEAF_SIZE), -1, np.int32), np.zeros((m, LEAF_SIZE, dim)),
                   np.zeros(n, np.int32), np.zeros(n, np.int32), np.array([1 if m else 0, 0], np.int64))


def grown_tree(tree: BoxTree, capacity: int, node_capacity: int) -> BoxTree:
    """The same tree in larger arrays."""
    out = new_tree(tree.box.shape[2], capacity, node_capacity)
    m, n = tree.box.shape[0], tree.leaf.shape[0]
    for a, b in zip(tree[:8], out[:8]):
        b[:m] = a
    out.leaf[:n], out.slot[:n] = tree.leaf, tree.slot
    out.size[:] = tree.size
    return out


@nb.njit(cache=True, inline="always")
def _box_lb2(x, box, t):
    """Squared distance from x to box t (0 inside it); never more than the squared
    distance to any point the box holds, in floating point too (rounding is monotonic)."""
    s = 0.0
    for i in range(x.shape[0]):
        lo = box[t, 0, i]
        hi = box[t, 1, i]
        if x[i] < lo:
            s += (lo - x[i]) * (lo - x[i])
        elif x[i] > hi:
            s += (x[i] - hi) * (x[i] - hi)
    return s


@nb.njit(cache=True, inline="always")
def _scan_leaf(x, t, count, ids, pts, best, best_d2):
    d = x.shape[0]
    for k in range(count[t]):
        dist2 = 0.0
        for i in range(d):
            g = pts[t, k, i] - x[i]
            dist2 += g * g
        j = ids[t, k]
        if dist2 < best_d2 or (dist2 == best_d2 and j < best):
            best = j
            best_d2 = dist2
    return best, best_d2


@nb.njit(cache=True)
def _search(x, top, lb_top, box, child, count, ids, pts, best, best_d2, radius2, stack, stack_lb):
    """The nearest so far after the subtree of tree node `top` (its box lb_top from x):
    depth first, nearer child first, skipping boxes farther than the best so far."""
    stack[0] = top
    stack_lb[0] = lb_top
    sp = 1
    while sp > 0:
        sp -= 1
        t = stack[sp]
        lim = best_d2 if best_d2 < radius2 else radius2
        if stack_lb[sp] > lim:
            continue
        c0 = child[t]
        if c0 < 0:
            best, best_d2 = _scan_leaf(x, t, count, ids, pts, best, best_d2)
            continue
        c1 = c0 + 1
        l0 = _box_lb2(x, box, c0)
        l1 = _box_lb2(x, box, c1)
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


@nb.njit(cache=True)
def tree_nearest(x, nodes, tree, hint, radius2):
    """Nearest node to x by the box tree: (index, squared distance); (-1, inf) for an
    empty network.

    With `hint`, a node near x (the previous winner of a walk), the search starts in the
    hint's leaf and climbs to the root, searching each sibling subtree whose box is not
    farther than the best so far: every leaf is in exactly one of them, so the result is
    exact, and near the hint most siblings are skipped after one box test. Without
    (hint -1) it descends from the root. As grid_nearest: with no node within
    sqrt(radius2) the search may stop early and return some node farther than that
    (np.inf: always exact).
    """
    # arrays taken out of the tuple once (an attribute read in a loop costs a reference count)
    box, child, parent, count, ids, pts = tree.box, tree.child, tree.parent, tree.count, tree.ids, tree.pts
    # each inner node pushes at most its two children: the stack never outgrows depth + 1;
    # made only when a subtree is searched (near the hint most queries need none)
    depth = tree.size[1]
    if hint < 0:
        stack = np.empty(depth + 2, np.int64)
        stack_lb = np.empty(depth + 2)
        return _search(x, 0, _box_lb2(x, box, 0), box, child, count, ids, pts, -1, np.inf, radius2, stack,
                       stack_lb)
    t = tree.leaf[hint]
    best, best_d2 = _scan_leaf(x, t, count, ids, pts, -1, np.inf)
    stack = np.empty(0, np.int64)
    stack_lb = np.empty(0)
    a = parent[t]
    while a >= 0:
        sib = child[a] if child[a] != t else child[a] + 1
        lb = _box_lb2(x, box, sib)
        if lb <= (best_d2 if best_d2 < radius2 else radius2):
            if stack.shape[0] == 0:
                stack = np.empty(depth + 2, np.int64)
                stack_lb = np.empty(depth + 2)
            best, best_d2 = _search(x, sib, lb, box, child, count, ids, pts, best, best_d2, radius2, stack,
                                    stack_lb)
        t = a
        a = parent[a]
    return best, best_d2


@nb.njit(cache=True, inline="always")
def _widen(box, t, x):
    for i in range(x.shape[0]):
        if x[i] < box[t, 0, i]:
            box[t, 0, i] = x[i]
        if x[i] > box[t, 1, i]:
            box[t, 1, i] = x[i]


@nb.njit(cache=True, inline="always")
def _put(tree, t, j, x):
    k = tree.count[t]
    tree.ids[t, k] = j
    for i in range(x.shape[0]):
        tree.pts[t, k, i] = x[i]
    tree.count[t] = k + 1
    tree.leaf[j] = t
    tree.slot[j] = k
    _widen(tree.box, t, x)


@nb.njit(cache=True)
def _split(tree, t, j, x):
    """Leaf t is full: make it an inner node whose two new leaves share its nodes and j
    (at x), split at the median of their widest coordinate."""
    d = x.shape[0]
    n = tree.count[t]
    dim = -1
    ext = 0.0
    for i in range(d):
        mn = x[i]
        mx = x[i]
        for k in range(n):
            mn = min(mn, tree.pts[t, k, i])
            mx = max(mx, tree.pts[t, k, i])
        if mx - mn > ext:
            ext = mx - mn
            dim = i
    at = 0.0
    if dim >= 0:
        vals = np.empty(n + 1)
        for k in range(n):
            vals[k] = tree.pts[t, k, dim]
        vals[n] = x[dim]
        vals.sort()
        # between two distinct values nearest the middle, so neither side is empty
        m = (n + 1) // 2
        k = m
        for off in range(n + 1):
            k = m + (off + 1) // 2 if off % 2 else m - off // 2
            if 0 < k <= n and vals[k - 1] < vals[k]:
                break
        at = 0.5 * (vals[k - 1] + vals[k])
        if not at > vals[k - 1]:
            at = vals[k]
    c0 = tree.size[0]
    tree.size[0] = c0 + 2
    depth = tree.size[1]
    for c in (c0, c0 + 1):
        tree.child[c] = -1
        tree.parent[c] = t
        tree.count[c] = 0
        for i in range(d):
            tree.box[c, 0, i] = np.inf
            tree.box[c, 1, i] = -np.inf
    for k in range(n):
        c = c0 if dim < 0 or tree.pts[t, k, dim] < at else c0 + 1
        _put(tree, c, tree.ids[t, k], tree.pts[t, k])
    _put(tree, c0 if dim >= 0 and x[dim] < at else c0 + 1, j, x)
    tree.child[t] = c0
    tree.split_dim[t] = dim
    tree.split_at[t] = at
    tree.count[t] = 0
    d_new = 1
    a = t
    while a > 0:
        a = tree.parent[a]
        d_new += 1
    if d_new > depth:
        tree.size[1] = d_new


@nb.njit(cache=True)
def tree_insert(j, nodes, tree):
    """Add network node j (at nodes[j]); needs room for two more tree nodes."""
    x = nodes[j]
    t = 0
    while True:
        _widen(tree.box, t, x)
        c = tree.child[t]
        if c < 0:
            break
        dim = tree.split_dim[t]
        t = c if dim >= 0 and x[dim] < tree.split_at[t] else c + 1
    if tree.count[t] < LEAF_SIZE:
        _put(tree, t, j, x)
    else:
        _split(tree, t, j, x)


@nb.njit(cache=True)
def tree_build(nodes, start, stop, tree):
    """Insert network nodes start..stop-1; returns the first not inserted (stop, or where
    the tree ran out of room: grow it and continue from there)."""
    for j in range(start, stop):
        if tree.size[0] + 2 > tree.box.shape[0]:
            return j
        tree_insert(j, nodes, tree)
    return stop


@nb.njit(cache=True)
def tree_move(j, nodes, tree):
    """Network node j has moved to nodes[j]: update its leaf's copy and widen the boxes
    that no longer hold it."""
    x = nodes[j]
    t = tree.leaf[j]
    k = tree.slot[j]
    box = tree.box
    for i in range(x.shape[0]):
        tree.pts[t, k, i] = x[i]
    while t >= 0:
        inside = True
        for i in range(x.shape[0]):
            if x[i] < box[t, 0, i] or x[i] > box[t, 1, i]:
                inside = False
                break
        if inside:
            return
        _widen(box, t, x)
        t = tree.parent[t]


@nb.njit(cache=True)
def tree_within(x, r2, tree, out):
    """The network nodes within sqrt(r2) of x (squared distance <= r2) into out; returns
    how many there are (those beyond len(out) are counted, not written)."""
    box, child, count, ids, pts = tree.box, tree.child, tree.count, tree.ids, tree.pts
    stack = np.empty(2 * tree.size[1] + 2, np.int64)
    stack[0] = 0
    sp = 1
    n = 0
    while sp > 0:
        sp -= 1
        t = stack[sp]
        if _box_lb2(x, box, t) > r2:
            continue
        c = child[t]
        if c >= 0:
            stack[sp] = c
            stack[sp + 1] = c + 1
            sp += 2
            continue
        for k in range(count[t]):
            d2 = 0.0
            for i in range(x.shape[0]):
                g = pts[t, k, i] - x[i]
                d2 += g * g
            if d2 <= r2:
                if n < out.shape[0]:
                    out[n] = ids[t, k]
                n += 1
    return n


@nb.njit(cache=True)
def tree_k_nearest(nodes, tree, k):
    """(n, k) the k nearest other nodes of every node of a box-tree-indexed network, nearest
    first, ties to the lower index (exact, as brute_k_nearest): for each node a depth-first
    descent, nearer child first, skipping every box farther than the k-th best so far."""
    n = nodes.shape[0]
    box, child, count, ids, pts = tree.box, tree.child, tree.count, tree.ids, tree.pts
    depth = tree.size[1]
    stack = np.empty(depth + 2, np.int64)
    stack_lb = np.empty(depth + 2)
    out = np.empty((n, k), np.int64)
    bd = np.empty(k)
    for i in range(n):
        x = nodes[i]
        row = out[i]
        bd[:] = np.inf
        row[:] = n                           # above every index: a real node wins a tie
        stack[0] = 0
        stack_lb[0] = _box_lb2(x, box, 0)
        sp = 1
        while sp > 0:
            sp -= 1
            t = stack[sp]
            if stack_lb[sp] > bd[k - 1]:
                continue
            c0 = child[t]
            if c0 < 0:
                for u in range(count[t]):
                    j = ids[t, u]
                    if j == i:
                        continue
                    d2 = 0.0
                    for a in range(x.shape[0]):
                        g = pts[t, u, a] - x[a]
                        d2 += g * g
                    if d2 > bd[k - 1] or (d2 == bd[k - 1] and j > row[k - 1]):
                        continue
                    p = k - 1                # insert, keeping (distance, index) ascending
                    while p > 0 and (bd[p - 1] > d2 or (bd[p - 1] == d2 and row[p - 1] > j)):
                        bd[p] = bd[p - 1]
                        row[p] = row[p - 1]
                        p -= 1
                    bd[p] = d2
                    row[p] = j
                continue
            c1 = c0 + 1
            l0 = _box_lb2(x, box, c0)
            l1 = _box_lb2(x, box, c1)
            if l1 < l0:
                c0, c1, l0, l1 = c1, c0, l1, l0
            if l1 <= bd[k - 1]:
                stack[sp] = c1
                stack_lb[sp] = l1
                sp += 1
            if l0 <= bd[k - 1]:
                stack[sp] = c0
                stack_lb[sp] = l0
                sp += 1
    return out


@nb.njit(cache=True)
def brute_k_nearest(nodes, k):
    """tree_k_nearest by a scan of every pair (a small, grid-indexed network): the k nearest
    other nodes of each, nearest first, ties to the lower index."""
    n = nodes.shape[0]
    out = np.empty((n, k), np.int64)
    d2 = np.empty(n)
    for i in range(n):
        for j in range(n):
            v = 0.0
            for a in range(nodes.shape[1]):
                g = nodes[j, a] - nodes[i, a]
                v += g * g
            d2[j] = v if j != i else np.inf
        order = np.argsort(d2, kind="mergesort")
        for t in range(k):
            out[i, t] = order[t]
    return out


class Walk(NamedTuple):
    """A walk's list of the nodes near where it was (a Verlet list): every node within
    `radius` of `anchor`. While the best of them at a new point x is nearer than
    radius - |x - anchor|, no unlisted node can be nearer, so the walk's next nearest node
    costs a few distances instead of a tree search (see walk_nearest)."""

    ids: np.ndarray
    """The listed nodes (WALK_CAPACITY,) int64."""
    anchor: np.ndarray
    """Where the list was made (dim,)."""
    meta: np.ndarray
    """(radius, skin, listed count) (3,): skin is how much farther than the nearest node
    the list reaches when it is made."""


def new_walk(dim: int, skin: float) -> Walk:
    """An empty walk list (nothing listed) for `dim`-dimensional nodes."""
    if not skin > 0.0:
        raise ValueError(f"a walk list's skin must be positive, got {skin}")
    return Walk(np.zeros(WALK_CAPACITY, np.int64), np.zeros(dim), np.array([0.0, float(skin), 0.0]))


@nb.njit(cache=True, inline="always")
def _nearest_listed(x, nodes, ids, n):
    """The nearest of nodes ids[:n] to x (ties to the lower index)."""
    best = -1
    best_d2 = np.inf
    for k in range(n):
        j = ids[k]
        d2 = 0.0
        for i in range(x.shape[0]):
            g = nodes[j, i] - x[i]
            d2 += g * g
        if d2 < best_d2 or (d2 == best_d2 and j < best):
            best = j
            best_d2 = d2
    return best, best_d2


@nb.njit(cache=True)
def walk_nearest(x, nodes, tree, hint, walk):
    """Nearest node to x (exact: as tree_nearest) for a walk whose previous nearest node
    was `hint` (-1: none; the list is then remade)."""
    ids, anchor, meta = walk.ids, walk.anchor, walk.meta
    d = x.shape[0]
    n = int(meta[2])
    if n > 0:
        m2 = 0.0
        for i in range(d):
            g = x[i] - anchor[i]
            m2 += g * g
        lim = meta[0] - math.sqrt(m2)
        if lim > 0.0:
            best, best_d2 = _nearest_listed(x, nodes, ids, n)
            # every unlisted node is farther than lim from x (margin: rounding of the distances)
            if best_d2 < lim * lim * (1.0 - 1e-9):
                return best, best_d2
    meta[2] = 0.0
    if hint < 0:
        return tree_nearest(x, nodes, tree, -1, np.inf)
    # a new list around x reaching skin beyond the hint, so it holds x's nearest node
    h2 = 0.0
    for i in range(d):
        g = nodes[hint, i] - x[i]
        h2 += g * g
    r = math.sqrt(h2) + meta[1]
    n = tree_within(x, r * r, tree, ids)
    if n == 0 or n > ids.shape[0]:
        return tree_nearest(x, nodes, tree, hint, np.inf)
    best, best_d2 = _nearest_listed(x, nodes, ids, n)
    for i in range(d):
        anchor[i] = x[i]
    meta[0] = r
    meta[2] = float(n)
    return best, best_d2


class NodeIndex(NamedTuple):
    """A grid-indexed network's nodes and grid, as kernels read them (built by
    :meth:`TGNG.node_index`; valid until the network learns again)."""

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


class TreeIndex(NamedTuple):
    """A tree-indexed network's nodes and box tree, as kernels read them. A kernel takes
    either index type; each is compiled for the one it gets, so a grid-indexed network's
    kernels never carry the tree's arrays (passing them costs a reference count each)."""

    nodes: np.ndarray
    """Node positions (n_nodes, dim), exactly the network's nodes."""
    tree: BoxTree
    """The box tree."""


def index_nearest(x, index):
    """Nearest node of a NodeIndex or TreeIndex to x: (index, squared distance), exact.
    Inside kernels only (from Python: TGNG.nearest); each index type has its overload below."""
    raise NotImplementedError("index_nearest runs inside Numba kernels; from Python use TGNG.nearest")


def index_nearest_from(x, index, hint):
    """index_nearest for a query near node `hint` (the previous nearest of a walk): the box
    tree starts its search from it; the same exact result. Inside kernels only."""
    raise NotImplementedError("index_nearest_from runs inside Numba kernels; from Python use TGNG.nearest")


def index_nearest_walk(x, index, hint, walk):
    """index_nearest for a walk's every step (`hint` its previous nearest node, `walk` its
    Walk list): the same exact result; the box tree answers from the walk's list while it
    can (walk_nearest), the grid as index_nearest. Inside kernels only."""
    raise NotImplementedError("index_nearest_walk runs inside Numba kernels; from Python use TGNG.nearest")


def _is_tree_index(index) -> bool:
    return isinstance(index, nb.types.BaseNamedTuple) and index.instance_class is TreeIndex


@inlined(index_nearest)
def _ov_index_nearest(x, index):
    if _is_tree_index(index):
        return lambda x, index: tree_nearest(x, index.nodes, index.tree, -1, np.inf)
    return lambda x, index: grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo, index.cell,
                                         index.shape, index.strides, np.inf)


@inlined(index_nearest_from)
def _ov_index_nearest_from(x, index, hint):
    if _is_tree_index(index):
        return lambda x, index, hint: tree_nearest(x, index.nodes, index.tree, hint, np.inf)
    return lambda x, index, hint: grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo,
                                               index.cell, index.shape, index.strides, np.inf)


@inlined(index_nearest_walk)
def _ov_index_nearest_walk(x, index, hint, walk):
    if _is_tree_index(index):
        return lambda x, index, hint, walk: walk_nearest(x, index.nodes, index.tree, hint, walk)
    return lambda x, index, hint, walk: grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo,
                                                     index.cell, index.shape, index.strides, np.inf)


@nb.njit(cache=True)
def nearest_many(X, index):
    out = np.empty(X.shape[0], np.int64)
    d2 = np.empty(X.shape[0])
    for t in range(X.shape[0]):
        out[t], d2[t] = index_nearest(X[t], index)
    return out, d2
