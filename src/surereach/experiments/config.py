"""Each experiment of the paper as one documented, frozen dataclass (its defaults are the
paper's settings) that expands into independent runs: one run = learn + evaluate.

A run is described by plain data (`RunSpec`): the experiment's name, the full
configuration of that run (JSON), its hash, and the learning seed. The hash and the seed
key the run in the results store, so a rerun skips what is done.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from dataclasses import dataclass, field
from typing import ClassVar

from ..arm import PlanarArm
from ..errors import SurereachError
from ..evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
from ..params import MODES, LearningParams, ReachParams, check_mode
from ..validation import check_int

__all__ = ["config_hash", "normalize", "RunSpec", "Table1", "Sweep", "Obstacles", "Large", "EXPERIMENTS",
           "SWEEP_VALUES"]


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
            v = PlanarArm.from_dict(v).to_dict()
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
    return hashlib.sha256(json.dumps(normalize(config), sort_keys=True).encode()).hexdigest()[:16]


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
    arm: PlanarArm = field(default_factory=PlanarArm)
    """The arm (our calibrated default geometry)."""

    name: ClassVar[str] = ""

    def __post_init__(self) -> None:
        for name, minimum in (("runs", 1), ("sets", 1), ("steps", 1), ("seed", 0)):
            object.__setattr__(self, name, check_int(name, getattr(self, name), minimum))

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


EXPERIMENTS = {cls.name: cls for cls in (Table1, Sweep, Obstacles, Large)}
