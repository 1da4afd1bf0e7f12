"""Hebbian inverse kinematic mapping from a location space to posture space (Eqs. 3, 4).

Eq. 4, the activity trace: a_n <- (1 - lambda) a_n + lambda a_new_n, a_new_n = 1 for
the current winner and 0 elsewhere. Eq. 3, the Hebbian feedback (outstar) rule:
dw[p, l] = alpha_p * a_p * (a_l - w[p, l]) for every posture node p in the trace and
every location node l, so w[p, .] tracks how often each location is active while p's
trace is: w stays in [0, 1], and a posture node's weights sum to at most 1.

Our readings where the paper is silent (all parameters of LearningParams):
- a_l: 1 for the location winner, 0 elsewhere (`location_activity="winner"`), or an
  Eq. 4 trace of location winners (`"trace"`).
- the "decelerating learning rate .99": alpha_p = alpha * 0.99**n_p per posture node,
  n_p the trace activity the node has accumulated (`decay_count="trace"`) or its
  number of updates (`"updates"`).
- a node leaves the trace when its activity falls below `trace_cutoff`.
- beyond the paper, for a body that changes (`alpha_recovery`): where the posture
  winner p's weights fail to predict the active location node, n_p restarts from 0 and
  that update's rate is at least alpha_recovery * a_p, so what the row held gives way.
- sparsity: a weight decayed below `weight_floor` is dropped; each posture node keeps at
  most `max_weights` weights per location space (the weakest is replaced).
"""

from __future__ import annotations

from typing import NamedTuple

import numba as nb
import numpy as np

from .errors import SurereachError

__all__ = ["ActivityTrace", "HebbianMapping", "Activity", "WeightPool", "HebbianRule", "hebbian_run"]


@nb.njit(cache=True, nogil=True)
def trace_run(winners, lam, cutoff, idx, val, n_active, out_idx, out_val, out_n):
    """Eq. 4 for a sequence of winners; the active set (idx, val, n_active[0]) is updated
    in place and its state after each step written to out_idx/out_val/out_n."""
    for t in range(winners.shape[0]):
        w = winners[t]
        m = n_active[0]
        found = False
        k2 = 0
        for k in range(m):
            a = (1.0 - lam) * val[k]
            if idx[k] == w:
                a += lam
                found = True
            if a >= cutoff or idx[k] == w:
                idx[k2] = idx[k]
                val[k2] = a
                k2 += 1
        if not found:
            idx[k2] = w
            val[k2] = lam
            k2 += 1
        n_active[0] = k2
        for k in range(k2):
            out_idx[t, k] = idx[k]
            out_val[t, k] = val[k]
        out_n[t] = k2


@nb.njit(cache=True, nogil=True, inline="always")
def _row_holds(pool_l, b, m, loc_idx, loc_n):
    """Whether slots b .. b + m - 1 hold a weight for any of the loc_n active location nodes."""
    for j in range(loc_n):
        for s in range(b, b + m):
            if pool_l[s] == loc_idx[j]:
                return True
    return False


class Activity(NamedTuple):
    """A sequence of steps' sparse activities, as ActivityTrace.run returns them."""

    idx: np.ndarray
    """(T, k) int64: the active nodes of each step (the first n[t])."""
    val: np.ndarray
    """(T, k): their activities."""
    n: np.ndarray
    """(T,) int64: how many nodes are active."""


class WeightPool(NamedTuple):
    """The sparse weights of a HebbianMapping as hebbian_run reads and writes them: posture
    node p's weights are slots start[p] .. start[p] + n_used[p] - 1 of the pool (pool_l:
    location node, pool_w: weight), with room for cap[p]; top[0] is the pool's first free slot."""

    start: np.ndarray
    cap: np.ndarray
    n_used: np.ndarray
    pool_l: np.ndarray
    pool_w: np.ndarray
    top: np.ndarray
    decay_n: np.ndarray
    """n of each posture node's learning rate alpha * decay**n (Eq. 3, footnote 1)."""


class HebbianRule(NamedTuple):
    """The parameters of Eq. 3 as hebbian_run reads them (LearningParams)."""

    alpha: float
    decay: float
    """alpha_decay."""
    count_trace: bool
    """decay_count == "trace": n grows by the trace activity, else by 1 per update."""
    floor: float
    """weight_floor."""
    max_weights: int
    recovery: float
    """alpha_recovery."""


@nb.njit(cache=True, nogil=True)
def hebbian_run(tr, loc, pool, rule, resume, winners):
    """Eq. 3 for a sequence of steps: posture trace `tr` against location activity `loc`
    (Activity), into the WeightPool under the HebbianRule.

    A row that may outgrow its room moves to the pool's end (top[0]) with twice the room, up
    to max_weights. Returns the steps applied: fewer than given when the pool is full, with
    the trace entries of the unfinished step already applied in resume[0] (the caller makes
    room and resumes there; each posture node's row changes alone, so this equals one run).
    recovery: where the step's posture winner (winners[t]) holds no weight for any active
    location node (its mapping failed to predict the location), its decay_n restarts from 0
    and this update's rate is at least recovery * a_p (0: off).
    """
    tr_idx, tr_val, tr_n = tr.idx, tr.val, tr.n
    loc_idx, loc_val, loc_n = loc.idx, loc.val, loc.n
    start, cap, n_used, pool_l, pool_w = pool.start, pool.cap, pool.n_used, pool.pool_l, pool.pool_w
    top, decay_n = pool.top, pool.decay_n
    alpha, decay, count_trace, floor = rule.alpha, rule.decay, rule.count_trace, rule.floor
    max_weights, recovery = rule.max_weights, rule.recovery
    k0 = resume[0]
    for t in range(tr_n.shape[0]):
        for k in range(k0, tr_n[t]):
            p = tr_idx[t, k]
            m = n_used[p]
            need = min(m + loc_n[t], max_weights)
            if need > cap[p]:
                new = min(max(need, 2 * cap[p], 4), max_weights)
                b = top[0]
                if b + new > pool_l.shape[0]:
                    resume[0] = k
                    return t
                for s in range(m):
                    pool_l[b + s] = pool_l[start[p] + s]
                    pool_w[b + s] = pool_w[start[p] + s]
                start[p] = b
                cap[p] = new
                top[0] = b + new
            a = tr_val[t, k]
            b = start[p]
            g = alpha * decay ** decay_n[p] * a
            if recovery > 0.0 and p == winners[t] and not _row_holds(pool_l, b, m, loc_idx[t], loc_n[t]):
                decay_n[p] = 0.0
                g = max(alpha, recovery) * a
            for s in range(b, b + m):
                target = 0.0
                for j in range(loc_n[t]):
                    if loc_idx[t, j] == pool_l[s]:
                        target = loc_val[t, j]
                        break
                pool_w[s] += g * (target - pool_w[s])
            for j in range(loc_n[t]):
                l = loc_idx[t, j]
                present = False
                for s in range(b, b + m):
                    if pool_l[s] == l:
                        present = True
                        break
                if present:
                    continue
                wv = g * loc_val[t, j]
                if m < max_weights:
                    pool_l[b + m] = l
                    pool_w[b + m] = wv
                    m += 1
                else:
                    smin = b
                    for s in range(b + 1, b + m):
                        if pool_w[s] < pool_w[smin]:
                            smin = s
                    if wv > pool_w[smin]:
                        pool_l[smin] = l
                        pool_w[smin] = wv
            s = b
            while s < b + m:
                if pool_w[s] < floor:
                    m -= 1
                    pool_l[s] = pool_l[b + m]
                    pool_w[s] = pool_w[b + m]
                    pool_l[b + m] = -1
                    pool_w[b + m] = 0.0
                else:
                    s += 1
            n_used[p] = m
            decay_n[p] += a if count_trace else 1.0
        k0 = 0
    resume[0] = 0
    return tr_n.shape[0]


class ActivityTrace:
    """The Eq. 4 trace of a network's winners, kept sparse (nodes above the cutoff)."""

    def __init__(self, lam: float, cutoff: float, length: int) -> None:
        self.lam, self.cutoff = float(lam), float(cutoff)
        self.idx = np.zeros(length, np.int64)
        self.val = np.zeros(length)
        self.n_active = np.zeros(1, np.int64)

    def run(self, winners: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The trace after each winner: node indices (T, length), activities, counts (T,)."""
        T, L = winners.shape[0], self.idx.shape[0]
        out_idx = np.zeros((T, L), np.int64)
        out_val = np.zeros((T, L))
        out_n = np.zeros(T, np.int64)
        trace_run(winners.astype(np.int64), self.lam, self.cutoff, self.idx, self.val,
                  self.n_active, out_idx, out_val, out_n)
        return out_idx, out_val, out_n

    def reset(self) -> None:
        """Forget every activity (a new sequence begins)."""
        self.n_active[0] = 0

    def state(self) -> dict[str, np.ndarray]:
        n = int(self.n_active[0])
        return {"idx": self.idx[:n].copy(), "val": self.val[:n].copy()}

    def set_state(self, state: dict[str, np.ndarray]) -> None:
        idx, val = np.asarray(state["idx"], np.int64), np.asarray(state["val"], np.float64)
        if idx.shape != val.shape or idx.size > self.idx.size or np.any(val < 0) or np.any(val > 1):
            raise SurereachError("the saved activity trace is invalid")
        self.idx[: idx.size], self.val[: idx.size], self.n_active[0] = idx, val, idx.size


class HebbianMapping:
    """Sparse weights w[p, l] in [0, 1] from one location space to posture space.

    Stored per posture node: up to `max_weights` (location node, weight) slots, in one pool
    where each node has only the room its weights have needed (see hebbian_run); saved as
    compressed sparse rows.
    """

    def __init__(self, alpha: float, alpha_decay: float, decay_count: str, weight_floor: float,
                 max_weights: int, capacity: int = 1024, recovery: float = 0.0) -> None:
        self.alpha, self.alpha_decay, self.recovery = float(alpha), float(alpha_decay), float(recovery)
        self.count_trace = decay_count == "trace"
        self.weight_floor, self.max_weights = float(weight_floor), int(max_weights)
        self.start = np.zeros(capacity, np.int64)
        self.cap = np.zeros(capacity, np.int32)
        self.n_used = np.zeros(capacity, np.int32)
        self.decay_n = np.zeros(capacity)
        self.pool_l = np.full(4 * capacity, -1, np.int32)
        self.pool_w = np.zeros(4 * capacity)
        self.top = np.zeros(1, np.int64)
        self.n_posture = 0
        self._csc = None

    def ensure_rows(self, n_posture: int) -> None:
        """Make room for n_posture posture nodes."""
        cap = self.n_used.shape[0]
        if n_posture > cap:
            new = max(n_posture, 2 * cap)
            grow = lambda a: np.concatenate([a, np.zeros(new - cap, a.dtype)])
            self.start, self.cap = grow(self.start), grow(self.cap)
            self.n_used, self.decay_n = grow(self.n_used), grow(self.decay_n)
        self.n_posture = max(self.n_posture, n_posture)

    def _compact(self, room: int) -> None:
        """A new pool holding every row with its room, side by side, and `room` to spare."""
        n = self.n_posture
        cap = self.cap[:n].astype(np.int64)
        start = np.concatenate([[0], np.cumsum(cap)])
        size = int(start[-1]) + max(int(room), int(start[-1]))
        src, dst = self._slots(self.start[:n]), self._slots(start[:-1])
        pool_l, pool_w = np.full(size, -1, np.int32), np.zeros(size)
        pool_l[dst], pool_w[dst] = self.pool_l[src], self.pool_w[src]
        self.pool_l, self.pool_w = pool_l, pool_w
        self.start[:n] = start[:-1]
        self.top[0] = start[-1]

    def _slots(self, starts: np.ndarray) -> np.ndarray:
        """Pool positions of every used slot, row by row, for rows starting at `starts`."""
        n = starts.shape[0]
        used = self.n_used[:n].astype(np.int64)
        first = np.repeat(np.cumsum(used) - used, used)
        return np.repeat(starts, used) + (np.arange(int(used.sum())) - first)

    def update(self, trace: tuple[np.ndarray, np.ndarray, np.ndarray],
               location: tuple[np.ndarray, np.ndarray, np.ndarray], winners: np.ndarray | None = None) -> None:
        """Apply Eq. 3 for each step: posture trace (idx, val, n) against location
        activity (idx, val, n), both as returned by ActivityTrace.run; winners: each step's
        posture winner (needed when recovery > 0)."""
        (tr_idx, tr_val, tr_n), (loc_idx, loc_val, loc_n) = trace, location
        if winners is None:
            if self.recovery > 0:
                raise SurereachError("a mapping with recovery > 0 needs each step's posture winner")
            winners = np.full(tr_n.shape[0], -1, np.int64)
        winners = np.ascontiguousarray(winners, np.int64)
        done, T = 0, tr_n.shape[0]
        resume = np.zeros(1, np.int64)
        rule = HebbianRule(self.alpha, self.alpha_decay, self.count_trace, self.weight_floor, self.max_weights,
                           self.recovery)
        while done < T:
            pool = WeightPool(self.start, self.cap, self.n_used, self.pool_l, self.pool_w, self.top, self.decay_n)
            done += hebbian_run(Activity(tr_idx[done:], tr_val[done:], tr_n[done:]),
                                Activity(loc_idx[done:], loc_val[done:], loc_n[done:]), pool, rule, resume,
                                winners[done:])
            if done < T:
                self._compact(room=64 * self.max_weights)
        self._csc = None

    # -- queries -----------------------------------------------------------------------
    @property
    def nnz(self) -> int:
        return int(self.n_used[: self.n_posture].sum())

    def rows(self, n_posture: int | None = None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Every weight as (posture node, location node, weight), row by row in slot order."""
        n = self.n_posture if n_posture is None else n_posture
        at = self._slots(self.start[:n])
        p = np.repeat(np.arange(n), self.n_used[:n])
        return p, self.pool_l[at].astype(np.int64), self.pool_w[at]

    def by_location(self, n_location: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The weights column by column (CSC): for location l, posture nodes
        p_idx[indptr[l]:indptr[l + 1]] with weights w[...], strongest first."""
        if self._csc is None or self._csc[0].size != n_location + 1:
            p, l, w = self.rows()
            order = np.lexsort((p, -w, l))
            indptr = np.zeros(n_location + 1, np.int64)
            np.cumsum(np.bincount(l, minlength=n_location), out=indptr[1:])
            self._csc = (indptr, p[order].astype(np.int64), w[order])
        return self._csc

    def strongest(self, n_posture: int) -> tuple[np.ndarray, np.ndarray]:
        """Each posture node's strongest location node (n_posture,) and whether the node
        has any weight (where it has none, the location index is 0); ties: the first slot."""
        p, l, w = self.rows(n_posture)
        best = np.zeros(n_posture, np.int64)
        has = self.n_used[:n_posture] > 0
        if p.size:
            order = np.lexsort((np.arange(p.size), -w, p))      # per row: strongest, then first slot
            first = order[np.concatenate([[True], p[order][1:] != p[order][:-1]])]
            best[p[first]] = l[first]
        return best, has

    def weighted_mean(self, X: np.ndarray, n_posture: int) -> np.ndarray:
        """For each posture node, the weight-averaged row of X (n_location, k) over the
        location nodes it keeps a weight for; NaN for a node without weights."""
        # summed over max_weights slots per node, as the fixed-width storage of format 2 did,
        # so that every number derived from these means stays the same bit for bit
        p, l, w = self.rows(n_posture)
        k = np.arange(p.size) - np.repeat(np.cumsum(self.n_used[:n_posture]) - self.n_used[:n_posture],
                                          self.n_used[:n_posture])
        slot_w = np.zeros((n_posture, self.max_weights))
        slot_l = np.zeros((n_posture, self.max_weights), np.int64)
        slot_w[p, k], slot_l[p, k] = w, l
        with np.errstate(invalid="ignore", divide="ignore"):
            return (slot_w[:, :, None] * X[slot_l]).sum(axis=1) / slot_w.sum(axis=1)[:, None]

    def dense(self, n_location: int) -> np.ndarray:
        """The full weight matrix (n_posture, n_location); for small models and tests."""
        W = np.zeros((self.n_posture, n_location))
        p, l, w = self.rows()
        W[p, l] = w
        return W

    # -- persistence -------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        """Compressed sparse rows: posture node p's weights are loc / w[indptr[p]:indptr[p + 1]]."""
        n = self.n_posture
        _, l, w = self.rows()
        indptr = np.concatenate([[0], np.cumsum(self.n_used[:n], dtype=np.int64)])
        return {"indptr": indptr, "loc": l.astype(np.int32), "w": w, "decay_n": self.decay_n[:n].copy()}

    def set_arrays(self, arrays: dict[str, np.ndarray], n_location: int) -> None:
        """Load to_arrays' rows, or the fixed-width slots of format versions 1 and 2
        (slot_l, slot_w: (n, max_weights), n_used)."""
        if "slot_l" in arrays:
            slot_l = np.asarray(arrays["slot_l"]).astype(np.int32)
            slot_w = np.asarray(arrays["slot_w"], np.float64)
            n_used = np.asarray(arrays["n_used"]).astype(np.int32)
            n = n_used.shape[0]
            if slot_l.shape != (n, self.max_weights) or slot_w.shape != slot_l.shape:
                raise SurereachError("mapping arrays have inconsistent shapes")
            if np.any(n_used < 0) or np.any(n_used > self.max_weights):
                raise SurereachError("mapping arrays hold invalid slot counts")
            used = np.arange(self.max_weights)[None, :] < n_used[:, None]
            loc, w = slot_l[used], slot_w[used]
            indptr = np.concatenate([[0], np.cumsum(n_used, dtype=np.int64)])
        else:
            indptr = np.asarray(arrays["indptr"]).astype(np.int64)
            loc = np.asarray(arrays["loc"]).astype(np.int32)
            w = np.asarray(arrays["w"], np.float64)
            if indptr.ndim != 1 or indptr.size < 1 or loc.shape != w.shape or loc.ndim != 1:
                raise SurereachError("mapping arrays have inconsistent shapes")
            n_used = np.diff(indptr)
            if indptr[0] != 0 or indptr[-1] != loc.size or np.any(n_used < 0) or np.any(n_used > self.max_weights):
                raise SurereachError("mapping arrays hold invalid slot counts")
            n, n_used = indptr.size - 1, n_used.astype(np.int32)
        decay_n = np.asarray(arrays["decay_n"], np.float64)
        if decay_n.shape != (n,):
            raise SurereachError("mapping arrays have inconsistent shapes")
        if np.any((loc < 0) | (loc >= n_location)):
            raise SurereachError("mapping weights refer to location nodes that do not exist")
        if not np.all(np.isfinite(w)) or np.any(w < 0) or np.any(w > 1) or not np.all(np.isfinite(decay_n)):
            raise SurereachError("mapping weights must lie in [0, 1]")
        self.ensure_rows(n)
        self.n_posture = n
        self.n_used[:n], self.decay_n[:n] = n_used, decay_n
        self.cap[:n] = n_used       # rows grow again as learning needs
        start = np.concatenate([[0], np.cumsum(self.cap[:n], dtype=np.int64)])
        self.start[:n] = start[:-1]
        size = int(start[-1]) + 64 * self.max_weights
        self.pool_l, self.pool_w = np.full(size, -1, np.int32), np.zeros(size)
        at = self._slots(self.start[:n])
        self.pool_l[at], self.pool_w[at] = loc, w
        self.top[0] = start[-1]
        self._csc = None
