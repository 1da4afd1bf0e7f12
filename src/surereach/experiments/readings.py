"""Calibrating the graph controller's readings: what Sec. 2.2 says only in words.

The physical unknowns are calibrated (calibrate.py); what is left between our Table 1 and
the paper's is how the controller reads three sentences of Sec. 2.2, none with a formula:

- "we estimate the approximate distance d the arm has to travel when starting at node v and
  aiming at neighbor node w": `transition_distance` ("edge": |w - v|; "aim": from the posture
  where the arm began the edge to w) and `distance_scale` (d is that times the scale; the
  grid keeps to 0.8-1.25, "approximately" the distance);
- "once a node has been visited by the arm, it gets inhibited, in order to make it less
  interesting": `inhibition` (the factor) and `inhibition_rule` ("visits": inhibition**k
  after k visits; "once": inhibition after any);
- the guard of edge following, `max_edge_steps`, in the sensitivity study around the best.

Fixed here before any search:

- the grid (`GRID`): every combination is evaluated (one setting costs seconds, and a grid
  shows the whole trade-off, which is the question);
- the objective (`readings_objective`): the root mean square of log ratios to the paper's
  Table 1, over every mode, of the failures 702 - reached and of QoP where they are worse
  than the paper's, and of STD's mean steps (the calibrated row) either way;
- adoption (`adoptable`): the best fitted reading is validated beside the defaults on
  held-out seeds in every mode and adopted only where the validation objective is lower
  and no mode loses more than one reached goal (of 702) or gains more than one mean step.

Fitting uses learning seeds and trial sets from 30,000, validation from 40,000; neither
the Table 1 protocol's (0-99, sets 0-19) nor the physical calibration's (10,000, 20,000).
Learning does not read the readings, so each fit model is learned once per process and
every reading is evaluated on the same models.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import json
import math
import time
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from ..arms import PlanarArm
from ..body import BodyModel
from ..errors import SurereachError
from ..evaluation import PAPER_TABLE1, TABLE1_METRICS, evaluate
from ..parallel import threads
from ..params import MODES, LearningParams, ReachParams
from ..validation import check_int
from .config import Table1, config_hash

__all__ = ["Readings", "ReadingValidation", "GRID", "GUARD_VALUES", "DEFAULT_READING", "grid_settings",
           "readings_objective", "adoptable", "reach_params", "ranked", "evaluate_reading", "run_readings"]

GRID: dict[str, tuple] = {
    "transition_distance": ("edge", "aim"),
    "distance_scale": (0.8, 0.9, 1.0, 1.1, 1.25),
    "inhibition": (0.0, 0.1, 0.25, 0.5, 0.75),
    "inhibition_rule": ("visits", "once"),
}
"""The readings searched and their values (GraphParams' fields of the same names)."""

GUARD_VALUES = {"max_edge_steps": (5, 10, 20, 40)}
"""The guard varied one at a time around the best reading (GraphParams.max_edge_steps)."""

DEFAULT_READING = {k: getattr(ReachParams(), k) for k in (*GRID, *GUARD_VALUES)}
"""Today's defaults of the readings."""


def grid_settings() -> list[dict]:
    """Every reading of the grid, each once: with inhibition 0 the two rules are the same
    reading (a visited node is never aimed at again), so only "visits" is kept there."""
    out = []
    for values in itertools.product(*GRID.values()):
        r = dict(zip(GRID, values))
        if r["inhibition"] == 0.0 and r["inhibition_rule"] != "visits":
            continue
        out.append(r)
    return out


def readings_objective(rows: dict[str, dict]) -> float:
    """Distance of a Table 1 (mean over runs, by mode) to the paper's (module docstring)."""
    terms = []
    for m in MODES:
        r, paper = rows[m], PAPER_TABLE1[m]
        if not (math.isfinite(r["qop"]) and r["qop"] > 0 and math.isfinite(r["mean_steps"])):
            return 10.0   # nothing reached in a mode: as far as it gets
        fail = max(702.0 - r["reached"], 1e-6)
        terms += [max(0.0, math.log(fail / (702.0 - paper["reached"]))), max(0.0, math.log(r["qop"] / paper["qop"]))]
    terms.append(math.log(rows["STD"]["mean_steps"] / PAPER_TABLE1["STD"]["mean_steps"]))
    return math.sqrt(sum(t * t for t in terms) / len(terms))


REACHED_SLACK = 1.0
"""Adoption allows a mode at most this many fewer reached goals (of 702) than the defaults."""

STEPS_SLACK = 1.0
"""... and at most this many more mean steps."""


def adoptable(candidate: dict[str, dict], defaults: dict[str, dict]) -> tuple[bool, list[str]]:
    """Whether a validated reading may replace the defaults (both Table 1s on the same held-out
    seeds, mean over runs by mode), and the reasons it may not."""
    why = []
    if readings_objective(candidate) >= readings_objective(defaults):
        why.append(f"objective {readings_objective(candidate):.3f} is not below the defaults' "
                   f"{readings_objective(defaults):.3f}")
    for m in MODES:
        c, d = candidate[m], defaults[m]
        if c["reached"] < d["reached"] - REACHED_SLACK:
            why.append(f"{m} reaches {c['reached']:.1f} against {d['reached']:.1f}")
        if c["mean_steps"] > d["mean_steps"] + STEPS_SLACK:
            why.append(f"{m} takes {c['mean_steps']:.1f} mean steps against {d['mean_steps']:.1f}")
    return not why, why


def reach_params(reading: dict, base: ReachParams | None = None) -> ReachParams:
    """The reaching parameters of a reading (the base's, or the defaults', otherwise)."""
    unknown = set(reading) - set(DEFAULT_READING)
    if unknown:
        raise SurereachError(f"a reading sets only {', '.join(DEFAULT_READING)}; unknown {sorted(unknown)}")
    return (base or ReachParams()).replace(**reading)


@functools.lru_cache(maxsize=16)
def _model(seed: int, steps: int, learning: str, arm: str) -> BodyModel:
    from ..arms import arm_from_dict
    return BodyModel(arm_from_dict(json.loads(arm)), LearningParams.from_dict(json.loads(learning)),
                     seed=seed).learn_more(steps)


def evaluate_reading(spec: dict) -> dict:
    """Evaluate one reading on the fitting seeds: every mode's Table 1 row on `sets` trial
    sets per run, and the objective. In one thread, as the runner's tasks."""
    with threads(1):
        t0 = time.perf_counter()
        protocol = spec["protocol"]
        reach = reach_params(spec["params"], ReachParams.from_dict(protocol["reach"]))
        learning, arm = json.dumps(protocol["learning"], sort_keys=True), json.dumps(protocol["arm"], sort_keys=True)
        runs = []
        for seed in protocol["seeds"]:
            model = _model(seed, protocol["steps"], learning, arm)
            rows = {m: evaluate(model, m, sets=protocol["sets"], seed=protocol["set_seed"], params=reach)
                    for m in MODES}
            runs.append({"seed": seed, **{m: {k: r[k] for k in TABLE1_METRICS} for m, r in rows.items()}})
        mean = {m: {k: float(np.nanmean([r[m][k] for r in runs])) for k in TABLE1_METRICS} for m in MODES}
        return {"params": spec["params"], "varied": spec.get("varied"), "runs": runs, "modes": mean,
                "objective": readings_objective(mean), "seconds": time.perf_counter() - t0}


@dataclass(frozen=True)
class Readings:
    """The readings search (`surereach experiment calibrate --readings`): every reading of
    `GRID` on the fitting seeds, the best validated beside the defaults on held-out seeds in
    every Table 1 configuration, and the guard varied around the best."""

    fit_runs: int = 5
    """Learning runs per reading while fitting (seeds fit_seed, fit_seed + 1, ...)."""
    fit_sets: int = 2
    """Trial sets per run while fitting (seeds fit_seed, ...)."""
    fit_seed: int = 30_000
    """First learning seed and trial-set seed of fitting."""
    steps: int = 100_000
    """Learning steps per run (Sec. 3: T = 100,000)."""
    validate: int = 3
    """Best fitted readings validated on held-out seeds, beside the defaults (0: none)."""
    validate_runs: int = 20
    """Learning runs per validated reading (seeds validate_seed, ...)."""
    validate_sets: int = 5
    """Trial sets per validation run."""
    validate_seed: int = 40_000
    """First learning seed and trial-set seed of validation."""
    guard: bool = True
    """Vary the guard (GUARD_VALUES) around the best reading."""
    learning: LearningParams = dataclasses.field(default_factory=LearningParams)
    """Learning parameters (today's calibrated defaults)."""
    reach: ReachParams = dataclasses.field(default_factory=ReachParams)
    """Reaching parameters apart from the readings (today's defaults)."""
    arm: PlanarArm = dataclasses.field(default_factory=PlanarArm)
    """The arm (today's calibrated default)."""

    name: ClassVar[str] = "calibrate-readings"

    def __post_init__(self) -> None:
        for f in ("fit_runs", "fit_sets", "steps"):
            object.__setattr__(self, f, check_int(f, getattr(self, f), 1))
        for f in ("fit_seed", "validate", "validate_runs", "validate_sets", "validate_seed"):
            object.__setattr__(self, f, check_int(f, getattr(self, f)))
        if self.reach.controller != "graph":
            raise SurereachError("the readings are the graph controller's: the search needs controller='graph'")

    def protocol(self) -> dict:
        """What one reading's evaluation depends on, apart from the reading."""
        return {"steps": self.steps, "seeds": list(range(self.fit_seed, self.fit_seed + self.fit_runs)),
                "sets": self.fit_sets, "set_seed": self.fit_seed, "learning": self.learning.to_dict(),
                "reach": self.reach.to_dict(), "arm": self.arm.to_dict()}

    def search_config(self) -> dict:
        return {"kind": "calibrate-readings", "phase": "grid", "protocol": self.protocol(),
                "grid": {k: list(v) for k, v in GRID.items()}, "objective": "rms-log-table1-v1"}

    def guard_config(self, center: dict) -> dict:
        return {"kind": "calibrate-readings", "phase": "guard", "protocol": self.protocol(), "center": center,
                "values": {k: list(v) for k, v in GUARD_VALUES.items()}}

    def validation(self, reading: dict, trial: int) -> "ReadingValidation":
        """The held-out validation of a reading (trial -1: the defaults)."""
        return ReadingValidation(runs=self.validate_runs, sets=self.validate_sets, seed=self.validate_seed,
                                 steps=self.steps, learning=self.learning, arm=self.arm,
                                 reach=reach_params(reading, self.reach), trial=trial, reading=reading)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["learning"], d["reach"], d["arm"] = self.learning.to_dict(), self.reach.to_dict(), self.arm.to_dict()
        return {"name": self.name, **d}


@dataclass(frozen=True)
class ReadingValidation(Table1):
    """One reading on held-out learning seeds and trial sets, every configuration."""

    trial: int = -1
    """The grid trial the reading comes from (-1: the defaults; len(grid) + k: guard value k)."""
    reading: dict = dataclasses.field(default_factory=dict)
    """The reading (GRID's fields, and the guard's where varied)."""
    name: ClassVar[str] = "calibrate-readings-validate"

    def settings(self) -> list[dict]:
        return [{**super().settings()[0], "kind": "table1", "trial": self.trial, "reading": self.reading}]


def ranked(history: dict[int, dict]) -> list[tuple[int, dict]]:
    """The evaluated readings (number, result), best objective first (ties: lower number)."""
    return sorted(history.items(), key=lambda nr: (nr[1]["objective"], nr[0]))


def run_readings(search: Readings, db, workers: int | None = None, scheduler: str | None = None,
                 serial: bool = False, progress: bool | Callable[[str, int, int], None] = True,
                 timeout: float = 10.0, evaluate: Callable[[dict], dict] | None = None) -> dict:
    """Run (or resume) the grid, the validation of its best readings beside the defaults and
    the guard around the best, every result into the store at `db`. Returns counts of what
    ran per phase. evaluate: the function that evaluates a reading (default
    `evaluate_reading`; tests count calls through it)."""
    from .calibrate import Settings
    from .runner import run_experiment
    from .store import ResultStore

    pool = Settings(evaluate or evaluate_reading, workers, scheduler, serial, progress, timeout)
    store = ResultStore(db)
    ran = {"grid": 0, "validate": 0, "guard": 0}
    try:
        protocol = search.protocol()
        cfg = search.search_config()
        h = config_hash(cfg)
        store.register(search.name, h, search.to_dict(), cfg)
        done = store.rows(search.name, h)
        settings = grid_settings()
        for n, r in done.items():
            if n >= len(settings) or r["params"] != settings[n]:
                raise SurereachError(f"reading {n} in {db} is another than this grid's; the database was written "
                                     "by a different version of the search")
        todo = [(n, {"params": p, "protocol": protocol}) for n, p in enumerate(settings) if n not in done]
        pool.run(store, search.name, todo, h, "readings")
        ran["grid"] = len(todo)
        best = ranked(store.rows(search.name, h))
        candidates = [(n, r["params"]) for n, r in best[: search.validate]]

        if search.guard:
            center = best[0][1]["params"]
            gcfg = search.guard_config(center)
            gh = config_hash(gcfg)
            store.register(search.name, gh, search.to_dict(), gcfg)
            gdone = store.rows(search.name, gh)
            specs = [(key, v) for key, values in GUARD_VALUES.items() for v in values]
            todo = [(n, {"params": {**center, key: v}, "protocol": protocol, "varied": key})
                    for n, (key, v) in enumerate(specs) if n not in gdone]
            pool.run(store, search.name, todo, gh, "guard")
            ran["guard"] = len(todo)
            # a guard value that beats the best reading on the fit seeds is validated too
            n, r = ranked(store.rows(search.name, gh))[0]
            if search.validate and r["objective"] < best[0][1]["objective"]:
                candidates.append((len(settings) + n, r["params"]))
        pool.close()   # run_experiment starts its own workers

        if search.validate:
            todo_v = [search.validation({}, -1)]
            todo_v += [search.validation(p, n) for n, p in candidates
                       if reach_params(p, search.reach) != search.reach]
            for v in todo_v:
                ran["validate"] += run_experiment(v, db, workers=workers, scheduler=scheduler, serial=serial,
                                                  progress=progress is True, timeout=timeout)
        return ran
    finally:
        store.close()
        pool.close()
