"""Every parameter of the model, with the paper's defaults, validated in one place.

The paper is Butz et al., "Learning a body model from scratch" (SURE_REACH with
TGNG population codes); section and equation numbers below refer to it. Where the
paper is silent the default is ours, and the docstring says so.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Any

from .errors import SurereachError
from .forward import SLOPES
from .validation import Interval, Options

__all__ = ["LearningParams", "ReachParams", "SurereachError", "MODES"]

MODES = ("STD", "1ACT", "ALLACT", "NNEM")
"""The goal-activation configurations of Table 1."""
MAX_TRACE = 10_000
"""Most nodes an activity trace may hold (memory per learning chunk grows with it)."""


def param(default, constraint: Interval | Options, optional: bool = False):
    """A parameter field: its default and the constraint the base class checks. An optional
    field (one added after model files existed, whose default changes nothing) is left out of
    `stored()` while at its default, so models that do not use it keep their files and
    fingerprints."""
    return field(default=default, metadata={"constraint": constraint, "optional": optional})


_DISTANCE = Interval(0.0, math.inf, "neither", hint=" (a threshold is a distance, so it must be positive)")
_POSITIVE = Interval(0.0, math.inf, "neither")
_NON_NEGATIVE = Interval(0.0, math.inf, "left")
_RATE = Interval(0.0, 1.0)


def _controller_names() -> tuple[str, ...]:
    from .controllers import names
    return names()


class _Params:
    """Shared behaviour of the frozen parameter dataclasses: every field is checked
    against the constraint declared beside it (integers are stored as int)."""

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = f.metadata["constraint"].check(f.name, getattr(self, f.name))
            object.__setattr__(self, f.name, value)

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)  # type: ignore[call-overload]

    def stored(self) -> dict[str, Any]:
        """to_dict() without the optional fields that are at their defaults (what model files keep)."""
        return {f.name: getattr(self, f.name) for f in fields(self)  # type: ignore[arg-type]
                if not (f.metadata["optional"] and getattr(self, f.name) == f.default)}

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

    theta_p: float = param(0.4, _DISTANCE)
    """TGNG node-creation threshold in posture space (rad), footnote 1: theta_P = .4."""
    theta_l: float = param(0.2, _DISTANCE)
    """TGNG node-creation threshold in every location space, footnote 1: theta_L = .2."""
    eps_p: float = param(0.075, _RATE)
    """TGNG winner adaptation rate in posture space, footnote 1: eps_P = .075."""
    eps_l: float = param(0.2, _RATE)
    """TGNG winner adaptation rate in location spaces, footnote 1: eps_L = .2."""
    alpha: float = param(0.15, Interval(0.0, 1.0, "right",
                                        hint=" (a learning rate: 1 means immediate weight changes)"))
    """Hebbian learning rate alpha of Eq. 3, footnote 1: alpha = .15."""
    lam: float = param(0.6, Interval(0.0, 1.0, "right", hint=" (1 means no trace)"))
    """Activity-trace parameter lambda of Eq. 4, footnote 1: lambda = .6 (1 = no trace)."""
    alpha_decay: float = param(0.99, Interval(0.0, 1.0, "right", hint=" (1 switches the deceleration off)"))
    """Decelerating learning rate (footnote 1: .99): a posture node's rate is
    alpha * alpha_decay**n, n counted as `decay_count` says. 1.0 switches it off."""
    decay_count: str = param("trace", Options(("trace", "updates")))
    """What n in alpha * alpha_decay**n counts (the paper does not say): "trace" sums
    the node's trace activity a_p over its updates (our default),
    "updates" counts every update of the node however small its trace."""
    location_activity: str = param("winner", Options(("winner", "trace")))
    """a_l of Eq. 3 (not specified in the paper): "winner" is 1 for the nearest
    location node and 0 elsewhere; "trace" uses an Eq. 4 trace of location winners."""
    trace_cutoff: float = param(1e-2, Interval(0.0, 1.0, "neither"))
    """Trace activity below which a node leaves the trace (Eq. 4 never reaches 0;
    ours). Also bounds how many weights a weak, old trace can touch."""
    weight_floor: float = param(1e-3, Interval(0.0, 1.0, "left"))
    """Mapping weights decayed below this are dropped from the sparse store (ours);
    a posture node is "connected" to a location node iff it keeps a weight."""
    max_weights: int = param(48, Interval(1, 100_000, integer=True))
    """At most this many location weights are kept per posture node and location
    space; the weakest is replaced when full (ours)."""
    babble_amplitude: float = param(0.34, Interval(0.0, 10.0, "right", hint=(
        " (radians per joint per step; commands beyond the arm's max_step are clipped)")))
    """Motor babbling: each new random command is uniform in +-this (rad per joint
    per step; clipped to the arm's max_step when executed), Sec. 2.1 "random arm
    movements". Calibrated (README; surereach 0.1: 0.1)."""
    babble_redraw: float = param(0.082, Interval(0.0, 1.0, "right"))
    """Motor babbling: probability per step of drawing a new command; otherwise the
    command is held, so movements are smooth (mean hold 1/p = 12 steps). Calibrated
    (README; surereach 0.1: 0.2)."""

    exploration: str = param("random", Options(("random", "goal", "curiosity")), optional=True)
    """How the arm explores (ours, beyond the paper; surereach.babbling): "random" motor
    babbling (the paper's); "goal" babbling toward goals along paths across the hand
    space explored so far; "curiosity", goals where the learning progress is highest."""
    explore_every: int = param(1000, Interval(1, 10_000_000, integer=True), optional=True)
    """Goal and curiosity babbling: steps between two snapshots of the body model the
    explorer moves by (ours)."""
    goal_speed: float = param(0.05, _POSITIVE, optional=True)
    """Goal babbling: how far the goal moves along its path per step (hand-space units; ours)."""
    goal_expand: float = param(0.4, _NON_NEGATIVE, optional=True)
    """Goal babbling: targets are uniform within this distance of a learned hand location
    node, so exploration reaches past the region known so far (ours: 2 theta_L)."""
    explore_noise: float = param(0.7, _RATE, optional=True)
    """Goal babbling: the share of the random babbling command (clipped to the largest step)
    in each movement, the rest the body model's step toward the goal (ours: of 0.3-0.8, tried
    on 4 learning runs, seeds 100-103, 20,000 steps, 3 joints, 0.7 and 0.8 reached most goals)."""
    curiosity_mix: float = param(0.2, _RATE, optional=True)
    """Curiosity: the share of targets drawn uniformly over the regions, not by learning
    progress (ours)."""
    alpha_recovery: float = param(0.0, _RATE, optional=True)
    """A learning rate that recovers where the mapping's prediction fails (ours, for a body
    that changes, Eq. 3): when the posture winner holds no weight for the active location
    node, its count n in alpha * alpha_decay**n restarts from 0 and this update's rate is
    at least alpha_recovery * a_p, so what it held of an old body gives way. 0 = off (the paper)."""

    def __post_init__(self) -> None:
        super().__post_init__()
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

    tau: float = param(0.15, _RATE)
    """Correlation threshold of Eq. 1: posture nodes with w[p, l*] >= tau are goal nodes."""
    xi: float = param(0.3, _NON_NEGATIVE)
    """Weight factor of Eq. 1: a_ext = w * xi + 1."""
    gamma: float = param(0.7, Interval(0.0, 1.0, "neither"))
    """Discount factor of the propagation rule, Eq. 2."""
    tolerance: float = param(0.2, _POSITIVE)
    """A location goal is reached when the hand is this close to the target. Not in
    the paper; 0.2 = theta_L by default (we report 0.1 too)."""
    posture_tolerance: float = param(0.2, _POSITIVE)
    """A posture goal is reached when the arm's current node is a goal node or the
    posture is this close (rad, Euclidean) to the goal posture. Ours."""
    stop_rule: str = param("global", Options(("global", "local")))
    """When "the highest activated node in posture space is reached" (Sec. 3.1) and the
    target is not, the trial fails. "global": the most active node of the whole
    network (our reading of the paper); "local": any node none of whose non-inhibited
    neighbours is more active."""
    extra_transitions: int = param(0, Interval(0, 1_000_000, integer=True))
    """Node transitions still allowed after the stop rule fired (0 = the paper). Ours."""
    transition: str = param("distance", Options(("distance", "nnem")))
    """When to search for a new current node (Sec. 2.2): "distance" after moving at
    least the edge's length d; "nnem" after every movement (mode NNEM forces this)."""
    motor: str = param("code", Options(("code", "node")))
    """What is executed toward the chosen neighbour: "code" the edge's mean motor
    command (the paper); "node" a step toward the neighbour's node position, scaled to
    the maximum step (an option inside the architecture; benchmarks/reaching_report.md)."""
    inhibition: float = param(0.5, _RATE)
    """Inhibition of visited nodes (Sec. 2.2: a visited node becomes "less interesting
    for the arm to aim at"): when the next neighbour is chosen, a node visited k times
    counts with activity * inhibition**k. 0 means a visited node is never aimed at again
    (a node whose neighbours were all visited is then a dead end); our default 0.5 makes
    each visit halve a node's interest, so the arm goes back only when that is clearly
    best and never loops for long. Obstacle-inhibited nodes are never chosen."""
    smoothing: float = param(0.0, Interval(0.0, 1.0, "left"))
    """Low-pass filter of executed commands, cmd <- s * previous + (1 - s) * cmd; the
    paper suggests it (Sec. 3.2, "Low-pass filters in the motion generation may
    alleviate this problem"). 0 = none (the paper's system)."""
    approach_steps: int = param(0, Interval(0, 1_000_000, integer=True))
    """A final approach phase for location goals (ours, benchmarks/reaching_report.md; 0 = none, the
    paper): when the stop rule fires, up to this many damped least-squares steps move
    the sensed hand toward the target, with a Jacobian fitted to learned data only (the
    current node's neighbours and the hand positions the mapping expects for them)."""
    max_edge_steps: int = param(20, Interval(1, 1_000_000, integer=True))
    """At most this many steps are spent following one edge (guard; ours)."""
    step_cap: int = param(2000, Interval(1, 10_000_000, integer=True))
    """A trial that has not ended after this many steps fails ("step_cap")."""
    obstacle_margin: float = param(0.2, _NON_NEGATIVE)
    """Location nodes (and, with obstacle_rule="segments", predicted arm segments)
    within this distance of an obstacle inhibit postures (Sec. 3.2, "neurons near and
    within obstacles"). Ours: theta_L at the defaults; 0.1 let about 3x more trials
    collide, 0.3 left most trials without a free path (benchmarks/reaching_report.py)."""

    obstacle_rule: str = param("segments", Options(("points", "segments")))
    """Which postures obstacles inhibit (Sec. 3.2): "points", those mapped (w >= tau) to
    location nodes near an obstacle; "segments" (default) also those whose arm, as the
    mapping predicts it (strongest location node per space, joined by segments), passes
    near an obstacle: the paper's "postures that are possibly causing crashes"."""

    controller: str = param("graph", Options(_controller_names))
    """Which controller reaches (surereach.controllers): "graph", the paper's (Sec. 2.2);
    "graph" with approach_steps > 0 runs "approach", the graph controller with the final
    approach phase. Controllers registered later are accepted too."""
    slopes: str = param("hinge", Options(SLOPES))
    """Ours, the straight controller's: the learned forward model's slopes (surereach.forward.SLOPES),
    "hinge" (the learned arm points as a chain of hinges) or "fit" (each node's least-squares fit)."""


def check_mode(mode) -> str:
    """A Table 1 configuration name, case-insensitive."""
    m = str(mode).upper() if isinstance(mode, str) else mode
    if m not in MODES:
        raise SurereachError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    return m
