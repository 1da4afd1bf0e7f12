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
- sparsity: a weight decayed below `weight_floor` is dropped; each posture node keeps at
  most `max_weights` weights per location space (the weakest is replaced).
"""

from __future__ import annotations

import numba as nb
import numpy as np

from .errors import SurereachError

__all__ = ["ActivityTrace", "HebbianMapping"]


@nb.njit(cache=True)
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


@nb.njit(cache=True)
def hebbian_run(tr_idx, tr_val, tr_n, loc_idx, loc_val, loc_n, slot_l, slot_w, n_used,
                decay_n, alpha, decay, count_trace, floor):
    """Eq. 3 for a sequence of steps: posture trace (tr_*) against location activity (loc_*)."""
    K = slot_l.shape[1]
    for t in range(tr_n.shape[0]):
        for k in range(tr_n[t]):
            p = tr_idx[t, k]
            a = tr_val[t, k]
            g = alpha * decay ** decay_n[p] * a
            m = n_used[p]
            for s in range(m):
                target = 0.0
                for j in range(loc_n[t]):
                    if loc_idx[t, j] == slot_l[p, s]:
                        target = loc_val[t, j]
                        break
                slot_w[p, s] += g * (target - slot_w[p, s])
            for j in range(loc_n[t]):
                l = loc_idx[t, j]
                present = False
                for s in range(m):
                    if slot_l[p, s] == l:
                        present = True
                        break
                if present:
                    continue
                wv = g * loc_val[t, j]
                if m < K:
                    slot_l[p, m] = l
                    slot_w[p, m] = wv
                    m += 1
                else:
                    smin = 0
                    for s in range(1, m):
                        if slot_w[p, s] < slot_w[p, smin]:
                            smin = s
                    if wv > slot_w[p, smin]:
                        slot_l[p, smin] = l
                        slot_w[p, smin] = wv
            s = 0
            while s < m:
                if slot_w[p, s] < floor:
                    m -= 1
                    slot_l[p, s] = slot_l[p, m]
                    slot_w[p, s] = slot_w[p, m]
                    slot_l[p, m] = -1
                    slot_w[p, m] = 0.0
                else:
                    s += 1
            n_used[p] = m
            decay_n[p] += a if count_trace else 1.0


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

    Stored per posture node: up to `max_weights` (location node, weight) slots.
    """

    def __init__(self, alpha: float, alpha_decay: float, decay_count: str, weight_floor: float,
                 max_weights: int, capacity: int = 1024) -> None:
        self.alpha, self.alpha_decay = float(alpha), float(alpha_decay)
        self.count_trace = decay_count == "trace"
        self.weight_floor, self.max_weights = float(weight_floor), int(max_weights)
        self.slot_l = np.full((capacity, self.max_weights), -1, np.int32)
        self.slot_w = np.zeros((capacity, self.max_weights))
        self.n_used = np.zeros(capacity, np.int32)
        self.decay_n = np.zeros(capacity)
        self.n_posture = 0
        self._csc = None

    def ensure_rows(self, n_posture: int) -> None:
        """Make room for n_posture posture nodes."""
        cap = self.slot_l.shape[0]
        if n_posture > cap:
            new = max(n_posture, 2 * cap)
            grow = lambda a, fill: np.concatenate([a, np.full((new - cap,) + a.shape[1:], fill, a.dtype)])
            self.slot_l, self.slot_w = grow(self.slot_l, -1), grow(self.slot_w, 0.0)
            self.n_used, self.decay_n = grow(self.n_used, 0), grow(self.decay_n, 0.0)
        self.n_posture = max(self.n_posture, n_posture)

    def update(self, trace: tuple[np.ndarray, np.ndarray, np.ndarray],
               location: tuple[np.ndarray, np.ndarray, np.ndarray]) -> None:
        """Apply Eq. 3 for each step: posture trace (idx, val, n) against location
        activity (idx, val, n), both as returned by ActivityTrace.run."""
        hebbian_run(*trace, *location, self.slot_l, self.slot_w, self.n_used, self.decay_n,
                    self.alpha, self.alpha_decay, self.count_trace, self.weight_floor)
        self._csc = None

    # -- queries -----------------------------------------------------------------------
    @property
    def nnz(self) -> int:
        return int(self.n_used[: self.n_posture].sum())

    def by_location(self, n_location: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The weights column by column (CSC): for location l, posture nodes
        p_idx[indptr[l]:indptr[l + 1]] with weights w[...], strongest first."""
        if self._csc is None or self._csc[0].size != n_location + 1:
            n = self.n_posture
            used = np.arange(self.max_weights)[None, :] < self.n_used[:n, None]
            p = np.broadcast_to(np.arange(n)[:, None], used.shape)[used]
            l = self.slot_l[:n][used].astype(np.int64)
            w = self.slot_w[:n][used]
            order = np.lexsort((p, -w, l))
            indptr = np.zeros(n_location + 1, np.int64)
            np.cumsum(np.bincount(l, minlength=n_location), out=indptr[1:])
            self._csc = (indptr, p[order].astype(np.int64), w[order])
        return self._csc

    def strongest(self, n_posture: int) -> tuple[np.ndarray, np.ndarray]:
        """Each posture node's strongest location node (n_posture,) and whether the node
        has any weight (where it has none, the location index is 0)."""
        used = np.arange(self.max_weights)[None, :] < self.n_used[:n_posture, None]
        k = np.argmax(np.where(used, self.slot_w[:n_posture], -1.0), axis=1)
        l = self.slot_l[:n_posture][np.arange(n_posture), k]
        return np.maximum(l, 0), self.n_used[:n_posture] > 0

    def weighted_mean(self, X: np.ndarray, n_posture: int) -> np.ndarray:
        """For each posture node, the weight-averaged row of X (n_location, k) over the
        location nodes it keeps a weight for; NaN for a node without weights."""
        used = np.arange(self.max_weights)[None, :] < self.n_used[:n_posture, None]
        w = np.where(used, self.slot_w[:n_posture], 0.0)
        rows = X[np.maximum(self.slot_l[:n_posture], 0)]
        with np.errstate(invalid="ignore", divide="ignore"):
            return (w[:, :, None] * rows).sum(axis=1) / w.sum(axis=1)[:, None]

    def dense(self, n_location: int) -> np.ndarray:
        """The full weight matrix (n_posture, n_location); for small models and tests."""
        W = np.zeros((self.n_posture, n_location))
        for p in range(self.n_posture):
            m = self.n_used[p]
            W[p, self.slot_l[p, :m]] = self.slot_w[p, :m]
        return W

    # -- persistence -------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        n = self.n_posture
        return {"slot_l": self.slot_l[:n].copy(), "slot_w": self.slot_w[:n].copy(),
                "n_used": self.n_used[:n].copy(), "decay_n": self.decay_n[:n].copy()}

    def set_arrays(self, arrays: dict[str, np.ndarray], n_location: int) -> None:
        slot_l = np.asarray(arrays["slot_l"]).astype(np.int32)
        slot_w = np.asarray(arrays["slot_w"], np.float64)
        n_used = np.asarray(arrays["n_used"]).astype(np.int32)
        decay_n = np.asarray(arrays["decay_n"], np.float64)
        n = n_used.shape[0]
        if slot_l.shape != (n, self.max_weights) or slot_w.shape != slot_l.shape or decay_n.shape != (n,):
            raise SurereachError("mapping arrays have inconsistent shapes")
        used = np.arange(self.max_weights)[None, :] < n_used[:, None]
        if np.any(n_used < 0) or np.any(n_used > self.max_weights):
            raise SurereachError("mapping arrays hold invalid slot counts")
        if np.any((slot_l[used] < 0) | (slot_l[used] >= n_location)):
            raise SurereachError("mapping weights refer to location nodes that do not exist")
        w = slot_w[used]
        if not np.all(np.isfinite(w)) or np.any(w < 0) or np.any(w > 1) or not np.all(np.isfinite(decay_n)):
            raise SurereachError("mapping weights must lie in [0, 1]")
        self.ensure_rows(n)
        self.slot_l[:n], self.slot_w[:n], self.n_used[:n], self.decay_n[:n] = slot_l, slot_w, n_used, decay_n
        self._csc = None
