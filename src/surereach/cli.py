"""The `surereach` command. Each subcommand is a few lines over the Python API.

One module for the whole command (about 500 lines): each subcommand is a small `cmd_*`
function and its parser, and they share the option groups built from the parameter
classes; split apart they would import each other back.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import re
import sys
import time
from pathlib import Path

from .errors import SurereachError
from .params import LearningParams, ReachParams, recommended
from .validation import Options


def _add_field_option(g, f, prefix: str) -> None:
    # Types and choices come from the field's constraint; the constraint itself checks
    # the value (argparse's own choices would answer with the whole usage text).
    c = f.metadata["constraint"]
    metavar = "{" + ",".join(c.values()) + "}" if isinstance(c, Options) else f.name.upper()
    g.add_argument("--" + f.name.replace("_", "-"), dest=f"{prefix}.{f.name}", type=c.type,
                   default=None, metavar=metavar,
                   help=f"default {f.default!r}" + ("" if isinstance(c, Options) else f", in {c.describe()}"))


def _composed_fields(cls) -> dict[str, tuple]:
    """Every option of a Composed parameter class (ReachParams, LearningParams): field name ->
    (field, the components that read it; () for the shared ones), the shared fields first,
    then each registered component's own, as they declare them."""
    out = {f.name: (f, ()) for f in dataclasses.fields(cls) if f.name != cls._own}
    for name, entry in cls._registry().items():
        for f in dataclasses.fields(entry.params):
            field_, owners = out.get(f.name, (f, ()))
            out[f.name] = (field_, owners + (name,))
    return out


def _add_composed_options(p: argparse.ArgumentParser, cls, title: str) -> None:
    """The options of a parameter class, grouped by the components that read them (from their
    declarations): the shared ones, then one group per set of components."""
    groups: dict[tuple, list] = {}
    for f, owners in _composed_fields(cls).values():
        groups.setdefault(owners, []).append(f)
    for owners, fs in groups.items():
        if not owners:
            g = p.add_argument_group(f"{title}: every {cls._kind}'s ({cls.__name__})")
        else:
            whose = cls.owners_phrase(owners)
            whose += "'" if whose.endswith("s") else "'s"
            g = p.add_argument_group(f"{title}: {whose} own (with --{cls._choice} {' or '.join(owners)})")
        for f in fs:
            _add_field_option(g, f, cls.__name__)


def _composed_given(cls, args) -> dict:
    """The options of that class given on the command line."""
    return {name: getattr(args, f"{cls.__name__}.{name}") for name in _composed_fields(cls)
            if getattr(args, f"{cls.__name__}.{name}", None) is not None}


FILE_OPTIONS = ("joints", "points", "tool", "locked", "package_dir")
"""The options that shape an arm read from a file (--arm FILE)."""
ARM_OPTIONS = ("arm", "lengths", "joint_limit", "max_step", "noise") + FILE_OPTIONS


def _add_arm_options(p: argparse.ArgumentParser, chain: bool = True) -> None:
    """The arm's options; chain=False leaves --joints to the command (the experiments')."""
    from .arms.kinds import body_names, file_suffixes
    from .arms.planar import DEFAULT_JOINT_LIMIT, DEFAULT_LENGTHS, DEFAULT_MAX_STEP, DEFAULT_NOISE
    g = p.add_argument_group("arm")
    others = ", ".join(n for n in body_names() if n != "planar")
    g.add_argument("--arm", default=None, metavar="ARM",
                   help=f"the body: planar (default; shaped by --lengths and --joint-limit), {others} (pusher: "
                        f"Gymnasium's Pusher arm, 7 joints in 3-D; a plugin's bodies by their names) or a file "
                        f"({', '.join(file_suffixes())}: MJCF or URDF, its chain of hinge joints; needs "
                        "surereach[mujoco])")
    g.add_argument("--lengths", type=float, nargs="+", default=None,
                   help=f"segment lengths, base to hand; their number is the number of joints (default "
                        f"{' '.join(map(str, DEFAULT_LENGTHS))})")
    g.add_argument("--joint-limit", type=float, default=None,
                   help=f"every joint limited to +-this (default {DEFAULT_JOINT_LIMIT})")
    g.add_argument("--max-step", type=float, default=None,
                   help=f"maximum joint change per step (default {DEFAULT_MAX_STEP})")
    g.add_argument("--noise", type=float, default=None,
                   help=f"motor noise standard deviation (default {DEFAULT_NOISE})")
    if chain:
        g.add_argument("--joints", nargs="+", default=None, metavar="JOINT",
                       help="--arm FILE: the chain's hinge joints, base to hand (default every hinge joint not "
                            "locked)")
    g.add_argument("--points", nargs="+", default=None, metavar="POINT",
                   help="--arm FILE: the sensed points, base to hand, the last the hand: BODY (its origin; a "
                        "URDF's fixed links are bodies), BODY:com (its centre of mass), or NAME=BODY to name one")
    g.add_argument("--tool", type=float, nargs=3, default=None, metavar=("X", "Y", "Z"),
                   help="--arm FILE: the hand moved by this offset in its body's frame (a tool centre point)")
    g.add_argument("--locked", nargs="+", default=None, metavar="JOINT=POSITION",
                   help="--arm FILE: joints outside the chain (hinge or prismatic) held at a position")
    g.add_argument("--package-dir", action="append", default=None, metavar="DIR",
                   help="--arm FILE: where a URDF's package:// files are looked for first (repeatable; then "
                        "ROS_PACKAGE_PATH and the file's own folders)")


def _cli_wording(message: str) -> str:
    """A file reader's message in the command line's words (--joints, --locked, ...)."""
    message = re.sub(r"locked=\{'([^']*)': position\}", r"--locked \1=POSITION", message)
    for python, cli in (("joints=", "--joints"), ("locked: ", "--locked: "), ("points must", "--points must"),
                        ("point_names", "--points"), ("tool must", "--tool must"), ("max_step", "--max-step"),
                        ("noise must", "--noise must")):
        message = message.replace(python, cli)
    return message


def _file_options(args, chain: bool = True) -> dict:
    """--arm FILE's options as from_mujoco's arguments (those given; chain=False: --joints
    is the command's own)."""
    out = {}
    if chain and args.joints is not None:
        out["joints"] = list(args.joints)
    if args.points is not None:
        pairs = [p.split("=", 1) if "=" in p else [None, p] for p in args.points]
        if any(not body for _, body in pairs) or any(n == "" for n, _ in pairs):
            raise SurereachError(f"--points takes BODY, BODY:com or NAME=BODY, got {' '.join(args.points)}")
        if all(n is None for n, _ in pairs):
            out["points"] = [body for _, body in pairs]
        else:
            names = [n if n is not None else (body if k < len(pairs) - 1 else "hand")
                     for k, (n, body) in enumerate(pairs)]
            if names[-1] != "hand" or "hand" in names[:-1]:
                raise SurereachError(f"--points: the last point is the hand, and only it is named 'hand', got {names}")
            if len(set(names)) != len(names):
                raise SurereachError(f"--points: names must be unique, got {names}")
            out["points"] = {n: body for n, (_, body) in zip(names, pairs)}
    if args.tool is not None:
        out["tool"] = list(args.tool)
    if args.locked is not None:
        locked = {}
        for item in args.locked:
            name, _, value = item.partition("=")
            try:
                locked[name] = float(value)
            except ValueError:
                raise SurereachError(f"--locked takes JOINT=POSITION (a number), got {item!r}") from None
            if not name:
                raise SurereachError(f"--locked takes JOINT=POSITION, got {item!r}")
        out["locked"] = locked
    if args.package_dir is not None:
        out["package_dirs"] = list(args.package_dir)
    return out


def _arm_from_args(args, chain: bool = True):
    """The arm the options describe; chain=False: --joints is the command's own (the
    exploration experiment's numbers of joints), not a file's chain."""
    from .arms import PlanarArm, named_arm
    from .arms.kinds import body_names
    given = [f"--{a.replace('_', '-')}" for a in FILE_OPTIONS
             if getattr(args, a, None) is not None and (chain or a != "joints")]
    if given and (args.arm is None or args.arm in body_names()):
        raise SurereachError(f"{' and '.join(given)} shape an arm read from a file (--arm FILE), not "
                             f"{'the planar arm' if args.arm in (None, 'planar') else '--arm ' + args.arm}")
    if args.arm not in (None, "planar"):
        planar = [f"--{a.replace('_', '-')}" for a in ("lengths", "joint_limit") if getattr(args, a) is not None]
        if planar:
            raise SurereachError(f"{' and '.join(planar)} shape the planar arm, not --arm {args.arm}")
        try:
            return named_arm(args.arm, args.max_step, args.noise, **_file_options(args, chain))
        except SurereachError as exc:
            raise SurereachError(_cli_wording(str(exc))) from None
    kw = {}
    if args.lengths is not None:
        kw["lengths"] = args.lengths
    if args.joint_limit is not None:
        kw["joint_limits"] = (-args.joint_limit, args.joint_limit)
    if args.max_step is not None:
        kw["max_step"] = args.max_step
    if args.noise is not None:
        kw["noise"] = args.noise
    return PlanarArm(**kw)


def _load(path):
    from .body import BodyModel
    return BodyModel.load(path)


def _check_out(path: str) -> Path:
    out = Path(path)
    parent = out.parent if str(out.parent) else Path(".")
    if not parent.is_dir():
        raise SurereachError(f"cannot write {out}: directory {parent} does not exist")
    return out


def cmd_learn(args) -> int:
    from .body import BodyModel, new_model
    out = _check_out(args.out)
    t0 = time.perf_counter()
    if args.resume:
        if _composed_given(LearningParams, args) or any(getattr(args, a) is not None for a in ARM_OPTIONS) \
                or args.seed is not None:
            raise SurereachError("--resume continues the checkpoint with its own arm, parameters and seed: "
                                 "give only --steps (the total), --out, --checkpoint-every and --threads")
        model = BodyModel.load(args.resume)
        if args.steps is None:
            if model.learning_to is None:
                raise SurereachError(f"{args.resume} does not say how many steps its learning was to reach "
                                     "(it is not a checkpoint of surereach learn): give --steps, the total")
            args.steps = model.learning_to
        if model.steps > args.steps:
            raise SurereachError(f"the checkpoint {args.resume} has learned {model.steps:,} steps, more than "
                                 f"--steps {args.steps:,} (the total to reach)")
    else:
        arm = _arm_from_args(args)
        model = new_model(arm, _learning_params(args, arm), seed=args.seed if args.seed is not None else 0)
        if args.steps is None:
            args.steps = 100_000
        if args.steps == 0:
            raise SurereachError("--steps must be at least 1: a model that has learned nothing cannot reach")
    ckpt = None
    if args.checkpoint_every:
        ckpt = out.with_name(out.name[: -len(".npz")] if out.name.endswith(".npz") else out.name)
        ckpt = ckpt.with_name(ckpt.name + ".ckpt.npz")
    model.learn_more(args.steps - model.steps, progress=not args.quiet, checkpoint=ckpt,
                     checkpoint_every=args.checkpoint_every, threads=args.threads)
    dt = time.perf_counter() - t0
    path = model.save(out)
    # the finished model holds everything a checkpoint did, the one resumed from too
    for done in {ckpt, Path(args.resume) if args.resume else None} - {None}:
        if done.exists() and done.resolve() != path.resolve():
            done.unlink()
    s = model.summary()["networks"]
    if getattr(model, "modular", False):
        sizes = " + ".join(str(m.posture.n_nodes) for m in model.modules)
        print(f"learned {model.steps:,} steps in {dt:.2f} s: {model.posture_nodes} posture nodes in "
              f"{len(model.modules)} modules ({sizes}) -> {path}")
    else:
        print(f"learned {model.steps:,} steps in {dt:.2f} s: {s['posture']['nodes']} posture nodes, "
              f"{s['location:hand']['nodes']} hand location nodes -> {path}")
    return 0


def _arm_info(arm) -> dict:
    """A body before anything is learned: its chain, its points at the zero posture, its reach."""
    import numpy as np
    out = {"arm": arm.describe(), "kind": arm.kind, "joints": list(getattr(arm, "joint_names", ())) or arm.n_joints,
           "joint_limits": arm.limit_rows,
           "points": list(arm.point_names), "reach": arm.reach}
    if arm.has_kinematics:
        q0 = np.clip(np.zeros(arm.n_joints), arm.joint_limits[:, 0], arm.joint_limits[:, 1])
        out["points_at"] = {"posture": q0.tolist(),
                            **{n: p for n, p in zip(arm.point_names, np.round(arm.forward(q0), 6).tolist())}}
    return out


def cmd_info(args) -> int:
    if (args.model is None) == (args.arm is None):
        raise SurereachError("info describes a model file (surereach info MODEL) or a body before learning "
                             "(surereach info --arm ARM), one of them")
    if args.model is None:
        a = _arm_info(_arm_from_args(args))
        if args.json:
            print(json.dumps(a, indent=2))
            return 0
        print(f"arm: {a['arm']}")
        print(f"reach: {a['reach']:.4g} (the hand's largest distance from the base)")
        for name, p in a.get("points_at", {}).items():
            print(f"{name:>16}: {p}" if name != "posture" else f"{'at posture':>16}: {p}")
        return 0
    if any(getattr(args, a, None) is not None for a in ARM_OPTIONS):
        raise SurereachError("a model file carries its arm: the arm's options go with surereach info --arm")
    model = _load(args.model)
    s = model.summary()
    if args.json:
        print(json.dumps(s, indent=2))
        return 0
    print(f"{args.model}: format {s['format_version']}, {s['steps']:,} learning steps, seed {s['seed']}")
    print(f"arm: {model.arm.describe()}")
    print("parameters: " + ", ".join(f"{k}={v}" for k, v in s["params"].items()))
    for name, n in s["networks"].items():
        print(f"{name:>16}: {n['nodes']:6d} nodes {n['edges']:7d} edges (mean out-degree {n['mean_out_degree']})")
    for name, m in s["mappings"].items():
        print(f"{'mapping ' + name:>16}: {m['weights']:7d} weights, density {m['density']:.4f}, "
              f"{m['mean_weights_per_posture_node']} per posture node, "
              f"{m['mean_weights_per_location_node']} per location node")
    return 0


def cmd_plot(args) -> int:
    from .plots import plot_networks
    from .plots import output_path
    out = output_path(args.out)
    model = _load(args.model)
    out = plot_networks(model, out)
    print(f"wrote {out}")
    return 0


def _reach_params(args, arm=None):
    """The reaching options given (checked before any model is read), over the arm's
    recommended ones (surereach.params.recommended)."""
    given = _composed_given(ReachParams, args)
    params = ReachParams(**given)
    return params if arm is None else recommended(ReachParams, arm, **given)


def _learning_params(args, arm):
    """The learning options given, over the arm's recommended ones (surereach.params.recommended)."""
    return recommended(LearningParams, arm, **_composed_given(LearningParams, args))


def _obstacles(args):
    from .arms import Obstacle
    return [Obstacle(*o) for o in (args.obstacle or [])] + [Obstacle(*o) for o in (getattr(args, "box", None) or [])]


def cmd_reach(args) -> int:
    _reach_params(args)
    model = _load(args.model)
    params = _reach_params(args, model.arm)
    obstacles = _obstacles(args)
    from .plots import output_path, planar_only
    if args.plot:
        output_path(args.plot)
    if args.animate:
        output_path(args.animate, ".gif", (".gif",))
        planar_only(model.arm, "animated trajectory")      # refused before anything is reached or written
    from .constraints import Frozen, JointRange
    bad = [j for j, _, _ in args.joint_range or () if not float(j).is_integer()]
    if bad:
        raise SurereachError(f"--joint-range takes a joint index first, got {bad[0]:g}")
    constraints = [JointRange(int(j), lo, hi) for j, lo, hi in args.joint_range or ()]
    if args.freeze:
        constraints.append(Frozen(args.freeze))
    if args.goal_posture is not None:
        traj = model.reach_posture(args.start, args.goal_posture, args.mode, obstacles, params, seed=args.seed,
                                   constraints=constraints)
    elif args.target is not None:
        traj = model.reach(args.start, args.target, args.mode, obstacles, params, seed=args.seed,
                           constraints=constraints)
    else:
        raise SurereachError("give a location goal with --target X Y or a posture goal with --goal-posture A B C")
    if args.json:
        print(json.dumps(traj.to_dict(), indent=2))
    else:
        status = "reached" if traj.success else f"failed ({traj.reason})"
        print(f"{traj.mode}, {traj.goal_kind} goal: {status} after {traj.steps} steps, "
              f"path length {traj.path_length:.3f}, QoP {traj.qop:.2f}; final hand "
              f"({', '.join(f'{v:.3f}' for v in traj.hands[-1])})")
    if args.plot:
        from .plots import plot_trajectory
        print(f"wrote {plot_trajectory(model, traj, args.plot)}", file=sys.stderr if args.json else sys.stdout)
    if args.animate:
        from .plots import animate_trajectory
        print(f"wrote {animate_trajectory(model, traj, args.animate)}", file=sys.stderr if args.json else sys.stdout)
    return 0 if traj.success or not args.check else 1


def cmd_evaluate(args) -> int:
    from .evaluation import PAPER_TABLE1, evaluate
    from .params import check_mode
    from .validation import check_int
    _reach_params(args)
    # the arguments checked before the model loads (and, on a first run, its kernels compile)
    check_int("sets", args.sets, 1)
    check_int("seed", args.seed)
    for m in args.mode or ():
        check_mode(m)
    model = _load(args.model)
    params = _reach_params(args, model.arm)
    modes = args.mode or ["STD"]
    results = {m.upper(): evaluate(model, m, sets=args.sets, seed=args.seed, goal=args.goal,
                                   obstacles=_obstacles(args), params=params) for m in modes}
    if args.json:
        print(json.dumps(results, indent=2))
        return 0
    from .evaluation import markdown_table1
    # the paper's columns belong to its arm: a planar chain of three joints, location goals
    paper = args.goal == "location" and model.arm.planar_chain and model.arm.n_joints == 3
    print(markdown_table1(results, PAPER_TABLE1 if paper else None))
    for m, r in results.items():
        reasons = ", ".join(f"{k} {v:g}" for k, v in r["reasons"].items())
        print(f"{m}: {reasons}; empty goal sets (fallbacks) {r['fallbacks']:g}")
    return 0


ALLACT_NOTE = ("ALLACT's path and steps are far from the paper's: they depend on how broad its goal set is, which "
               "the paper leaves open; none of the readings tried gives its QoP 10.50 (README, \"Table 1\"; "
               "benchmarks/allact_readings.md)")
"""The line under the demo's Table 1 that says where ALLACT's difference is explained."""


def cmd_demo(args) -> int:
    for name in ("runs", "sets", "steps"):
        if getattr(args, name) < 1:
            raise SurereachError(f"--{name} must be a positive integer, got {getattr(args, name)}")
    if args.seed < 0:
        raise SurereachError(f"--seed must be a non-negative integer, got {args.seed}")
    out = _make_dir(args.out)
    t0 = time.perf_counter()
    from . import _warm
    warm = _warm.beside()      # a first run compiles the straight controller on the second core meanwhile
    try:
        return _demo(args, out, t0, warm)
    finally:
        if warm is not None and warm.poll() is None:
            warm.kill()


def _demo(args, out, t0, warm) -> int:
    from ._warm import joined
    from .body import learn
    from .evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET, PAPER_TABLE1, evaluate, table1
    from .plots import plot_networks, plot_trajectories
    print(f"learning {args.runs} body model(s) of {args.steps:,} babbling steps (seeds {args.seed}..."
          f"{args.seed + args.runs - 1}) and evaluating each on {args.sets} set(s) of 702 trials in every mode ...")
    res = table1(args.runs, args.steps, args.sets, args.seed, progress=not args.quiet)
    print(f"\nTable 1, location goals, tolerance {ReachParams().tolerance:g} (ours: mean ± sd over {args.runs} "
          f"learning run(s); paper: 100 runs x 20 sets)")
    from .evaluation import markdown_table1
    print(markdown_table1(res["summary"], PAPER_TABLE1))
    print(ALLACT_NOTE)
    model = learn(steps=args.steps, seed=args.seed, progress=False)
    s = model.summary()["networks"]
    print(f"\nmodel of seed {args.seed}: {s['posture']['nodes']} posture nodes, "
          f"{s['location:hand']['nodes']} hand location nodes")
    model.save(out / "model.npz")
    extra = {"posture goals, STD": evaluate(model, "STD", sets=args.sets, seed=args.seed, goal="posture"),
             "location goals, tolerance 0.1, STD": evaluate(model, "STD", sets=args.sets, seed=args.seed,
                                                            params=ReachParams(tolerance=0.1)),
             "location goals, motor='node', extra_transitions=10": evaluate(
                 model, "STD", sets=args.sets, seed=args.seed, params=ReachParams(motor="node", extra_transitions=10))}
    start, target, obstacles = FIG3_START, FIG3_TARGET, FIG3_OBSTACLES
    free = model.reach(start, target)
    blocked = model.reach(start, target, obstacles=obstacles)
    nets = plot_networks(model, out / "networks.png")
    joined(warm)                # the straight controller's loops: compiled beside, loaded from the cache here
    straight = ReachParams(controller="straight")
    extra |= {"location goals, controller='straight' (learned forward model)": evaluate(
                  model, "STD", sets=args.sets, seed=args.seed, params=straight),
              "location goals, tolerance 0.05, controller='straight'": evaluate(
                  model, "STD", sets=args.sets, seed=args.seed, params=straight.replace(tolerance=0.05))}
    for name, r in extra.items():
        print(f"  {name}: {r['reached']:.1f} of 702 reached, QoP {r['qop']:.2f}, mean steps {r['mean_steps']:.1f}")
    direct = model.reach(start, target, obstacles=obstacles, params=straight)
    fig3 = plot_trajectories(model, [free, blocked, direct],
                             ["(a) without obstacles", "(b) with two obstacles",
                              "(c) with two obstacles, controller='straight'"],
                             out / "fig3_trajectories.png", suptitle="Reaching the same target (cf. the paper's Fig. 3)")
    with open(out / "table1.json", "w") as f:
        json.dump({"summary": res["summary"], "runs": res["runs"], "paper": PAPER_TABLE1,
                   "seed_model": extra}, f, indent=2)
    print(f"\nwrote {fig3}, {nets}, {out / 'table1.json'} and {out / 'model.npz'} "
          f"({time.perf_counter() - t0:.1f} s in all)")
    return 0


def _experiment_from_args(args):
    from .experiments import EXPERIMENTS
    cls = EXPERIMENTS[args.name]
    kw = {k: getattr(args, k) for k in ("runs", "sets", "seed", "steps") if getattr(args, k) is not None}
    if args.name == "sweep":
        kw["param"] = args.param or "alpha"
        if args.values:
            kw["values"] = tuple(args.values)
    elif args.param or args.values:
        raise SurereachError("--param and --values belong to `surereach experiment sweep`")
    if args.name == "large" and args.checkpoints is not None:
        kw["checkpoints"] = args.checkpoints
    from .arms.kinds import body_names
    file_arm = args.arm is not None and args.arm not in body_names()     # --joints names its chain
    own = {"exploration": ("strategies",) + (() if file_arm else ("joints",)), "body-change": ("changes", "recovery"),
           "flexibility": ("controllers",)}
    for name, options in own.items():
        for o in options:
            value = getattr(args, o)
            if value is None:
                continue
            if args.name != name:
                raise SurereachError(f"--{o} belongs to `surereach experiment {name}`")
            if o == "joints":
                try:
                    value = [int(v) for v in value]
                except ValueError:
                    raise SurereachError(f"--joints of the exploration experiment takes numbers of joints, got "
                                         f"{' '.join(value)}") from None
            kw[o] = tuple(value)
    if _composed_given(ReachParams, args):
        kw["reach"] = _reach_params(args)
    if any(getattr(args, a) is not None for a in ARM_OPTIONS if file_arm or a != "joints"):
        kw["arm"] = _arm_from_args(args, chain=file_arm)
    learning = _composed_given(LearningParams, args)
    if kw.get("arm") is not None and kw["arm"].scaled_defaults:      # the parameters of its scale
        kw["learning"] = LearningParams.for_arm(kw["arm"], **learning)
        kw["reach"] = ReachParams.for_arm(kw["arm"], **_composed_given(ReachParams, args))
    elif learning:  # over the experiment's own learning defaults (the large run's thresholds)
        kw["learning"] = cls.__dataclass_fields__["learning"].default_factory().replace(**learning)
    return cls(**kw)


def _check_dir(path) -> Path:
    """An output directory that exists or can be made (checked, not made yet)."""
    out = Path(path)
    probe = out
    while not probe.exists() and probe != probe.parent:
        probe = probe.parent
    if not probe.is_dir():
        raise SurereachError(f"cannot create output directory {out}: {probe} is a file")
    if not os.access(probe, os.W_OK):
        raise SurereachError(f"cannot create output directory {out}: {probe} is not writable")
    return out


def _make_dir(path) -> Path:
    out = _check_dir(path)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise SurereachError(f"cannot create output directory {out}: {exc.strerror}") from exc
    return out


def _calibration_from_args(args):
    from .experiments.calibrate import Calibration
    if (args.param or args.values or args.checkpoints is not None
            or any(getattr(args, o) is not None for o in ("strategies", "joints", "changes", "recovery", "controllers"))):
        raise SurereachError("--param, --values, --checkpoints, --strategies, --joints, --changes, --recovery and "
                             "--controllers do "
                             "not belong to `surereach experiment calibrate`")
    given = [f"--{k.replace('_', '-')}" for cls in (ReachParams, LearningParams) for k in _composed_given(cls, args)]
    given += [f"--{a.replace('_', '-')}" for a in ARM_OPTIONS if getattr(args, a) is not None]
    if given:
        raise SurereachError(f"{', '.join(given)}: the calibration searches the arm and babbling and evaluates the "
                             "paper's parameters; arm, learning and reaching options belong to the other experiments")
    if args.readings:
        from .experiments.readings import Readings
        given = [f"--{a}" for a in ("trials", "batch", "seed", "sensitivity") if getattr(args, a) is not None]
        if given:
            raise SurereachError(f"{', '.join(given)}: the readings search evaluates a fixed grid on its own seeds; "
                                 "it takes --runs, --sets, --steps and --validate")
        names = {"runs": "fit_runs", "sets": "fit_sets", "steps": "steps", "validate": "validate"}
        return Readings(**{field: getattr(args, a) for a, field in names.items() if getattr(args, a) is not None})
    names = {"trials": "trials", "batch": "batch", "runs": "fit_runs", "sets": "fit_sets", "steps": "steps",
             "seed": "seed", "validate": "validate", "sensitivity": "sensitivity"}
    return Calibration(**{field: getattr(args, a) for a, field in names.items() if getattr(args, a) is not None})


def _calibration_only(args) -> None:
    given = [f"--{a}" for a in ("trials", "batch", "validate", "sensitivity") if getattr(args, a) is not None]
    given += ["--readings"] if args.readings else []
    if given:
        raise SurereachError(f"{', '.join(given)} belong(s) to `surereach experiment calibrate`")


def cmd_experiment(args) -> int:
    from .experiments import report, run_experiment
    out = _check_dir(args.out)
    t0 = time.perf_counter()
    run_options = {"workers": args.workers, "scheduler": args.scheduler, "serial": args.serial,
                   "progress": not args.quiet}
    if args.name == "calibrate":
        from .experiments.calibrate import run_calibration
        from .experiments.readings import run_readings
        experiment = _calibration_from_args(args)
        ran = (run_readings if args.readings else run_calibration)(experiment, args.db, **run_options)
        print(f"{experiment.name}: {', '.join(f'{v} {k}' for k, v in ran.items())} setting(s)/run(s) done in "
              f"{time.perf_counter() - t0:.1f} s")
    else:
        _calibration_only(args)
        experiment = _experiment_from_args(args)
        n = run_experiment(experiment, args.db, **run_options)
        print(f"{experiment.name}: {n} run(s) done in {time.perf_counter() - t0:.1f} s "
              f"({len(experiment.tasks()) - n} already in {args.db})")
    md, files = report(args.db, out, experiment.name)
    print(md)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_report(args) -> int:
    from .experiments import report
    md, files = report(args.db, Path(args.out))
    print(md)
    print("wrote " + ", ".join(str(f) for f in files))
    return 0


def cmd_db(args) -> int:
    from .experiments.config import config_hash
    from .experiments.store import ResultStore
    if not Path(args.path).is_file():
        raise SurereachError(f"results database {args.path} does not exist")
    store = ResultStore(args.path)
    try:
        moved = store.rekey(config_hash)
    finally:
        store.close()
    print(f"{args.path}: {moved} configuration(s) re-keyed to this version's hashes"
          if moved else f"{args.path}: already keyed as this version keys it; nothing changed")
    return 0


def cmd_figure(args) -> int:
    from . import plots
    out = plots.output_path(args.out or f"{args.kind}.png")
    from .evaluation import FIG3_TARGET
    target = args.target if args.target is not None else list(FIG3_TARGET)
    if args.kind == "learning-curve":
        if args.model is None and args.steps is None:
            raise SurereachError("learning-curve needs a model file (its learning is rerun, in chunks) or --steps N")
        kw = {"steps": args.steps, "seed": args.seed if args.seed is not None else 0}
        if args.model is not None:
            model = _load(args.model)
            kw = {"steps": args.steps if args.steps is not None else model.steps, "seed": model.seed,
                  "arm": model.arm, "params": model.params}
            if args.seed is not None and args.seed != model.seed:
                raise SurereachError(f"{args.model} was learned with seed {model.seed}; drop --seed or the model")
        from .evaluation import learning_curve
        curve = learning_curve(every=args.every, evaluate_every=args.evaluate_every, mode=args.mode,
                               reach_params=ReachParams(), progress=not args.quiet, **kw)
        out = plots.plot_learning_curves(curve, out)
    else:
        if args.model is None:
            raise SurereachError(f"figure {args.kind} needs a model file: surereach figure {args.kind} model.npz")
        model = _load(args.model)
        if args.kind == "manifold":
            out = plots.plot_goal_manifold(model, target, out, mode=args.mode)
        else:
            out = plots.plot_activity(model, target, out, mode=args.mode, obstacles=_obstacles(args),
                                      start=args.start)
    print(f"wrote {out}")
    return 0


def cmd_explore(args) -> int:
    from .explore import serve
    if args.model is not None:
        _load(args.model)             # a bad file is refused before the server starts
    serve(args.model, host=args.host, port=args.port, open_browser=not args.no_browser, learn_to=args.steps,
          token=not args.no_token)
    return 0


class _Parser(argparse.ArgumentParser):
    """argparse, answering a mistake with one line (and where to read more), not the usage text."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def _command(sub, name: str, func, help: str, **kw) -> argparse.ArgumentParser:
    """A subcommand that runs `func(args)`."""
    p = sub.add_parser(name, help=help, **kw)
    p.set_defaults(func=func)
    return p


def _add_quiet(p: argparse.ArgumentParser) -> None:
    p.add_argument("--quiet", action="store_true", help="no progress bar")


class _Coordinates(argparse.Action):
    """A point: two numbers (a planar arm's) or three (an arm in 3-D)."""

    def __call__(self, parser, namespace, values, option_string=None):
        if len(values) not in (2, 3):
            parser.error(f"{option_string} takes 2 numbers (X Y) or 3 (X Y Z), got {len(values)}")
        setattr(namespace, self.dest, values)


def build_parser() -> argparse.ArgumentParser:
    from .experiments.config import CHANGES, NAMES as experiment_names, SWEEP_FIELDS
    from .exploration import names as strategy_names
    from .controllers import names as controller_names
    parser = _Parser(
        prog="surereach", description="A planar arm that learns its body model from scratch and reaches with it.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks on errors")
    parser.add_argument("--plugin", action="append", metavar="MODULE",
                        help="import MODULE first: a plugin that registers controllers, exploration strategies "
                             "or kinds of body "
                             "(repeatable; installed plugins load by their entry points)")
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND")

    p = _command(sub, "learn", cmd_learn, help="learn a body model by motor babbling and save it")
    p.add_argument("--steps", type=int, default=None,
                   help="babbling steps in all (default 100000; with --resume, the total the checkpoint was "
                        "started for)")
    p.add_argument("--seed", type=int, default=None, help="random seed (default 0)")
    p.add_argument("--out", default="model.npz", help="model file to write (default model.npz)")
    p.add_argument("--checkpoint-every", type=int, default=None, metavar="N",
                   help="save OUT's checkpoint (OUT.ckpt.npz) every N steps; removed when learning is done")
    p.add_argument("--resume", metavar="CKPT", help="continue a checkpoint to --steps steps in all; "
                                                    "removed when learning is done")
    _add_quiet(p)
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="learning stages run at once (default: the CPUs available; the model is the same)")
    _add_arm_options(p)
    _add_composed_options(p, LearningParams, "learning parameters")

    p = _command(sub, "info", cmd_info, help="describe a model file, or a body before learning (--arm)")
    p.add_argument("model", nargs="?", default=None)
    p.add_argument("--json", action="store_true", help="print JSON")
    _add_arm_options(p)

    p = _command(sub, "plot", cmd_plot, help="draw the learned networks")
    p.add_argument("model")
    p.add_argument("--out", default="networks.png", help="image to write (default networks.png)")

    from .params import MODES
    p = _command(sub, "reach", cmd_reach, help="reach for a location (or posture) goal with a learned model")
    p.add_argument("model")
    p.add_argument("--start", type=float, nargs="+", required=True, metavar="ANGLE", help="start posture (rad)")
    p.add_argument("--target", type=float, nargs="+", metavar="X", action=_Coordinates,
                   help="hand location goal: X Y (X Y Z for an arm in 3-D)")
    p.add_argument("--goal-posture", type=float, nargs="+", metavar="ANGLE", help="posture goal (rad)")
    p.add_argument("--mode", default="STD", type=str.upper, choices=MODES, help="configuration (default STD)")
    p.add_argument("--obstacle", type=float, nargs=4, action="append", metavar=("X0", "Y0", "X1", "Y1"),
                   help="a rectangular obstacle of a planar arm (repeatable)")
    p.add_argument("--box", type=float, nargs=6, action="append", metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="a box obstacle of an arm in 3-D (repeatable)")
    p.add_argument("--freeze", type=int, action="append", metavar="JOINT",
                   help="a joint that must not move (0 = shoulder; repeat for more)")
    p.add_argument("--joint-range", type=float, nargs=3, action="append", metavar=("JOINT", "LO", "HI"),
                   help="the final posture's angle of JOINT within [LO, HI] (rad; repeat for more)")
    p.add_argument("--seed", type=int, default=0, help="seed of the motor noise (default 0)")
    p.add_argument("--plot", metavar="PNG", help="draw the movement")
    p.add_argument("--animate", metavar="GIF", help="animate the movement")
    p.add_argument("--json", action="store_true", help="print the trajectory summary as JSON")
    p.add_argument("--check", action="store_true", help="exit with status 1 when the goal is not reached")
    _add_composed_options(p, ReachParams, "reaching parameters")

    p = _command(sub, "evaluate", cmd_evaluate, help="the 702 start-goal trials (Table 1 metrics)")
    p.add_argument("model")
    p.add_argument("--mode", type=str.upper, choices=MODES, action="append",
                   help="configuration, repeatable (default STD)")
    p.add_argument("--goal", choices=("location", "posture"), default="location")
    p.add_argument("--sets", type=int, default=1, help="sets of 702 trials (default 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the first set (default 0)")
    p.add_argument("--obstacle", type=float, nargs=4, action="append", metavar=("X0", "Y0", "X1", "Y1"))
    p.add_argument("--box", type=float, nargs=6, action="append", metavar=("X0", "Y0", "Z0", "X1", "Y1", "Z1"),
                   help="a box obstacle of an arm in 3-D (repeatable)")
    p.add_argument("--json", action="store_true")
    _add_composed_options(p, ReachParams, "reaching parameters")

    p = _command(sub, "demo", cmd_demo, help="learn, evaluate all four configurations, print Table 1, write figures")
    p.add_argument("--out", default="surereach-demo", help="output directory (default surereach-demo)")
    p.add_argument("--steps", type=int, default=100_000, help="learning steps (default 100000)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--runs", type=int, default=10, help="learning runs averaged (default 10)")
    p.add_argument("--sets", type=int, default=1, help="sets of 702 trials per configuration (default 1)")
    _add_quiet(p)

    p = _command(sub, "experiment", cmd_experiment,
                 help="one of the paper's experiments, on Dask, into a results database",
                 description="Run an experiment of the paper (table1: Table 1; sweep: Fig. 2; obstacles: "
                             "Fig. 3; large: Figs. 4-5) or the calibration of what the paper leaves open "
                             "(calibrate: search, validation, sensitivity), or one beyond it (exploration: "
                             "learning curves of random babbling, goal babbling and curiosity; body-change: "
                             "reaching after a tool, a shorter segment, a joint range halved; flexibility: a frozen joint, a "
                             "joint range and two-target sequences with anticipation). "
                             "Finished runs are stored in --db at "
                             "once; rerunning skips them. The tables and figures are written into --out.")
    p.add_argument("name", choices=experiment_names)
    p.add_argument("--param", choices=tuple(SWEEP_FIELDS), default=None,
                   help="sweep: the parameter varied (Fig. 2 a-d; default alpha)")
    p.add_argument("--values", type=float, nargs="+", help="sweep: its values (default: the Fig. 2 grid)")
    p.add_argument("--runs", type=int, help="learning runs per setting (default 100; large: 5; exploration, "
                   "body-change: 10; calibrate: 5 "
                   "while fitting)")
    p.add_argument("--sets", type=int, help="sets of 702 trials per run (default 20; large: 2; exploration, "
                   "body-change: 1; calibrate: 2)")
    p.add_argument("--steps", type=int, help="learning steps per run (default 100000; large: 500000; exploration: "
                   "of the 3-joint arm; body-change: before the change)")
    p.add_argument("--checkpoints", type=int, help="large: evaluations during learning (default 10)")
    p.add_argument("--seed", type=int, help="first learning seed and start-goal seed (default 0; calibrate: "
                   "the sampler's seed)")
    p.add_argument("--trials", type=int, help="calibrate: settings the search evaluates (default 200)")
    p.add_argument("--batch", type=int, help="calibrate: settings proposed and evaluated at once (default 8)")
    p.add_argument("--validate", type=int, help="calibrate: best settings validated on held-out seeds (default 3)")
    p.add_argument("--sensitivity", type=int, help="calibrate: values per unknown around the best (default 5; 0: none)")
    p.add_argument("--readings", action="store_true",
                   help="calibrate: search the graph controller's readings of Sec. 2.2 (the distance d, the "
                        "inhibition of visited nodes, the edge guard) instead of the physical unknowns")
    p.add_argument("--strategies", nargs="+", choices=strategy_names(),
                   help="exploration: the strategies compared (default all)")
    p.add_argument("--joints", nargs="+", metavar="N",
                   help="exploration: the arms' numbers of joints (default 3 7); with --arm FILE: the chain's hinge "
                        "joints, base to hand")
    p.add_argument("--changes", nargs="+", choices=CHANGES,
                   help="body-change: the changes (default all)")
    p.add_argument("--recovery", type=float, nargs="+",
                   help="body-change: the values of alpha_recovery compared (default 0 0.5)")
    p.add_argument("--controllers", nargs="+", choices=controller_names(),
                   help="flexibility: the controllers compared (default graph approach straight)")
    p.add_argument("--db", default="surereach-results.db", help="SQLite results database (default surereach-results.db)")
    p.add_argument("--out", default="surereach-results", help="directory for tables and figures")
    _add_arm_options(p, chain=False)
    _add_composed_options(p, LearningParams, "learning parameters of every run (over the "
                           "experiment's own; not for calibrate)")
    _add_composed_options(p, ReachParams, "reaching parameters of every evaluation (not for calibrate)")
    p.add_argument("--workers", type=int, default=None, help="local Dask workers (default: one per core)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="use the Dask cluster at tcp://host:port")
    p.add_argument("--serial", action="store_true", help="run in this process, without Dask")
    _add_quiet(p)

    p = _command(sub, "report", cmd_report, help="rebuild every table and figure from a results database")
    p.add_argument("--db", default="surereach-results.db")
    p.add_argument("--out", default="surereach-results")
    p = _command(sub, "db", cmd_db, help="maintain a results database: upgrade re-keys it for this version",
                 description="upgrade: store each configuration under this version's hash of it (a "
                             "parameter added since completes older configurations with its default), so that "
                             "experiments resume from the rows already there. `surereach report` needs no "
                             "upgrade: it re-keys in memory and never writes to the database.")
    p.add_argument("action", choices=("upgrade",))
    p.add_argument("path", help="the results database")
    from .params import MODES as _FIGURE_MODES
    p = _command(sub, "figure", cmd_figure,
                 help="draw a figure: goal manifold, propagated activity or learning curves",
                 description="manifold: the hand location network with the posture nodes a target "
                             "activates drawn as ghost arms; activity: the posture network coloured by the "
                             "activity propagated for a target; learning-curve: network sizes (and, with "
                             "--evaluate-every, 702-trial success) against learning steps")
    p.add_argument("kind", choices=("manifold", "activity", "learning-curve"))
    p.add_argument("model", nargs="?", help="model file (learning-curve: its learning is rerun; or give --steps)")
    p.add_argument("--out", metavar="PNG", help="image to write (default KIND.png)")
    p.add_argument("--target", type=float, nargs="+", metavar="X", action=_Coordinates,
                   help="manifold, activity: the location target, X Y (X Y Z in 3-D; default: the Fig. 3 "
                        "scene's, evaluation.FIG3_TARGET)")
    p.add_argument("--mode", default="STD", type=str.upper, choices=_FIGURE_MODES,
                   help="goal activation (default STD)")
    p.add_argument("--start", type=float, nargs="+", metavar="ANGLE", help="activity: mark this start posture")
    p.add_argument("--obstacle", type=float, nargs=4, action="append", metavar=("X0", "Y0", "X1", "Y1"),
                   help="activity: an obstacle that inhibits postures (repeatable)")
    p.add_argument("--steps", type=int, help="learning-curve: learning steps (default: the model's)")
    p.add_argument("--seed", type=int, help="learning-curve without a model: learning seed (default 0)")
    p.add_argument("--every", type=int, help="learning-curve: record the sizes every N steps (default steps/25)")
    p.add_argument("--evaluate-every", type=int, default=0, metavar="N",
                   help="learning-curve: also evaluate the 702 trials every N steps (default 0: never)")
    _add_quiet(p)

    p = _command(sub, "explore", cmd_explore,
                 help="the model live in the browser: set targets, draw obstacles, reach, learn",
                 description="Starts a local web server and opens its page: click a target, draw "
                             "obstacles, drag the arm's start posture, choose mode, controller and its parameters, "
                             "watch the goal manifold, the propagated activity and the reach; learn live and save "
                             "the model. Only the page at the printed URL (it carries a token, as Jupyter's does) may "
                             "use the server. Needs the web extra: pip install 'surereach[explore]'.")
    p.add_argument("model", nargs="?", help="model file to explore (default: learn one from scratch on the page)")
    p.add_argument("--port", type=int, default=8765, help="port to serve on (default 8765)")
    p.add_argument("--host", default="127.0.0.1", help="address to bind (default 127.0.0.1: this machine only; "
                   "any other address prints a warning and always asks for the token)")
    p.add_argument("--no-browser", action="store_true", help="do not open a browser")
    p.add_argument("--no-token", action="store_true",
                   help="loopback only: ask for no token, so any program or user on this machine can use the "
                   "server (web pages of other sites are still refused); by default the printed URL carries one")
    p.add_argument("--steps", type=int, default=100_000,
                   help="without a model: learning steps to run live (default 100,000)")
    parser.commands = sub.choices
    return parser


def _plugin_modules(argv: list[str]) -> list[str]:
    """The modules named by --plugin (read before the parser is built: they add choices)."""
    out = []
    for i, a in enumerate(argv):
        if a == "--plugin" and i + 1 < len(argv):
            out.append(argv[i + 1])
        elif a.startswith("--plugin="):
            out.append(a.split("=", 1)[1])
    return out


def main(argv: list[str] | None = None) -> int:
    from . import plugins
    argv = list(sys.argv[1:] if argv is None else argv)
    modules = _plugin_modules(argv)
    try:
        plugins.announce(modules)       # the worker processes import them too
        plugins.load(modules)
    except SurereachError as exc:
        print(f"surereach: error: {exc}", file=sys.stderr)
        return 2
    parser = build_parser()
    args, extra = parser.parse_known_args(argv)
    if extra:       # said by the command's own parser, so that the hint names its --help
        parser.commands[args.command].error("unrecognized arguments: " + " ".join(extra))
    from ._cache import announce_compiling
    announce_compiling()
    try:
        return args.func(args)
    except SurereachError as exc:
        if args.debug:
            raise
        print(f"surereach: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("surereach: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
