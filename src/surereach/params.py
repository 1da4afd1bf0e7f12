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

from . import registry
from .errors import SurereachError
from .validation import Interval, JointGroups, Options

__all__ = ["LearningParams", "ReachParams", "Params", "NoParams", "Composed", "param", "SurereachError", "MODES", "SHARED"]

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


_controller_names = registry.CONTROLLERS.names
_strategy_names = registry.STRATEGIES.names


class Params:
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
class NoParams(Params):
    """The own parameters of a component (controller, exploration strategy) that has none."""


class Composed(Params):
    """Parameters spelled flat that hold a chosen component's own parameters: a choice field
    (`_choice`, e.g. ReachParams.controller) names a registered component, whose own frozen
    dataclass (its `.params`) is kept in the `_own` field; the other fields are shared.

    ``Cls(choice=name, shared=..., own_field=...)`` routes each keyword; the component's own
    fields read back as attributes. A keyword the chosen component does not read is refused
    in one line naming the component and the parameter; stored data (`from_dict`) may hold
    other components' fields (older files held them all), which are dropped: the component
    never read them.
    """

    _choice = ""
    _own = ""
    _kind = ""
    """What the components are called in messages ("controller", "strategy")."""

    @classmethod
    def _registry(cls) -> dict:
        raise NotImplementedError

    @classmethod
    def check_component(cls, name: str, params: type) -> None:
        """Refuse a component's own parameter class that is not a frozen Params dataclass or
        that redefines a shared field (what `register` checks of a controller or strategy)."""
        what = f"{cls._kind} {name!r}"
        if not (isinstance(params, type) and issubclass(params, Params) and dataclasses.is_dataclass(params)
                and params.__dataclass_params__.frozen):
            raise SurereachError(f"{what}: its params must be a frozen dataclass subclassing surereach.params.Params "
                                 f"(fields made with surereach.params.param), got {params!r}")
        clash = {f.name for f in fields(params)} & {f.name for f in fields(cls)}
        if clash:
            raise SurereachError(f"{what}: its params may not redefine the shared field(s) {', '.join(sorted(clash))}")

    @classmethod
    def _reads(cls, entry) -> tuple[str, ...]:
        """The shared fields a component reads (all, unless it says otherwise)."""
        return cls._shared()

    @classmethod
    def _shared(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls) if f.name not in (cls._choice, cls._own))

    def __init__(self, **kw) -> None:
        self._build(kw, set(kw))

    def _check(self) -> None:
        """Checks across fields, after they are set."""

    def _build(self, flat: dict, explicit: set) -> None:
        flat = dict(flat)
        registry = self._registry()
        choice = next(f for f in fields(self) if f.name == self._choice)
        name = choice.metadata["constraint"].check(self._choice, flat.pop(self._choice, choice.default))
        entry = registry[name]
        given = flat.pop(self._own, None)
        own_names = {f.name for f in fields(entry.params)}
        if given is not None and not isinstance(given, entry.params):
            raise SurereachError(f"{self._own} of the {name} {self._kind} must be a {entry.params.__name__}, "
                                 f"got {type(given).__name__}")
        shared, reads = set(self._shared()), set(self._reads(entry))
        own = {}
        for key, value in flat.items():
            if key in own_names:
                own[key] = value
            elif key in shared:
                if key not in reads and key in explicit:
                    raise SurereachError(self._not_read(name, key))
            elif self._default_anywhere(key) is _NO_DEFAULT:
                known = sorted({f.name for e in registry.values() for f in fields(e.params)} | shared | {self._choice})
                raise SurereachError(f"unknown {type(self).__name__} field {key!r}; known fields are "
                                     f"{', '.join(known)}")
            elif key in explicit:
                raise SurereachError(self._not_read(name, key))
        base = given if given is not None else entry.params()
        object.__setattr__(self, self._choice, name)
        object.__setattr__(self, self._own, base.replace(**own) if own else base)
        for f in fields(self):
            if f.name in shared:
                value = flat.get(f.name, f.default)
                object.__setattr__(self, f.name, f.metadata["constraint"].check(f.name, value))
        self._check()

    def __getattr__(self, name: str):
        # only reached when normal lookup fails: a field of the component's own parameters
        if name.startswith("_"):
            raise AttributeError(name)
        own = getattr(self, self._own)
        if any(f.name == name for f in fields(own)):
            return getattr(own, name)
        raise AttributeError(f"{type(self).__name__}: {self._not_read(getattr(self, self._choice), name)}")

    def _flat(self, own: dict) -> dict[str, Any]:
        out: dict[str, Any] = {}
        for f in fields(self):
            if f.name == self._choice:
                out[f.name] = getattr(self, f.name)
                out.update(own)
            elif f.name != self._own:
                out[f.name] = getattr(self, f.name)
        return out

    def to_dict(self) -> dict[str, Any]:
        """Flat: the shared fields, the choice, and the chosen component's own fields."""
        return self._flat(getattr(self, self._own).to_dict())

    def stored(self) -> dict[str, Any]:
        """to_dict() without the optional fields that are at their defaults (what model files keep)."""
        d = self._flat(getattr(self, self._own).stored())
        return {k: v for k, v in d.items() if not any(
            f.name == k and f.metadata["optional"] and v == f.default for f in fields(self))}

    @classmethod
    def fields_of(cls, name: str | None = None) -> list:
        """The dataclass fields a component reads (the default one's if None): the shared ones it
        uses, then its own."""
        entry = cls._registry()[name if name is not None else _default(cls, cls._choice)]
        reads = set(cls._reads(entry))
        return [f for f in fields(cls) if f.name in reads] + list(fields(entry.params))

    @classmethod
    def describe(cls, name: str | None = None) -> list[dict[str, Any]]:
        """The fields a component reads as plain data (name, default, owner "shared" or the
        component, and the constraint: kind "choice" with choices, or "integer"/"number" with
        lo, hi and the interval written out), for forms such as the explorer's."""
        name = name if name is not None else _default(cls, cls._choice)
        if name not in cls._registry():
            raise SurereachError(f"{cls._choice} must be one of {', '.join(map(repr, cls._registry()))}, got {name!r}")
        out = []
        shared = set(cls._shared())
        for f in cls.fields_of(name):
            c = f.metadata["constraint"]
            d = {"name": f.name, "default": f.default, "owner": "shared" if f.name in shared else name}
            if isinstance(c, Options):
                d.update(kind="choice", choices=list(c.values()))
            elif isinstance(c, JointGroups):
                d.update(kind="groups", interval=c.describe())
            else:
                d.update(kind="integer" if c.integer else "number", lo=c.lo if math.isfinite(c.lo) else None,
                         hi=c.hi if math.isfinite(c.hi) else None, interval=c.describe())
            out.append(d)
        return out

    @classmethod
    def from_dict(cls, d: dict[str, Any]):
        """From stored data: a field of another component, which the chosen one never read, is
        dropped (older results and files held every component's fields); user input goes
        through the constructor, which refuses it."""
        if not isinstance(d, dict):
            raise SurereachError(f"{cls.__name__}.from_dict takes a dict, got {type(d).__name__}")
        self = cls.__new__(cls)
        self._build(cls._legacy(dict(d)), set())
        return self

    @classmethod
    def _legacy(cls, d: dict) -> dict:
        """Stored data of older versions in today's spelling."""
        return d

    def replace(self, **changes):
        """A copy with some fields changed (validated again; changing the component keeps the
        fields the new one reads and refuses changed ones it does not)."""
        # what was set beside the defaults counts as given: a new component that does not read it refuses it
        own = getattr(self, self._own)
        given = set(changes) | {f.name for f in fields(own) if not _at_default(own, f.name)}
        new = type(self).__new__(type(self))
        new._build({**self.to_dict(), **changes}, given)
        return new

    def __reduce__(self):
        return (_from_dict, (type(self), self.to_dict()))

    @classmethod
    def _default_anywhere(cls, name: str):
        """The default of a field some registered component declares (_NO_DEFAULT if none does)."""
        for e in cls._registry().values():
            for f in fields(e.params):
                if f.name == name:
                    return f.default
        return _NO_DEFAULT

    @classmethod
    def _not_read(cls, name: str, key: str) -> str:
        shared = key in cls._shared()
        owners = [n for n, e in cls._registry().items()
                  if any(f.name == key for f in fields(e.params)) or (shared and key in cls._reads(e))]
        if not owners:
            return f"no {cls._kind} has a parameter {key!r}"
        return f"the {name} {cls._kind} does not read {key}: it is a parameter of {cls.owners_phrase(owners)}"

    @classmethod
    def owners_phrase(cls, owners) -> str:
        """"the graph controller", "the graph and approach controllers", ... (for messages and --help)."""
        listed = owners[0] if len(owners) == 1 else ", ".join(owners[:-1]) + " and " + owners[-1]
        kind = cls._kind
        if len(owners) > 1:
            kind = kind[:-1] + "ies" if kind.endswith("y") else kind + "s"
        return f"the {listed} {kind}"


def _from_dict(cls, d):
    return cls.from_dict(d)


def _default(cls, name: str):
    return next(f.default for f in fields(cls) if f.name == name)


def _at_default(params, name: str) -> bool:
    return any(f.name == name and getattr(params, name) == f.default for f in fields(params))


_NO_DEFAULT = object()


@dataclass(frozen=True, init=False)
class LearningParams(Composed):
    """Parameters of learning the body model by motor babbling (Sec. 2.1, 3.2).

    Paper defaults are those of footnote 1 of Sec. 3. The babbling and sparsity
    parameters are ours (the paper gives none); see each field. The exploration strategy's
    own parameters are spelled flat beside them (``LearningParams(exploration="goal",
    goal_speed=0.1)``) and kept in ``exploration_params``; one the chosen strategy does not
    read is refused.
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

    exploration: str = param("random", Options(_strategy_names), optional=True)
    """How the arm explores (surereach.exploration): "random" motor babbling (the paper's);
    "goal" babbling toward goals along paths across the hand space explored so far (ours);
    "curiosity", goals where the learning progress is highest (ours). Strategies registered
    later are accepted too."""
    exploration_params: Params = field(default=None, metadata={"constraint": None, "optional": False})
    """The strategy's own parameters (its Strategy.params dataclass, e.g.
    surereach.exploration.goal.GoalParams), built from the flat keywords; its fields read back
    as attributes of the LearningParams."""
    alpha_recovery: float = param(0.0, _RATE, optional=True)
    """A learning rate that recovers where the mapping's prediction fails (ours, for a body
    that changes, Eq. 3): when the posture winner holds no weight for the active location
    node, its count n in alpha * alpha_decay**n restarts from 0 and this update's rate is
    at least alpha_recovery * a_p, so what it held of an old body gives way. 0 = off (the paper)."""

    posture_modules: Any = param(None, JointGroups(), optional=True)
    """The posture space as one network (None, the paper's) or as modules of at most three
    joints each, every module a TGNG of its joint group with its own limb frame space and
    mapping (the paper's outlook, MMF; surereach.modular): "auto" groups the chain by the rule
    of surereach.modular.auto_groups, or give the groups ((0, 1, 2), (3, 4), (5, 6)). Ours."""

    _choice, _own, _kind = "exploration", "exploration_params", "strategy"

    @classmethod
    def for_arm(cls, arm, **changes) -> "LearningParams":
        """The recommended learning parameters for `arm`: the paper's thresholds carried over
        by scale, theta_P = 0.4 sqrt(n_joints / 3) (a node spans about as much of the diagonal
        of posture space; the rule of the many-joint benchmarks) and theta_L = 0.2 reach / 1.74
        (the default planar arm's reach), to 3 significant digits, and so a goal-babbling
        strategy's goal_speed and goal_expand (lengths in hand space); the rest the defaults. At
        the default planar arm these are the defaults. `changes` override any field."""
        joints, workspace = arm_scale(arm)
        scaled = {"theta_p": _sig3(0.4 * joints), "theta_l": _sig3(0.2 * workspace)}
        if changes.get("exploration", "random") != "random":
            entry = registry.STRATEGIES.lookup(changes["exploration"])
            for name, default in (("goal_speed", 0.05), ("goal_expand", 0.4)):    # hand-space lengths
                if entry.params is not None and name in {f.name for f in fields(entry.params)}:
                    scaled[name] = _sig3(default * workspace)
        return cls(**{**scaled, **changes})

    @classmethod
    def _registry(cls) -> dict:
        return registry.STRATEGIES

    def _check(self) -> None:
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


def recommended(cls, arm, **changes):
    """The parameters (`cls`: LearningParams or ReachParams) a command uses for `arm` when the
    user gives `changes` only: ``cls.for_arm`` where the arm scales its defaults
    (Arm.scaled_defaults), else the paper's defaults as they are."""
    return cls.for_arm(arm, **changes) if arm.scaled_defaults else cls(**changes)


def arm_scale(arm) -> tuple[float, float]:
    """How an arm's spaces compare with the default planar arm's, for the ``for_arm``
    parameters: (sqrt(n_joints / 3), the diagonal of posture space grows so; reach / the
    default arm's reach, the size of the workspace)."""
    from .arms.planar import DEFAULT_LENGTHS
    return math.sqrt(arm.n_joints / 3), arm.reach / float(sum(DEFAULT_LENGTHS))


def _sig3(v: float) -> float:
    return float(f"{v:.3g}")


TOLERANCE = 0.2
"""The distance of the hand from a location target at which it counts as reached, by default
(ReachParams.tolerance; the environment, the true arm's feasibility test and the sequence
ceiling default to it too)."""


@dataclass(frozen=True, init=False)
class ReachParams(Composed):
    """Parameters of goal-directed reaching (Sec. 2.2, 3.1): the fields every controller
    shares, the controller's name and the controller's own parameters.

    Spelled flat: ``ReachParams(controller="graph", inhibition=0.3, tolerance=0.1)``; the
    controller's own fields (here inhibition) go to its parameter dataclass
    (``controller_params``, e.g. :class:`surereach.controllers.graph.GraphParams`) and read
    back as attributes (``p.inhibition``). A parameter the chosen controller does not read
    is refused, naming the controller and the parameter.
    """

    tau: float = param(0.15, _RATE)
    """Correlation threshold of Eq. 1: posture nodes with w[p, l*] >= tau are goal nodes."""
    xi: float = param(0.3, _NON_NEGATIVE)
    """Weight factor of Eq. 1: a_ext = w * xi + 1."""
    gamma: float = param(0.7, Interval(0.0, 1.0, "neither"))
    """Discount factor of the propagation rule, Eq. 2."""
    tolerance: float = param(TOLERANCE, _POSITIVE)
    """A location goal is reached when the hand is this close to the target (in the units of
    hand space, metres). Not in the paper; 0.2 = theta_L by default (we report 0.1 too)."""
    posture_tolerance: float = param(0.2, _POSITIVE)
    """A posture goal is reached when the arm's current node is a goal node or the
    posture is this close (rad, Euclidean) to the goal posture. Ours."""
    step_cap: int = param(2000, Interval(1, 10_000_000, integer=True))
    """A trial that has not ended after this many steps fails ("step_cap")."""
    controller: str = param("graph", Options(_controller_names))
    """Which controller reaches (surereach.controllers): "graph", the paper's (Sec. 2.2);
    "approach", the graph controller with a final approach phase; "straight", the hand
    straight to the target from the learned forward model. Controllers registered later
    are accepted too."""
    controller_params: Params = field(default=None, metadata={"constraint": None, "optional": False})
    """The controller's own parameters (its Controller.params dataclass), built from the
    flat keywords; its fields read back as attributes of the ReachParams."""

    _choice, _own, _kind = "controller", "controller_params", "controller"

    @classmethod
    def for_arm(cls, arm, **changes) -> "ReachParams":
        """The recommended reaching parameters for `arm`: the tolerances carried over by scale as
        LearningParams.for_arm's thresholds (tolerance 0.2 reach / 1.74, posture_tolerance
        0.2 sqrt(n_joints / 3)), for a body that is not a planar chain (Arm.planar_chain) the
        straight controller's slopes "near" (its hinge slopes read a planar chain), its
        Jacobian "refined" by the executed steps (the fitted slopes of a 3-D body err by a
        third or more) and its clearances scaled so, the rest the defaults. `changes` override any field."""
        joints, workspace = arm_scale(arm)
        if not arm.planar_chain and changes.get("controller") == "straight":
            # hinge slopes read a planar chain; the clearances are lengths of the planar workspace
            changes = {"slopes": "near", "jacobian": "refined", "clearance": _sig3(0.05 * workspace),
                       "node_clearance": _sig3(0.1 * workspace), **changes}
        return cls(**{"tolerance": _sig3(0.2 * workspace), "posture_tolerance": _sig3(0.2 * joints), **changes})

    @classmethod
    def _registry(cls) -> dict:
        return registry.CONTROLLERS

    @classmethod
    def _reads(cls, entry) -> tuple[str, ...]:
        return entry.shared

    @classmethod
    def _legacy(cls, d: dict) -> dict:
        # surereach 0.2 spelled the approach controller "graph" with approach_steps > 0
        if d.get("controller", "graph") == "graph" and d.get("approach_steps", 0) not in (0, None):
            d["controller"] = "approach"
        return d


SHARED = ReachParams._shared()
"""The ReachParams fields every controller may read (a controller declares which it does:
Controller.shared); the others are the chosen controller's own (Controller.params)."""


def check_mode(mode) -> str:
    """A Table 1 configuration name, case-insensitive."""
    m = str(mode).upper() if isinstance(mode, str) else mode
    if m not in MODES:
        raise SurereachError(f"mode must be one of {', '.join(MODES)}, got {mode!r}")
    return m
