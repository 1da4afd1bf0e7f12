"""Bad input, over the API and the CLI (issue 7, part 2).

Every case asserts the exact error class (surereach.SurereachError, a ValueError
subclass), a fragment of the message that names the value or what was expected, and
that nothing was written where it should not be: the output path does not exist
afterwards and the directory holds no stray (temporary) files. CLI cases run
`surereach.cli.main` in-process: exit status 2, exactly one line on stderr starting
"surereach: error:", no traceback. Mistakes argparse itself refuses (an unknown
--mode choice) are usage errors: status 2, the bad value named, no traceback.
"""

from __future__ import annotations

import functools
import json
import zipfile
from pathlib import Path

import numpy as np
import pytest

import surereach as sr
from surereach import model_file as file_format
import surereach.experiments as sx
from surereach.body import FORMAT_VERSION, BodyModel
from surereach.cli import main
from surereach.control import run_batch
from surereach.evaluation import FIG3_START, FIG3_TARGET
from surereach.experiments import Large, Sweep, Table1, run_experiment

START = list(FIG3_START)
TARGET = list(FIG3_TARGET)
S = [str(v) for v in START]
T = [str(v) for v in TARGET]
BASE_OBSTACLE = (-0.1, -0.1, 0.1, 0.1)          # overlaps the arm's base at (0, 0)
TINY_EXPERIMENT = ["--runs", "1", "--sets", "1", "--steps", "500", "--quiet"]
NAN, INF = float("nan"), float("inf")


# --------------------------------------------------------------------------------------
# helpers
# --------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def model():
    """A default-arm model of 3,000 babbling steps (seed 1)."""
    return sr.learn(steps=3_000, seed=1, progress=False)


@pytest.fixture(scope="module")
def model_file(tmp_path_factory, model):
    return model.save(tmp_path_factory.mktemp("bad_input_model") / "model.npz")


def snapshot(directory: Path) -> dict[str, tuple]:
    """Every file and directory below `directory`: (kind, size, mtime)."""
    out = {}
    for p in sorted(Path(directory).rglob("*")):
        st = p.stat()
        out[str(p.relative_to(directory))] = ("dir", 0, 0) if p.is_dir() else ("file", st.st_size, st.st_mtime_ns)
    return out


def assert_unchanged(directory: Path, before: dict) -> None:
    after = snapshot(directory)
    added = sorted(set(after) - set(before))
    removed = sorted(set(before) - set(after))
    changed = sorted(k for k in set(after) & set(before) if after[k] != before[k])
    assert not (added or removed or changed), f"written: {added}, removed: {removed}, changed: {changed}"


def api_error(fn, *fragments) -> str:
    """fn() raises exactly SurereachError whose message holds every fragment."""
    with pytest.raises(sr.SurereachError) as info:
        fn()
    assert type(info.value) is sr.SurereachError, type(info.value)
    msg = str(info.value)
    for f in fragments:
        assert f in msg, (f, msg)
    return msg


def cli_error(capsys, argv, *fragments) -> str:
    """main(argv) answers with status 2 and one line "surereach: error: ..." holding the fragments."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    assert code == 2, (code, out, err)
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("surereach: error: "), lines[0]
    for f in fragments:
        assert f in lines[0], (f, lines[0])
    return lines[0]


def cli_usage_error(capsys, argv, *fragments) -> str:
    """An argparse refusal: SystemExit(2), one line on stderr naming the bad value and
    pointing to the command's --help, no usage text, no traceback."""
    with pytest.raises(SystemExit) as info:
        main([str(a) for a in argv])
    err = capsys.readouterr().err
    assert info.value.code == 2
    assert "Traceback" not in err
    lines = err.splitlines()
    assert len(lines) == 1, err
    line = lines[0]
    assert line.startswith(f"surereach {argv[0]}: error: ") and line.endswith(f"(see surereach {argv[0]} --help)"), line
    for f in fragments:
        assert f in line, (f, line)
    return line


def test_the_error_type_is_a_value_error():
    assert issubclass(sr.SurereachError, ValueError)
    assert sr.SurereachError is sr.params.SurereachError is sr.errors.SurereachError


# --------------------------------------------------------------------------------------
# LearningParams and ReachParams: every field out of range or of the wrong type
# --------------------------------------------------------------------------------------

# field -> values out of its range
LEARNING_RANGES = {
    "theta_p": (0.0, -0.4), "theta_l": (0.0, -1e-9), "eps_p": (-0.01, 1.01), "eps_l": (-1.0, 2.0),
    "alpha": (0.0, 1.5), "lam": (0.0, 1.000001), "alpha_decay": (0.0, 1.1), "trace_cutoff": (0.0, 1.0),
    "weight_floor": (-0.001, 1.0), "max_weights": (0, 100_001), "babble_amplitude": (0.0, -0.1, 10.5, 1e308),
    "babble_redraw": (0.0, 1.2), "explore_every": (0, 10_000_001), "goal_speed": (0.0, -0.05),
    "goal_expand": (-0.1,), "explore_noise": (-0.1, 1.1), "curiosity_mix": (-0.2, 1.5), "alpha_recovery": (-0.5, 1.01),
}
REACH_RANGES = {
    "tau": (-0.1, 1.5), "xi": (-0.3,), "gamma": (0.0, 1.0), "tolerance": (0.0, -0.2),
    "posture_tolerance": (0.0, -1.0), "extra_transitions": (-1, 1_000_001), "inhibition": (-0.5, 1.5),
    "smoothing": (-0.1, 1.0), "max_edge_steps": (0, 1_000_001), "step_cap": (0, 10_000_001),
    "obstacle_margin": (-0.2,), "distance_scale": (0.0, 10.5), "approach_steps": (-1, 1_000_001), "clearance": (-0.01,), "node_clearance": (-0.1,),
}
INTEGER_FIELDS = {"max_weights", "explore_every", "extra_transitions", "max_edge_steps", "step_cap", "approach_steps"}
LEARNING_CHOICES = {"decay_count": ("trace", "updates"), "location_activity": ("winner", "trace"),
                    "exploration": ("random", "goal", "curiosity")}
REACH_CHOICES = {"stop_rule": ("global", "local"), "transition": ("distance", "nnem"), "motor": ("code", "node"),
                 "obstacle_rule": ("points", "segments"), "controller": ("graph", "approach"),
                 "transition_distance": ("edge", "aim"), "inhibition_rule": ("visits", "once"),
                 "slopes": ("hinge", "fit", "pooled", "near"), "jacobian": ("model", "refined"),
                 "line": ("target", "corridor")}
OWN_COMPONENT = {"approach_steps": {"controller": "approach"}, "slopes": {"controller": "straight"},
                 "jacobian": {"controller": "straight"}, "line": {"controller": "straight"},
                 "clearance": {"controller": "straight"}, "node_clearance": {"controller": "straight"},
                 "explore_every": {"exploration": "goal"}, "goal_speed": {"exploration": "goal"},
                 "goal_expand": {"exploration": "goal"}, "explore_noise": {"exploration": "goal"},
                 "curiosity_mix": {"exploration": "curiosity"}}
"""The component whose own field it is, where that is not the default one (the graph
controller, random babbling)."""
WRONG_TYPES = (True, False, "0.1", None, NAN, INF, -INF, [0.1])


def _param_cases():
    for cls, ranges, choices in ((sr.LearningParams, LEARNING_RANGES, LEARNING_CHOICES),
                                 (sr.ReachParams, REACH_RANGES, REACH_CHOICES)):
        for name, bad in ranges.items():
            for v in bad:
                yield pytest.param(cls, name, v, ("must be in", f"got {v!r}"), id=f"{cls.__name__}.{name}={v!r}")
            for v in WRONG_TYPES:
                frag = "must be finite" if isinstance(v, float) and name not in INTEGER_FIELDS else "must be"
                yield pytest.param(cls, name, v, (frag, f"got {v!r}"), id=f"{cls.__name__}.{name}={v!r}")
            if name in INTEGER_FIELDS:
                yield pytest.param(cls, name, 2.5, ("must be an integer", "got 2.5"),
                                   id=f"{cls.__name__}.{name}=2.5")
        for name, allowed in choices.items():
            for v in ("XYZ", None, 1, True, allowed[0].upper()):
                yield pytest.param(cls, name, v, ("must be one of", repr(allowed[0]), f"got {v!r}"),
                                   id=f"{cls.__name__}.{name}={v!r}")


@pytest.mark.parametrize("cls, name, value, fragments", list(_param_cases()))
def test_parameter_out_of_range_or_of_the_wrong_type(cls, name, value, fragments):
    kw = OWN_COMPONENT.get(name, {})
    msg = api_error(lambda: cls(**kw, **{name: value}), name, *fragments)
    assert msg.startswith(name), msg                   # the message names the field first


def test_every_parameter_field_is_covered():
    import dataclasses
    for cls, ranges, choices in ((sr.LearningParams, LEARNING_RANGES, LEARNING_CHOICES),
                                 (sr.ReachParams, REACH_RANGES, REACH_CHOICES)):
        names = {f.name for f in dataclasses.fields(cls)} - {cls._own}
        for entry in cls._registry().values():
            if entry.params.__module__.startswith("surereach."):     # not a test's own component
                names |= {f.name for f in dataclasses.fields(entry.params)}
        assert names == set(ranges) | set(choices) | (set(GROUPINGS) if cls is sr.LearningParams else set())


GROUPINGS = {"posture_modules": [("auto!", "must be None, 'auto' or joint groups"), (3, "must be None"),
                                 ([[0, 1], []], "no empty group"), ([[0, "a"]], "a joint index of posture_modules"),
                                 ([[0, -1]], "a joint index of posture_modules"), ([0, 1], "each group a list")]}
"""Fields whose values are joint groupings (validation.JointGroups), with bad values and their words."""


@pytest.mark.parametrize("name, value, words", [(n, v, w) for n, cases in GROUPINGS.items() for v, w in cases])
def test_a_bad_grouping_is_refused_naming_the_field(name, value, words):
    msg = api_error(lambda: sr.LearningParams(**{name: value}), name, words)
    assert "\n" not in msg


@pytest.mark.parametrize("controller, kw", [("straight", {"inhibition": 0.3}), ("straight", {"motor": "node"}),
                                            ("straight", {"approach_steps": 30}), ("graph", {"slopes": "fit"}),
                                            ("graph", {"approach_steps": 30}), ("approach", {"slopes": "fit"})])
def test_a_parameter_the_controller_does_not_read_is_refused(controller, kw):
    (name, value), = kw.items()
    msg = api_error(lambda: sr.ReachParams(controller=controller, **kw), f"the {controller} controller",
                    f"does not read {name}", "it is a parameter of the")
    assert "\n" not in msg
    # also at its default, when given: the user asked for something the controller ignores
    default = sr.ReachParams.describe("approach" if name == "approach_steps" else
                                      "straight" if name == "slopes" else "graph")
    at_default = next(d["default"] for d in default if d["name"] == name)
    api_error(lambda: sr.ReachParams(controller=controller, **{name: at_default}), f"does not read {name}")
    # and when the controller changes under a changed value
    owner = sr.ReachParams(controller="approach" if name == "approach_steps" else "straight" if name == "slopes"
                           else "graph", **kw)
    api_error(lambda: owner.replace(controller=controller), f"does not read {name}")


@pytest.mark.parametrize("strategy, kw", [("random", {"goal_speed": 0.1}), ("random", {"explore_every": 500}),
                                          ("goal", {"curiosity_mix": 0.3})])
def test_a_parameter_the_strategy_does_not_read_is_refused(strategy, kw):
    (name, _), = kw.items()
    msg = api_error(lambda: sr.LearningParams(exploration=strategy, **kw), f"the {strategy} strategy does not read "
                    f"{name}: it is a parameter of the")
    assert "\n" not in msg
    owner = sr.LearningParams(exploration="curiosity", **kw)
    assert getattr(owner, name) == kw[name]
    api_error(lambda: owner.replace(exploration=strategy), f"does not read {name}")


def test_stored_parameters_drop_what_their_component_never_read():
    """Files and results of older versions held every component's fields: from_dict drops the
    ones the chosen component does not read (it never read them); the constructor refuses them."""
    old = {**sr.ReachParams(controller="straight").to_dict(), "inhibition": 0.3, "motor": "node"}
    assert sr.ReachParams.from_dict(old) == sr.ReachParams(controller="straight")
    old = {**sr.LearningParams().to_dict(), "explore_every": 500, "goal_speed": 0.05}
    assert sr.LearningParams.from_dict(old) == sr.LearningParams()
    # surereach 0.2's spelling of the approach controller
    assert sr.ReachParams.from_dict({"approach_steps": 30, "motor": "node"}) == sr.ReachParams(
        controller="approach", approach_steps=30, motor="node")
    assert sr.ReachParams.from_dict({"approach_steps": 0}) == sr.ReachParams()
    api_error(lambda: sr.ReachParams.from_dict({"inhibiton": 0.3}), "unknown ReachParams field 'inhibiton'")


def test_reading_a_field_the_controller_does_not_have_names_it():
    p = sr.ReachParams(controller="straight")
    with pytest.raises(AttributeError, match="the straight controller does not read inhibition"):
        p.inhibition
    assert sr.ReachParams(inhibition=0.3).inhibition == 0.3


def test_an_unknown_reach_parameter_lists_the_known_ones():
    api_error(lambda: sr.ReachParams(inhibiton=0.3), "unknown ReachParams field 'inhibiton'", "known fields are",
              "inhibition")


@pytest.mark.parametrize("lam, cutoff", [(1e-300, 1e-2), (1e-9, 1e-2), (1e-4, 1e-300), (5e-324, 0.5)])
def test_trace_that_would_hold_too_many_nodes(lam, cutoff):
    """Each value is in range, but together they keep a trace of (nearly) every node."""
    api_error(lambda: sr.LearningParams(lam=lam, trace_cutoff=cutoff), f"lam = {lam!r}", f"trace_cutoff = {cutoff!r}")


@pytest.mark.parametrize("cls", [sr.LearningParams, sr.ReachParams])
def test_unknown_parameter_field_from_dict(cls):
    api_error(lambda: cls.from_dict({"theta": 0.3}), "unknown", "theta", "known fields are")


@pytest.mark.parametrize("argv, fragments", [
    (["learn", "--theta-p", "nan"], ("theta_p", "finite", "nan")),
    (["learn", "--theta-l", "-0.2"], ("theta_l", "-0.2")),
    (["learn", "--alpha", "inf"], ("alpha", "finite", "inf")),
    (["learn", "--max-weights", "0"], ("max_weights", "got 0")),
    (["learn", "--decay-count", "XYZ"], ("decay_count", "'XYZ'", "'trace'")),
    (["learn", "--babble-redraw", "0"], ("babble_redraw", "got 0")),
    (["learn", "--steps", "-5"], ("steps", "-5")),
    (["learn", "--seed", "-1"], ("seed", "-1")),
    (["learn", "--threads", "0"], ("threads", "got 0")),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_cli_learn_bad_parameters(tmp_path, capsys, argv, fragments):
    out = tmp_path / "m.npz"
    before = snapshot(tmp_path)
    cli_error(capsys, [*argv[:1], "--quiet", "--steps", "100", "--out", out, *argv[1:]], *fragments)
    assert not out.exists()
    assert_unchanged(tmp_path, before)


@pytest.mark.parametrize("argv, fragments", [
    (["reach", "--tau", "2"], ("tau", "got 2")),
    (["reach", "--gamma", "inf"], ("gamma", "finite")),
    (["reach", "--step-cap", "0"], ("step_cap", "got 0")),
    (["reach", "--stop-rule", "XYZ"], ("stop_rule", "'XYZ'", "'global'")),
    (["reach", "--motor", "codes"], ("motor", "'codes'")),
    (["evaluate", "--smoothing", "1"], ("smoothing", "got 1")),
    (["evaluate", "--tolerance", "nan"], ("tolerance", "finite")),
    (["evaluate", "--sets", "0"], ("sets", "got 0")),
    (["evaluate", "--seed", "-3"], ("seed", "-3")),
    (["reach", "--controller", "straight", "--inhibition", "0.3"],
     ("the straight controller does not read inhibition", "graph and approach controllers")),
    (["evaluate", "--approach-steps", "30"], ("the graph controller does not read approach_steps", "approach")),
    (["evaluate", "--controller", "approach", "--slopes", "fit"], ("the approach controller does not read slopes",)),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_cli_reach_and_evaluate_bad_parameters(model_file, capsys, argv, fragments):
    before = snapshot(model_file.parent)
    goal = ["--start", *S, "--target", *T] if argv[0] == "reach" else []
    cli_error(capsys, [argv[0], model_file, *goal, *argv[1:]], *fragments)
    assert_unchanged(model_file.parent, before)


# --------------------------------------------------------------------------------------
# the arm
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("kwargs, fragments", [
    (dict(lengths=[1.0, 0.0]), ("lengths must be positive", "0.0")),
    (dict(lengths=[1.0, -0.5]), ("positive", "-0.5")),
    (dict(lengths=[1.0, NAN]), ("lengths must be finite", "nan")),
    (dict(lengths=[INF]), ("lengths must be finite", "inf")),
    (dict(lengths=[]), ("1 to 32 segment lengths", "[]")),
    (dict(lengths=[0.1] * 33), ("1 to 32 segment lengths",)),
    (dict(lengths=[[1.0, 0.8]]), ("1 to 32 segment lengths",)),
    (dict(lengths="long"), ("lengths must be numbers", "'long'")),
    (dict(lengths=None), ("lengths", "None")),
    (dict(joint_limits=[(1.0, -1.0)] * 3), ("low < high", "[1.0, -1.0]")),
    (dict(joint_limits=[(0.5, 0.5)] * 3), ("low < high", "[0.5, 0.5]")),
    (dict(joint_limits=[(-1.0, 1.0)] * 2), ("joint_limits must have shape (3, 2)", "(2, 2)")),
    (dict(joint_limits=(-1.0, 0.0, 1.0)), ("joint_limits must have shape (3, 2)", "(3,)")),
    (dict(joint_limits=[(-1.0, NAN)] * 3), ("joint_limits must be finite", "nan")),
    (dict(joint_limits=(-INF, INF)), ("joint_limits must be finite", "inf")),
    (dict(joint_limits="wide"), ("joint_limits must be numbers", "'wide'")),
    (dict(max_step=0.0), ("max_step must be a positive number", "0.0")),
    (dict(max_step=-0.1), ("max_step must be a positive number", "-0.1")),
    (dict(max_step=[0.1, 0.1]), ("max_step must be a positive number or 3 positive numbers", "[0.1, 0.1]")),
    (dict(max_step=NAN), ("max_step must be finite", "nan")),
    (dict(max_step=INF), ("max_step must be finite", "inf")),
    (dict(max_step="fast"), ("max_step must be numbers", "'fast'")),
    (dict(max_step=None), ("max_step", "None")),
    (dict(max_step=True), ("max_step", "True")),
    (dict(noise=-0.005), ("noise must be a non-negative number", "-0.005")),
    (dict(noise=NAN), ("noise must be finite", "nan")),
    (dict(noise=INF), ("noise must be finite", "inf")),
    (dict(noise=[0.1, 0.1, 0.1]), ("noise must be a non-negative number", "[0.1, 0.1, 0.1]")),
    (dict(noise=None), ("noise", "None")),
    (dict(noise=True), ("noise", "True")),
    (dict(noise="0.005"), ("noise", "'0.005'")),
], ids=lambda v: ",".join(f"{k}={v[k]!r}"[:40] for k in v) if isinstance(v, dict) else None)
def test_bad_arm(kwargs, fragments):
    api_error(lambda: sr.PlanarArm(**kwargs), *fragments)


@pytest.mark.parametrize("argv, fragments", [
    (["--lengths", "1", "0"], ("positive", "0.0")),
    (["--lengths", "1", "inf"], ("lengths must be finite",)),
    (["--joint-limit", "-1"], ("low < high",)),
    (["--joint-limit", "nan"], ("joint_limits must be finite",)),
    (["--max-step", "0"], ("max_step", "0.0")),
    (["--noise", "-1"], ("noise", "-1.0")),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_cli_learn_bad_arm(tmp_path, capsys, argv, fragments):
    out = tmp_path / "m.npz"
    cli_error(capsys, ["learn", "--quiet", "--steps", "100", "--out", out, *argv], *fragments)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# postures, targets, obstacles, modes, goal kinds (API)
# --------------------------------------------------------------------------------------

def _start_obstacle(model):
    """A small square around the start posture's hand."""
    x, y = model.arm.hand(START)
    return (x - 0.05, y - 0.05, x + 0.05, y + 0.05)


REACH_CASES = {
    # postures: NaN, infinity, shapes, joint limits, types
    "start NaN": (lambda m: m.reach([NAN, 0, 0], TARGET), ("start posture must be finite", "nan")),
    "start inf": (lambda m: m.reach([0, INF, 0], TARGET), ("start posture must be finite", "inf")),
    "start -inf": (lambda m: m.reach([0, 0, -INF], TARGET), ("start posture must be finite", "-inf")),
    "start 2 angles": (lambda m: m.reach([0.0, 0.0], TARGET), ("3 joint angles", "(2,)")),
    "start 4 angles": (lambda m: m.reach([0.0] * 4, TARGET), ("3 joint angles", "(4,)")),
    "start scalar": (lambda m: m.reach(0.5, TARGET), ("3 joint angles", "()")),
    "start 2-D": (lambda m: m.reach([START], TARGET), ("one posture of 3 angles", "(1, 3)")),
    "start None": (lambda m: m.reach(None, TARGET), ("start posture", "None")),
    "start text": (lambda m: m.reach("elbow up", TARGET), ("start posture must be numbers", "'elbow up'")),
    "start beyond the limits": (lambda m: m.reach([0.0, 4.0, 0.0], TARGET),
                                ("outside the joint limits", "4.0", "[-2.9, 2.9]")),
    "start below the limits": (lambda m: m.reach([-3.0001, 0.0, 0.0], TARGET), ("outside the joint limits",)),
    "goal posture NaN": (lambda m: m.reach_posture(START, [0, NAN, 0]), ("goal posture must be finite",)),
    "goal posture inf": (lambda m: m.reach_posture(START, [INF, 0, 0]), ("goal posture must be finite",)),
    "goal posture beyond the limits": (lambda m: m.reach_posture(START, [0.0, 0.0, 3.5]),
                                       ("goal posture", "outside the joint limits", "3.5")),
    "goal posture shape": (lambda m: m.reach_posture(START, [0.0, 0.0]), ("goal posture", "3 joint angles")),
    "goal posture 2-D": (lambda m: m.reach_posture(START, [[0.0, 0.0, 0.0]] * 2), ("one posture", "(2, 3)")),
    # targets
    "target NaN": (lambda m: m.reach(START, [NAN, 0.0]), ("target must be finite", "nan")),
    "target inf": (lambda m: m.reach(START, [0.0, INF]), ("target must be finite", "inf")),
    "target 3 numbers": (lambda m: m.reach(START, [1.0, 0.0, 0.0]), ("target must be two numbers", "(3,)")),
    "target scalar": (lambda m: m.reach(START, 1.0), ("target must be two numbers", "()")),
    "target text": (lambda m: m.reach(START, "north"), ("target must be two numbers", "'north'")),
    "target outside the workspace": (lambda m: m.reach(START, [3.0, 0.0]),
                                     ("outside the workspace", "[3.0, 0.0]", "1.74")),
    "target just outside": (lambda m: m.reach(START, [0.0, -1.7401]), ("outside the workspace", "1.74")),
    # obstacles
    "obstacle NaN": (lambda m: m.reach(START, TARGET, obstacles=[(0.0, 0.0, NAN, 1.0)]),
                     ("obstacle corners must be finite", "nan")),
    "obstacle inf": (lambda m: m.reach(START, TARGET, obstacles=[(0.0, -INF, 1.0, 1.0)]),
                     ("obstacle corners must be finite", "inf")),
    "obstacle x0 == x1": (lambda m: m.reach(START, TARGET, obstacles=[(0.5, 0.5, 0.5, 1.0)]),
                          ("degenerate", "X0 < X1", "(0.5, 0.5, 0.5, 1.0)")),
    "obstacle x0 > x1": (lambda m: m.reach(START, TARGET, obstacles=[(1.0, 0.5, 0.5, 1.0)]),
                         ("degenerate", "X0 < X1")),
    "obstacle y0 > y1": (lambda m: m.reach(START, TARGET, obstacles=[(0.5, 1.0, 1.0, 0.5)]), ("degenerate", "Y0 < Y1")),
    "obstacle square of negative size": (lambda m: sr.Obstacle.square(1.0, 1.0, -0.2), ("degenerate",)),
    "obstacle of 3 numbers": (lambda m: m.reach(START, TARGET, obstacles=[(0.0, 0.0, 1.0)]),
                              ("3 numbers, not 4",)),
    "obstacle not a list of rectangles": (lambda m: m.reach(START, TARGET, obstacles=(0.0, 0.0, 1.0, 1.0)),
                                          ("is not four numbers",)),
    "obstacles None": (lambda m: m.reach(START, TARGET, obstacles=None), ("obstacles must be a list", "None")),
    "obstacle of text": (lambda m: m.reach(START, TARGET, obstacles=[("a", "b", "c", "d")]),
                         ("obstacle corners must be numbers",)),
    "obstacle of bools": (lambda m: m.reach(START, TARGET, obstacles=[(False, False, True, True)]),
                          ("obstacle corners must be numbers",)),
    "obstacle over the base (reach)": (lambda m: m.reach(START, TARGET, obstacles=[BASE_OBSTACLE]),
                                       ("an obstacle covers the start posture",)),
    "obstacle over the base (posture goal)": (lambda m: m.reach_posture(START, [0, 0, 0], obstacles=[BASE_OBSTACLE]),
                                              ("an obstacle covers the start posture",)),
    "obstacle covering the start": (lambda m: m.reach(START, TARGET, obstacles=[_start_obstacle(m)]),
                                    ("an obstacle covers the start posture", str(list(FIG3_START)))),
    # modes and goal kinds
    "mode XYZ": (lambda m: m.reach(START, TARGET, mode="XYZ"), ("mode must be one of", "STD", "'XYZ'")),
    "mode None": (lambda m: m.reach(START, TARGET, mode=None), ("mode must be one of", "None")),
    "mode number": (lambda m: m.reach(START, TARGET, mode=1), ("mode must be one of", "got 1")),
    "mode XYZ (posture goal)": (lambda m: m.reach_posture(START, [0, 0, 0], mode="XYZ"), ("mode", "'XYZ'")),
    "params of the wrong type": (lambda m: m.reach(START, TARGET, params={"tau": 0.1}),
                                 ("params must be a ReachParams", "dict")),
    "learning params to reach": (lambda m: m.reach(START, TARGET, params=sr.LearningParams()),
                                 ("params must be a ReachParams", "LearningParams")),
    "noise seed negative": (lambda m: m.reach(START, TARGET, seed=-1), ("seed", "-1")),
    "noise seed text": (lambda m: m.reach(START, TARGET, seed="one"), ("seed", "'one'")),
    # batches
    "batch goal kind XYZ": (lambda m: run_batch(m, np.zeros((2, 3)), np.zeros((2, 2)), "XYZ"),
                            ("goal_kind must be one of 'location', 'posture'", "'XYZ'")),
    "batch starts of a 2-joint arm": (lambda m: run_batch(m, np.zeros((2, 2)), np.zeros((2, 2)), "location"),
                                      ("3 joint angles", "(2, 2)")),
    "batch one start, not a batch": (lambda m: run_batch(m, np.zeros(3), np.zeros((1, 2)), "location"),
                                     ("start postures must have shape (trials, 3)",)),
    "batch goals of the wrong shape": (lambda m: run_batch(m, np.zeros((2, 3)), np.tile([0.0, 1.0], (3, 1)),
                                                           "location"),
                                       ("location goals", "(2, 2)", "(3, 2)")),
    "batch NaN goal": (lambda m: run_batch(m, np.zeros((1, 3)), [[NAN, 0.0]], "location"), ("finite",)),
    "batch goal outside the workspace": (lambda m: run_batch(m, np.zeros((1, 3)), [[0.0, 5.0]], "location"),
                                         ("outside the workspace", "[0.0, 5.0]")),
    "batch posture goals of another shape": (lambda m: run_batch(m, np.zeros((2, 3)), np.zeros((1, 3)), "posture"),
                                             ("goal postures must have the shape of the start postures",)),
    "batch start covered": (lambda m: run_batch(m, np.array([START]), np.array([[0.0, 1.0]]), "location",
                                                obstacles=[_start_obstacle(m)]),
                            ("an obstacle covers 1 start posture",)),
    # evaluation
    "evaluate mode XYZ": (lambda m: sr.evaluate(m, mode="XYZ"), ("mode must be one of", "'XYZ'")),
    "evaluate goal kind XYZ": (lambda m: sr.evaluate(m, goal="XYZ"), ("goal must be 'location' or 'posture'",
                                                                       "'XYZ'")),
    "evaluate goal kind None": (lambda m: sr.evaluate(m, goal=None), ("goal must be", "None")),
    "evaluate sets 0": (lambda m: sr.evaluate(m, sets=0), ("sets must be a positive integer", "0")),
    "evaluate sets 1.0": (lambda m: sr.evaluate(m, sets=1.0), ("sets must be a positive integer", "1.0")),
    "evaluate seed -1": (lambda m: sr.evaluate(m, seed=-1), ("seed must be a non-negative integer", "-1")),
    "evaluate degenerate obstacle": (lambda m: sr.evaluate(m, obstacles=[(0.0, 0.0, 0.0, 0.0)]), ("degenerate",)),
    "evaluate obstacle over the base": (lambda m: sr.evaluate(m, obstacles=[BASE_OBSTACLE]),
                                        ("no room for start and goal postures", "base")),
    "evaluate obstacle over the base (posture goals)": (
        lambda m: sr.evaluate(m, goal="posture", obstacles=[(-0.5, -0.5, 0.5, 0.5)]), ("no room", "base")),
    "evaluate_all bad params": (lambda m: sr.evaluate_all(m, params=0.15), ("params must be a ReachParams",)),
    # learning
    "learn steps -1": (lambda m: sr.learn(steps=-1, progress=False), ("steps must be a non-negative integer", "-1")),
    "learn steps 1.5": (lambda m: sr.learn(steps=1.5, progress=False), ("steps", "1.5")),
    "learn steps True": (lambda m: sr.learn(steps=True, progress=False), ("steps", "True")),
    "learn seed -1": (lambda m: sr.learn(steps=10, seed=-1, progress=False), ("seed", "-1")),
    "learn seed text": (lambda m: sr.learn(steps=10, seed="0", progress=False), ("seed", "'0'")),
    "learn params of the wrong type": (lambda m: sr.learn(steps=10, params={"alpha": 0.1}, progress=False),
                                       ("params must be a LearningParams", "dict")),
    "learn arm of the wrong type": (lambda m: sr.learn(arm=[1.0, 0.8], steps=10, progress=False),
                                    ("arm must be an arm", "list")),
    "learn_more steps text": (lambda m: BodyModel().learn_more("10"), ("steps", "'10'")),
    "reach with an untrained model": (lambda m: BodyModel().reach(START, TARGET), ("has not learned anything",)),
    "evaluate an untrained model": (lambda m: sr.evaluate(BodyModel()), ("has not learned anything",)),
    "policy observation shape": (lambda m: m.policy()([0.0, 0.0]), ("observation must be 7 finite numbers",)),
    "policy observation NaN": (lambda m: m.policy()([NAN] * 7), ("observation must be 7 finite numbers",)),
}


@pytest.mark.parametrize("case", list(REACH_CASES))
def test_bad_reaching_input(model, case):
    fn, fragments = REACH_CASES[case]
    api_error(lambda: fn(model), *fragments)


# --------------------------------------------------------------------------------------
# postures, targets, obstacles, modes, goal kinds (CLI)
# --------------------------------------------------------------------------------------

CLI_REACH_CASES = {
    "start NaN": (["--start", "nan", "0", "0", "--target", *T], ("start posture must be finite",)),
    "start inf": (["--start", "0", "inf", "0", "--target", *T], ("start posture must be finite",)),
    "start 2 angles": (["--start", "0", "0", "--target", *T], ("3 joint angles",)),
    "start beyond the limits": (["--start", "0", "4", "0", "--target", *T], ("outside the joint limits", "4.0")),
    "target NaN": (["--start", *S, "--target", "nan", "0"], ("target must be finite",)),
    "target inf": (["--start", *S, "--target", "0", "inf"], ("target must be finite",)),
    "target outside the workspace": (["--start", *S, "--target", "5", "0"], ("outside the workspace", "[5.0, 0.0]")),
    "no goal": (["--start", *S], ("--target X Y", "--goal-posture")),
    "goal posture beyond the limits": (["--start", *S, "--goal-posture", "0", "5", "0"], ("goal posture", "5.0")),
    "goal posture NaN": (["--start", *S, "--goal-posture", "0", "nan", "0"], ("goal posture must be finite",)),
    "goal posture 4 angles": (["--start", *S, "--goal-posture", "0", "0", "0", "0"], ("3 joint angles",)),
    "obstacle NaN": (["--start", *S, "--target", *T, "--obstacle", "0", "0", "nan", "1"], ("finite",)),
    "obstacle inf": (["--start", *S, "--target", *T, "--obstacle", "0", "0", "inf", "1"], ("finite",)),
    "obstacle degenerate": (["--start", *S, "--target", *T, "--obstacle", "1", "0", "0", "1"],
                            ("degenerate", "X0 < X1")),
    "obstacle over the base": (["--start", *S, "--target", *T, "--obstacle", *map(str, BASE_OBSTACLE)],
                               ("covers the start posture",)),
    "obstacle covering the start": (["--start", *S, "--target", *T, "--obstacle",
                                     *map(str, _start_obstacle(sr.BodyModel()))],
                                    ("covers the start posture",)),
    "noise seed negative": (["--start", *S, "--target", *T, "--seed", "-1"], ("seed", "-1")),
}


@pytest.mark.parametrize("case", list(CLI_REACH_CASES))
def test_cli_bad_reaching_input(model_file, capsys, case):
    argv, fragments = CLI_REACH_CASES[case]
    before = snapshot(model_file.parent)
    cli_error(capsys, ["reach", model_file, *argv], *fragments)
    assert_unchanged(model_file.parent, before)


@pytest.mark.parametrize("argv, fragments", [
    (["--obstacle", *map(str, BASE_OBSTACLE)], ("no room for start and goal postures", "base")),
    (["--obstacle", "0", "0", "0", "1"], ("degenerate",)),
    (["--obstacle", "0", "0", "nan", "1"], ("finite",)),
], ids=["obstacle over the base", "degenerate obstacle", "NaN obstacle"])
def test_cli_evaluate_bad_obstacles(model_file, capsys, argv, fragments):
    cli_error(capsys, ["evaluate", model_file, *argv], *fragments)


@pytest.mark.parametrize("argv, fragments", [
    (["reach", "MODEL", "--start", *S, "--target", *T, "--mode", "XYZ"], ("--mode", "'XYZ'")),
    (["evaluate", "MODEL", "--mode", "XYZ"], ("--mode", "'XYZ'")),
    (["evaluate", "MODEL", "--goal", "XYZ"], ("--goal", "'XYZ'")),
    (["reach", "MODEL", "--start", "a", "b", "c", "--target", *T], ("--start", "'a'")),
    (["reach", "MODEL", "--start", *S, "--target", "1"], ("--target", "takes 2 numbers (X Y) or 3 (X Y Z), got 1")),
    (["reach", "MODEL", "--start", *S, "--target", *T, "--obstacle", "0", "0", "1"], ("--obstacle", "4 arguments")),
    (["learn", "--max-weights", "2.5"], ("--max-weights", "'2.5'")),
    (["learn", "--steps", "abc"], ("--steps", "'abc'")),
    (["learn", "--no-such-option"], ("--no-such-option",)),
    (["reach", "MODEL", "--start", *S, "--target", *T, "--mode", "BEST"], ("--mode", "'BEST'")),
    (["evaluate", "MODEL", "--goal", "elbow"], ("--goal", "'elbow'")),
    (["experiment", "sweep", "--param", "gamma"], ("--param", "'gamma'")),
], ids=["reach mode", "evaluate mode", "evaluate goal kind", "start text", "target 1 number", "obstacle 3 numbers",
        "max-weights float", "steps text", "unknown option", "reach mode BEST", "evaluate goal elbow", "sweep param"])
def test_cli_usage_errors(model_file, tmp_path, monkeypatch, capsys, argv, fragments):
    monkeypatch.chdir(tmp_path)
    cli_usage_error(capsys, [model_file if a == "MODEL" else a for a in argv], *fragments)
    assert list(tmp_path.iterdir()) == []


# --------------------------------------------------------------------------------------
# model files: missing, empty, truncated, bit-flipped, wrong version, another arm
# --------------------------------------------------------------------------------------

def _read(path):
    with np.load(path, allow_pickle=False) as z:
        arrays = {k: z[k] for k in z.files}
    return arrays, json.loads(str(arrays.pop("__meta__")))


def _write(out, arrays, meta, recompute: bool):
    meta = dict(meta)
    if recompute:
        meta["checksum"] = file_format.checksum(arrays, meta)
    np.savez(out, __meta__=np.array(json.dumps(meta)), **arrays)
    return out


def _flip(src, out, member, offset):
    data = bytearray(Path(src).read_bytes())
    with zipfile.ZipFile(src) as zf:
        info = zf.getinfo(member)
    data[info.header_offset + 30 + len(info.filename) + offset] ^= 0x01
    out.write_bytes(bytes(data))
    return out


def _meta_changed(changes, recompute=True):
    def make(src, out):
        arrays, meta = _read(src)
        return _write(out, arrays, {**meta, **changes}, recompute)
    return make


def _meta_without(key):
    def make(src, out):
        arrays, meta = _read(src)
        del meta[key]
        return _write(out, arrays, meta, recompute=True)
    return make


def _arm_changed(arm: sr.PlanarArm):
    return _meta_changed({"arm": arm.to_dict()})


def _array_changed(key, change, recompute=True):
    def make(src, out):
        arrays, meta = _read(src)
        a = arrays[key].copy()
        change(a)
        arrays[key] = a
        return _write(out, arrays, meta, recompute)
    return make


def _raw(data: bytes):
    def make(src, out):
        out.write_bytes(data)
        return out
    return make


def _truncated(fraction):
    def make(src, out):
        data = Path(src).read_bytes()
        out.write_bytes(data[: int(len(data) * fraction)])
        return out
    return make


def _plain_npz(src, out):
    np.savez(out, weights=np.arange(3.0))
    return out


def _npy(src, out):
    with open(out, "wb") as f:
        np.save(f, np.arange(3.0))
    return out


def _nan_node(a):
    a[0, 0] = NAN


def _weight_above_one(a):
    a[0] = 1.5


def _nudge(a):
    a.flat[3] += 1e-9


MODEL_FILE_CASES = {
    "missing": (None, ("does not exist",)),
    "empty": (_raw(b""), ("not a readable surereach model file",)),
    "text": (_raw(b"surereach model, honest\n"), ("not a readable surereach model file",)),
    "truncated to 10%": (_truncated(0.1), ("not a readable surereach model file",)),
    "truncated to 50%": (_truncated(0.5), ("not a readable surereach model file",)),
    "truncated at 99.99%": (_truncated(0.9999), ("not a readable surereach model file",)),
    "bit flipped in the posture nodes": (lambda s, o: _flip(s, o, "posture/nodes.npy", 200),
                                         ("damaged", "posture/nodes.npy")),
    "bit flipped in the metadata": (lambda s, o: _flip(s, o, "__meta__.npy", 150), ("damaged", "__meta__")),
    "array changed, checksum kept": (_array_changed("posture/nodes", _nudge, recompute=False),
                                     ("corrupted", "checksum")),
    "metadata changed, checksum kept": (_meta_changed({"steps": 99}, recompute=False), ("corrupted", "checksum")),
    "plain npz": (_plain_npz, ("not a surereach model file", "no model metadata")),
    "plain npy": (_npy, ("single array", "not a saved model")),
    "wrong format name": (_meta_changed({"format": "other-model"}), ("not a surereach model file",)),
    "future version, checksum kept": (_meta_changed({"version": FORMAT_VERSION + 1}, recompute=False),
                                      ("format version", str(FORMAT_VERSION + 1), "relearn")),
    "future version, checksum recomputed": (_meta_changed({"version": FORMAT_VERSION + 1}),
                                            ("format version", str(FORMAT_VERSION + 1),
                                             f"reads versions 1, 2, {FORMAT_VERSION}", "relearn")),
    "version 0, checksum recomputed": (_meta_changed({"version": 0}), ("format version", "0")),
    "version as text": (_meta_changed({"version": str(FORMAT_VERSION)}), ("format version", f"'{FORMAT_VERSION}'")),
    "another arm: 2 joints": (_arm_changed(sr.PlanarArm([1.0, 0.8])), ("inconsistent", "joint")),
    "another arm: 4 joints": (_arm_changed(sr.PlanarArm([1.0, 0.8, 0.6, 0.4])), ("inconsistent", "joint")),
    "another arm: narrower limits": (_arm_changed(sr.PlanarArm(joint_limits=(-1.0, 1.0))),
                                     ("inconsistent", "bounds")),
    "another arm: shorter segments": (_arm_changed(sr.PlanarArm([0.5, 0.4, 0.3])), ("inconsistent", "bounds")),
    "invalid arm in the metadata": (_meta_changed({"arm": {"lengths": [1.0, -1.0, 1.0], "joint_limits": [[-3, 3]] * 3,
                                                           "max_step": [0.1] * 3, "noise": 0.005}}),
                                    ("inconsistent", "lengths must be positive")),
    "other max_weights": (_meta_changed({"params": {**sr.LearningParams(max_weights=10).to_dict()}}),
                          ("inconsistent", "mapping")),
    "invalid params": (_meta_changed({"params": {**sr.LearningParams().to_dict(), "alpha": 5}}),
                       ("inconsistent", "alpha", "5")),
    "no arm in the metadata": (_meta_without("arm"), ("incomplete", "arm")),
    "negative steps": (_meta_changed({"steps": -1}), ("inconsistent", "steps", "-1")),
    "NaN node": (_array_changed("posture/nodes", _nan_node), ("inconsistent", "invalid values")),
    "weight above 1": (_array_changed("mapping/hand/w", _weight_above_one), ("inconsistent", "[0, 1]")),
}


def _make_model_file(case, model_file, directory):
    make, fragments = MODEL_FILE_CASES[case]
    path = directory / ("bad.npy" if make is _npy else "bad.npz")
    if make is not None:
        make(model_file, path)
    return path, fragments


@pytest.mark.parametrize("case", list(MODEL_FILE_CASES))
def test_bad_model_file(model_file, tmp_path, case):
    path, fragments = _make_model_file(case, model_file, tmp_path)
    before = snapshot(tmp_path)
    msg = api_error(lambda: BodyModel.load(path), str(path), *fragments)
    assert "Traceback" not in msg
    assert_unchanged(tmp_path, before)


@pytest.mark.parametrize("case", ["missing", "empty", "truncated to 50%", "bit flipped in the posture nodes",
                                  "future version, checksum recomputed", "another arm: narrower limits"])
@pytest.mark.parametrize("command", ["info", "reach", "evaluate", "plot"])
def test_cli_bad_model_file(model_file, tmp_path, capsys, case, command):
    path, fragments = _make_model_file(case, model_file, tmp_path)
    extra = {"reach": ["--start", *S, "--target", *T], "plot": ["--out", tmp_path / "net.png"]}.get(command, [])
    before = snapshot(tmp_path)
    cli_error(capsys, [command, path, *extra], path.name, *fragments)
    assert_unchanged(tmp_path, before)


def test_a_future_version_file_says_format_version_before_anything_else(model_file, tmp_path):
    """A real file of a future format: version changed AND checksum recomputed, so the
    checksum passes and only the version check can refuse it."""
    path, _ = _make_model_file("future version, checksum recomputed", model_file, tmp_path)
    arrays, meta = _read(path)
    assert file_format.checksum(arrays, meta) == meta["checksum"]     # a consistent file
    msg = api_error(lambda: BodyModel.load(path), "format version")
    assert "checksum" not in msg and "corrupted" not in msg


# --------------------------------------------------------------------------------------
# unwritable output paths
# --------------------------------------------------------------------------------------

def test_save_into_a_missing_directory(model, tmp_path):
    out = tmp_path / "no" / "such" / "m.npz"
    api_error(lambda: model.save(out), "cannot write", "does not exist")
    assert list(tmp_path.iterdir()) == []


def test_save_onto_a_directory(model, tmp_path):
    (tmp_path / "m.npz").mkdir()
    before = snapshot(tmp_path)
    api_error(lambda: model.save(tmp_path / "m.npz"), "cannot write", "m.npz")
    assert_unchanged(tmp_path, before)                   # no temporary file left behind


def test_figure_into_a_missing_directory_or_onto_a_directory(model, tmp_path):
    from surereach.plots import plot_networks
    api_error(lambda: plot_networks(model, tmp_path / "no" / "n.png"), "cannot write", "does not exist")
    (tmp_path / "n.png").mkdir()
    before = snapshot(tmp_path)
    api_error(lambda: plot_networks(model, tmp_path / "n.png"), "cannot write", "n.png")
    api_error(lambda: plot_networks(model, tmp_path / "n.bmpx"), "unknown image format", ".bmpx")
    assert_unchanged(tmp_path, before)


def _out_cases():
    reach = ["reach", "MODEL", "--start", *S, "--target", *T, "--step-cap", "30"]   # short: fast to draw
    return {
        "learn --out in a missing directory": (["learn", "--quiet", "--steps", "100", "--out", "TMP/no/m.npz"],
                                               ("cannot write", "does not exist")),
        "learn --out below a file": (["learn", "--quiet", "--steps", "100", "--out", "TMP/file/m.npz"],
                                     ("cannot write", "file")),
        "learn --out onto a directory": (["learn", "--quiet", "--steps", "100", "--out", "TMP/dir.npz"],
                                         ("cannot write", "dir.npz")),
        "plot --out in a missing directory": (["plot", "MODEL", "--out", "TMP/no/n.png"],
                                              ("cannot write", "does not exist")),
        "plot --out onto a directory": (["plot", "MODEL", "--out", "TMP/dir.png"], ("cannot write", "dir.png")),
        "plot --out unknown format": (["plot", "MODEL", "--out", "TMP/n.bmpx"], ("unknown image format", ".bmpx")),
        "reach --plot in a missing directory": ([*reach, "--plot", "TMP/no/r.png"], ("cannot write", "does not exist")),
        "reach --plot onto a directory": ([*reach, "--plot", "TMP/dir.png"], ("cannot write", "dir.png")),
        "reach --animate in a missing directory": ([*reach, "--animate", "TMP/no/r.gif"],
                                                   ("cannot write", "does not exist")),
        "reach --animate onto a directory": ([*reach, "--animate", "TMP/dir.gif"], ("cannot write", "dir.gif")),
        "reach --animate not a gif": ([*reach, "--animate", "TMP/r.png"], ("unknown image format", ".gif")),
        "demo --out is a file": (["demo", "--quiet", "--steps", "100", "--runs", "1", "--out", "TMP/file"],
                                 ("cannot create output directory", "file")),
        "demo --out below a file": (["demo", "--quiet", "--steps", "100", "--runs", "1", "--out", "TMP/file/demo"],
                                    ("cannot create output directory", "demo")),
        "experiment --db in a missing directory": (["experiment", "table1", *TINY_EXPERIMENT, "--serial",
                                                    "--db", "TMP/no/r.db", "--out", "TMP/results"],
                                                   ("cannot open results database", "does not exist")),
        "experiment --db is a directory": (["experiment", "table1", *TINY_EXPERIMENT, "--serial",
                                            "--db", "TMP/dbdir", "--out", "TMP/results"],
                                           ("not a usable surereach results database", "dbdir")),
        "experiment --db below a file": (["experiment", "table1", *TINY_EXPERIMENT, "--serial",
                                          "--db", "TMP/file/r.db", "--out", "TMP/results"],
                                         ("cannot open results database", "file")),
        "experiment --out is a file": (["experiment", "table1", *TINY_EXPERIMENT, "--serial",
                                        "--db", "TMP/r.db", "--out", "TMP/file"],
                                       ("cannot create output directory", "file")),
        "experiment --out below a file": (["experiment", "table1", *TINY_EXPERIMENT, "--serial",
                                           "--db", "TMP/r.db", "--out", "TMP/file/results"],
                                          ("cannot create output directory", "results")),
        "report --db missing": (["report", "--db", "TMP/r.db", "--out", "TMP/results"],
                                ("results database", "r.db", "does not exist")),
        "report --out is a file": (["report", "--db", "TMP/empty.db", "--out", "TMP/file"],
                                   ("cannot create output directory", "file")),
    }


OUT_CASES = _out_cases()


@pytest.mark.parametrize("case", list(OUT_CASES))
def test_cli_unwritable_outputs(model_file, tmp_path, capsys, case):
    argv, fragments = OUT_CASES[case]
    (tmp_path / "file").write_text("a file, not a directory\n")
    for d in ("dir.npz", "dir.png", "dir.gif", "dbdir"):
        (tmp_path / d).mkdir()
    sx.ResultStore(tmp_path / "empty.db").close()          # a valid results database without runs
    before = snapshot(tmp_path)
    argv = [str(model_file) if a == "MODEL" else a.replace("TMP", str(tmp_path)) for a in argv]
    cli_error(capsys, argv, *fragments)
    assert_unchanged(tmp_path, before)                  # nothing written, no stray temporary files


def test_cli_demo_with_bad_settings_creates_no_directory(tmp_path, capsys):
    out = tmp_path / "demo"
    cli_error(capsys, ["demo", "--quiet", "--steps", "100", "--runs", "0", "--out", out], "runs", "0")
    assert not out.exists()
    cli_error(capsys, ["demo", "--quiet", "--steps", "-1", "--runs", "1", "--out", out], "steps", "-1")
    assert not out.exists()


# --------------------------------------------------------------------------------------
# experiments: bad settings, an unreachable Dask scheduler
# --------------------------------------------------------------------------------------

@pytest.mark.parametrize("make, fragments", [
    (lambda: Table1(runs=0), ("runs must be a positive integer", "0")),
    (lambda: Table1(runs=2.0), ("runs", "2.0")),
    (lambda: Table1(runs=True), ("runs", "True")),
    (lambda: Table1(sets=0), ("sets must be a positive integer", "0")),
    (lambda: Table1(steps=0), ("steps must be a positive integer", "0")),
    (lambda: Table1(seed=-1), ("seed must be a non-negative integer", "-1")),
    (lambda: Table1(modes=("STD", "XYZ")), ("mode must be one of", "'XYZ'")),
    (lambda: Sweep(param="gamma"), ("must be one of alpha, lambda, theta_p, theta_l", "'gamma'")),
    (lambda: Sweep(param=None), ("must be one of", "None")),
    (lambda: Sweep(param="alpha", values=(0.1, 1.5)), ("alpha must be in (0, 1]", "1.5")),
    (lambda: Sweep(param="lambda", values=(0.0,)), ("lam must be in (0, 1]", "0.0")),
    (lambda: Sweep(param="theta_p", values=(-0.4,)), ("theta_p", "-0.4")),
    (lambda: Sweep(param="theta_l", values=(NAN,)), ("theta_l must be finite", "nan")),
    (lambda: Sweep(param="alpha", values=("fast",)), ("alpha", "'fast'")),
    (lambda: Large(checkpoints=0), ("checkpoints must be a positive integer", "0")),
], ids=["runs 0", "runs 2.0", "runs True", "sets 0", "steps 0", "seed -1", "mode XYZ", "sweep gamma", "sweep None",
        "alpha 1.5", "lambda 0", "theta_p negative", "theta_l NaN", "alpha text", "checkpoints 0"])
def test_bad_experiment_settings(make, fragments):
    api_error(make, *fragments)


def test_run_experiment_bad_workers(tmp_path):
    db = tmp_path / "r.db"
    api_error(lambda: run_experiment(Table1(runs=1, sets=1, steps=500), db, workers=0, progress=False),
              "workers must be a positive integer", "0")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("argv, fragments", [
    (["table1", "--runs", "0"], ("runs must be a positive integer", "0")),
    (["table1", "--sets", "0"], ("sets", "0")),
    (["table1", "--steps", "-100"], ("steps", "-100")),
    (["table1", "--seed", "-1"], ("seed", "-1")),
    (["sweep", "--values", "0.1", "1.5"], ("alpha must be in (0, 1]", "1.5")),
    (["sweep", "--param", "lambda", "--values", "0"], ("lam", "0.0")),
    (["sweep", "--param", "theta_p", "--values", "nan"], ("theta_p must be finite",)),
    (["table1", "--param", "alpha"], ("--param and --values belong to `surereach experiment sweep`",)),
    (["large", "--checkpoints", "0"], ("checkpoints", "0")),
    (["table1", "--controller", "nope"], ("controller must be one of", "'nope'")),
    (["obstacles", "--tolerance", "-1"], ("tolerance", "-1")),
    (["calibrate", "--controller", "straight"], ("--controller", "calibration", "other experiments")),
    (["calibrate", "--lengths", "1", "1", "--alpha", "0.5"], ("--alpha, --lengths", "calibration")),
    (["calibrate", "--readings", "--trials", "5"], ("--trials", "the readings search", "--validate")),
    (["calibrate", "--readings", "--inhibition", "0.3"], ("--inhibition", "calibration")),
    (["table1", "--readings"], ("--readings belong(s) to `surereach experiment calibrate`",)),
    (["table1", "--lengths", "1", "-1"], ("segment lengths must be positive",)),
    (["large", "--theta-p", "0"], ("theta_p", "0")),
    (["table1", "--runs", "1", "--workers", "0"], ("workers must be a positive integer", "0")),
], ids=lambda v: " ".join(v) if isinstance(v, list) else None)
def test_cli_bad_experiment_settings(tmp_path, capsys, argv, fragments):
    cli_error(capsys, ["experiment", *argv, "--quiet", "--db", tmp_path / "r.db", "--out", tmp_path / "results"],
              *fragments)
    assert list(tmp_path.iterdir()) == []


def test_unreachable_scheduler(tmp_path):
    db = tmp_path / "r.db"
    api_error(lambda: run_experiment(Table1(runs=1, sets=1, steps=500), db, scheduler="tcp://127.0.0.1:9",
                                     timeout=1, progress=False),
              "cannot reach the Dask scheduler", "tcp://127.0.0.1:9", "omit --scheduler")
    assert not db.exists(), "a failed connection left a results database behind"
    assert list(tmp_path.iterdir()) == []


def test_cli_unreachable_scheduler(tmp_path, capsys, monkeypatch):
    # the CLI has no --timeout; run the real command with a 1 s connection timeout
    monkeypatch.setattr(sx, "run_experiment", functools.partial(run_experiment, timeout=1))
    db, out = tmp_path / "r.db", tmp_path / "results"
    cli_error(capsys, ["experiment", "table1", *TINY_EXPERIMENT, "--scheduler", "tcp://127.0.0.1:9",
                       "--db", db, "--out", out], "cannot reach the Dask scheduler", "tcp://127.0.0.1:9")
    assert not out.exists()
    assert not db.exists(), "a failed connection left a results database behind"


@pytest.mark.parametrize("address", ["nonsense", "tcp://127.0.0.1:notaport"])
def test_cli_malformed_scheduler_address(tmp_path, capsys, monkeypatch, address):
    monkeypatch.setattr(sx, "run_experiment", functools.partial(run_experiment, timeout=1))
    db, out = tmp_path / "r.db", tmp_path / "results"
    cli_error(capsys, ["experiment", "table1", *TINY_EXPERIMENT, "--scheduler", address, "--db", db, "--out", out],
              "scheduler", address)
    assert not out.exists()


def test_a_file_that_is_no_model_is_refused_without_numpys_pickle_advice(tmp_path):
    from surereach.cli import main
    text = tmp_path / "README.md"
    text.write_text("# not a model\n")
    png = tmp_path / "figure.png"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"PK\x03\x04" + bytes(100))
    for path in (text, png, broken):
        with pytest.raises(sr.SurereachError) as exc:
            sr.BodyModel.load(path)
        msg = str(exc.value)
        assert "pickle" not in msg and "unsafe" not in msg and "\n" not in msg, msg
        assert "not a" in msg and str(path) in msg
        assert main(["info", str(path)]) == 2


def test_learning_nothing_is_refused_in_the_words_of_the_caller(tmp_path, capsys):
    from surereach.cli import main
    with pytest.raises(sr.SurereachError, match="steps must be at least 1"):
        sr.learn(steps=0)
    with pytest.raises(sr.SurereachError, match=r"give the number of steps by name: learn\(steps=100000\)"):
        sr.learn(100000)
    assert main(["learn", "--steps", "0", "--out", str(tmp_path / "m.npz")]) == 2
    err = capsys.readouterr().err
    assert "--steps must be at least 1" in err and "learn_more" not in err
    assert not (tmp_path / "m.npz").exists()



def test_a_target_an_obstacle_covers_is_refused_with_that_reason(small_model):
    box = sr.Obstacle(0.3, 1.0, 0.6, 1.3)
    with pytest.raises(sr.SurereachError, match=r"lies inside the obstacle .*the hand cannot get there"):
        small_model.reach([0.3, 0.5, 0.5], [0.45, 1.15], obstacles=[box])
    with pytest.raises(sr.SurereachError, match="lies inside the obstacle"):   # its edge counts
        small_model.reach([0.3, 0.5, 0.5], [0.6, 1.15], obstacles=[box])
    assert small_model.reach([0.3, 0.5, 0.5], [0.65, 1.15], obstacles=[box]).steps >= 0
