"""Each experiment of the paper as one documented, frozen dataclass (its defaults are the
paper's settings) that expands into independent runs: one run = learn + evaluate.

A run is described by plain data (`RunSpec`): the experiment's name, the full
configuration of that run (JSON), its hash, and the learning seed. The hash and the seed
key the run in the results store, so a rerun skips what is done.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from typing import ClassVar

from ..arms import Arm, PlanarArm, arm_from_dict
from ..control import ANTICIPATION
from ..controllers import names as controller_names
from ..errors import SurereachError
from ..evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
from ..exploration import names as strategy_names
from ..params import MODES, LearningParams, ReachParams, check_mode
from ..validation import Interval, check_int

__all__ = ["config_hash", "normalize", "RunSpec", "Table1", "Sweep", "Obstacles", "Large", "Exploration",
           "BodyChange", "Flexibility", "EXPERIMENTS", "NAMES", "SWEEP_VALUES", "SWEEP_FIELDS", "CHANGES", "jointed_arm",
           "changed_arm"]


@dataclass(frozen=True)
class RunSpec:
    """One run: what to compute (config), under which name, with which learning seed."""

    experiment: str
    config: dict
    seed: int

    @property
    def config_hash(self) -> str:
        return config_hash(self.config)

    @property
    def key(self) -> str:
        return f"surereach-{self.experiment}-{self.config_hash}-{self.seed}"

    def to_dict(self) -> dict:
        return {"experiment": self.experiment, "config": self.config, "seed": self.seed}


def normalize(config):
    """The configuration with every arm, learning and reach dict completed by its class's
    defaults. A parameter added later with a default that changes nothing (the project's
    rule for new parameters) thus leaves the hash of an older run's configuration as it was
    once the older configuration is normalized: stored rows are re-keyed, not recomputed."""
    if isinstance(config, list):
        return [normalize(v) for v in config]
    if not isinstance(config, dict):
        return config
    out = {}
    for k, v in config.items():
        if k == "arm" and isinstance(v, dict):
            v = arm_from_dict(v).to_dict()
        elif k == "learning" and isinstance(v, dict):
            v = LearningParams.from_dict(v).to_dict()
        elif k == "reach" and isinstance(v, dict):
            v = ReachParams.from_dict(v).to_dict()
        else:
            v = normalize(v)
        out[k] = v
    return out


def config_hash(config: dict) -> str:
    """Hash of a run configuration (normalized, so older rows keep their identity)."""
    try:
        raw = json.dumps(config, sort_keys=True)
    except (TypeError, ValueError):
        return _hash_of(config)
    return _hash_of_json(raw)


def _hash_of(config) -> str:
    return hashlib.sha256(json.dumps(normalize(config), sort_keys=True).encode()).hexdigest()[:16]


@functools.lru_cache(maxsize=4096)
def _hash_of_json(raw: str) -> str:
    # a report hashes the same few configurations thousands of times, and normalizing one
    # builds and validates its parameter dataclasses
    return _hash_of(json.loads(raw))


@dataclass(frozen=True)
class _Experiment:
    runs: int = 100
    """Independent learning runs per setting (Sec. 3: results average 100 runs)."""
    sets: int = 20
    """Sets of 702 start-goal trials each run is evaluated on (Sec. 3: 20 identical sets)."""
    seed: int = 0
    """Run k learns with seed + k; the start-goal sets are drawn from seed, seed + 1, ..."""
    steps: int = 100_000
    """Learning steps per run (Sec. 3: T = 100,000)."""
    learning: LearningParams = field(default_factory=LearningParams)
    """Learning parameters (paper defaults)."""
    reach: ReachParams = field(default_factory=ReachParams)
    """Reaching parameters (paper defaults)."""
    arm: Arm = field(default_factory=PlanarArm)
    """The arm (our calibrated default planar geometry, or any surereach.arms.Arm)."""

    name: ClassVar[str] = ""
    planar_only: ClassVar[str] = ""
    """Why the experiment needs a planar arm (its scene or its arms are the plane's), or ""."""

    def __post_init__(self) -> None:
        for name, minimum in (("runs", 1), ("sets", 1), ("steps", 1), ("seed", 0)):
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum))
        if self.planar_only and not self.arm.planar_chain:
            raise SurereachError(f"the {self.name} experiment needs a planar chain ({self.planar_only}); "
                                 f"this arm is of kind {self.arm.kind!r}: table1, sweep and large run on "
                                 "any arm")

    def _base(self, learning: LearningParams | None = None) -> dict:
        return {"kind": self.name, "steps": self.steps, "sets": self.sets, "eval_seed": self.seed,
                "arm": self.arm.to_dict(), "learning": (learning or self.learning).to_dict(),
                "reach": self.reach.to_dict()}

    def settings(self) -> list[dict]:
        """The run configurations of one learning run each (several for a sweep)."""
        return [self._base()]

    def tasks(self) -> list[RunSpec]:
        return [RunSpec(self.name, cfg, self.seed + k) for cfg in self.settings() for k in range(self.runs)]

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["learning"], d["reach"], d["arm"] = self.learning.to_dict(), self.reach.to_dict(), self.arm.to_dict()
        return {"name": self.name, **{k: list(v) if isinstance(v, tuple) else v for k, v in d.items()}}


@dataclass(frozen=True)
class Table1(_Experiment):
    """Table 1: location goals in the configurations STD, 1ACT, ALLACT, NNEM at the defaults."""

    modes: tuple[str, ...] = MODES
    """Configurations evaluated on every run."""
    name: ClassVar[str] = "table1"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "modes", tuple(check_mode(m) for m in self.modes))

    def settings(self) -> list[dict]:
        return [{**self._base(), "modes": list(self.modes)}]


SWEEP_VALUES = {
    "alpha": (0.04, 0.1, 0.15, 0.2, 0.3, 0.5, 0.7, 1.0),
    "lambda": (0.1, 0.2, 0.4, 0.6, 0.8, 1.0),
    "theta_p": (0.6, 0.5, 0.4, 0.35, 0.3),
    "theta_l": (0.3, 0.25, 0.2, 0.15, 0.1),
}
"""Fig. 2's parameters and our default grids (the paper: alpha from 0.04 to 1.0)."""

SWEEP_FIELDS = {"alpha": "alpha", "lambda": "lam", "theta_p": "theta_p", "theta_l": "theta_l"}
"""The LearningParams field each sweep parameter varies."""


@dataclass(frozen=True)
class Sweep(_Experiment):
    """Fig. 2: goals reached and QoP (STD, location goals) against one learning parameter."""

    param: str = "alpha"
    """The parameter varied: alpha, lambda, theta_p or theta_l (Fig. 2 a-d)."""
    values: tuple[float, ...] = ()
    """Its values (default: SWEEP_VALUES[param])."""
    name: ClassVar[str] = "sweep"

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.param not in SWEEP_FIELDS:
            raise SurereachError(f"--param must be one of {', '.join(SWEEP_FIELDS)}, got {self.param!r}")
        try:
            values = tuple(float(v) for v in (self.values or SWEEP_VALUES[self.param]))
        except (TypeError, ValueError) as exc:
            raise SurereachError(f"the values of {self.param} must be numbers, got {self.values!r}") from exc
        for v in values:  # validated by LearningParams, with its message
            self.learning.replace(**{SWEEP_FIELDS[self.param]: v})
        object.__setattr__(self, "values", values)

    def settings(self) -> list[dict]:
        out = []
        for v in self.values:
            learning = self.learning.replace(**{SWEEP_FIELDS[self.param]: v})
            out.append({**self._base(learning), "modes": ["STD"], "param": self.param, "value": v})
        return out


@dataclass(frozen=True)
class Obstacles(_Experiment):
    """Fig. 3: one reaching movement without and with two square obstacles, and the 702
    trials (STD) without and with the obstacles."""

    obstacles: tuple[tuple[float, float, float, float], ...] = FIG3_OBSTACLES
    """The obstacles (x0, y0, x1, y1); our two squares (evaluation.FIG3_OBSTACLES)."""
    start: tuple[float, ...] = FIG3_START
    """Start posture of the Fig. 3 movement."""
    target: tuple[float, float] = FIG3_TARGET
    """Target of the Fig. 3 movement."""
    name: ClassVar[str] = "obstacles"
    planar_only: ClassVar[str] = "its scene is the plane's Fig. 3"

    def settings(self) -> list[dict]:
        return [{**self._base(), "modes": ["STD"], "obstacles": [list(o) for o in self.obstacles],
                 "start": list(self.start), "target": list(self.target)}]


@dataclass(frozen=True)
class Large(_Experiment):
    """Figs. 4-5: theta_P = 0.2, theta_L = 0.05, 500,000 steps, evaluated at checkpoints
    for location and posture goals (STD), with the network sizes."""

    runs: int = 5
    """The paper reports "slightly more involved runs" without a count; ours: 5."""
    sets: int = 2
    """Sets of 702 trials per checkpoint (ours)."""
    steps: int = 500_000
    learning: LearningParams = field(default_factory=lambda: LearningParams(theta_p=0.2, theta_l=0.05))
    checkpoints: int = 10
    """Evaluations at steps/checkpoints, 2 steps/checkpoints, ..., steps."""
    name: ClassVar[str] = "large"

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "checkpoints", check_int("checkpoints", self.checkpoints, 1))

    def settings(self) -> list[dict]:
        return [{**self._base(), "checkpoints": self.checkpoints}]




def jointed_arm(joints: int, arm: PlanarArm, learning: LearningParams) -> tuple[PlanarArm, LearningParams]:
    """The arm and learning parameters of the exploration experiment for `joints` joints: for 3,
    the given ones; otherwise the arms of the joints benchmarks (reach 2.4 in `joints` equal
    segments, limits +-2, the other measures as `arm`'s first joint) with theta_P = theta_P
    sqrt(joints / 3), so a node spans about as much of each joint's range."""
    if joints == 3:
        return arm, learning
    other = PlanarArm([2.4 / joints] * joints, joint_limits=(-2.0, 2.0), max_step=float(arm.max_step[0]),
                      noise=arm.noise)
    return other, learning.replace(theta_p=learning.theta_p * math.sqrt(joints / 3))


@dataclass(frozen=True)
class Exploration(_Experiment):
    """Learning curves of the exploration strategies (ours, beyond the paper): goals reached and
    QoP (STD, location goals) against learning steps for random babbling, goal babbling and
    curiosity, on the 3-joint arm and on more joints."""

    runs: int = 10
    """Learning runs per strategy and arm."""
    sets: int = 1
    """Sets of 702 trials per checkpoint."""
    steps: int = 100_000
    """The 3-joint curve's last checkpoint (the paper's T)."""
    strategies: tuple[str, ...] = field(default_factory=strategy_names)
    """The strategies compared (LearningParams.exploration; default every registered one)."""
    joints: tuple[int, ...] = (3, 7)
    """The arms: 3 joints (the experiment's arm) and others (jointed_arm)."""
    checkpoints: tuple[int, ...] = (2_000, 5_000, 10_000, 20_000, 50_000)
    """Learning steps at which the 3-joint models are also evaluated (and at `steps`)."""
    checkpoints_more: tuple[int, ...] = (10_000, 20_000, 50_000, 100_000, 200_000, 500_000)
    """Learning steps at which the models of more joints are evaluated."""
    name: ClassVar[str] = "exploration"
    planar_only: ClassVar[str] = "its arms of more joints are planar chains"

    def __post_init__(self) -> None:
        super().__post_init__()
        for s in self.strategies:
            if s not in strategy_names():
                raise SurereachError(f"--strategies must be among {', '.join(strategy_names())}, got {s!r}")
        if not self.strategies or not self.joints:
            raise SurereachError("the exploration experiment needs at least one strategy and one arm")
        object.__setattr__(self, "joints", tuple(check_int("joints", j, 2, "at least 2") for j in self.joints))
        for name in ("checkpoints", "checkpoints_more"):
            marks = tuple(sorted({check_int(name, m, 1) for m in getattr(self, name)}))
            object.__setattr__(self, name, marks)

    def marks(self, joints: int) -> list[int]:
        """The learning steps a model of `joints` joints is evaluated at."""
        if joints == 3:
            return sorted({m for m in self.checkpoints if m < self.steps} | {self.steps})
        return list(self.checkpoints_more)

    def settings(self) -> list[dict]:
        out = []
        for j in self.joints:
            arm, learning = jointed_arm(j, self.arm, self.learning)
            for strategy in self.strategies:
                base = self._base(learning.replace(exploration=strategy))
                base["arm"], base["steps"] = arm.to_dict(), self.marks(j)[-1]
                out.append({**base, "joints": j, "strategy": strategy, "checkpoints": self.marks(j)})
        return out


CHANGES = ("tool", "shorter", "range")
"""The body changes: a tool lengthening the last segment, a shorter last segment, a joint
range shrunk."""


def changed_arm(arm: PlanarArm, change: str, tool: float = 0.3, shorter: float = 0.15, joint: int = 1,
                factor: float = 0.5) -> PlanarArm:
    """`arm` after a change: "tool" lengthens the last segment by `tool`, "shorter" shortens it
    by `shorter`, "range" shrinks joint `joint`'s range about its middle by `factor`."""
    lengths, lim = arm.lengths.tolist(), arm.joint_limits.copy()
    if change == "tool":
        lengths[-1] += tool
    elif change == "shorter":
        if lengths[-1] - shorter <= 0:
            raise SurereachError(f"the last segment ({lengths[-1]}) is not longer than the shortening {shorter}")
        lengths[-1] -= shorter
    elif change == "range":
        if not 0 <= joint < arm.n_joints:
            raise SurereachError(f"the joint whose range shrinks must be 0 to {arm.n_joints - 1}, got {joint}")
        mid, half = lim[joint].mean(), (lim[joint, 1] - lim[joint, 0]) / 2
        lim[joint] = (mid - factor * half, mid + factor * half)
    else:
        raise SurereachError(f"a body change must be one of {', '.join(CHANGES)}, got {change!r}")
    return PlanarArm(lengths, lim, arm.max_step, arm.noise)


@dataclass(frozen=True)
class BodyChange(_Experiment):
    """A body that changes (ours, beyond the paper): learn `steps` steps on the arm, change it
    (a tool, a shorter segment, a joint range halved), continue learning; goals reached and
    QoP (STD) against the steps after the change, with and without the learning rates'
    recovery (LearningParams.alpha_recovery), beside learning from scratch on the new body."""

    runs: int = 10
    sets: int = 1
    changes: tuple[str, ...] = CHANGES
    """The changes (changed_arm)."""
    recovery: tuple[float, ...] = (0.0, 0.5)
    """The values of alpha_recovery compared (0: the paper's learning)."""
    after: tuple[int, ...] = (1_000, 2_000, 5_000, 10_000, 20_000, 50_000, 100_000)
    """Steps after the change (and, from scratch, of learning) at which the models are evaluated."""
    tool: float = 0.3
    """How much the tool lengthens the last segment."""
    shorter: float = 0.15
    """How much the shorter last segment lost."""
    joint: int = 1
    """The joint whose range shrinks (0 = shoulder)."""
    factor: float = 0.5
    """The share of its range it keeps."""
    name: ClassVar[str] = "body-change"
    planar_only: ClassVar[str] = "its changes lengthen and shorten planar segments"

    def __post_init__(self) -> None:
        super().__post_init__()
        for c in self.changes:
            changed_arm(self.arm, c, self.tool, self.shorter, self.joint, self.factor)   # validated there
        if not self.changes or not self.recovery:
            raise SurereachError("the body-change experiment needs at least one change and one recovery value")
        for r in self.recovery:
            self.learning.replace(alpha_recovery=r)
        object.__setattr__(self, "recovery", tuple(float(r) for r in self.recovery))
        object.__setattr__(self, "after", tuple(sorted({check_int("after", a, 1) for a in self.after})))
        if not 0.0 < self.factor < 1.0:
            raise SurereachError(f"factor must be in (0, 1), got {self.factor!r}")

    def settings(self) -> list[dict]:
        out = []
        for c in self.changes:
            new = changed_arm(self.arm, c, self.tool, self.shorter, self.joint, self.factor).to_dict()
            for r in self.recovery:
                out.append({**self._base(self.learning.replace(alpha_recovery=r)), "modes": ["STD"], "change": c,
                            "new_arm": new, "after": list(self.after), "scratch": False})
            scratch = {**self._base(), "modes": ["STD"], "change": c, "arm": new, "after": list(self.after),
                       "scratch": True}
            out.append(scratch)
        return out


@dataclass(frozen=True)
class Flexibility(_Experiment):
    """SURE_REACH's flexibility (ours, beyond the paper; Butz, Herbort & Hoffmann 2007): the 702
    trials (STD, location goals) per controller without a constraint, with a frozen joint and with
    a joint range (evaluate's constrained protocols); how near the start a reach ends; two-target
    sequences with and without anticipation, beside the most the true arm lets anticipation save."""

    runs: int = 5
    sets: int = 1
    seed: int = 300
    """Learning seeds 300, 301, ... and set 300: not the seeds anticipation's kappa was chosen on (0, 1)."""
    controllers: tuple[str, ...] = ("graph", "approach", "straight")
    """The controllers compared (ReachParams.controller)."""
    samples: int = 40_000
    """Postures of the true arm's grid that decide whether a frozen-joint trial is feasible."""
    sequences: int = 100
    """Two-target sequences per run (evaluation.sequence_triples of the evaluation seed)."""
    kappa: float = ANTICIPATION
    """The anticipation weight of reach_sequence."""
    ceiling_samples: int = 60_000
    """Random postures of the true arm that stand for the goal manifolds of the sequences' ceiling."""
    name: ClassVar[str] = "flexibility"

    def __post_init__(self) -> None:
        super().__post_init__()
        known = controller_names()
        for c in self.controllers:
            if c not in known:
                raise SurereachError(f"--controllers must be among {', '.join(known)}, got {c!r}")
        if not self.controllers:
            raise SurereachError("the flexibility experiment needs at least one controller")
        object.__setattr__(self, "controllers", tuple(self.controllers))
        for name in ("samples", "sequences", "ceiling_samples"):
            object.__setattr__(self, name, check_int(name, getattr(self, name), 1))
        object.__setattr__(self, "kappa", float(Interval(0.0, 1e6).check("kappa", self.kappa)))

    def settings(self) -> list[dict]:
        return [{**self._base(), "modes": ["STD"], "controllers": list(self.controllers), "samples": self.samples,
                 "sequences": self.sequences, "kappa": self.kappa, "ceiling_samples": self.ceiling_samples}]


def modular_arm(joints: int = 7) -> PlanarArm:
    """The modular experiment's arm: `joints` equal segments summing to the default arm's
    length, limits +-2 rad (the arm of the 7-joint benchmarks)."""
    from ..arms.planar import DEFAULT_LENGTHS
    return PlanarArm([sum(DEFAULT_LENGTHS) / joints] * joints, joint_limits=(-2.0, 2.0))


@dataclass(frozen=True)
class Modular(_Experiment):
    """One posture space beside posture modules (the paper's outlook, MMF; surereach.modular; ours
    beyond the paper): the 702 trials per mode (the paper's controller) and with the straight
    controller at learning checkpoints, for both models learned from the same babbling of the
    same seeds, on a planar chain of seven joints by default."""

    runs: int = 3
    """Learning runs per model."""
    sets: int = 1
    """Sets of 702 trials per checkpoint."""
    seed: int = 0
    """Learning seeds 0, 1, ... and their sets: not the seed the modules' design was chosen on (100)."""
    steps: int = 500_000
    """The last checkpoint."""
    checkpoints: tuple[int, ...] = (50_000, 100_000, 200_000)
    """Learning steps at which both models are also evaluated (and at `steps`)."""
    modules: tuple[str, ...] = ("none", "auto")
    """The models compared: "none" one posture space, "auto" posture modules by the auto rule."""
    learning: LearningParams = field(default_factory=lambda: LearningParams(theta_p=_sig(0.4 * math.sqrt(7 / 3))))
    """theta_P = 0.4 sqrt(7 / 3) (a posture node spans about as much of each joint's range as at 3 joints)."""
    reach: ReachParams = field(default_factory=lambda: ReachParams(tolerance=0.1))
    """Tolerance 0.1, as the 7-joint benchmarks."""
    arm: Arm = field(default_factory=modular_arm)
    name: ClassVar[str] = "modular"
    planar_only: ClassVar[str] = "posture modules read a planar chain's limb frames"

    def __post_init__(self) -> None:
        super().__post_init__()
        for m in self.modules:
            if m not in ("none", "auto"):
                raise SurereachError(f"--modules must be among none, auto, got {m!r}")
        if not self.modules:
            raise SurereachError("the modular experiment needs at least one model")
        object.__setattr__(self, "modules", tuple(self.modules))
        marks = tuple(sorted({check_int("checkpoints", m, 1) for m in self.checkpoints}))
        object.__setattr__(self, "checkpoints", marks)

    def marks(self) -> list[int]:
        """The learning steps the models are evaluated at."""
        return sorted({m for m in self.checkpoints if m < self.steps} | {self.steps})

    def settings(self) -> list[dict]:
        out = []
        for m in self.modules:
            base = self._base(self.learning.replace(posture_modules=None if m == "none" else m))
            out.append({**base, "modules": m, "checkpoints": self.marks(), "modes": list(MODES), "straight": True})
        return out


def _sig(v: float) -> float:
    return float(f"{v:.3g}")


EXPERIMENTS = {cls.name: cls for cls in (Table1, Sweep, Obstacles, Large, Exploration, BodyChange, Flexibility,
                                         Modular)}
"""The experiments run by the runner, by name."""
NAMES = ("table1", "sweep", "obstacles", "large", "calibrate", "exploration", "body-change", "flexibility",
         "modular")
"""Every experiment's name, in the order the CLI shows them (calibrate has its own runner)."""
assert set(NAMES) == set(EXPERIMENTS) | {"calibrate"}
