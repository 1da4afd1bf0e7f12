"""The learned forward model: posture -> elbow, wrist and hand locations, and its derivative.

The paper closes with "forward kinematic mappings can also be learned along similar
lines, allowing the anticipation of action consequences". Ours is learned from the same
babbling experience as the rest of the body model: every posture node keeps running
statistics of the samples it won (count, means of the posture and of the arm's points,
co-moments; Welford-style, so chunking changes nothing) and from them a local linear
model of the arm's points,

    x(q) = mean_x + J (q - mean_q).

The slopes J (SLOPES) come either from the least-squares fit of the node's samples,
J = C_xq (C_qq + ridge)^-1, which assumes nothing about the body, or ("hinge", the
default) from the learned mean points read as a chain of hinges: joint j turns every
point after it about point j - 1, so column j of a point's J is that point's offset from
point j - 1 turned by 90 degrees. The hinge slopes assume what the arm is (a planar chain
of revolute joints, each angle relative to the previous segment) but nothing of its
measures: where the joints are, is learned. They need only means, which a few samples
give well, where a fit needs many samples per node: at 7 joints after 500,000 steps a
node has about 5 samples, and the fitted slopes are off by 90% (median relative error
against the true Jacobian; hinge slopes 2% at the node's mean posture). It also keeps what the babbling showed of the motor system: the range each
joint was seen in and the largest command each joint executed, so a controller that
reads only learned data can respect joint limits and step sizes without being told
them. Predictions for a posture use its nearest posture node's model.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba as nb
import numpy as np

from .dls import cholesky_solve
from .errors import SurereachError
from .geometry import planar, wrap_angle, wrap_angles
from .validation import Options

__all__ = ["ForwardModel", "LocalModels", "forward_update", "local_predict", "hinge_jacobians", "pooled_moments",
           "near_moments", "RIDGE", "SLOPES", "NEAR_NODES"]

RIDGE = 1e-4
"""Ridge per sample on C_qq (rad^2): directions a node's samples barely span get a
Jacobian shrunk toward zero instead of a noisy one."""
SLOPES = ("hinge", "fit", "pooled", "near")
"""Where the local models' slopes J come from: "hinge", the learned mean points of the node
read as a chain of hinges (joint j turns the points after it about point j - 1, the
first about the origin of hand space, the shoulder; planar chains only); "fit", the
least-squares fit of the node's samples, which assumes nothing about the body but needs
many samples per node (about 5 per node at 7 planar joints after 500,000 steps: too few
for 14 slopes); "pooled", the same fit of the samples of the node and its posture-graph
neighbours together (about ten times the samples, over a region a few theta_P wide;
assumes nothing about the body either); "near", the same fit over the node's NEAR_NODES
nearest posture nodes (in posture space, whatever the graph's edges: a sparse graph of many
joints links a node to one or two others)."""
NEAR_NODES = 30
"""The nodes a "near" fit pools besides the node itself."""


def hinge_jacobians(mean_x: np.ndarray, hand_only: bool = False) -> np.ndarray:
    """(n, 2P, nj) the derivative of every arm point for a chain of hinges at the mean
    points: joint j turns every point from j on about point j - 1 (the base, the origin, for j = 0).
    hand_only: the hand's rows alone, (n, 2, nj)."""
    n, m = mean_x.shape
    P = m // 2
    pts = mean_x.reshape(n, P, 2)
    pivots = np.concatenate([np.zeros((n, 1, 2)), pts[:, :-1]], axis=1)
    if hand_only:
        r = pts[:, -1:, :] - pivots                                # (n, joint, 2): every joint moves the hand
        return np.ascontiguousarray(np.stack([-r[..., 1], r[..., 0]], axis=1))
    r = pts[:, :, None, :] - pivots[:, None, :, :]               # (n, point, joint, 2)
    below = np.tril(np.ones((P, P), bool))[None, :, :, None]      # joint j moves points k >= j
    r = np.where(below, r, 0.0)
    jac = np.empty((n, P, 2, P))
    jac[:, :, 0, :] = -r[..., 1]
    jac[:, :, 1, :] = r[..., 0]
    return np.ascontiguousarray(jac.reshape(n, m, P))


@nb.njit(cache=True, nogil=True)
def forward_update(winners, postures, points, commands, count, mean_q, c_qq, mean_x, c_xq, q_lo, q_hi, step):
    """Add each step's (posture, points) to its winner's statistics, in place.

    winners (T,), postures (T, nj), points (T, P * 2) flattened x, y per point,
    commands (T, nj): the executed commands (for the largest step per joint).
    """
    nj = postures.shape[1]
    m = points.shape[1]
    dq = np.empty(nj)
    for t in range(winners.shape[0]):
        w = winners[t]
        count[w] += 1.0
        inv = 1.0 / count[w]
        for i in range(nj):
            q = postures[t, i]
            dq[i] = q - mean_q[w, i]
            mean_q[w, i] += dq[i] * inv
            q_lo[i] = min(q_lo[i], q)
            q_hi[i] = max(q_hi[i], q)
            step[i] = max(step[i], abs(commands[t, i]))
        # co-moments: old deviation of q times new deviation (Welford's update)
        for i in range(nj):
            ri = postures[t, i] - mean_q[w, i]
            for j in range(nj):
                c_qq[w, i, j] += dq[j] * ri
        for r in range(m):
            dx = points[t, r] - mean_x[w, r]
            mean_x[w, r] += dx * inv
            for j in range(nj):
                c_xq[w, r, j] += dq[j] * (points[t, r] - mean_x[w, r])


@nb.njit(cache=True, nogil=True)
def ridge_slopes(c_qq, c_xq, ridge):
    """Each node's least-squares slopes J = C_xq (C_qq + ridge I)^-1, shape (n, m, nj).

    Solved here by Cholesky factorisation, in a fixed order of operations, rather than by
    LAPACK: OpenBLAS picks its kernels by CPU, so its solutions differ in the last bits
    from one machine to the next."""
    n, m, nj = c_xq.shape
    jac = np.empty((n, m, nj))
    L = np.empty((nj, nj))
    y = np.empty(nj)
    for c in range(n):
        for i in range(nj):                     # A = L L^T, A = C_qq + ridge I (symmetric positive definite)
            for j in range(i + 1):
                v = c_qq[c, i, j] + (ridge[c] if i == j else 0.0)
                for k in range(j):
                    v -= L[i, k] * L[j, k]
                L[i, j] = math.sqrt(v) if i == j else v / L[j, j]
        for r in range(m):                      # A x = C_xq[r] (A symmetric: row r of J is x)
            cholesky_solve(L, c_xq[c, r], y, jac[c, r])
    return jac


def pooled_moments(count, mean_q, c_qq, mean_x, c_xq, pairs, continuous=None):
    """Each node's sample statistics merged with those of the nodes `pairs` (m, 2) links it to
    (both ways, each pair once, no self pairs): (count, C_qq, C_xq) of the pooled samples
    about their pooled mean, exactly as if one node had won them all (the merge of
    Welford statistics, about the node's own mean first so no large sums cancel).
    continuous: (nj,) bool, joints whose angle wraps: a neighbour across pi is taken
    where it is, the nearer way round."""
    n = count.shape[0]
    src = np.concatenate([np.arange(n), pairs[:, 0], pairs[:, 1]])
    dst = np.concatenate([np.arange(n), pairs[:, 1], pairs[:, 0]])
    w = count[dst]
    dq = mean_q[dst] - mean_q[src]                         # the neighbour's mean about the node's
    if continuous is not None and np.any(continuous):
        dq[:, continuous] = wrap_angles(dq[:, continuous])
    dx = mean_x[dst] - mean_x[src]
    tot = np.zeros(n)
    np.add.at(tot, src, w)
    sq = np.zeros_like(mean_q)
    np.add.at(sq, src, w[:, None] * dq)
    sx = np.zeros_like(mean_x)
    np.add.at(sx, src, w[:, None] * dx)
    cqq = np.zeros_like(c_qq)
    np.add.at(cqq, src, c_qq[dst] + w[:, None, None] * dq[:, :, None] * dq[:, None, :])
    cxq = np.zeros_like(c_xq)
    np.add.at(cxq, src, c_xq[dst] + w[:, None, None] * dx[:, :, None] * dq[:, None, :])
    # from about the node's own mean to about the pooled mean
    with np.errstate(invalid="ignore", divide="ignore"):
        mq = np.where(tot[:, None] > 0, sq / tot[:, None], 0.0)
        mx = np.where(tot[:, None] > 0, sx / tot[:, None], 0.0)
    cqq -= tot[:, None, None] * mq[:, :, None] * mq[:, None, :]
    cxq -= tot[:, None, None] * mx[:, :, None] * mq[:, None, :]
    return tot, cqq, cxq


@nb.njit(cache=True)
def near_moments(count, mean_q, c_qq, mean_x, c_xq, near, continuous):
    """Each node's sample statistics merged with those of the nodes in its row of `near`
    (n, k): (count, C_qq, C_xq) of the pooled samples about their pooled mean, as if one
    node had won them all (merged about the node's own mean first, so no large sums cancel;
    a wrapping joint, `continuous`, takes each neighbour the nearer way round)."""
    n, nj = mean_q.shape
    m = mean_x.shape[1]
    k = near.shape[1]
    tot = np.zeros(n)
    cqq = np.zeros((n, nj, nj))
    cxq = np.zeros((n, m, nj))
    dq = np.empty(nj)
    dx = np.empty(m)
    sq = np.empty(nj)
    sx = np.empty(m)
    for i in range(n):
        sq[:] = 0.0
        sx[:] = 0.0
        t = 0.0
        for u in range(k + 1):
            j = i if u == 0 else near[i, u - 1]
            w = count[j]
            for a in range(nj):
                d = mean_q[j, a] - mean_q[i, a]
                if continuous[a]:
                    d = wrap_angle(d)
                dq[a] = d
            for r in range(m):
                dx[r] = mean_x[j, r] - mean_x[i, r]
            t += w
            for a in range(nj):
                sq[a] += w * dq[a]
                for b in range(nj):
                    cqq[i, a, b] += c_qq[j, a, b] + w * dq[a] * dq[b]
            for r in range(m):
                sx[r] += w * dx[r]
                for b in range(nj):
                    cxq[i, r, b] += c_xq[j, r, b] + w * dx[r] * dq[b]
        tot[i] = t
        if t > 0.0:
            for a in range(nj):
                for b in range(nj):
                    cqq[i, a, b] -= sq[a] * sq[b] / t
            for r in range(m):
                for b in range(nj):
                    cxq[i, r, b] -= sx[r] * sq[b] / t
    return tot, cqq, cxq


class LocalModels(NamedTuple):
    """The forward model as kernels read it: one affine model per posture node."""

    mean_q: np.ndarray
    """(n_nodes, nj) the mean posture of each node's samples."""
    mean_x: np.ndarray
    """(n_nodes, P * 2) the mean arm points, x, y per point, base to hand."""
    jac: np.ndarray
    """(n_nodes, P * 2, nj) d points / d posture."""
    known: np.ndarray
    """(n_nodes,) bool: the node has samples."""
    q_lo: np.ndarray
    """(nj,) the lowest angle each joint was seen at."""
    q_hi: np.ndarray
    """(nj,) the highest angle each joint was seen at."""
    step: np.ndarray
    """(nj,) the largest command each joint executed (the learned step limit)."""


@nb.njit(cache=True, inline="always")
def local_predict(models, c, q, r):
    """Predicted coordinate r (x, y per point, hand last) of posture q by node c's model."""
    jac, mean_q = models.jac, models.mean_q
    v = models.mean_x[c, r]
    for j in range(q.shape[0]):
        v += jac[c, r, j] * (q[j] - mean_q[c, j])
    return v


class ForwardModel:
    """Per posture node, the running statistics of its samples' postures and arm points."""

    def __init__(self, n_joints: int, n_points: int, dim: int = 2, capacity: int = 1024) -> None:
        self.n_joints, self.n_points, self.dim = int(n_joints), int(n_points), int(dim)
        m = self.dim * self.n_points
        self.count = np.zeros(capacity)
        self.mean_q = np.zeros((capacity, n_joints))
        self.c_qq = np.zeros((capacity, n_joints, n_joints))
        self.mean_x = np.zeros((capacity, m))
        self.c_xq = np.zeros((capacity, m, n_joints))
        self.q_lo = np.full(n_joints, np.inf)
        self.q_hi = np.full(n_joints, -np.inf)
        self.step = np.zeros(n_joints)
        self.n_nodes = 0

    def ensure_rows(self, n_nodes: int) -> None:
        """Make room for n_nodes posture nodes."""
        cap = self.count.shape[0]
        if n_nodes > cap:
            new = max(n_nodes, 2 * cap)
            grow = lambda a: np.concatenate([a, np.zeros((new - cap,) + a.shape[1:])])
            self.count, self.mean_q, self.c_qq = grow(self.count), grow(self.mean_q), grow(self.c_qq)
            self.mean_x, self.c_xq = grow(self.mean_x), grow(self.c_xq)
        self.n_nodes = max(self.n_nodes, n_nodes)

    def update(self, winners: np.ndarray, postures: np.ndarray, points: np.ndarray, commands: np.ndarray) -> None:
        """Learn from babbling steps: posture winners (T,), postures (T, nj), the arm's
        points (T, P, dim), the executed commands (T, nj)."""
        self.ensure_rows(int(winners.max()) + 1 if winners.size else 0)
        flat = np.ascontiguousarray(points.reshape(points.shape[0], -1))
        forward_update(winners, postures, flat, commands, self.count, self.mean_q, self.c_qq, self.mean_x,
                       self.c_xq, self.q_lo, self.q_hi, self.step)

    @property
    def empty(self) -> bool:
        """No sample learned yet (for example a model saved before forward models existed)."""
        return not np.any(self.count[: self.n_nodes] > 0)

    def local_models(self, slopes: str = "hinge", pairs: np.ndarray | None = None,
                     continuous: np.ndarray | None = None, near: np.ndarray | None = None) -> LocalModels:
        """Each node's affine model: its mean posture and mean points, and slopes (SLOPES)
        from the mean points ("hinge"), from its statistics ("fit", ridge RIDGE per sample) or
        from its and its neighbours' ("pooled": `pairs`, the posture graph's node pairs; "near":
        `near`, (n, k) each node's nearest nodes; `continuous`, the joints whose angle wraps)."""
        slopes = Options(SLOPES).check("slopes", slopes)
        n, nj = self.n_nodes, self.n_joints
        count = self.count[:n]
        if slopes == "hinge":
            if not planar(self.dim):
                raise SurereachError("hinge slopes read the learned points as a planar chain; for an arm in 3-D "
                                     "use slopes='fit'")
            if self.n_points != nj:
                raise SurereachError(f"hinge slopes need one point per joint, this model has {self.n_points} points "
                                     f"for {nj} joints")
            jac = hinge_jacobians(self.mean_x[:n])
        elif slopes == "fit":
            jac = ridge_slopes(self.c_qq[:n], self.c_xq[:n], RIDGE * count + 1e-12)
        elif slopes == "near":
            if near is None:
                raise SurereachError("near slopes need each node's nearest nodes")
            cont = np.zeros(nj, np.bool_) if continuous is None else np.asarray(continuous, np.bool_)
            tot, cqq, cxq = near_moments(count, self.mean_q[:n], self.c_qq[:n], self.mean_x[:n], self.c_xq[:n],
                                         np.ascontiguousarray(near, np.int64), cont)
            jac = ridge_slopes(cqq, cxq, RIDGE * tot + 1e-12)
        else:
            if pairs is None:
                raise SurereachError("pooled slopes need the posture graph's node pairs")
            tot, cqq, cxq = pooled_moments(count, self.mean_q[:n], self.c_qq[:n], self.mean_x[:n], self.c_xq[:n],
                                           np.asarray(pairs, np.int64).reshape(-1, 2), continuous)
            jac = ridge_slopes(cqq, cxq, RIDGE * tot + 1e-12)
        return LocalModels(self.mean_q[:n].copy(), self.mean_x[:n].copy(), np.ascontiguousarray(jac), count > 0,
                           self.q_lo.copy(), self.q_hi.copy(), self.step.copy())

    def hand_models(self) -> LocalModels:
        """Each node's affine model of the hand alone (mean_x (n, 2), jac (n, 2, nj), hinge
        slopes): what an explorer that moves the hand reads (exploration.goal)."""
        n, nj = self.n_nodes, self.n_joints
        mean_x = self.mean_x[:n]
        return LocalModels(self.mean_q[:n].copy(), np.ascontiguousarray(mean_x[:, 2 * nj - 2:]),
                           hinge_jacobians(mean_x, hand_only=True), self.count[:n] > 0, self.q_lo.copy(),
                           self.q_hi.copy(), self.step.copy())

    # -- persistence -------------------------------------------------------------------
    def to_arrays(self) -> dict[str, np.ndarray]:
        n = self.n_nodes
        return {"count": self.count[:n].copy(), "mean_q": self.mean_q[:n].copy(), "c_qq": self.c_qq[:n].copy(),
                "mean_x": self.mean_x[:n].copy(), "c_xq": self.c_xq[:n].copy(), "q_lo": self.q_lo.copy(),
                "q_hi": self.q_hi.copy(), "step": self.step.copy()}

    def set_arrays(self, arrays: dict[str, np.ndarray], n_nodes: int) -> None:
        """Restore saved statistics for n_nodes posture nodes (checked)."""
        nj, m = self.n_joints, self.dim * self.n_points
        a = {k: np.asarray(arrays[k], np.float64) for k in ("count", "mean_q", "c_qq", "mean_x", "c_xq", "q_lo",
                                                            "q_hi", "step")}
        shapes = {"count": (n_nodes,), "mean_q": (n_nodes, nj), "c_qq": (n_nodes, nj, nj), "mean_x": (n_nodes, m),
                  "c_xq": (n_nodes, m, nj), "q_lo": (nj,), "q_hi": (nj,), "step": (nj,)}
        for k, shape in shapes.items():
            if a[k].shape != shape:
                raise SurereachError(f"forward model array {k} has shape {a[k].shape}, expected {shape}")
        if np.any(a["count"] < 0) or not all(np.all(np.isfinite(a[k])) for k in ("count", "mean_q", "c_qq",
                                                                                 "mean_x", "c_xq", "step")):
            raise SurereachError("forward model statistics must be finite with non-negative counts")
        self.n_nodes = 0
        self.ensure_rows(n_nodes)
        self.count[:n_nodes], self.mean_q[:n_nodes], self.c_qq[:n_nodes] = a["count"], a["mean_q"], a["c_qq"]
        self.mean_x[:n_nodes], self.c_xq[:n_nodes] = a["mean_x"], a["c_xq"]
        self.q_lo, self.q_hi, self.step = a["q_lo"], a["q_hi"], a["step"]
