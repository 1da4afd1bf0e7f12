"""Slow, obviously-correct plain-Python/NumPy twins of surereach's Numba kernels.

Each function here restates one kernel the simple way: one step at a time, brute
force where the kernel is clever (nearest node by argmin over every node, edges in a
dict), and with exact rational arithmetic where the kernel uses floating-point
geometry (segment_hits_rect). Floating-point expressions are written in the same
order as the kernels' so results can be compared bit for bit with np.array_equal;
the comments say where that order matters.

Nothing here imports a Numba kernel: the only things taken from surereach are plain
data (an arm's lengths and limits, a LearningParams).
"""

from __future__ import annotations

import math
from fractions import Fraction
from types import SimpleNamespace

import numpy as np

# --------------------------------------------------------------------------------------
# arm.py
# --------------------------------------------------------------------------------------


def arm_step(q, command, noise, lo, hi, max_step):
    """The posture after one motor command (pure; the kernel works in place):
    change = clip(command + noise, -max_step, max_step), then clip to [lo, hi]."""
    d = np.clip(np.asarray(command, float) + np.asarray(noise, float), -np.asarray(max_step), max_step)
    return np.clip(np.asarray(q, float) + d, lo, hi)


def forward_one(q, lengths):
    """Joint positions (n_joints, 2), the hand last, by walking the chain with math.cos/sin."""
    out = np.empty((len(q), 2))
    a = x = y = 0.0
    for j in range(len(q)):
        a += float(q[j])
        x += float(lengths[j]) * math.cos(a)
        y += float(lengths[j]) * math.sin(a)
        out[j] = (x, y)
    return out


def forward(postures, lengths):
    """forward_one over any leading axes: shape (..., n_joints, 2)."""
    Q = np.asarray(postures, float)
    flat = Q.reshape(-1, Q.shape[-1])
    out = np.array([forward_one(q, lengths) for q in flat]).reshape(Q.shape + (2,))
    return out


# -- an exact segment / closed-rectangle test -------------------------------------------


def _orient(ax, ay, bx, by, cx, cy):
    v = (bx - ax) * (cy - ay) - (by - ay) * (cx - ax)
    return (v > 0) - (v < 0)


def _on_segment(ax, ay, bx, by, px, py):
    """p collinear with a-b lies within the bounding box of a-b."""
    return min(ax, bx) <= px <= max(ax, bx) and min(ay, by) <= py <= max(ay, by)


def _segments_meet(a, b, c, d):
    """Closed segments a-b and c-d share a point (exact for Fraction inputs)."""
    o1 = _orient(*a, *b, *c)
    o2 = _orient(*a, *b, *d)
    o3 = _orient(*c, *d, *a)
    o4 = _orient(*c, *d, *b)
    if o1 != o2 and o3 != o4 and o1 * o2 <= 0 and o3 * o4 <= 0:
        if o1 != 0 or o2 != 0:
            return True
    if o1 == 0 and _on_segment(*a, *b, *c):
        return True
    if o2 == 0 and _on_segment(*a, *b, *d):
        return True
    if o3 == 0 and _on_segment(*c, *d, *a):
        return True
    if o4 == 0 and _on_segment(*c, *d, *b):
        return True
    return False


def segment_hits_rect(x0, y0, x1, y1, rx0, ry0, rx1, ry1):
    """Whether the closed segment meets the closed rectangle [rx0, rx1] x [ry0, ry1].

    Exact (all floats are converted to Fractions): the segment meets the rectangle
    iff an endpoint is inside it, or the segment meets one of its four edges.
    An empty rectangle (rx0 > rx1 or ry0 > ry1) is met by nothing.
    """
    x0, y0, x1, y1, rx0, ry0, rx1, ry1 = (Fraction(v) for v in (x0, y0, x1, y1, rx0, ry0, rx1, ry1))
    if rx0 > rx1 or ry0 > ry1:
        return False
    for px, py in ((x0, y0), (x1, y1)):
        if rx0 <= px <= rx1 and ry0 <= py <= ry1:
            return True
    corners = [(rx0, ry0), (rx1, ry0), (rx1, ry1), (rx0, ry1)]
    for k in range(4):
        if _segments_meet((x0, y0), (x1, y1), corners[k], corners[(k + 1) % 4]):
            return True
    return False


def arm_collides(points, rects):
    """Whether any segment base -> points[0] -> ... -> points[-1] meets any rectangle."""
    prev = (0.0, 0.0)
    segs = []
    for p in points:
        segs.append((prev[0], prev[1], float(p[0]), float(p[1])))
        prev = (float(p[0]), float(p[1]))
    return any(segment_hits_rect(*s, *map(float, r)) for s in segs for r in rects)


# --------------------------------------------------------------------------------------
# babbling.py
# --------------------------------------------------------------------------------------


def babble(q, command, redraw_u, new_commands, noise, redraw, lo, hi, max_step):
    """Babbling step by step; returns (postures, commands, final q, final command).

    A new command is taken when redraw_u[t] < redraw, otherwise the old one is held;
    the recorded command is the held one clipped to the maximum step."""
    q = np.array(q, float)
    command = np.array(command, float)
    postures, commands = [], []
    for t in range(len(redraw_u)):
        if redraw_u[t] < redraw:
            command = np.array(new_commands[t], float)
        q = arm_step(q, command, noise[t], lo, hi, max_step)
        postures.append(q.copy())
        commands.append(np.clip(command, -np.asarray(max_step), max_step))
    n = len(q)
    return (np.array(postures).reshape(-1, n), np.array(commands).reshape(-1, n), q, command)


class RefBabbler:
    """Motor babbling with the same random streams as surereach.babbling.Babbler,
    drawn one step at a time: SeedSequence(seed).spawn(3) -> (redraw decisions,
    commands, noise); the first command is drawn at construction."""

    def __init__(self, lengths, joint_limits, max_step, noise, amplitude, redraw, seed):
        self.lo = np.array(joint_limits, float)[:, 0]
        self.hi = np.array(joint_limits, float)[:, 1]
        self.max_step = np.array(max_step, float)
        self.noise = float(noise)
        self.amplitude, self.redraw = float(amplitude), float(redraw)
        self.n = len(lengths)
        ss = np.random.SeedSequence(seed)
        self.rngs = [np.random.Generator(np.random.PCG64(s)) for s in ss.spawn(3)]
        self.posture = (self.lo + self.hi) / 2.0
        self.command = self.rngs[1].uniform(-self.amplitude, self.amplitude, self.n)

    def step(self):
        """One step: (posture after it, executed noise-free command clipped to max_step)."""
        u = self.rngs[0].random()
        new = self.rngs[1].uniform(-self.amplitude, self.amplitude, self.n)
        noise = self.rngs[2].standard_normal(self.n) * self.noise
        if u < self.redraw:
            self.command = new
        self.posture = arm_step(self.posture, self.command, noise, self.lo, self.hi, self.max_step)
        return self.posture.copy(), np.clip(self.command, -self.max_step, self.max_step)


def goal_babble(q, command, redraw_u, new_commands, noise, target_u, redraw, lo, hi, max_step, lengths,
                nodes, mean_q, hand_x, hand_jac, known, q_lo, q_hi, step, targets, cum, path, hint, speed, expand,
                explore, damping, limit_weight):
    """Step-by-step twin of babbling.goal_babble (brute-force nearest node, lowest index on
    ties); returns postures, commands, errors, q, command, path, hint."""
    q, command, path = np.array(q, float), np.array(command, float), np.array(path, float)
    max_step, step = np.asarray(max_step, float), np.asarray(step, float)
    c = int(hint)
    nj = len(q)

    def pick(u):
        k = int(np.searchsorted(cum, u[0], side="left"))
        r, a = expand * np.sqrt(u[1]), 2.0 * np.pi * u[2]
        return np.array([targets[k, 0] + r * np.cos(a), targets[k, 1] + r * np.sin(a)])

    P, C, E = [], [], []
    for t in range(len(redraw_u)):
        if redraw_u[t] < redraw:
            command = np.array(new_commands[t], float)
        cmd = command
        if len(targets) and len(nodes) and known[c]:
            hand = forward_one(q, lengths)[-1]
            if path[4] == 0.0:
                path[:2], path[2:4], path[4] = hand, pick(target_u[t]), 1.0
            d = path[2:4] - path[:2]
            dist = np.sqrt(d[0] ** 2 + d[1] ** 2)
            if dist <= speed:
                path[:2], path[2:4] = path[2:4], pick(target_u[t])
            else:
                path[:2] = path[:2] + d / dist * speed
            J, e = hand_jac[c], path[:2] - hand

            def dls(w):
                return w * (J.T @ np.linalg.solve((J * w) @ J.T + damping ** 2 * np.eye(2), e))
            dq = dls(np.ones(nj))
            pressed = ((dq < 0) & (q - q_lo < step)) | ((dq > 0) & (q_hi - q < step))
            if pressed.any():
                dq = dls(np.where(pressed, limit_weight, 1.0))
            dq = dq * min(1.0, np.min(step / np.maximum(np.abs(dq), 1e-300)))
            cmd = (1.0 - explore) * dq + explore * np.clip(command, -step, step)
        q = arm_step(q, cmd, noise[t], lo, hi, max_step)
        P.append(q.copy())
        C.append(np.clip(cmd, -max_step, max_step))
        err = np.nan
        if len(nodes):
            c = int(np.argmin(sqdist(nodes, q)))
            if known[c]:
                pred = hand_x[c] + hand_jac[c] @ (q - mean_q[c])
                err = float(np.linalg.norm(pred - forward_one(q, lengths)[-1]))
        E.append(err)
    return np.array(P), np.array(C), np.array(E), q, command, path, c


# --------------------------------------------------------------------------------------
# tgng.py
# --------------------------------------------------------------------------------------


def sqdist(nodes, x):
    """Squared distances of x to every node, summed over coordinates in order
    (d = (N[:,0]-x0)**2; d += (N[:,1]-x1)**2; ...) as the kernel sums them."""
    nodes = np.asarray(nodes, float).reshape(-1, len(x))
    d = (nodes[:, 0] - x[0]) ** 2
    for i in range(1, len(x)):
        d += (nodes[:, i] - x[i]) ** 2
    return d


def nearest(nodes, x):
    """Brute-force nearest node: (index, squared distance); ties to the lowest index."""
    d = sqdist(nodes, x)
    j = int(np.argmin(d))
    return j, float(d[j])


class RefTGNG:
    """A TGNG fed one input at a time, brute force, edges in a dict."""

    def __init__(self, dim, theta, eps, motor_dim):
        self.dim, self.theta, self.eps, self.motor_dim = dim, float(theta), float(eps), motor_dim
        self.nodes = np.zeros((0, dim))
        self.edge_index = {}           # (src, dst) -> edge number, in creation order
        self.src, self.dst, self.code, self.count = [], [], [], []
        self.prev = -1
        self.insertions = []           # (step, node, distance to the nearest older node)
        self.t = 0

    def step(self, x, m=None):
        x = np.asarray(x, float)
        m = np.zeros(self.motor_dim) if m is None else np.asarray(m, float)
        theta2 = self.theta * self.theta
        w = -1
        if len(self.nodes):
            w, d2 = nearest(self.nodes, x)
            if d2 > theta2:
                self.insertions.append((self.t, len(self.nodes), math.sqrt(d2)))
                w = -1
        else:
            self.insertions.append((self.t, 0, math.inf))
        if w < 0:
            w = len(self.nodes)
            self.nodes = np.vstack([self.nodes, x[None, :]])
        else:
            self.nodes[w] = self.nodes[w] + self.eps * (x - self.nodes[w])
        v = self.prev
        if v >= 0 and v != w:
            e = self.edge_index.get((v, w))
            if e is None:
                e = len(self.src)
                self.edge_index[(v, w)] = e
                self.src.append(v)
                self.dst.append(w)
                self.code.append(np.zeros(self.motor_dim))
                self.count.append(0)
            self.count[e] += 1
            inv = 1.0 / self.count[e]                      # the kernel multiplies by 1/n
            self.code[e] = self.code[e] + (m - self.code[e]) * inv
        self.prev = w
        self.t += 1
        return w

    def fit(self, X, M=None):
        M = [None] * len(X) if M is None else M
        return np.array([self.step(x, m) for x, m in zip(X, M)], dtype=np.int64)

    # views comparable with TGNG's properties
    @property
    def edges(self):
        return np.array([self.src, self.dst], dtype=np.int64).T.reshape(-1, 2)

    @property
    def motor_codes(self):
        return np.array(self.code, float).reshape(-1, self.motor_dim)

    @property
    def edge_counts(self):
        return np.array(self.count, dtype=np.int64)


def tgng_fit(X, M, theta, eps):
    """Whole-sequence twin of tgng.tgng_fit starting from an empty network."""
    X = np.asarray(X, float)
    net = RefTGNG(X.shape[1], theta, eps, np.asarray(M).shape[1])
    winners = net.fit(X, M)
    return {"nodes": net.nodes, "edges": net.edges, "codes": net.motor_codes,
            "counts": net.edge_counts, "winners": winners, "net": net}


# --------------------------------------------------------------------------------------
# mapping.py
# --------------------------------------------------------------------------------------


class RefTrace:
    """Eq. 4 activity trace, as an ordered list of [node, activity]."""

    def __init__(self, lam, cutoff):
        self.lam, self.cutoff = float(lam), float(cutoff)
        self.active = []

    def step(self, w):
        new, found = [], False
        for node, val in self.active:
            a = (1.0 - self.lam) * val
            if node == w:
                a += self.lam
                found = True
            if a >= self.cutoff or node == w:
                new.append([node, a])
        if not found:
            new.append([w, self.lam])
        self.active = new
        return [(n, a) for n, a in new]


def trace_run(winners, lam, cutoff):
    """The trace after each winner: a list (per step) of [(node, activity), ...]."""
    tr = RefTrace(lam, cutoff)
    return [tr.step(int(w)) for w in winners]


def trace_dense(winners, lam, cutoff, n_nodes):
    """Eq. 4 on a dense activity vector: a <- (1 - lam) a + lam [winner], then
    activities below the cutoff (except the winner's) are set to zero. (T, n_nodes)."""
    a = np.zeros(n_nodes)
    out = np.zeros((len(winners), n_nodes))
    for t, w in enumerate(winners):
        a = (1.0 - lam) * a
        a[w] += lam
        keep = a >= cutoff
        keep[w] = True
        a = np.where(keep, a, 0.0)
        out[t] = a
    return out


class RefHebbian:
    """Eq. 3 with the package's sparse store, one posture-trace entry at a time.

    Per posture node: a list of slots [location node, weight] (slot order as in the
    kernel: appended at the end, the weakest replaced in place when full, a weight
    below the floor removed by moving the last slot into its place).
    """

    def __init__(self, alpha, decay, count_trace, floor, max_weights, recovery=0.0):
        self.alpha, self.decay, self.recovery = float(alpha), float(decay), float(recovery)
        self.count_trace, self.floor, self.K = bool(count_trace), float(floor), int(max_weights)
        self.slots = {}      # p -> list of [l, w]
        self.decay_n = {}    # p -> float

    def step(self, trace, location, winner=-1):
        """trace: [(p, a_p), ...]; location: [(l, a_l), ...] (active location nodes);
        winner: the step's posture winner (its rate recovers where its row fails)."""
        loc = dict(location)
        for p, a in trace:
            slots = self.slots.setdefault(p, [])
            n = self.decay_n.get(p, 0.0)
            failed = self.recovery > 0 and p == winner and not any(s[0] in loc for s in slots)
            if failed:                         # the mapping failed to predict the location
                n = 0.0
            g = self.alpha * self.decay ** n * a
            if failed:
                g = max(g, self.recovery * a)
            for s in slots:                                  # existing weights move toward a_l
                s[1] = s[1] + g * (loc.get(s[0], 0.0) - s[1])
            for l, al in location:                           # new weights start from 0
                if any(s[0] == l for s in slots):
                    continue
                wv = g * al
                if len(slots) < self.K:
                    slots.append([l, wv])
                else:
                    weakest = min(range(len(slots)), key=lambda i: (slots[i][1], i))
                    if wv > slots[weakest][1]:
                        slots[weakest] = [l, wv]
            i = 0
            while i < len(slots):                            # drop weights below the floor
                if slots[i][1] < self.floor:
                    last = slots.pop()
                    if i < len(slots):
                        slots[i] = last
                else:
                    i += 1
            self.decay_n[p] = n + (a if self.count_trace else 1.0)

    def dense(self, n_posture, n_location):
        W = np.zeros((n_posture, n_location))
        for p, slots in self.slots.items():
            for l, w in slots:
                W[p, l] = w
        return W

    def decay_vector(self, n_posture):
        return np.array([self.decay_n.get(p, 0.0) for p in range(n_posture)])

    def n_used(self, n_posture):
        return np.array([len(self.slots.get(p, [])) for p in range(n_posture)])


def hebbian_run(traces, locations, alpha, decay, count_trace, floor, max_weights, recovery=0.0, winners=None):
    """Whole-sequence twin of mapping.hebbian_run starting from no weights."""
    h = RefHebbian(alpha, decay, count_trace, floor, max_weights, recovery)
    for t, (tr, lo) in enumerate(zip(traces, locations)):
        h.step(tr, lo, -1 if winners is None else winners[t])
    return h


# --------------------------------------------------------------------------------------
# body.py: the whole learning loop, step by step, interleaved
# --------------------------------------------------------------------------------------


def point_names(n_joints):
    if n_joints <= 3:
        return ("elbow", "wrist")[: n_joints - 1] + ("hand",)
    return tuple(f"joint{i + 1}" for i in range(n_joints - 1)) + ("hand",)


def reference_learn(arm, params, seed, steps):
    """Learn a body model the slow way: for each babbling step, forward kinematics, the
    posture TGNG, the posture trace, then for each location space its TGNG, its
    location activity and the Hebbian update, before the next step is drawn.

    Uses only plain data from `arm` (lengths, limits, max_step, noise) and `params`.
    Returns a dict with the babbler, posture net, location nets, traces and mappings.
    """
    lengths = np.array(arm.lengths, float)
    lim = np.array(arm.joint_limits, float)
    nj = len(lengths)
    p = params
    bab = RefBabbler(lengths, lim, arm.max_step, arm.noise, p.babble_amplitude, p.babble_redraw, seed)
    names = point_names(nj)
    posture = RefTGNG(nj, p.theta_p, p.eps_p, nj)
    locs = {n: RefTGNG(2, p.theta_l, p.eps_l, nj) for n in names}
    ptrace = RefTrace(p.lam, p.trace_cutoff)
    ltraces = {n: RefTrace(p.lam, p.trace_cutoff) for n in names}
    maps = {n: RefHebbian(p.alpha, p.alpha_decay, p.decay_count == "trace", p.weight_floor, p.max_weights,
                          p.alpha_recovery)
            for n in names}
    for _ in range(steps):
        q, cmd = bab.step()
        pts = forward_one(q, lengths)
        wp = posture.step(q, cmd)
        tr = ptrace.step(wp)
        for s, name in enumerate(names):
            wl = locs[name].step(pts[s], cmd)
            if p.location_activity == "winner":
                act = [(wl, 1.0)]
            else:
                act = ltraces[name].step(wl)
            maps[name].step(tr, act, wp)
    return {"babbler": bab, "posture": posture, "locations": locs, "trace": ptrace,
            "location_traces": ltraces, "mappings": maps, "names": names}


# --------------------------------------------------------------------------------------
# evaluation.py
# --------------------------------------------------------------------------------------

def start_goal_postures(lengths, limits, seed, min_separation=0.4, rects=()):
    """The 27 postures of evaluation.start_goal_set for a planar arm with finite limits:
    one candidate at a time, each first tested against the obstacles (exactly), then against
    every hand chosen so far. Returns the (27, n_joints) postures or the error's message."""
    rng = np.random.default_rng(seed)
    lo, hi = np.asarray(limits, float)[:, 0], np.asarray(limits, float)[:, 1]
    chosen, hands, blocked = [], [], 0
    for attempt in range(20_000):
        q = lo + (hi - lo) * rng.random((1, len(lengths)))[0]
        pts = forward_one(q, lengths)
        if rects and arm_collides(pts, rects):
            blocked += 1
            if attempt >= 1000 and blocked > 0.99 * (attempt + 1):
                return f"the obstacles touch {blocked} of {attempt + 1} random postures"
            continue
        if all(math.hypot(*(h - pts[-1])) >= min_separation for h in hands):
            chosen.append(q)
            hands.append(pts[-1])
            if len(chosen) == 27:
                return np.array(chosen)
    return f"could not draw 27 postures with hands {min_separation:g} apart"


# --------------------------------------------------------------------------------------
# comparison helpers
# --------------------------------------------------------------------------------------


def model_arrays_equal(a, b) -> bool:
    """Whether two models hold the same arrays (keys, dtypes, shapes, values) bit for bit."""
    A, B = a._arrays(), b._arrays()
    if A.keys() != B.keys():
        return False
    return all(A[k].dtype == B[k].dtype and A[k].shape == B[k].shape and np.array_equal(A[k], B[k])
               for k in A)


def assert_models_equal(a, b) -> None:
    A, B = a._arrays(), b._arrays()
    assert A.keys() == B.keys()
    for k in A:
        assert A[k].dtype == B[k].dtype, k
        assert A[k].shape == B[k].shape, k
        assert np.array_equal(A[k], B[k]), f"array {k} differs"
    assert a.steps == b.steps


# --------------------------------------------------------------------------------------
# planning.py, controllers/graph.py, controllers/approach.py, simulator.py
# --------------------------------------------------------------------------------------


class SplitMix:
    """SplitMix64 with Box-Muller normals, in Python integers (arm.standard_normal)."""

    MASK = (1 << 64) - 1

    def __init__(self, seed: int) -> None:
        self.state = int(seed) & self.MASK

    def next(self) -> int:
        self.state = (self.state + 0x9E3779B97F4A7C15) & self.MASK
        z = self.state
        z = ((z ^ (z >> 30)) * 0xBF58476D1CE4E5B9) & self.MASK
        z = ((z ^ (z >> 27)) * 0x94D049BB133111EB) & self.MASK
        return z ^ (z >> 31)

    def normal(self) -> float:
        u1 = ((self.next() >> 11) + 1) * (1.0 / 9007199254740992.0)
        u2 = (self.next() >> 11) * (1.0 / 9007199254740992.0)
        return math.sqrt(-2.0 * math.log(u1)) * math.cos(2.0 * math.pi * u2)


class RefBody:
    """A learned model as plain data: posture nodes, out-edges in a dict {v: {w: (code,
    length)}}, hand location nodes, the dense hand mapping and the hand position the
    mapping expects for each posture node."""

    def __init__(self, model) -> None:
        net = model.posture_net
        self.nodes = np.array(net.nodes)
        self.out: dict[int, dict[int, tuple]] = {v: {} for v in range(net.n_nodes)}
        for (a, b), code, length in zip(net.edges.tolist(), np.asarray(net.motor_codes), net.edge_lengths):
            self.out[a][b] = (np.array(code), float(length))
        # the same out-edges as (source, target) arrays, for ref_propagate's sweeps
        self.edges = (np.array([a for a in self.out for _ in self.out[a]], np.int64),
                      np.array([b for a in self.out for b in self.out[a]], np.int64))
        self.hand_nodes = np.array(model.location_net.nodes)
        self.W = model.mapping.dense(model.location_net.n_nodes)
        with np.errstate(invalid="ignore", divide="ignore"):
            self.expected = (self.W @ self.hand_nodes) / self.W.sum(axis=1)[:, None]
        arm = model.arm
        self.lengths, self.lo, self.hi = arm.lengths, arm.joint_limits[:, 0], arm.joint_limits[:, 1]
        self.max_step, self.noise = arm.max_step, arm.noise

    def neighbours(self, v):
        """Out-neighbours of v in ascending order (a controller's ties go to the first)."""
        return sorted(self.out[v])


def ref_goal_activation(body, target, mode, tau, xi):
    """Eq. 1 for a location target: (a_ext, fallback)."""
    n = body.nodes.shape[0]
    a_ext = np.zeros(n)
    l_star, _ = nearest(body.hand_nodes, target)
    col = body.W[:, l_star]
    kept = np.flatnonzero(col > 0)
    if kept.size == 0:
        return a_ext, True
    strongest = kept[np.argmax(col[kept])]           # ties: the lowest posture node
    if mode == "1ACT":
        chosen, fallback = [strongest], False
    elif mode == "ALLACT":
        chosen, fallback = list(kept), False
    else:
        chosen = [p for p in kept if col[p] >= tau]
        fallback = not chosen
        if fallback:
            chosen = [strongest]
    for p in chosen:
        a_ext[p] = col[p] * xi + 1.0
    return a_ext, fallback


def ref_propagate(body, a_ext, inhibited, gamma):
    """Eq. 2 iterated to its fixed point, all nodes at once (Jacobi), until nothing changes:
    each sweep sets every node that is not inhibited to max(a_ext, gamma * the highest
    activity of its out-neighbours), that highest being 0 for a node without any."""
    src, dst = body.edges
    act = np.where(inhibited, 0.0, a_ext)
    while True:
        best = np.zeros_like(act)
        np.maximum.at(best, src, act[dst])
        new = np.where(inhibited, act, np.maximum(a_ext, gamma * best))
        if np.array_equal(new, act):
            return act
        act = new


def _dls_step(body, q, hand, goal, c):
    """The approach's command: J fitted by least squares to the neighbours' (posture,
    expected hand) differences, then a damped least-squares step, scaled to max_step."""
    if not np.isfinite(body.expected[c, 0]):
        return None
    # out-neighbours, then in-neighbours: a node linked both ways counts twice, as in the kernel
    nb = [v for v in list(body.out[c]) + [u for u in body.out if c in body.out[u]]
          if np.isfinite(body.expected[v, 0])]
    if len(nb) < 2:
        return None
    dQ = body.nodes[nb] - body.nodes[c]
    dX = body.expected[nb] - body.expected[c]
    A = dQ.T @ dQ + np.eye(len(q)) * 1e-6
    J = np.linalg.solve(A, dQ.T @ dX).T              # J = B A^-1, B = dX^T dQ
    e = np.asarray(goal) - hand
    cmd = J.T @ np.linalg.solve(J @ J.T + 0.01 * np.eye(2), e)
    s = np.max(np.abs(cmd) / body.max_step)
    return cmd / s if s > 1.0 else cmd


def _sq(v) -> float:
    """Sum of squares, left to right (as the kernels sum them)."""
    total = 0.0
    for x in v:
        total += float(x) * float(x)
    return total


def ref_reach(body, q0, goal, goal_kind, inhibited, params, mode, rects, seed):
    """One trial of the graph controller (with the approach phase when
    params.controller == "approach") in the plant: (postures, reason). Written from the rules
    in the controllers' docstrings, one decision at a time."""
    p = SimpleNamespace(**params.to_dict())     # read as plain attributes (the loop reads them often)
    budget = p.approach_steps if p.controller == "approach" else 0
    nnem = mode == "NNEM" or p.transition == "nnem"
    if goal_kind == "location":
        a_ext, _ = ref_goal_activation(body, goal, mode, p.tau, p.xi)
        goal_node, tol = -1, p.tolerance
    else:
        goal_node, _ = nearest(body.nodes, goal)
        a_ext = np.zeros(body.nodes.shape[0])
        a_ext[goal_node] = 1.0 + p.xi
        tol = p.posture_tolerance
    act = ref_propagate(body, a_ext, inhibited, p.gamma)
    gmax = float(act.max())
    rng = SplitMix(seed)
    q = np.array(q0, float)
    postures = [q.copy()]
    visits = np.zeros(body.nodes.shape[0], int)

    def hand_of(x):
        return forward_one(x, body.lengths)[-1]

    def at_goal(x, c):
        if goal_kind == "location":
            h = hand_of(x)
            dx, dy = h[0] - goal[0], h[1] - goal[1]
            return dx * dx + dy * dy <= tol * tol
        return c == goal_node or _sq(x - goal) <= tol * tol

    cur, _ = nearest(body.nodes, q)
    visits[cur] = 1
    fired, left, new_node, in_edge = False, p.extra_transitions, True, False
    best = edge_steps = moves = 0
    edge_start = q.copy()
    last = np.zeros_like(q)
    approaching, approach_used = False, 0
    while True:
        # -- the controller decides ------------------------------------------------
        cmd = None
        if approaching:
            if at_goal(q, cur):
                return np.array(postures), "reached"
            cmd = _dls_step(body, q, hand_of(q), goal, cur) if approach_used < budget else None
            if cmd is None:
                approach_used, approaching, in_edge, new_node = budget, False, False, True
            else:
                approach_used += 1
        elif (not in_edge and new_node and goal_kind == "location" and approach_used < budget
              and act[cur] >= 1.0 and not at_goal(q, cur)):
            approaching = True
            cmd = _dls_step(body, q, hand_of(q), goal, cur)
            if cmd is None:
                approach_used, approaching, in_edge, new_node = budget, False, False, True
            else:
                approach_used += 1
        if cmd is None:
            if not in_edge:
                if at_goal(q, cur):
                    return np.array(postures), "reached"
                power = (lambda k: min(k, 1)) if p.inhibition_rule == "once" else (lambda k: k)
                interest = {v: act[v] * p.inhibition ** power(visits[v]) if visits[v] else act[v]
                            for v in body.neighbours(cur) if not inhibited[v]}
                chosen = max((v for v in interest if interest[v] > 0), key=lambda v: interest[v], default=-1)
                if new_node:
                    new_node = False
                    if p.stop_rule == "local":
                        at_max = act[cur] > 0 and max(interest.values(), default=0.0) <= act[cur]
                    else:
                        at_max = act[cur] > 0 and act[cur] >= gmax
                    if fired or at_max:
                        fired = True
                        if left == 0:
                            return np.array(postures), "stuck"
                        left -= 1
                if chosen < 0:
                    return np.array(postures), "dead_end"
                best, edge_start, edge_steps, in_edge = chosen, q.copy(), 0, True
            if p.motor == "node":
                cmd = body.nodes[best] - q
                s = np.max(np.abs(cmd) / body.max_step)
                cmd = cmd / s if s > 1.0 else cmd
            else:
                cmd = body.out[cur][best][0].copy()
            if p.smoothing > 0 and moves > 0:
                cmd = p.smoothing * last + (1.0 - p.smoothing) * cmd
            last = cmd.copy()
        # -- the plant ---------------------------------------------------------------
        noise = np.array([body.noise * rng.normal() for _ in q]) if body.noise > 0 else np.zeros_like(q)
        new_q = arm_step(q, cmd, noise, body.lo, body.hi, body.max_step)
        if len(rects) and arm_collides(forward_one(new_q, body.lengths), rects):
            return np.array(postures), "collision"
        qp, q = q, new_q
        postures.append(q.copy())
        if goal_kind == "location" and at_goal(q, -1):
            return np.array(postures), "reached"
        if len(postures) - 1 >= p.step_cap:
            return np.array(postures), "step_cap"
        # -- the controller sees the movement ----------------------------------------
        moves += 1
        if approaching:
            cur, _ = nearest(body.nodes, q)
            continue
        edge_steps += 1
        d = np.sqrt(_sq(body.nodes[best] - edge_start)) if p.transition_distance == "aim" else body.out[cur][best][1]
        d2 = (p.distance_scale * d) ** 2
        end = (nnem or edge_steps >= p.max_edge_steps or _sq(q - edge_start) >= d2 or _sq(q - qp) < 1e-14
               or (p.motor == "node" and _sq(body.nodes[best] - q) <= 0.01 * d2))
        if end:
            in_edge = False
            c_new, _ = nearest(body.nodes, q)
            if c_new != cur:
                cur = c_new
                visits[cur] += 1
                new_node = True


def exact_segment_hits_box(p0, p1, lo, hi) -> bool:
    """Exact (Fractions): the parameters t in [0, 1] with lo <= p0 + t (p1 - p0) <= hi on
    every axis form an interval; the segment meets the box iff it is not empty."""
    t0, t1 = Fraction(0), Fraction(1)
    for a, b, l, h in zip(map(Fraction, p0), map(Fraction, p1), map(Fraction, lo), map(Fraction, hi)):
        d = b - a
        if d == 0:
            if not l <= a <= h:
                return False
            continue
        u, v = (l - a) / d, (h - a) / d
        t0, t1 = max(t0, min(u, v)), min(t1, max(u, v))
    return t0 <= t1


def arm_meets_boxes(points, base, boxes) -> bool:
    """Whether the arm's segments (base to point 0, then point to point) meet any box (lo,
    hi) of boxes (n, 2 dim), decided exactly (exact_segment_hits_box): a judge apart from
    the simulator's own kinematics.arm_hits."""
    dim = len(base)
    chain = [tuple(base)] + [tuple(p) for p in points]
    return any(exact_segment_hits_box(a, b, box[:dim], box[dim:])
               for box in np.asarray(boxes).tolist() for a, b in zip(chain, chain[1:]))


def serve_env(conn, env_id: str) -> None:
    """Run a Gymnasium environment in this process and answer ("reset", kwargs) and
    ("step", action) over the pipe `conn`, until ("close", None): an agent in another process
    then sees its observations only (tests/test_gym_agents.py's ObservationsOnly)."""
    import gymnasium as gym
    env = gym.make(env_id)
    conn.send((env.spec, env.action_space))
    while True:
        what, arg = conn.recv()
        if what == "close":
            env.close()
            conn.close()
            return
        conn.send(env.reset(**arg) if what == "reset" else env.step(arg))
