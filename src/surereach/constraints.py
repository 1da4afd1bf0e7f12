"""Constraints beside the goal (SURE_REACH's flexibility): what the final posture must
satisfy besides putting the hand on the target, and which joints must not move.

Two kinds, both in the paper's machinery of goal activation and propagation rather than a
separate solver:

- a *kinematic* constraint (:class:`JointRange`, :class:`PointRange`): a range for a joint
  angle, or for one coordinate of a sensed point ("elbow above y = 0"), that the final posture
  must satisfy. The goal manifold becomes the location goal's posture nodes that also satisfy
  it (a node's angles; a node's points where the mapping expects them, learned data only),
  and the trial counts as reached only when the hand is within tolerance *and* the sensed
  posture satisfies every range.
- a *motor* constraint (:class:`Frozen`): joints that must not move ("don't move the
  wrist"). The posture nodes farther than `band` from a held joint's start angle are
  inhibited (propagation and the controllers skip them, so only movements that leave the
  joint near its angle are planned), they are no goal either (nor, for a location goal, a
  node whose hand the learned forward model puts beyond tolerance of the target once the held
  joints are at their start angles, where another is within), and the plant executes no
  command on a held joint: its command *and its motor noise* are zeroed, so a held joint
  never moves (the noise of the other joints is drawn as without constraints).

Where the constraints leave no posture node of the target's mapping column to aim at, the
trial ends at once with the reason "infeasible"; a contradictory combination (a frozen
joint whose start angle lies outside its own range, an empty range, a range outside the
joint's limits) is refused with a SurereachError.

The kernels read :class:`Bounds`, plain arrays; "no constraint" is infinite ranges and no
held joint, which every kernel reads as the unconstrained case (so unconstrained results do
not change by a bit).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numba as nb
import numpy as np

from .errors import SurereachError
from .geometry import wrap_angles
from .params import TOLERANCE

__all__ = ["JointRange", "PointRange", "Frozen", "Bounds", "resolve", "unconstrained", "satisfied", "goal_mask",
           "held_inhibition", "check_constraints", "describe", "reachable", "protocol_constraints", "honoured",
           "PROTOCOL_RULES", "RANGE_WIDTH"]

_AXES = {"x": 0, "y": 1, "z": 2}


def _number(name: str, value, default: float) -> float:
    if value is None:
        return default
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise SurereachError(f"{name} must be a number, got {value!r}") from None
    if math.isnan(v):
        raise SurereachError(f"{name} must be a number, got nan")
    return v


@dataclass(frozen=True)
class JointRange:
    """A range for one joint angle at the end of the movement: joint (0 = shoulder) within
    [lo, hi] (radians; None: unbounded on that side)."""

    joint: int
    lo: float | None = None
    hi: float | None = None

    def __post_init__(self):
        if isinstance(self.joint, bool) or not isinstance(self.joint, (int, np.integer)):
            raise SurereachError(f"JointRange: joint must be a joint index (int), got {self.joint!r}")
        lo, hi = _number("JointRange lo", self.lo, -math.inf), _number("JointRange hi", self.hi, math.inf)
        if not lo < hi:
            raise SurereachError(f"JointRange: lo must be below hi, got [{lo:g}, {hi:g}]")
        object.__setattr__(self, "joint", int(self.joint))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)


@dataclass(frozen=True)
class PointRange:
    """A range for one coordinate of a sensed point at the end of the movement: axis 0/"x",
    1/"y", 2/"z" of point (a name of arm.point_names such as "elbow", or its index) within
    [lo, hi]."""

    point: str | int
    axis: int | str
    lo: float | None = None
    hi: float | None = None

    def __post_init__(self):
        axis = _AXES.get(self.axis, self.axis) if isinstance(self.axis, str) else self.axis
        if isinstance(axis, bool) or not isinstance(axis, (int, np.integer)) or axis < 0:
            raise SurereachError(f"PointRange: axis must be 0, 1, 2 or 'x', 'y', 'z', got {self.axis!r}")
        lo, hi = _number("PointRange lo", self.lo, -math.inf), _number("PointRange hi", self.hi, math.inf)
        if not lo < hi:
            raise SurereachError(f"PointRange: lo must be below hi, got [{lo:g}, {hi:g}]")
        object.__setattr__(self, "axis", int(axis))
        object.__setattr__(self, "lo", lo)
        object.__setattr__(self, "hi", hi)


@dataclass(frozen=True)
class Frozen:
    """Joints that must not move during the movement (held at their start angles).

    band: how far from a held joint's start angle a posture node may lie and still be used
    (radians); None: the posture network's insertion threshold theta_P, the nodes one
    spacing of the network around the held angle."""

    joints: tuple
    band: float | None = None

    def __post_init__(self):
        joints = (self.joints,) if isinstance(self.joints, (int, np.integer)) else self.joints
        try:
            joints = tuple(joints)
        except TypeError:
            raise SurereachError(f"Frozen: joints must be a joint index or indices, got {self.joints!r}") from None
        if not joints or any(isinstance(j, bool) or not isinstance(j, (int, np.integer)) for j in joints):
            raise SurereachError(f"Frozen: joints must be one or more joint indices (int), got {self.joints!r}")
        object.__setattr__(self, "joints", tuple(sorted({int(j) for j in joints})))
        if self.band is not None:
            band = _number("Frozen band", self.band, 0.0)
            if not band > 0.0:
                raise SurereachError(f"Frozen: band must be positive, got {band:g}")
            object.__setattr__(self, "band", band)


CONSTRAINTS = (JointRange, PointRange, Frozen)


class Bounds(NamedTuple):
    """The constraints of one trial as the kernels read them."""

    joint_lo: np.ndarray
    """(n_joints,) the least angle of each joint at the end (-inf: none)."""
    joint_hi: np.ndarray
    """(n_joints,) the largest (inf: none)."""
    point_lo: np.ndarray
    """(n_points, dim) the least coordinates of each sensed point at the end (-inf: none)."""
    point_hi: np.ndarray
    """(n_points, dim) the largest (inf: none)."""
    held: np.ndarray
    """(n_joints,) bool: joints that must not move."""
    kinematic: bool
    """Whether any range is finite (else the goal test skips them)."""


def unconstrained(n_joints: int, n_points: int, dim: int) -> Bounds:
    """The Bounds of no constraint."""
    return Bounds(np.full(n_joints, -np.inf), np.full(n_joints, np.inf), np.full((n_points, dim), -np.inf),
                  np.full((n_points, dim), np.inf), np.zeros(n_joints, np.bool_), False)


def check_constraints(constraints) -> tuple:
    """A sequence of constraint objects as a tuple (None or () for none)."""
    if constraints is None:
        return ()
    if isinstance(constraints, CONSTRAINTS):
        constraints = (constraints,)
    try:
        out = tuple(constraints)
    except TypeError:
        raise SurereachError(f"constraints must be a list of JointRange, PointRange or Frozen, got {constraints!r}") \
            from None
    for c in out:
        if not isinstance(c, CONSTRAINTS):
            raise SurereachError(f"constraints must be JointRange, PointRange or Frozen objects, got {c!r}")
    return out


def _point_index(arm, point) -> int:
    names = arm.point_names
    if isinstance(point, str):
        if point not in names:
            raise SurereachError(f"PointRange: {arm!r} senses the points {', '.join(names)}, not {point!r}")
        return names.index(point)
    if isinstance(point, bool) or not isinstance(point, (int, np.integer)) or not 0 <= point < len(names):
        raise SurereachError(f"PointRange: point must be one of {', '.join(names)} or an index below {len(names)}, "
                             f"got {point!r}")
    return int(point)


def resolve(arm, constraints, start) -> tuple[Bounds, float | None]:
    """The Bounds of `constraints` for an arm and a start posture, and the band of the frozen
    joints (None: none frozen, or the default band). Contradictions are refused."""
    constraints = check_constraints(constraints)
    nj, P, dim = arm.n_joints, arm.n_points, arm.dim
    b = unconstrained(nj, P, dim)
    limits = arm.joint_limits
    band = None
    for c in constraints:
        if isinstance(c, JointRange):
            if not 0 <= c.joint < nj:
                raise SurereachError(f"JointRange: joint {c.joint} does not exist; the arm has joints 0-{nj - 1}")
            b.joint_lo[c.joint] = max(b.joint_lo[c.joint], c.lo)
            b.joint_hi[c.joint] = min(b.joint_hi[c.joint], c.hi)
        elif isinstance(c, PointRange):
            p = _point_index(arm, c.point)
            if c.axis >= dim:
                raise SurereachError(f"PointRange: axis {c.axis} does not exist in {dim}-D")
            b.point_lo[p, c.axis] = max(b.point_lo[p, c.axis], c.lo)
            b.point_hi[p, c.axis] = min(b.point_hi[p, c.axis], c.hi)
        else:
            bad = [j for j in c.joints if not 0 <= j < nj]
            if bad:
                raise SurereachError(f"Frozen: joint {bad[0]} does not exist; the arm has joints 0-{nj - 1}")
            b.held[list(c.joints)] = True
            if c.band is not None:
                band = c.band if band is None else min(band, c.band)
    for j in range(nj):
        lo, hi = b.joint_lo[j], b.joint_hi[j]
        if not lo < hi:
            raise SurereachError(f"infeasible: the ranges given for joint {j} do not overlap")
        if hi < limits[j, 0] or lo > limits[j, 1]:
            raise SurereachError(f"infeasible: joint {j}'s range [{lo:g}, {hi:g}] lies outside its limits "
                                 f"[{limits[j, 0]:g}, {limits[j, 1]:g}]")
    if not np.all(b.point_lo < b.point_hi):
        p, a = np.argwhere(~(b.point_lo < b.point_hi))[0]
        raise SurereachError(f"infeasible: the ranges given for {arm.point_names[p]}'s coordinate {a} do not overlap")
    if start is not None and b.held.any():
        q0 = np.asarray(start, np.float64)
        for j in np.flatnonzero(b.held):
            if not b.joint_lo[j] <= q0[j] <= b.joint_hi[j]:
                raise SurereachError(f"infeasible: joint {j} is frozen at its start angle {q0[j]:.4g}, outside the "
                                     f"range [{b.joint_lo[j]:g}, {b.joint_hi[j]:g}] given for it")
    kin = bool(np.isfinite(b.joint_lo).any() or np.isfinite(b.joint_hi).any() or np.isfinite(b.point_lo).any()
               or np.isfinite(b.point_hi).any())
    return b._replace(kinematic=kin), band


def describe(constraints) -> str:
    """The constraints in words, for messages and figures."""
    parts = []
    for c in check_constraints(constraints):
        if isinstance(c, JointRange):
            parts.append(f"joint {c.joint} in [{c.lo:g}, {c.hi:g}]")
        elif isinstance(c, PointRange):
            parts.append(f"{c.point} {'xyz'[c.axis]} in [{c.lo:g}, {c.hi:g}]")
        else:
            parts.append("joint" + ("s " if len(c.joints) > 1 else " ") + ", ".join(map(str, c.joints)) + " frozen")
    return "; ".join(parts) or "none"


@nb.njit(cache=True, inline="always")
def satisfied(q, pts, bounds):
    """Whether posture q with points pts (one row per sensed point, hand last) satisfies
    the kinematic ranges of bounds (a Bounds)."""
    if not bounds.kinematic:
        return True
    for j in range(q.shape[0]):
        if q[j] < bounds.joint_lo[j] or q[j] > bounds.joint_hi[j]:
            return False
    lo, hi = bounds.point_lo, bounds.point_hi
    for p in range(pts.shape[0]):
        for r in range(pts.shape[1]):
            if pts[p, r] < lo[p, r] or pts[p, r] > hi[p, r]:
                return False
    return True


def goal_mask(model, bounds: Bounds) -> np.ndarray:
    """(n_posture_nodes,) bool: the nodes that satisfy the kinematic ranges, by their
    angles and by where the mapping expects their points (learned data; a node the
    mapping knows nothing of for a constrained point is no goal)."""
    from .planning import expected_locations
    nodes = model.posture_net.nodes
    ok = np.all((nodes >= bounds.joint_lo) & (nodes <= bounds.joint_hi), axis=1)
    for p, name in enumerate(model.arm.point_names):
        lo, hi = bounds.point_lo[p], bounds.point_hi[p]
        if np.isfinite(lo).any() or np.isfinite(hi).any():
            x = expected_locations(model, name)
            with np.errstate(invalid="ignore"):
                ok &= np.all((x >= lo) & (x <= hi), axis=1)
    return ok


def held_inhibition(model, bounds: Bounds, start, band: float | None) -> np.ndarray:
    """(n_posture_nodes,) bool: the nodes farther than band (default theta_P) from a held
    joint's start angle (the near way round for a continuous joint)."""
    nodes = model.posture_net.nodes
    out = np.zeros(nodes.shape[0], np.bool_)
    held = np.flatnonzero(bounds.held)
    if held.size == 0:
        return out
    band = model.params.theta_p if band is None else band
    q0 = np.asarray(start, np.float64)
    diff = nodes[:, held] - q0[held]
    cont = model.arm.continuous[held]
    diff[:, cont] = wrap_angles(diff[:, cont])
    return np.any(np.abs(diff) > band, axis=1)


def reachable(arm, start, target, constraints=(), tolerance: float = TOLERANCE, samples: int = 100_000) -> bool:
    """Whether the true arm can put its hand within `tolerance` of `target` under the
    constraints, decided by dense sampling: a regular grid over the joints that may move
    (each within its limits and its JointRange; held joints at their start angles), about
    `samples` postures, is searched for one whose hand is within tolerance and whose points
    satisfy every PointRange. True means a witness posture was found; a target reachable only
    between grid points is counted unreachable (the grid's spacing bounds that margin)."""
    bounds, _ = resolve(arm, constraints, start)
    q0 = np.asarray(start, np.float64)
    free = np.flatnonzero(~bounds.held)
    if free.size == 0:
        pts = arm.forward(q0)
        return bool(np.linalg.norm(pts[-1] - target) <= tolerance and satisfied_py(q0, pts, bounds))
    per = max(2, int(math.ceil(samples ** (1.0 / free.size))))
    lim = arm.joint_limits
    axes = []
    for j in free:
        lo, hi = max(lim[j, 0], bounds.joint_lo[j]), min(lim[j, 1], bounds.joint_hi[j])
        # a continuous joint's angle lies in [-pi, pi): an open side of its range ends there
        lo, hi = (lo if np.isfinite(lo) else -np.pi), (hi if np.isfinite(hi) else np.pi)
        if not lo < hi:
            return False            # the range lies outside the angles the joint takes
        axes.append(np.linspace(lo, hi, per))
    grid = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, free.size)
    target = np.asarray(target, np.float64)
    # the grid in strided passes, each spread over all of it: a witness region spans many grid
    # points, so the first pass mostly finds one; the answer is the same in any order
    stride = max(1, grid.shape[0] // 4096)
    for first in range(stride):
        rows = grid[first::stride]
        q = np.repeat(q0[None], rows.shape[0], 0)
        q[:, free] = rows
        pts = arm.forward(q)
        ok = np.sum((pts[:, -1] - target) ** 2, axis=1) <= tolerance ** 2
        if bounds.kinematic:
            ok &= np.all((pts >= bounds.point_lo) & (pts <= bounds.point_hi), axis=(1, 2))
        if ok.any():
            return True
    return False


def satisfied_py(q, pts, bounds: Bounds) -> bool:
    """`satisfied` for one posture, in NumPy."""
    return bool(np.all(q >= bounds.joint_lo) and np.all(q <= bounds.joint_hi) and np.all(pts >= bounds.point_lo)
                and np.all(pts <= bounds.point_hi))


PROTOCOL_RULES = ("frozen", "range")
"""The constrained 702-trial protocols (:func:`protocol_constraints`)."""
RANGE_WIDTH = 1.0
"""The "range" protocol's joint range: this many radians centred on the goal posture's angle."""


def protocol_constraints(arm, rule: str, starts, goal_postures, seed: int) -> list[list]:
    """The constraint of every trial of a constrained 702-trial protocol, by a stated rule.

    Each trial's joint j is drawn uniformly over the arm's joints by
    ``numpy.random.default_rng(seed)`` ("frozen") or ``default_rng(seed + 1)`` ("range"), the
    trials in order. "frozen": j is held at its start angle (``Frozen(j)``), so some targets
    cannot be reached at all (:func:`reachable` tells which). "range": j must end within
    RANGE_WIDTH radians centred on the goal posture's own angle, clipped to the joint's limits
    (``JointRange``), so every trial is feasible: the goal posture is a witness.
    """
    if rule not in PROTOCOL_RULES:
        raise SurereachError(f"the constrained protocol must be one of {', '.join(PROTOCOL_RULES)}, got {rule!r}")
    starts, goal_postures = np.asarray(starts, np.float64), np.asarray(goal_postures, np.float64)
    rng = np.random.default_rng(seed if rule == "frozen" else seed + 1)
    joints = rng.integers(0, arm.n_joints, starts.shape[0])
    if rule == "frozen":
        return [[Frozen(int(j))] for j in joints]
    lim = arm.joint_limits
    out = []
    for t, j in enumerate(joints):
        j = int(j)
        c = goal_postures[t, j]
        lo, hi = max(lim[j, 0], c - RANGE_WIDTH / 2), min(lim[j, 1], c + RANGE_WIDTH / 2)
        out.append([JointRange(j, lo, hi)])
    return out


def honoured(arm, constraints, postures) -> bool:
    """Whether a trajectory (its postures, start first) kept its constraints: every held joint
    at its start angle at every step, and the final posture inside every range."""
    postures = np.asarray(postures, np.float64)
    bounds, _ = resolve(arm, constraints, postures[0])
    if np.any(postures[:, bounds.held] != postures[0, bounds.held]):
        return False
    return satisfied_py(postures[-1], arm.forward(postures[-1]), bounds)
