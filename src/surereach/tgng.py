"""Time Growing Neural Gas (TGNG; Butz, Reif & Herbort 2010), used for every space (Sec. 2.1).

For each input x: find the nearest node; if it is farther than theta, insert a node
at x, else move the winner toward x by epsilon. The previous winner is connected to
the current one (temporal succession); the edge stores the running mean of the motor
command executed when the transition happened and how often it happened. The edge's
distance is the distance between its two nodes (`edge_lengths`), derived, not stored.

Nearest-node search is nearest.py's: its grid up to three dimensions, its box tree beyond.

Edges are directed (v -> w means the arm moved from v's region into w's); the edge
lists per node are singly linked lists through `out_head` / `out_next`.
"""

from __future__ import annotations

import copy
import math
from typing import NamedTuple

import numba as nb
import numpy as np

from .errors import SurereachError
from .nearest import (LEAF_SIZE, MAX_GRID_CELLS, TREE_MIN_DIM, NodeIndex, TreeIndex, brute_k_nearest, cell_of,
                      grid_nearest, grid_push, grid_remove, grown_tree, nearest_many, new_tree, tree_build,
                      tree_insert, tree_k_nearest, tree_move, tree_nearest)
from .validation import Interval, check_int

__all__ = ["TGNG", "NetArrays", "GridArrays", "tgng_fit"]

# Indices into the int64 state vector a network's kernels share.
N_NODES, N_EDGES, PREV = 0, 1, 2


@nb.njit(cache=True)
def find_edge(v, w, dst, out_head, out_next):
    """Index of edge v -> w, or -1."""
    e = out_head[v]
    while e >= 0:
        if dst[e] == w:
            return e
        e = out_next[e]
    return -1


class NetArrays(NamedTuple):
    """A TGNG's arrays as tgng_fit reads and writes them, at their capacity (built by
    TGNG.partial_fit for each call: the capacities grow between calls)."""

    nodes: np.ndarray
    """Node positions (capacity, dim); the first state[N_NODES] are used."""
    src: np.ndarray
    """Each edge's source node (edge capacity,)."""
    dst: np.ndarray
    """Each edge's target node."""
    code: np.ndarray
    """Each edge's motor code (edge capacity, motor_dim): the mean command."""
    count: np.ndarray
    """How many commands each edge's code averages."""
    out_head: np.ndarray
    """First out-edge of each node (-1: none)."""
    out_next: np.ndarray
    """Next out-edge of the same source (-1: none)."""
    state: np.ndarray
    """int64 (3,): node count, edge count, previous winner (N_NODES, N_EDGES, PREV)."""


class GridArrays(NamedTuple):
    """A TGNG's grid of nodes as tgng_fit updates it (surereach.nearest's grid functions)."""

    cell_head: np.ndarray
    node_next: np.ndarray
    node_cell: np.ndarray
    lo: np.ndarray
    cell: float
    shape: np.ndarray
    strides: np.ndarray


@nb.njit(cache=True, nogil=True)
def tgng_fit(X, M, net, grid, tree, theta, eps, winners):
    """Learn from inputs X (T, dim) with motor commands M (T, motor_dim) into the network's
    NetArrays `net`, indexed by its GridArrays `grid` or its box tree.

    Writes each step's winner into winners and returns how many inputs were consumed:
    fewer than T when node, edge or tree capacity ran out (the caller grows and resumes).
    `tree` is the network's box tree, or None where the grid is used: Numba then compiles
    the grid's variant alone (every `tree is None` test below is decided at compile time).
    """
    nodes, src, dst, code, count = net.nodes, net.src, net.dst, net.code, net.count
    out_head, out_next, state = net.out_head, net.out_next, net.state
    cell_head, node_next, node_cell = grid.cell_head, grid.node_next, grid.node_cell
    lo, cell, shape, strides = grid.lo, grid.cell, grid.shape, grid.strides
    theta2 = theta * theta
    dim = X.shape[1]
    for t in range(X.shape[0]):
        n = state[N_NODES]
        if n >= nodes.shape[0] or state[N_EDGES] >= src.shape[0]:
            return t
        if tree is not None and tree.size[0] + 2 > tree.box.shape[0]:
            return t
        x = X[t]
        w = -1
        if n > 0:
            if tree is not None:
                w, d2 = tree_nearest(x, nodes[:n], tree, state[PREV], theta2)
            else:
                w, d2 = grid_nearest(x, nodes[:n], cell_head, node_next, lo, cell, shape, strides, theta2)
            if d2 > theta2:
                w = -1
        if w < 0:
            w = n
            for i in range(dim):
                nodes[w, i] = x[i]
            out_head[w] = -1
            if tree is not None:
                tree_insert(w, nodes, tree)
            else:
                grid_push(w, cell_of(x, lo, cell, shape, strides), cell_head, node_next, node_cell)
            state[N_NODES] = n + 1
        else:
            for i in range(dim):
                nodes[w, i] += eps * (x[i] - nodes[w, i])
            if tree is not None:
                tree_move(w, nodes, tree)
            else:
                flat = cell_of(nodes[w], lo, cell, shape, strides)
                if flat != node_cell[w]:
                    grid_remove(w, cell_head, node_next, node_cell)
                    grid_push(w, flat, cell_head, node_next, node_cell)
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


def _read_only(v: np.ndarray) -> np.ndarray:
    v.flags.writeable = False
    return v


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
        dim = check_int("dim", dim, 1)
        theta = Interval(0.0, math.inf, "neither").check("theta", theta)
        eps = Interval(0.0, 1.0).check("eps", eps)
        b = np.array(bounds, dtype=np.float64).reshape(dim, 2)
        if not np.all(np.isfinite(b)) or np.any(b[:, 0] >= b[:, 1]):
            raise SurereachError(f"bounds must be finite (low, high) pairs with low < high, got {b.tolist()}")
        self.dim, self.theta, self.eps, self.motor_dim = int(dim), float(theta), float(eps), int(motor_dim)
        self.bounds = b
        span = b[:, 1] - b[:, 0]
        cell = self.theta
        self._use_tree = self.dim >= TREE_MIN_DIM
        if self._use_tree:      # the grid is one unused cell
            cell = float(np.max(span)) * 2.0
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
        self._tree = new_tree(self.dim, self._tree_capacity(cap_n) if self._use_tree else 0, cap_n)

    @staticmethod
    def _tree_capacity(cap_n: int) -> int:
        # a split leaves about LEAF_SIZE / 2 nodes or more per leaf, two tree nodes per split:
        # some 4 tree nodes per LEAF_SIZE network nodes (a leaf keeps LEAF_SIZE coordinates, so
        # room far beyond that is memory for nothing); the tree grows when it needs more
        return max(64, 8 * cap_n // LEAF_SIZE)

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
            if self._use_tree:
                self._tree = grown_tree(self._tree, max(self._tree.box.shape[0], self._tree_capacity(n)), n)
        if self._use_tree and self._tree.size[0] + 2 > self._tree.box.shape[0]:
            self._tree = grown_tree(self._tree, 2 * self._tree.box.shape[0], n)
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
            net = NetArrays(self._nodes, self._src, self._dst, self._code, self._count, self._out_head,
                            self._out_next, self._state)
            grid = GridArrays(self._cell_head, self._node_next, self._node_cell, self._lo, self._cell, self._shape,
                              self._strides)
            done += tgng_fit(X[done:], M[done:], net, grid, self._tree if self._use_tree else None, self.theta,
                             self.eps, winners[done:])
            if done < X.shape[0]:
                self._grow()
        return winners

    def reset_succession(self) -> None:
        """Forget the previous winner, so the next input starts no edge."""
        self._state[PREV] = -1

    def copy(self) -> "TGNG":
        """An independent copy, index included (no rebuild)."""
        return copy.deepcopy(self)

    # -- queries -----------------------------------------------------------------------
    def node_index(self) -> NodeIndex | TreeIndex:
        """The nodes and their nearest-node index as kernels read them (views, no copies):
        the grid's (NodeIndex) or the box tree's (TreeIndex)."""
        if self._use_tree:
            return TreeIndex(self._nodes[: self.n_nodes], self._tree)
        return NodeIndex(self._nodes[: self.n_nodes], self._cell_head, self._node_next, self._lo, self._cell,
                         self._shape, self._strides)

    def k_nearest(self, k: int) -> np.ndarray:
        """(n_nodes, k) each node's k nearest other nodes, nearest first."""
        n = self.n_nodes
        if not 0 < k < n:
            raise SurereachError(f"k must lie in 1..{n - 1} for a network of {n} nodes, got {k}")
        nodes = np.ascontiguousarray(self._nodes[:n])
        if self._use_tree:
            return tree_k_nearest(nodes, self._tree, int(k))
        return brute_k_nearest(nodes, int(k))

    def nearest(self, X) -> tuple[np.ndarray, np.ndarray]:
        """Nearest node of each query point (..., dim): indices and distances."""
        X = np.asarray(X, dtype=np.float64)
        if X.shape[-1:] != (self.dim,):
            raise SurereachError(f"query points must have {self.dim} coordinates, got shape {X.shape}")
        if self.n_nodes == 0:
            raise SurereachError("the network has no nodes yet: learn before querying it")
        flat = np.ascontiguousarray(X.reshape(-1, self.dim))
        idx, d2 = nearest_many(flat, self.node_index())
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
        return _read_only(self._nodes[: self.n_nodes])

    @property
    def edges(self) -> np.ndarray:
        """Directed edges (n_edges, 2): source and target node."""
        return np.stack([self._src[: self.n_edges], self._dst[: self.n_edges]], axis=1)

    @property
    def motor_codes(self) -> np.ndarray:
        """Mean motor command executed on each edge's transition (n_edges, motor_dim)."""
        return _read_only(self._code[: self.n_edges])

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
            raise SurereachError("network nodes lie outside the network's bounds (its arm's joint limits or reach): "
                                 "the arrays were learned with another arm")
        net._alloc(max(2 * n, 16), max(2 * e, 64))
        net._nodes[:n] = nodes
        net._src[:e], net._dst[:e], net._code[:e], net._count[:e] = src, dst, code, count
        _rebuild(net._nodes, n, net._src, e, net._out_head, net._out_next, net._cell_head,
                 net._node_next, net._node_cell, net._lo, net._cell, net._shape, net._strides, net._use_tree)
        done = 0
        while net._use_tree and done < n:
            done = tree_build(net._nodes, done, n, net._tree)
            if done < n:
                net._tree = grown_tree(net._tree, 2 * net._tree.box.shape[0], net._nodes.shape[0])
        net._state[:] = (n, e, prev)
        return net


@nb.njit(cache=True)
def _rebuild(nodes, n, src, e, out_head, out_next, cell_head, node_next, node_cell, lo, cell, shape, strides,
             use_tree):
    for j in range(n):
        out_head[j] = -1
        if not use_tree:
            grid_push(j, cell_of(nodes[j], lo, cell, shape, strides), cell_head, node_next, node_cell)
    for k in range(e):
        out_next[k] = out_head[src[k]]
        out_head[src[k]] = k
