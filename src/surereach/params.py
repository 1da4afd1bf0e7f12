"""Every parameter of the model, with the paper's defaults, validated in one place.

The paper is Butz et al., "Learning a body model from scratch" (SURE_REACH with
TGNG population codes); section and equation numbers below refer to it. Where the
paper is silent the default is ours, and the docstring says so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, fields
from typing import Any

from .errors import SurereachError

__all__ = ["LearningParams", "ReachParams", "SurereachError", "MODES"]

MODES = ("STD", "1ACT", "ALLACT", "NNEM")
"""The goal-activation configurations of Table 1."""
MAX_TRACE = 10_000
"""Most nodes an activity trace may hold (memory per learning chunk grows with it)."""


def _check_number(name: str, value: Any, lo: float, hi: float, lo_open: bool, hi_open: bool,
                  integer: bool = False, hint: str = "") -> None:
    kind = "an integer" if integer else "a number"
    if isinstance(value, bool) or not isinstance(value, (int, float)) or (
            integer and not float(value).is_integer()):
        raise SurereachError(f"{name} must be {kind}, got {value!r} ({type(value).__name__}){hint}")
    v = float(value)
    if not math.isfinite(v):
        raise SurereachError(f"{name} must be finite, got {value!r}{hint}")
    bad_lo = v <= lo if lo_open else v < lo
    bad_hi = v >= hi if hi_open else v > hi
    if bad_lo or bad_hi:
        interval = f"{'(' if lo_open else '['}{lo:g}, {hi:g}{')' if hi_open else ']'}"
        raise SurereachError(f"{name} must be in {interval}, got {value!r}{hint}")


def _check_choice(name: str, value: Any, choices: tuple[str, ...]) -> None:
    if value not in choices:
        raise SurereachError(f"{name} must be one of {', '.join(map(repr, choices))}, got {value!r}")


class _Params:
    """Shared behaviour of the frozen parameter dataclasses."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        names = {f.name for f in fields(cls)}  # type: ignore[arg-type]
        unknown = set(d) - names
        if unknown:
            raise SurereachError(f"unknown {cls.__name__} field(s): {', '.join(sorted(unknown))}; "
                                 f"known fields are {', '.join(sorted(names))}")
        return cls(**d)

    def replace(self, **changes):
        """A copy with some fields changed (validated again)."""
        return dataclasses.replace(self, **changes)  # type: ignore[type-var]


@dataclass(frozen=True)
class LearningParams(_Params):
    """Parameters of learning the body model by motor babbling (Sec. 2.1, 3.2).

    Paper defaults are those of footnote 1 of Sec. 3. The babbling and sparsity
    parameters are ours (the paper gives none); see each field.
    """

    theta_p: float = 0.4
    """TGNG node-creation threshold in posture space (rad), footnote 1: theta_P = .4."""
    theta_l: float = 0.2
    """TGNG node-creation threshold in every location space, footnote 1: theta_L = .2."""
    eps_p: float = 0.075
    """TGNG winner adaptation rate in posture space, footnote 1: eps_P = .075."""
    eps_l: float = 0.2
    """TGNG winner adaptation rate in location spaces, footnote 1: eps_L = .2."""
    alpha: float = 0.15
    """Hebbian learning rate alpha of Eq. 3, footnote 1: alpha = .15."""
    lam: float = 0.6
    """Activity-trace parameter lambda of Eq. 4, footnote 1: lambda = .6 (1 = no trace)."""
    alpha_decay: float = 0.99
    """Decelerating learning rate (footnote 1: .99): a posture node's rate is
    alpha * alpha_decay**n, n counted as `decay_count` says. 1.0 switches it off."""
    decay_count: str = "trace"
    """What n in alpha * alpha_decay**n counts (the paper does not say): "trace" sums
    the node's trace activity a_p over its updates (our default),
    "updates" counts every update of the node however small its trace."""
    location_activity: str = "winner"
    """a_l of Eq. 3 (not specified in the paper): "winner" is 1 for the nearest
    location node and 0 elsewhere; "trace" uses an Eq. 4 trace of location winners."""
    trace_cutoff: float = 1e-2
    """Trace activity below which a node leaves the trace (Eq. 4 never reaches 0;
    ours). Also bounds how many weights a weak, old trace can touch."""
    weight_floor: float = 1e-3
    """Mapping weights decayed below this are dropped from the sparse store (ours);
    a posture node is "connected" to a location node iff it keeps a weight."""
    max_weights: int = 48
    """At most this many location weights are kept per posture node and location
    space; the weakest is replaced when full (ours)."""
    babble_amplitude: float = 0.34
    """Motor babbling: each new random command is uniform in +-this (rad per joint
    per step; clipped to the arm's max_step when executed), Sec. 2.1 "random arm
    movements". Calibrated (README; surereach 0.1: 0.1)."""
    babble_redraw: float = 0.082
    """Motor babbling: probability per step of drawing a new command; otherwise the
    command is held, so movements are smooth (mean hold 1/p = 12 steps). Calibrated
    (README; surereach 0.1: 0.2)."""

    def __post_init__(self) -> None:
        hint = " (a threshold is a distance, so it must be positive)"
        _check_number("theta_p", self.theta_p, 0.0, math.inf, True, True, hint=hint)
        _check_number("theta_l", self.theta_l, 0.0, math.inf, True, True, hint=hint)
        _check_number("eps_p", self.eps_p, 0.0, 1.0, False, False)
        _check_number("eps_l", self.eps_l, 0.0, 1.0, False, False)
        _check_number("alpha", self.alpha, 0.0, 1.0, True, False,
                      hint=" (a learning rate: 1 means immediate weight changes)")
        _check_number("lam", self.lam, 0.0, 1.0, True, False, hint=" (1 means no trace)")
        _check_number("alpha_decay", self.alpha_decay, 0.0, 1.0, True, False,
                      hint=" (1 switches the deceleration off)")
        _check_choice("decay_count", self.decay_count, ("trace", "updates"))
        _check_choice("location_activity", self.location_activity, ("winner", "trace"))
        _check_number("trace_cutoff", self.trace_cutoff, 0.0, 1.0, True, True)
        _check_number("weight_floor", self.weight_floor, 0.0, 1.0, False, True)
        _check_number("max_weights", self.max_weights, 1, 100_000, False, False, integer=True)
        object.__setattr__(self, "max_weights", int(self.max_weights))
        _check_number("babble_amplitude", self.babble_amplitude, 0.0, 10.0, True, False,
                      hint=" (radians per joint per step; commands beyond the arm's max_step are clipped)")
        _check_number("babble_redraw", self.babble_redraw, 0.0, 1.0, True, False)
        if self.trace_length > MAX_TRACE + 1:
            raise SurereachError(f"lam = {self.lam!r} with trace_cutoff = {self.trace_cutoff!r} keeps a trace of "
                                 f"more than {MAX_TRACE:,} nodes; raise lam or trace_cutoff")

    @property
    def trace_length(self) -> int:
        """Most nodes a trace can hold at once (a winner's activity is at most 1)."""
        if self.lam >= 1.0:
            return 1
        decay = math.log1p(-self.lam)
        steps = math.log(self.trace_cutoff) / decay if decay != 0.0 else math.inf
        if not math.isfinite(steps) or steps > MAX_TRACE:
            return MAX_TRACE + 2
        return int(math.ceil(steps)) + 2


@dataclass(frozen=True)
class ReachParams(_Params):
    """Parameters of goal-directed reaching (Sec. 2.2, 3.1); paper defaults where it gives them."""

    tau: float = 0.15
    """Correlation threshold of Eq. 1: posture nodes with w[p, l*] >= tau are goal nodes."""
    xi: float = 0.3
    """Weight factor of Eq. 1: a_ext = w * xi + 1."""
    gamma: float = 0.7
    """Discount factor of the propagation rule, Eq. 2."""
    tolerance: float = 0.2
    """A location goal is reached when the hand is this close to the target. Not in
    the paper; 0.2 = theta_L by default (we report 0.1 too)."""
    posture_tolerance: float = 0.2
    """A posture goal is reached when the arm's current node is a goal node or the
    posture is this close (rad, Euclidean) to the goal posture. Ours."""
    stop_rule: str = "global"
    """When "the highest activated node in posture space is reached" (Sec. 3.1) and the
    target is not, the trial fails. "global": the most active node of the whole
    network (our reading of the paper); "local": any node none of whose non-inhibited
    neighbours is more active."""
    extra_transitions: int = 0
    """Node transitions still allowed after the stop rule fired (0 = the paper). Ours."""
    transition: str = "distance"
    """When to search for a new current node (Sec. 2.2): "distance" after moving at
    least the edge's length d; "nnem" after every movement (mode NNEM forces this)."""
    motor: str = "code"
    """What is executed toward the chosen neighbour: "code" the edge's mean motor
    command (the paper); "node" a step toward the neighbour's node position, scaled to
    the maximum step (an option inside the architecture; benchmarks/reaching_report.md)."""
    inhibition: float = 0.5
    """Inhibition of visited nodes (Sec. 2.2: a visited node becomes "less interesting
    for the arm to aim at"): when the next neighbour is chosen, a node visited k times
    counts with activity * inhibition**k. 0 means a visited node is never aimed at again
    (a node whose neighbours were all visited is then a dead end); our default 0.5 makes
    each visit halve a node's interest, so the arm goes back only when that is clearly
    best and never loops for long. Obstacle-inhibited nodes are never chosen."""
    smoothing: float = 0.0
    """Low-pass filter of executed commands, cmd <- s * previous + (1 - s) * cmd; the
    paper suggests it (Sec. 3.2, "Low-pass filters in the motion generation may
    alleviate this problem"). 0 = none (the paper's system)."""
    approach_steps: int = 0
    """A final approach phase for location goals (ours, benchmarks/reaching_report.md; 0 = none, the
    paper): when the stop rule fires, up to this many damped least-squares steps move
    the sensed hand toward the target, with a Jacobian fitted to learned data only (the
    current node's neighbours and the hand positions the mapping expects for them)."""
    max_edge_steps: int = 20
    """At most this many steps are spent following one edge (guard; ours)."""
    step_cap: int = 2000
    """A trial that has not ended after this many steps fails ("step_cap")."""
    obstacle_margin: float = 0.2
    """Location nodes (and, with obstacle_rule="segments", predicted arm segments)
    within this distance of an obstacle inhibit postures (Sec. 3.2, "neurons near and
    within obstacles"). Ours: theta_L at the defaults; 0.1 let about 3x more trials
    collide, 0.3 left most trials without a free path (benchmarks/reaching_report.py)."""

    obstacle_rule: str = "segments"
    """Which postures obstacles inhibit (Sec. 3.2): "points", those mapped (w >= tau) to
    location nodes near an obstacle; "segments" (default) also those whose arm, as the
    mapping predicts it (strongest location node per space, joined by segments), passes
    near an obstacle: the paper's "postures that are possibly causing crashes"."""

    def __post_init__(self) -> None:
        _check_choice("obstacle_rule", self.obstacle_rule, ("points", "segments"))
        _check_number("tau", self.tau, 0.0, 1.0, False, False)
        _check_number("xi", self.xi, 0.0, math.inf, False, True)
        _check_number("gamma", self.gamma, 0.0, 1.0, True, True)
        _check_number("tolerance", self.tolerance, 0.0, math.inf, True, True)
        _check_number("posture_tolerance", self.posture_tolerance, 0.0, math.inf, True, True)
        _check_choice("stop_rule", self.stop_rule, ("global", "local"))
        _check_number("extra_transitions", self.extra_transitions, 0, 1_000_000, False, False, integer=True)
        _check_choice("transition", self.transition, ("distance", "nnem"))
        _check_choice("motor", self.motor, ("code", "node"))
        _check_number("inhibition", self.inhibition, 0.0, 1.0, False, False)
        _check_number("smoothing", self.smoothing, 0.0, 1.0, False, True)
        _check_number("approach_steps", self.approach_steps, 0, 1_000_000, False, False, integer=True)
        _check_number("max_edge_steps", self.max_edge_steps, 1, 1_000_000, False, False, integer=True)
        _check_number("step_cap", self.step_cap, 1, 10_000_000, False, False, integer=True)
        _check_number("obstacle_margin", self.obstacle_margin, 0.0, math.inf, False, True)
        for name in ("extra_transitions", "approach_steps", "max_edge_steps", "step_cap"):
            object.__setattr__(self, name, int(getattr(self, name)))


def check_mode(mode) -> str:
    """A Table 1 configuration name, case-insensitive."""
    m = str(mode).upper() if isinstance(mode, str) else mode
    if m not in MODES:
        raise SurereachError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    return m
