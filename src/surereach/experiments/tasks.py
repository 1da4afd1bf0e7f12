"""The work of one run: learn a body model, evaluate it, return plain metrics (JSON).

A run's numbers depend only on its configuration and seed, never on where or in which
order it runs, so a distributed experiment gives the serial numbers bit for bit.
"""

from __future__ import annotations

import time

import numpy as np

from .. import plugins
from ..arms import arm_from_dict
from ..body import new_model
from ..constraints import PROTOCOL_RULES
from ..evaluation import evaluate, posture_near_start, sequence_ceiling, sequences
from ..parallel import threads
from ..params import LearningParams, ReachParams

__all__ = ["run_task"]


def _evaluate(model, config: dict, mode: str, goal: str = "location", obstacles=(), params=None,
              constraints=None) -> dict:
    r = evaluate(model, mode, sets=config["sets"], seed=config["eval_seed"], goal=goal, obstacles=obstacles,
                 params=params or ReachParams.from_dict(config["reach"]), constraints=constraints,
                 **({"samples": config["samples"]} if constraints else {}))
    return {k: v for k, v in r.items() if k not in ("mode", "goal")}


def _sizes(model) -> dict:
    if getattr(model, "modular", False):
        return {"posture_nodes": model.posture_nodes}
    return {"posture_nodes": model.posture_net.n_nodes, "posture_edges": model.posture_net.n_edges,
            **{f"{k}_nodes": v.n_nodes for k, v in model.location_nets.items()}}


def run_task(spec: dict) -> dict:
    """Run one RunSpec (as a dict) and return its metrics. It runs in one thread: the
    runner keeps one worker process per CPU busy. A worker imports the plugins first
    (surereach.plugins: SUREREACH_PLUGINS, which the CLI sets, and the entry points)."""
    plugins.load()
    with threads(1):
        return _run_task(spec)


def _run_task(spec: dict) -> dict:
    t0 = time.perf_counter()
    config, seed = spec["config"], int(spec["seed"])
    arm = arm_from_dict(config["arm"])
    kind = config["kind"]
    learning = LearningParams.from_dict(config["learning"])
    model = new_model(arm, learning, seed)
    out: dict = {}
    if kind == "modular":
        out["checkpoints"] = []
        for m in config["checkpoints"]:
            t = time.perf_counter()
            model.learn_more(int(m) - model.steps)
            cp = {"steps": model.steps, "posture_nodes": model.posture_nodes, "learn_seconds": time.perf_counter() - t,
                  "modes": {}}
            straight = ReachParams.from_dict(config["reach"]).replace(controller="straight")
            for mode in config["modes"] + (["straight"] if config.get("straight") else []):
                t = time.perf_counter()
                r = (_evaluate(model, config, "STD", params=straight) if mode == "straight"
                     else _evaluate(model, config, mode))
                cp["modes"][mode] = {**r, "seconds": time.perf_counter() - t}
            out["checkpoints"].append(cp)
    elif kind == "large":
        reach = ReachParams.from_dict(config["reach"])
        tight = reach.replace(tolerance=0.1)
        marks = np.linspace(0, config["steps"], config["checkpoints"] + 1).astype(int)[1:]
        out["checkpoints"] = []
        for m in marks:
            model.learn_more(int(m) - model.steps)
            out["checkpoints"].append({"steps": model.steps, **_sizes(model),
                                       "location": _evaluate(model, config, "STD"),
                                       "location_tolerance_0.1": _evaluate(model, config, "STD", params=tight),
                                       "posture": _evaluate(model, config, "STD", goal="posture")})
    elif kind == "exploration":
        out["checkpoints"] = []
        for m in config["checkpoints"]:
            t = time.perf_counter()
            model.learn_more(int(m) - model.steps)
            out["checkpoints"].append({"steps": model.steps, **_sizes(model), "learn_seconds": time.perf_counter() - t,
                                       "location": _evaluate(model, config, "STD")})
    elif kind == "body-change":
        out["checkpoints"] = []
        if not config["scratch"]:
            model.learn_more(config["steps"])
            out["before"] = {"steps": model.steps, **_sizes(model), "location": _evaluate(model, config, "STD")}
            start = model.steps
            model.change_arm(arm_from_dict(config["new_arm"]))
            out["checkpoints"].append({"after": 0, **_sizes(model), "location": _evaluate(model, config, "STD")})
        else:
            start = 0
        for a in config["after"]:
            model.learn_more(start + int(a) - model.steps)
            out["checkpoints"].append({"after": int(a), **_sizes(model), "location": _evaluate(model, config, "STD")})
    elif kind == "flexibility":
        model.learn_more(config["steps"])
        out.update(_sizes(model))
        reach = ReachParams.from_dict(config["reach"])
        seed_set = config["eval_seed"]
        out["controllers"] = {}
        for ctrl in config["controllers"]:
            p = reach.replace(controller=ctrl)
            out["controllers"][ctrl] = {"free": _evaluate(model, config, "STD", params=p),
                                        **{rule: _evaluate(model, config, "STD", params=p, constraints=rule)
                                           for rule in PROTOCOL_RULES}}
        out["near"] = posture_near_start(model, seed_set, "STD", reach)
        out["sequences"] = sequences(model, seed_set, config["sequences"], "STD", reach, config["kappa"])
        out["ceiling"] = sequence_ceiling(model.arm, seed_set, config["sequences"], reach.tolerance,
                                          config["ceiling_samples"])
    else:
        model.learn_more(config["steps"])
        out.update(_sizes(model))
        out["modes"] = {m: _evaluate(model, config, m) for m in config["modes"]}
        if kind == "obstacles":
            obstacles = [tuple(o) for o in config["obstacles"]]
            out["with_obstacles"] = {m: _evaluate(model, config, m, obstacles=obstacles) for m in config["modes"]}
            reach = ReachParams.from_dict(config["reach"])
            out["example"] = {}
            for name, obs in (("free", ()), ("obstacles", obstacles)):
                t = model.reach(config["start"], config["target"], obstacles=obs, params=reach, seed=seed)
                out["example"][name] = {"postures": t.postures.tolist(), "success": t.success,
                                        "reason": t.reason, "steps": t.steps, "qop": t.qop}
    out["seconds"] = time.perf_counter() - t0
    return out
