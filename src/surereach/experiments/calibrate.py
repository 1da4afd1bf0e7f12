"""Calibrating what the paper leaves open: arm geometry, joint ranges, babbling, step and noise.

The paper gives its learning and reaching parameters but no arm, no babbling process, no
maximum step, no motor noise and no success tolerance. `Calibration` searches those
unknowns (`SPACE`) for the setting whose STD row (location goals) is closest to the
paper's, under the constraint that the networks have the paper's sizes. The objective and
the constraints are fixed here, before any search:

- objective (`objective`): the root mean square of log ratios to the paper's STD row of
  (a) the failures 702 - reached, (b) QoP, (c-e) mean, median and sd of steps; (a) and (b)
  count only where they fall short of the paper (more failures, a longer path), so a
  setting that reaches more goals on straighter paths is not pushed back toward the paper;
- constraints (`constraints`): posture nodes after 100,000 steps within 15 % of about 2,000
  at theta_P = 0.4 and about 4,000 at 0.3 (Sec. 3.2).

Fitting uses learning seeds and trial sets of its own (`fit_seed`, from 10,000), never the
ones the Table 1 protocol uses (0-99, sets 0-19), and validation (`validate_seed`, from
20,000) a third group. The success tolerance stays tied to theta_L (0.2) as in the
defaults; every reported setting says what the tolerance and theta_L are as fractions of
its arm's reach, because a shorter arm with the same tolerance makes goals easier.

The search space, objective, search, validation and sensitivity study stay in one module
(about 470 lines) because each step reads the one before from the same store rows.

Search: Optuna's TPE sampler (a well-kept library; a grid over nine unknowns would need
thousands of settings for the resolution TPE reaches in a few hundred). Optuna only
proposes settings; every evaluated setting is a row of the results store (experiment
"calibrate", seed column = trial number), and the sampler is rebuilt from those rows for
each batch with a seed that depends only on the batch, so an interrupted search resumes
where it stopped, proposes exactly what an uninterrupted one would, and repeats nothing.
"""

from __future__ import annotations

import dataclasses
import math
import time
import warnings
from dataclasses import dataclass
from typing import Callable, ClassVar

import numpy as np

from ..arms import PlanarArm
from ..body import BodyModel
from ..errors import SurereachError
from ..evaluation import PAPER_TABLE1, TABLE1_METRICS, evaluate
from ..parallel import threads
from ..params import LearningParams, ReachParams
from ..validation import check_int
from .config import Table1, config_hash

__all__ = ["Calibration", "SPACE", "INITIAL", "setting_arm", "setting_learning", "rounded_setting", "objective",
           "constraints", "evaluate_setting", "run_calibration", "PAPER_NODES"]

PAPER_NODES = {0.4: 2000.0, 0.3: 4000.0}
"""Posture nodes after 100,000 steps (Sec. 3.2: "approximately 4000 nodes for a threshold of
0.3 compared to 2000 nodes with the threshold set to 0.4")."""

NODE_SLACK = 0.15
"""Node counts must lie within this fraction of PAPER_NODES."""

SPACE: dict[str, tuple] = {
    "reach": ("float", 1.4, 2.6, False),
    "ratio_2": ("float", 0.3, 1.0, False),
    "ratio_3": ("float", 0.15, 1.0, False),
    "joint_limit": ("float", 2.0, 3.1, False),
    "wrist": ("choice", ("symmetric", "one-sided")),
    "babble_amplitude": ("float", 0.05, 0.5, True),
    "babble_redraw": ("float", 0.05, 0.6, True),
    "max_step": ("float", 0.05, 0.2, True),
    "noise": ("float", 0.0, 0.02, False),
}
"""The unknowns and their ranges: ("float", low, high, log scale) or ("choice", options).

reach: the sum of the segment lengths; ratio_2, ratio_3: the second and third segment as
fractions of the first; joint_limit: every joint in +-joint_limit rad, except that a
"one-sided" wrist moves in [0, joint_limit] (the lab's earlier arm: [0, pi]);
babble_amplitude, babble_redraw: LearningParams' babbling command range and redraw
probability; max_step: rad per joint per step; noise: motor noise sd (rad)."""

INITIAL: tuple[dict, ...] = (
    {"reach": 2.4, "ratio_2": 0.8, "ratio_3": 0.6, "joint_limit": 3.0, "wrist": "symmetric",
     "babble_amplitude": 0.1, "babble_redraw": 0.2, "max_step": 0.1, "noise": 0.005},
    {"reach": 1.75, "ratio_2": 0.5, "ratio_3": 0.25, "joint_limit": 3.0, "wrist": "symmetric",
     "babble_amplitude": 0.3, "babble_redraw": 0.1, "max_step": 0.1, "noise": 0.005},
    {"reach": 1.75, "ratio_2": 0.5, "ratio_3": 0.25, "joint_limit": 3.0, "wrist": "symmetric",
     "babble_amplitude": 0.2, "babble_redraw": 0.4, "max_step": 0.1, "noise": 0.005},
    {"reach": 1.8, "ratio_2": 0.5, "ratio_3": 0.3, "joint_limit": 3.0, "wrist": "symmetric",
     "babble_amplitude": 0.3, "babble_redraw": 0.2, "max_step": 0.1, "noise": 0.005},
)
"""Settings evaluated first, so the search starts from what is known: the defaults of
surereach 0.1 and the three settings an earlier look found close to the paper."""


def _check_setting(params: dict) -> dict:
    missing = set(SPACE) - set(params)
    unknown = set(params) - set(SPACE)
    if missing or unknown:
        raise SurereachError(f"a calibration setting needs exactly {', '.join(SPACE)}; "
                             f"missing {sorted(missing)}, unknown {sorted(unknown)}")
    return params


def setting_arm(params: dict) -> PlanarArm:
    """The arm of a setting."""
    p = _check_setting(params)
    l1 = p["reach"] / (1.0 + p["ratio_2"] + p["ratio_3"])
    lim = p["joint_limit"]
    wrist = (-lim, lim) if p["wrist"] == "symmetric" else (0.0, lim)
    return PlanarArm([l1, l1 * p["ratio_2"], l1 * p["ratio_3"]], [(-lim, lim), (-lim, lim), wrist],
                     p["max_step"], p["noise"])


def setting_learning(params: dict, base: LearningParams | None = None) -> LearningParams:
    """The learning parameters of a setting (the paper's otherwise)."""
    p = _check_setting(params)
    return (base or LearningParams()).replace(babble_amplitude=p["babble_amplitude"],
                                              babble_redraw=p["babble_redraw"])


def _sig(x: float, digits: int) -> float:
    return float(f"{x:.{digits}g}")


def rounded_setting(params: dict, base: LearningParams | None = None) -> tuple[PlanarArm, LearningParams]:
    """A setting in the round numbers a default is written in: segment lengths to 0.01, joint
    limits, babbling, step to two significant digits, noise to one. Validated as such, since
    that is what a default would be."""
    arm = setting_arm(params)
    lim = [[_sig(a, 2) if a else 0.0, _sig(b, 2)] for a, b in arm.joint_limits.tolist()]
    arm = PlanarArm([round(v, 2) for v in arm.lengths.tolist()], lim, _sig(float(arm.max_step[0]), 2),
                    _sig(arm.noise, 1) if arm.noise else 0.0)
    learning = (base or LearningParams()).replace(babble_amplitude=_sig(params["babble_amplitude"], 2),
                                                  babble_redraw=_sig(params["babble_redraw"], 2))
    return arm, learning


def objective(std: dict) -> float:
    """Distance of an STD row (mean over runs) to the paper's (see the module docstring)."""
    paper = PAPER_TABLE1["STD"]
    if not all(math.isfinite(std[k]) and std[k] > 0 for k in ("qop", "mean_steps", "median_steps", "std_steps")):
        return 10.0   # nothing reached: as far as it gets
    fail = max(702.0 - std["reached"], 1e-6)
    terms = [max(0.0, math.log(fail / (702.0 - paper["reached"]))),
             max(0.0, math.log(std["qop"] / paper["qop"]))]
    terms += [math.log(std[k] / paper[k]) for k in ("mean_steps", "median_steps", "std_steps")]
    return math.sqrt(sum(t * t for t in terms) / len(terms))


def constraints(nodes: dict) -> dict[str, float]:
    """Constraint values (feasible when <= 0): relative distance of the posture node counts
    to the paper's, minus the allowed slack. nodes: {theta_p: mean posture nodes}."""
    return {f"nodes_{t:g}": abs(nodes[t] - n) / n - NODE_SLACK for t, n in PAPER_NODES.items()}


def evaluate_setting(spec: dict) -> dict:
    """Evaluate one setting on the fitting seeds: node counts at theta_P 0.4 and 0.3, the
    STD row on `sets` trial sets per run, the objective and the constraints. In one
    thread, as the runner's tasks (one worker process per CPU)."""
    with threads(1):
        return _evaluate_setting(spec)


def _evaluate_setting(spec: dict) -> dict:
    t0 = time.perf_counter()
    params, protocol = spec["params"], spec["protocol"]
    arm = setting_arm(params)
    learning = setting_learning(params, LearningParams.from_dict(protocol["learning"]))
    reach = ReachParams.from_dict(protocol["reach"])
    runs = []
    for seed in protocol["seeds"]:
        model = BodyModel(arm, learning, seed=seed).learn_more(protocol["steps"])
        std = evaluate(model, "STD", sets=protocol["sets"], seed=protocol["set_seed"], params=reach)
        fine = BodyModel(arm, learning.replace(theta_p=0.3), seed=seed).learn_more(protocol["steps"])
        runs.append({"seed": seed, "posture_nodes": model.posture_net.n_nodes,
                     "posture_nodes_0.3": fine.posture_net.n_nodes, "hand_nodes": model.location_net.n_nodes,
                     "std": {k: std[k] for k in TABLE1_METRICS + ("fallbacks",)}, "reasons": std["reasons"]})
    mean = {k: float(np.nanmean([r["std"][k] for r in runs])) for k in TABLE1_METRICS}
    nodes = {0.4: float(np.mean([r["posture_nodes"] for r in runs])),
             0.3: float(np.mean([r["posture_nodes_0.3"] for r in runs]))}
    return {"params": params, "varied": spec.get("varied"), "arm": arm.to_dict(), "learning": learning.to_dict(),
            "runs": runs, "std": mean,
            "nodes": {f"{k:g}": v for k, v in nodes.items()}, "objective": objective(mean),
            "constraints": constraints(nodes), "tolerance_fraction": reach.tolerance / arm.reach,
            "theta_l_fraction": learning.theta_l / arm.reach, "seconds": time.perf_counter() - t0}


def feasible(result: dict) -> bool:
    return all(v <= 0 for v in result["constraints"].values())


def best_trials(history: dict[int, dict]) -> list[tuple[int, dict]]:
    """Feasible trials (number, result), best objective first (ties: lower number)."""
    return sorted(((n, r) for n, r in history.items() if feasible(r)), key=lambda nr: (nr[1]["objective"], nr[0]))


@dataclass(frozen=True)
class Calibration:
    """The calibration search (`surereach experiment calibrate`): TPE over `SPACE`, then the
    best feasible settings validated on held-out seeds in every Table 1 configuration, then
    a one-at-a-time sensitivity study around the best."""

    trials: int = 200
    """Settings the search evaluates (a rerun with more continues the same search)."""
    batch: int = 8
    """Settings proposed at once and evaluated in parallel."""
    seed: int = 0
    """Seed of the sampler."""
    fit_runs: int = 5
    """Learning runs per setting while fitting (seeds fit_seed, fit_seed + 1, ...)."""
    fit_sets: int = 2
    """Trial sets per run while fitting (seeds fit_seed, fit_seed + 1, ...)."""
    fit_seed: int = 10_000
    """First learning seed and trial-set seed of fitting (apart from Table 1's 0-99)."""
    steps: int = 100_000
    """Learning steps per run (Sec. 3: T = 100,000)."""
    startup: int = 24
    """Random settings before TPE models the objective (after the INITIAL ones)."""
    validate: int = 3
    """Best feasible settings validated on held-out seeds (0: no validation)."""
    validate_runs: int = 20
    """Learning runs per validated setting (seeds validate_seed, ...)."""
    validate_sets: int = 5
    """Trial sets per validation run."""
    validate_seed: int = 20_000
    """First learning seed and trial-set seed of validation."""
    sensitivity: int = 5
    """Values per unknown in the sensitivity study around the best setting (0: none)."""
    learning: LearningParams = dataclasses.field(default_factory=LearningParams)
    """Learning parameters apart from babbling (the paper's)."""
    reach: ReachParams = dataclasses.field(default_factory=ReachParams)
    """Reaching parameters (the paper's; tolerance 0.2 = theta_L)."""

    name: ClassVar[str] = "calibrate"

    def __post_init__(self) -> None:
        for f in ("trials", "batch", "fit_runs", "fit_sets", "steps"):
            object.__setattr__(self, f, check_int(f, getattr(self, f), 1))
        for f in ("seed", "fit_seed", "startup", "validate", "validate_runs", "validate_sets", "validate_seed",
                  "sensitivity"):
            object.__setattr__(self, f, check_int(f, getattr(self, f)))
        if self.sensitivity == 1:
            raise SurereachError("sensitivity needs at least 2 values per unknown (or 0 for none)")

    def protocol(self) -> dict:
        """What one setting's evaluation depends on, apart from the setting. The babbling
        fields every setting sets itself (`setting_learning`) are recorded at the first
        initial setting's values, as the search was first stored: LearningParams' defaults
        of them, which the calibration itself moved, are no part of it."""
        first = INITIAL[0]
        learning = self.learning.replace(babble_amplitude=first["babble_amplitude"],
                                         babble_redraw=first["babble_redraw"])
        return {"steps": self.steps, "seeds": list(range(self.fit_seed, self.fit_seed + self.fit_runs)),
                "sets": self.fit_sets, "set_seed": self.fit_seed, "learning": learning.to_dict(),
                "reach": self.reach.to_dict()}

    def search_config(self) -> dict:
        """The search's identity in the store: everything but the number of trials and the
        later phases, so raising --trials continues the same search."""
        return {"kind": "calibrate", "phase": "search", "protocol": self.protocol(), "batch": self.batch,
                "seed": self.seed, "startup": self.startup, "space": {k: list(v) for k, v in SPACE.items()},
                "initial": list(INITIAL), "objective": "rms-log-v1", "node_slack": NODE_SLACK}

    def sensitivity_config(self, center: dict) -> dict:
        return {"kind": "calibrate", "phase": "sensitivity", "protocol": self.protocol(), "center": center,
                "values": self.sensitivity}

    def validation(self, params: dict, trial: int, rounded: bool = False) -> "Validation":
        """The held-out validation of a setting, or of its rounded form (`rounded_setting`)."""
        arm, learning = (rounded_setting(params, self.learning) if rounded
                         else (setting_arm(params), setting_learning(params, self.learning)))
        return Validation(runs=self.validate_runs, sets=self.validate_sets, seed=self.validate_seed,
                          steps=self.steps, learning=learning, reach=self.reach, arm=arm, trial=trial,
                          params=params, rounded=rounded)

    def to_dict(self) -> dict:
        d = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        d["learning"], d["reach"] = self.learning.to_dict(), self.reach.to_dict()
        return {"name": self.name, **d}


@dataclass(frozen=True)
class Validation(Table1):
    """One calibrated setting on held-out learning seeds and trial sets, every configuration."""

    trial: int = 0
    """The search trial the setting comes from."""
    params: dict = dataclasses.field(default_factory=dict)
    """The setting (SPACE's unknowns)."""
    rounded: bool = False
    """Whether the arm and babbling are the setting's rounded form (`rounded_setting`)."""
    name: ClassVar[str] = "calibrate-validate"

    def settings(self) -> list[dict]:
        return [{**super().settings()[0], "kind": "table1", "trial": self.trial, "params": self.params,
                 "rounded": self.rounded}]


# -- the search --------------------------------------------------------------------------

def _optuna():
    try:
        import optuna
    except ImportError:  # pragma: no cover - depends on the installation
        raise SurereachError("the calibration search needs Optuna: pip install 'surereach[calibrate]'") from None
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    warnings.filterwarnings("ignore", category=optuna.exceptions.ExperimentalWarning)
    return optuna


def _distributions(optuna) -> dict:
    d = optuna.distributions
    out = {}
    for k, spec in SPACE.items():
        out[k] = (d.CategoricalDistribution(list(spec[1])) if spec[0] == "choice"
                  else d.FloatDistribution(spec[1], spec[2], log=spec[3]))
    return out


def propose(calibration: Calibration, history: dict[int, dict], batch_index: int) -> dict[int, dict]:
    """The settings of trials batch_index * batch ... (+ batch - 1), given the results of all
    earlier batches (history: trial number -> stored result). Deterministic."""
    optuna = _optuna()
    dists = _distributions(optuna)
    B = calibration.batch
    first = batch_index * B
    numbers = [n for n in range(first, min(first + B, calibration.trials))]
    out: dict[int, dict] = {}
    free = [n for n in numbers if n >= len(INITIAL)]
    for n in numbers:
        if n < len(INITIAL):
            out[n] = dict(INITIAL[n])
    if not free:
        return out
    sampler = optuna.samplers.TPESampler(seed=calibration.seed * 1_000_003 + batch_index, multivariate=True,
                                         n_startup_trials=len(INITIAL) + calibration.startup, constant_liar=True)
    study = optuna.create_study(direction="minimize", sampler=sampler)
    for n in sorted(k for k in history if k < first):
        r = history[n]
        study.add_trial(optuna.trial.create_trial(params=r["params"], distributions=dists, value=r["objective"],
                                                  constraints=r["constraints"]))
    for n in free:
        t = study.ask(dists)
        out[n] = {k: t.params[k] for k in SPACE}
    return out


def _center_values(center: dict, key: str, count: int) -> list:
    spec = SPACE[key]
    if spec[0] == "choice":
        return list(spec[1])
    lo, hi, log = spec[1], spec[2], spec[3]
    grid = np.geomspace(lo, hi, count) if log else np.linspace(lo, hi, count)
    return sorted({float(v) for v in grid} | {float(center[key])})


def sensitivity_settings(center: dict, count: int) -> list[tuple[str, dict]]:
    """One-at-a-time variations of `center`: each unknown over its range, the rest fixed."""
    out = []
    for key in SPACE:
        for v in _center_values(center, key, count):
            out.append((key, {**center, key: v}))
    return out


def run_calibration(calibration: Calibration, db, workers: int | None = None, scheduler: str | None = None,
                    serial: bool = False, progress: bool | Callable[[str, int, int], None] = True,
                    timeout: float = 10.0, evaluate: Callable[[dict], dict] | None = None) -> dict:
    """Run (or resume) the search, the validation of its best settings and the sensitivity
    study, every result into the store at `db`. Returns counts of what ran per phase.

    evaluate: the function that evaluates a setting (default `evaluate_setting`; tests
    count calls through it).
    """
    from .runner import run_experiment
    from .store import ResultStore

    _optuna()
    evaluate = evaluate or evaluate_setting
    pool = Settings(evaluate, workers, scheduler, serial, progress, timeout)
    store = ResultStore(db)
    store.rekey(config_hash)
    ran = {"search": 0, "validate": 0, "sensitivity": 0}
    try:
        # 1. the search
        cfg = calibration.search_config()
        h = config_hash(cfg)
        store.register("calibrate", h, calibration.to_dict(), cfg)
        protocol = calibration.protocol()
        batches = math.ceil(calibration.trials / calibration.batch)
        for b in range(batches):
            history = store.rows("calibrate", h)
            numbers = range(b * calibration.batch, min((b + 1) * calibration.batch, calibration.trials))
            if all(n in history for n in numbers):
                continue
            proposed = propose(calibration, history, b)
            for n, p in proposed.items():
                if n in history and history[n]["params"] != p:
                    raise SurereachError(f"trial {n} in {db} holds another setting than this search proposes; "
                                         "the database was written by a different version of the search")
            todo = {n: p for n, p in proposed.items() if n not in history}
            pool.run(store, "calibrate", [(n, {"params": p, "protocol": protocol}) for n, p in sorted(todo.items())],
                     h, f"calibration batch {b + 1}/{batches}")
            ran["search"] += len(todo)
        history = store.rows("calibrate", h)
        ranked = best_trials(history)
        if not ranked:
            return ran
        pool.close()   # run_experiment starts its own workers; don't keep two sets
        best = ranked[0][1]["params"]

        # 2. validation on held-out seeds: the best feasible settings, each also rounded, and
        # the first initial setting (surereach 0.1's defaults) to compare with
        if calibration.validate:
            todo = [calibration.validation(INITIAL[0], 0)]
            for n, r in ranked[: calibration.validate]:
                todo.append(calibration.validation(r["params"], n))
                rounded = calibration.validation(r["params"], n, rounded=True)
                if (rounded.arm, rounded.learning) != (todo[-1].arm, todo[-1].learning):
                    todo.append(rounded)
            for v in todo:
                ran["validate"] += run_experiment(v, db, workers=workers, scheduler=scheduler, serial=serial,
                                                  progress=progress is True, timeout=timeout)

        # 3. sensitivity around the best
        if calibration.sensitivity:
            scfg = calibration.sensitivity_config(best)
            sh = config_hash(scfg)
            store.register("calibrate", sh, calibration.to_dict(), scfg)
            done = store.rows("calibrate", sh)
            specs = [(n, {"params": p, "protocol": protocol, "varied": key})
                     for n, (key, p) in enumerate(sensitivity_settings(best, calibration.sensitivity))
                     if n not in done]
            pool.run(store, "calibrate", specs, sh, "sensitivity")
            ran["sensitivity"] = len(specs)
        return ran
    finally:
        store.close()
        pool.close()


class Settings:
    """Evaluates settings (trial number, spec) into a store: one after another in this process
    (serial) or on Dask workers, started on first use (a scheduler's address is tried at once,
    so a bad one fails before anything runs)."""

    def __init__(self, evaluate: Callable[[dict], dict], workers: int | None, scheduler: str | None, serial: bool,
                 progress, timeout: float) -> None:
        from .runner import dask_client
        self.evaluate, self.workers, self.scheduler, self.serial = evaluate, workers, scheduler, serial
        self.progress, self.timeout = progress, timeout
        self.client = self.cluster = None
        if scheduler and not serial:
            self.client, self.cluster = dask_client(workers, scheduler, timeout)

    def run(self, store, experiment: str, specs: list[tuple[int, dict]], h: str, label: str) -> None:
        if not specs:
            return
        bar = _bar(self.progress, label, len(specs))
        try:
            if self.serial:
                for n, spec in specs:
                    store.insert(experiment, h, n, self.evaluate(spec))
                    bar(1)
                return
            from distributed import as_completed
            from .runner import dask_client
            if self.client is None:
                self.client, self.cluster = dask_client(self.workers, self.scheduler, self.timeout)
            futures = {self.client.submit(self.evaluate, spec, key=f"surereach-{experiment}-{h}-{n}", pure=False,
                                          retries=3): n for n, spec in specs}
            for fut in as_completed(futures):
                store.insert(experiment, h, futures[fut], fut.result())
                bar(1)
        finally:
            bar(None)

    def close(self) -> None:
        if self.client is not None:
            self.client.close()
        if self.cluster is not None:
            self.cluster.close()
        self.client = self.cluster = None


def _bar(progress, label: str, total: int):
    """A callable advancing a progress display by n (None closes it)."""
    if progress is True:
        from tqdm.auto import tqdm
        bar = tqdm(total=total, unit="setting", desc=label, leave=False)
        return lambda n: bar.close() if n is None else bar.update(n)
    if callable(progress):
        state = {"k": 0}

        def step(n):
            if n is not None:
                state["k"] += n
                progress(label, state["k"], total)
        return step
    return lambda n: None
