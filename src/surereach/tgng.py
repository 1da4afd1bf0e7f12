"""Time Growing Neural Gas (TGNG; Butz, Reif & Herbort 2010), used for every space (Sec. 2.1).

For each input x: find the nearest node; if it is farther than theta, insert a node
at x, else move the winner toward x by epsilon. The previous winner is connected to
the current one (temporal succession); the edge stores the running mean of the motor
command executed when the transition happened and how often it happened. The edge's
distance is the distance between its two nodes (`edge_lengths`), derived, not stored.

Nearest-node search uses a uniform grid (cell size theta where the grid stays small)
with linked lists of nodes per cell and exact ring-by-ring search: since nodes are
inserted at least theta apart, a query looks at a few cells whatever the network
size. Ties go to the lower node index, as numpy.argmin does, so the result equals a
brute-force scan bit for bit.

Edges are directed (v -> w means the arm moved from v's region into w's); the edge
lists per node are singly linked lists through `out_head` / `out_next`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from .errors import SurereachError

__all__ = ["TGNG", "GridIndex"]

MAX_GRID_CELLS = 1 << 21

# Indices into the int64 state vector a network's kernels share.
N_NODES, N_EDGES, PREV = 0, 1, 2


@nb.njit(cache=True)
def _cell_of(x, lo, cell, shape, strides):
    flat = 0
    for i in range(x.shape[0]):
        c = int(math.floor((x[i] - lo[i]) / cell))
        if c < 0:
            c = 0
        elif c >= shape[i]:
            c = shape[i] - 1
        flat += c * strides[i]
    return flat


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
                    j = cell_head[flat]
                    while j >= 0:
                        dist2 = 0.0
                        for i in range(d):
                            g = nodes[j, i] - x[i]
                            dist2 += g * g
                        if dist2 < best_d2 or (dist2 == best_d2 and j < best):
                            best = j
                            best_d2 = dist2
                        j = node_next[j]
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
                j = cell_head[flat]
                while j >= 0:
                    dist2 = 0.0
                    for i in range(d):
                        g = nodes[j, i] - x[i]
                        dist2 += g * g
                    if dist2 < best_d2 or (dist2 == best_d2 and j < best):
                        best = j
                        best_d2 = dist2
                    j = node_next[j]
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
def _grid_push(j, flat, cell_head, node_next, node_cell):
    node_next[j] = cell_head[flat]
    cell_head[flat] = j
    node_cell[j] = flat


@nb.njit(cache=True)
def _grid_remove(j, cell_head, node_next, node_cell):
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
def find_edge(v, w, dst, out_head, out_next):
    """Index of edge v -> w, or -1."""
    e = out_head[v]
    while e >= 0:
        if dst[e] == w:
            return e
        e = out_next[e]
    return -1


@nb.njit(cache=True)
def tgng_fit(X, M, nodes, src, dst, code, count, out_head, out_next,
             cell_head, node_next, node_cell, state, lo, cell, shape, strides,
             theta, eps, winners):
    """Learn from inputs X (T, dim) with motor commands M (T, motor_dim).

    Writes each step's winner into winners and returns how many inputs were consumed:
    fewer than T when node or edge capacity ran out (the caller grows and resumes).
    """
    theta2 = theta * theta
    dim = X.shape[1]
    for t in range(X.shape[0]):
        n = state[N_NODES]
        if n >= nodes.shape[0] or state[N_EDGES] >= src.shape[0]:
            return t
        x = X[t]
        w = -1
        if n > 0:
            w, d2 = grid_nearest(x, nodes[:n], cell_head, node_next, lo, cell, shape, strides, theta2)
            if d2 > theta2:
                w = -1
        if w < 0:
            w = n
            for i in range(dim):
                nodes[w, i] = x[i]
            out_head[w] = -1
            _grid_push(w, _cell_of(x, lo, cell, shape, strides), cell_head, node_next, node_cell)
            state[N_NODES] = n + 1
        else:
            for i in range(dim):
                nodes[w, i] += eps * (x[i] - nodes[w, i])
            flat = _cell_of(nodes[w], lo, cell, shape, strides)
            if flat != node_cell[w]:
                _grid_remove(w, cell_head, node_next, node_cell)
                _grid_push(w, flat, cell_head, node_next, node_cell)
        v = state[PREV]
        if v >= 0 and v != w:
            e = find_edge(v, w, dst, out_head, out_next)
            if e < 0:
                e = state[N_EDGES]
                src[e] = v
                dst[e] = w
                count[e] = 0
                for i in range(M.shape[1]):
                    code[e, i] = 0.0
                out_next[e] = out_head[v]
                out_head[v] = e
                state[N_EDGES] = e + 1
            count[e] += 1
            inv = 1.0 / count[e]
            for i in range(M.shape[1]):
                code[e, i] += (M[t, i] - code[e, i]) * inv
        state[PREV] = w
        winners[t] = w
    return X.shape[0]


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


@nb.njit(cache=True)
def index_nearest(x, index):
    """Nearest node of a GridIndex to x: (index, squared distance), exact."""
    return grid_nearest(x, index.nodes, index.cell_head, index.node_next, index.lo, index.cell, index.shape,
                        index.strides, np.inf)


class TGNG:
    """A Time Growing Neural Gas over a box-bounded space.

    Parameters
    ----------
    dim : int
        Dimension of the inputs (3 joint angles, or 2 for a location).
    theta : float
        Node-creation threshold (distance).
    eps : float
        Winner adaptation rate in [0, 1].
    bounds : array (dim, 2)
        Box every input lies in (joint limits, or the workspace).
    motor_dim : int
        Size of the motor codes edges carry (the number of joints).
    """

    def __init__(self, dim: int, theta: float, eps: float, bounds, motor_dim: int,
                 capacity: int = 1024) -> None:
        if not (isinstance(dim, (int, np.integer)) and dim >= 1):
            raise SurereachError(f"dim must be a positive integer, got {dim!r}")
        if not (isinstance(theta, (int, float)) and math.isfinite(theta) and theta > 0):
            raise SurereachError(f"theta must be a positive number, got {theta!r}")
        if not (isinstance(eps, (int, float)) and 0.0 <= eps <= 1.0):
            raise SurereachError(f"eps must be in [0, 1], got {eps!r}")
        b = np.array(bounds, dtype=np.float64).reshape(dim, 2)
        if not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise SurereachError(f"bounds must be finite (low, high) pairs with low < high, got {b.tolist()}")
        self.dim, self.theta, self.eps, self.motor_dim = int(dim), float(theta), float(eps), int(motor_dim)
        self.bounds = b
        span = b[:, 1] - b[:, 0]
        cell = self.theta
        # Keep the grid small: coarser cells for high dimensions or tiny thresholds.
        while np.prod(np.ceil(span / cell + 1e-9) + 1, dtype=np.float64) > MAX_GRID_CELLS:
            cell *= 1.25
        self._cell = float(cell)
        self._shape = (np.ceil(span / cell + 1e-9).astype(np.int64) + 1)
        self._lo = b[:, 0] - (self._shape * cell - span) / 2.0
        self._strides = np.ones(dim, np.int64)
        for i in range(1, dim):
            self._strides[i] = self._strides[i - 1] * self._shape[i - 1]
        self._cell_head = np.full(int(np.prod(self._shape)), -1, np.int32)
        self._state = np.array([0, 0, -1], np.int64)
        self._alloc(max(int(capacity), 16), max(int(capacity), 16) * 4)

    def _alloc(self, cap_n: int, cap_e: int) -> None:
        self._nodes = np.zeros((cap_n, self.dim))
        self._node_next = np.full(cap_n, -1, np.int32)
        self._node_cell = np.zeros(cap_n, np.int64)
        self._out_head = np.full(cap_n, -1, np.int32)
        self._src = np.zeros(cap_e, np.int32)
        self._dst = np.zeros(cap_e, np.int32)
        self._code = np.zeros((cap_e, self.motor_dim))
        self._count = np.zeros(cap_e, np.int64)
        self._out_next = np.full(cap_e, -1, np.int32)

    @staticmethod
    def _grown(a: np.ndarray, size: int, fill) -> np.ndarray:
        out = np.full((size,) + a.shape[1:], fill, a.dtype)
        out[: a.shape[0]] = a
        return out

    def _grow(self) -> None:
        n, e = self._nodes.shape[0], self._src.shape[0]
        if self.n_nodes >= n:
            n *= 2
            self._nodes = self._grown(self._nodes, n, 0.0)
            self._node_next = self._grown(self._node_next, n, -1)
            self._node_cell = self._grown(self._node_cell, n, 0)
            self._out_head = self._grown(self._out_head, n, -1)
        if self.n_edges >= e:
            e *= 2
            self._src = self._grown(self._src, e, 0)
            self._dst = self._grown(self._dst, e, 0)
            self._code = self._grown(self._code, e, 0.0)
            self._count = self._grown(self._count, e, 0)
            self._out_next = self._grown(self._out_next, e, -1)

    # -- learning ----------------------------------------------------------------------
    def partial_fit(self, X, motor=None) -> np.ndarray:
        """Learn from a sequence of inputs (T, dim) and the motor commands (T, motor_dim)
        executed to reach them; returns each input's winner node (T,)."""
        X = np.ascontiguousarray(X, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != self.dim:
            raise SurereachError(f"inputs must have shape (T, {self.dim}), got {X.shape}")
        if not np.all(np.isfinite(X)):
            raise SurereachError("inputs must be finite (found NaN or infinity)")
        if np.any(X < self.bounds[:, 0]) or np.any(X > self.bounds[:, 1]):
            raise SurereachError(f"inputs must lie within the network's bounds {self.bounds.tolist()}")
        M = (np.zeros((X.shape[0], self.motor_dim)) if motor is None
             else np.ascontiguousarray(motor, dtype=np.float64))
        if M.shape != (X.shape[0], self.motor_dim):
            raise SurereachError(f"motor commands must have shape ({X.shape[0]}, {self.motor_dim}), got {M.shape}")
        winners = np.empty(X.shape[0], np.int32)
        done = 0
        while done < X.shape[0]:
            done += tgng_fit(X[done:], M[done:], self._nodes, self._src, self._dst, self._code,
                             self._count, self._out_head, self._out_next, self._cell_head,
                             self._node_next, self._node_cell, self._state, self._lo, self._cell,
                             self._shape, self._strides, self.theta, self.eps, winners[done:])
            if done < X.shape[0]:
                self._grow()
        return winners

    def reset_succession(self) -> None:
        """Forget the previous winner, so the next input starts no edge."""
        self._state[PREV] = -1

    # -- queries -----------------------------------------------------------------------
    def grid_index(self) -> GridIndex:
        """The nodes and the nearest-node grid as kernels read them (views, no copies)."""
        return GridIndex(self._nodes[: self.n_nodes], self._cell_head, self._node_next, self._lo, self._cell,
                         self._shape, self._strides)

    def nearest(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Nearest node of each query point (..., dim): indices and distances."""
        X = np.asarray(X, dtype=np.float64)
        if X.shape[-1:] != (self.dim,):
            raise SurereachError(f"query points must have {self.dim} coordinates, got shape {X.shape}")
        if self.n_nodes == 0:
            raise SurereachError("the network has no nodes yet: learn before querying it")
        flat = np.ascontiguousarray(X.reshape(-1, self.dim))
        idx, d2 = nearest_many(flat, self._nodes[: self.n_nodes], self._cell_head, self._node_next, self._lo,
                               self._cell, self._shape, self._strides)
        return idx.reshape(X.shape[:-1]), np.sqrt(d2).reshape(X.shape[:-1])

    @property
    def n_nodes(self) -> int:
        return int(self._state[N_NODES])

    @property
    def n_edges(self) -> int:
        return int(self._state[N_EDGES])

    @property
    def nodes(self) -> np.ndarray:
        """Node positions (n_nodes, dim) (a read-only view)."""
        v = self._nodes[: self.n_nodes]
        v.flags.writeable = False
        return v

    @property
    def edges(self) -> np.ndarray:
        """Directed edges (n_edges, 2): source and target node."""
        return np.stack([self._src[: self.n_edges], self._dst[: self.n_edges]], axis=1)

    @property
    def motor_codes(self) -> np.ndarray:
        """Mean motor command executed on each edge's transition (n_edges, motor_dim)."""
        v = self._code[: self.n_edges]
        v.flags.writeable = False
        return v

    @property
    def edge_counts(self) -> np.ndarray:
        """How often each edge was traversed while learning (n_edges,)."""
        return self._count[: self.n_edges].copy()

    @property
    def edge_lengths(self) -> np.ndarray:
        """Distance between each edge's nodes (n_edges,): the distance d of Sec. 2.2."""
        e = self.edges
        return np.linalg.norm(self.nodes[e[:, 1]] - self.nodes[e[:, 0]], axis=1)

    def neighbours(self, v: int) -> np.ndarray:
        """Targets of the out-edges of node v."""
        out = []
        e = self._out_head[v]
        while e >= 0:
            out.append(self._dst[e])
            e = self._out_next[e]
        return np.array(sorted(out), dtype=np.int64)

    # -- persistence -------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        n, e = self.n_nodes, self.n_edges
        return {"nodes": self._nodes[:n].copy(), "src": self._src[:e].copy(), "dst": self._dst[:e].copy(),
                "code": self._code[:e].copy(), "count": self._count[:e].copy(),
                "prev": np.array(self._state[PREV], np.int64)}

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], dim: int, theta: float, eps: float,
                    bounds, motor_dim: int) -> "TGNG":
        nodes = np.asarray(arrays["nodes"], np.float64)
        code = np.asarray(arrays["code"], np.float64)
        if nodes.ndim != 2 or nodes.shape[1] != dim or code.ndim != 2 or code.shape[1] != motor_dim:
            raise SurereachError(f"the network's arrays are for {nodes.shape[-1]}-dimensional nodes and "
                                 f"{code.shape[-1]}-joint motor codes, but its arm has {motor_dim} joints "
                                 f"(nodes of dimension {dim}): the file mixes two arms")
        src = np.asarray(arrays["src"]).astype(np.int32)
        dst = np.asarray(arrays["dst"]).astype(np.int32)
        count = np.asarray(arrays["count"]).astype(np.int64)
        prev = int(arrays["prev"])
        n, e = nodes.shape[0], src.shape[0]
        if not (dst.shape == count.shape == (e,) and code.shape[0] == e):
            raise SurereachError("network arrays have inconsistent shapes")
        if e and (src.min() < 0 or dst.min() < 0 or max(src.max(), dst.max()) >= n or np.any(src == dst)):
            raise SurereachError("network edges refer to nodes that do not exist")
        if not (-1 <= prev < n) or not np.all(np.isfinite(nodes)) or not np.all(np.isfinite(code)):
            raise SurereachError("network arrays hold invalid values")
        if np.any(count < 1):
            raise SurereachError("network edge counts must be positive")
        net = cls(dim, theta, eps, bounds, motor_dim, capacity=max(n, 16))
        if n and (np.any(nodes < net._lo) or np.any(nodes > net._lo + net._shape * net._cell)):
            raise SurereachError("network nodes lie outside the network's bounds")
        net._alloc(max(2 * n, 16), max(2 * e, 64))
        net._nodes[:n] = nodes
        net._src[:e], net._dst[:e], net._code[:e], net._count[:e] = src, dst, code, count
        _rebuild(net._nodes, n, net._src, e, net._out_head, net._out_next, net._cell_head,
                 net._node_next, net._node_cell, net._lo, net._cell, net._shape, net._strides)
        net._state[:] = (n, e, prev)
        return net


@nb.njit(cache=True)
def _rebuild(nodes, n, src, e, out_head, out_next, cell_head, node_next, node_cell, lo, cell, shape, strides):
    for j in range(n):
        out_head[j] = -1
        _grid_push(j, _cell_of(nodes[j], lo, cell, shape, strides), cell_head, node_next, node_cell)
    for k in range(e):
        out_next[k] = out_head[src[k]]
        out_head[src[k]] = k
