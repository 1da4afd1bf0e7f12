"""The `surereach` command: every subcommand in-process through cli.main, `python -m
surereach` once as a subprocess, and bad input answered with one line and status 2."""

from __future__ import annotations

import dataclasses

import json
import subprocess
import sys

import numpy as np
import pytest

import surereach as sr
from surereach.cli import main
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET

START = [str(v) for v in FIG3_START]
TARGET = [str(v) for v in FIG3_TARGET]


@pytest.fixture(scope="module")
def model_file(tmp_path_factory):
    """A 20,000-step default model saved once for this module."""
    path = tmp_path_factory.mktemp("cli") / "model.npz"
    sr.learn(steps=20_000, seed=0, progress=False).save(path)
    return path


@pytest.fixture(scope="module")
def model(model_file):
    return sr.BodyModel.load(model_file)


def run(capsys, *argv):
    """main(argv) -> (status, stdout, stderr)."""
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(code, err, *fragments):
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("surereach: error: ")
    assert "Traceback" not in err
    for f in fragments:
        assert f in lines[0], (f, lines[0])


# --------------------------------------------------------------------------------------
# the commands
# --------------------------------------------------------------------------------------


def test_help_via_python_m():
    p = subprocess.run([sys.executable, "-m", "surereach", "--help"], capture_output=True, text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    for cmd in ("learn", "info", "plot", "reach", "evaluate", "demo"):
        assert cmd in p.stdout
    assert "Traceback" not in p.stderr


@pytest.mark.parametrize("command", ["reach", "evaluate", "experiment"])
def test_the_reaching_options_are_grouped_by_the_controllers_that_read_them(capsys, command):
    from surereach import controllers
    with pytest.raises(SystemExit):
        main([command, "--help"])
    out = capsys.readouterr().out
    groups = {}
    for block in out.split("\n\n"):
        head, *rest = block.strip().splitlines() or [""]
        groups[head] = " ".join(rest)
    own = {name: next(v for k, v in groups.items() if f"the {name} controller's own" in k)
           for name in ("approach", "straight")}
    shared = next(v for k, v in groups.items() if "every controller's" in k)
    graph = next(v for k, v in groups.items() if "the graph and approach controllers' own" in k)
    for f in sr.params.SHARED:
        assert "--" + f.replace("_", "-") in shared
    for f in dataclasses.fields(controllers.get("graph").params):
        assert "--" + f.name.replace("_", "-") + " " in graph + " " and f.name not in shared
    assert "--approach-steps" in own["approach"] and "--inhibition" not in own["approach"]
    assert "--slopes" in own["straight"] and "--slopes" not in graph


def test_no_command_is_a_usage_error(capsys):
    with pytest.raises(SystemExit) as e:
        main([])
    assert e.value.code == 2
    err = capsys.readouterr().err
    assert err.splitlines() == ["surereach: error: the following arguments are required: COMMAND "
                                "(see surereach --help)"]


def test_learn_writes_the_model_the_api_learns(tmp_path, capsys):
    out = tmp_path / "m.npz"
    code, stdout, _ = run(capsys, "learn", "--steps", 3000, "--seed", 2, "--out", out, "--quiet",
                          "--theta-p", "0.5", "--alpha", "0.2")
    assert code == 0
    assert out.is_file() and str(out) in stdout and "3,000" in stdout
    m = sr.BodyModel.load(out)
    assert m.steps == 3000 and m.seed == 2
    assert m.params == sr.LearningParams(theta_p=0.5, alpha=0.2)
    ref = sr.learn(steps=3000, seed=2, params=sr.LearningParams(theta_p=0.5, alpha=0.2), progress=False)
    np.testing.assert_array_equal(m.posture_net.nodes, ref.posture_net.nodes)
    np.testing.assert_array_equal(m.mapping.dense(m.location_net.n_nodes), ref.mapping.dense(ref.location_net.n_nodes))
    assert f"{ref.posture_net.n_nodes} posture nodes" in stdout


def test_learn_other_arm_and_suffix(tmp_path, capsys):
    code, stdout, _ = run(capsys, "learn", "--steps", 2000, "--out", tmp_path / "two", "--quiet",
                          "--lengths", "1.0", "0.5", "--joint-limit", "2.0", "--max-step", "0.05", "--noise", "0")
    assert code == 0
    m = sr.BodyModel.load(tmp_path / "two.npz")
    assert m.arm == sr.PlanarArm(lengths=(1.0, 0.5), joint_limits=(-2.0, 2.0), max_step=0.05, noise=0.0)
    assert m.posture_net.nodes.shape[1] == 2


def test_learn_and_reach_with_an_arm_in_3d(tmp_path, capsys):
    pytest.importorskip("mujoco")
    out = tmp_path / "pusher.npz"
    code, stdout, _ = run(capsys, "learn", "--arm", "pusher", "--steps", 3000, "--out", out, "--quiet",
                          "--theta-p", "0.5", "--theta-l", "0.106", "--noise", "0")
    assert code == 0
    m = sr.BodyModel.load(out)
    assert m.arm == sr.arms.pusher(noise=0.0) and m.location_net.nodes.shape[1] == 3
    code, stdout, _ = run(capsys, "info", out)
    assert code == 0 and "arm: serial, 7 joints" in stdout and "'hand'" in stdout
    start = m.posture_net.nodes[0]
    target = m.arm.hand(m.posture_net.nodes[5])
    code, stdout, err = run(capsys, "reach", out, "--start", *start, "--target", *target, "--tolerance", 0.106)
    assert code == 0, err
    hand = stdout.rsplit("final hand (", 1)[1].split(")")[0].split(", ")
    assert len(hand) == 3                                      # every coordinate of the final hand
    gif = tmp_path / "reach.gif"
    code, _, err = run(capsys, "reach", out, "--start", *start, "--target", *target, "--plot", tmp_path / "r.png",
                       "--animate", gif)
    assert_one_line_error(code, err, "animated trajectory figure draws a planar arm")
    assert not (tmp_path / "r.png").exists() and not gif.exists()   # refused before anything is written
    code, stdout, err = run(capsys, "evaluate", out, "--controller", "straight")
    assert code == 0, err
    assert "paper" not in stdout.lower().split("\n")[0]         # the paper's columns are its arm's
    code, _, err = run(capsys, "figure", "manifold", out, "--target", *target)
    assert_one_line_error(code, err, "goal manifold figure draws a planar arm")   # parsed, then refused
    q = m.arm.random_postures(5, np.random.default_rng(0))
    assert m.predict(q).shape == (5, m.arm.n_points, 3)          # pooled slopes by default in 3-D
    code, _, err = run(capsys, "reach", out, "--start", *start, "--target", 0.3, 0.1)
    assert_one_line_error(code, err, "three numbers (x, y, z)")
    code, _, err = run(capsys, "learn", "--arm", "pusher", "--lengths", 1, 1, "--steps", 10, "--out", out)
    assert_one_line_error(code, err, "--lengths shape the planar arm, not --arm pusher")
    code, _, err = run(capsys, "learn", "--arm", tmp_path / "missing.xml", "--steps", 10, "--out", out)
    assert_one_line_error(code, err, "missing.xml")


def test_info_text_and_json(model_file, model, capsys):
    code, out, _ = run(capsys, "info", model_file)
    assert code == 0
    assert "20,000" in out and str(model.posture_net.n_nodes) in out and str(model.location_net.n_nodes) in out
    assert "posture" in out and "mapping hand" in out
    code, out, _ = run(capsys, "info", model_file, "--json")
    assert code == 0
    s = json.loads(out)
    assert s == json.loads(json.dumps(model.summary()))
    assert s["steps"] == 20_000
    assert s["networks"]["posture"]["nodes"] == model.posture_net.n_nodes
    assert s["networks"]["location:hand"]["edges"] == model.location_net.n_edges
    assert s["params"] == sr.LearningParams().to_dict()


def test_plot_writes_a_png(model_file, tmp_path, capsys):
    import matplotlib.image as mpimg
    out = tmp_path / "net.png"
    code, stdout, _ = run(capsys, "plot", model_file, "--out", out)
    assert code == 0 and str(out) in stdout
    assert out.stat().st_size > 10_000
    img = mpimg.imread(out)
    assert img.ndim == 3 and img.shape[2] in (3, 4)
    assert img.shape[0] >= 300 and img.shape[1] >= 600        # two panels side by side
    assert img[..., :3].std() > 0.01                          # not a blank canvas


def test_reach_json_equals_the_api(model_file, model, capsys):
    code, out, err = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET, "--json", "--seed", 3)
    assert code == 0
    d = json.loads(out)
    t = model.reach(FIG3_START, FIG3_TARGET, seed=3)
    assert d["steps"] == t.steps and d["reason"] == t.reason and d["success"] == t.success
    assert d["start_posture"] == list(FIG3_START) and d["goal"] == list(FIG3_TARGET)
    np.testing.assert_allclose(d["final_hand"], t.hands[-1])
    assert d["path_length"] == pytest.approx(t.path_length)
    assert d["mode"] == "STD" and d["goal_kind"] == "location"


def test_reach_options_mode_obstacles_params_posture(model_file, model, capsys):
    obstacles = FIG3_OBSTACLES
    argv = ["reach", model_file, "--start", *START, "--target", *TARGET, "--json", "--mode", "allact",
            "--tolerance", "0.1", "--stop-rule", "local"]
    for o in obstacles:
        argv += ["--obstacle", *map(str, o)]
    code, out, _ = run(capsys, *argv)
    assert code == 0
    d = json.loads(out)
    t = model.reach(FIG3_START, FIG3_TARGET, "ALLACT", obstacles,
                    sr.ReachParams(tolerance=0.1, stop_rule="local"))
    assert (d["steps"], d["reason"], d["mode"]) == (t.steps, t.reason, "ALLACT")
    assert d["obstacles"] == [list(o) for o in obstacles]
    code, out, _ = run(capsys, "reach", model_file, "--start", *START, "--goal-posture", "0.5", "0.5", "0.5", "--json")
    assert code == 0
    d = json.loads(out)
    t = model.reach_posture(FIG3_START, [0.5, 0.5, 0.5])
    assert d["goal_kind"] == "posture" and (d["steps"], d["reason"]) == (t.steps, t.reason)
    code, out, _ = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET)
    assert code == 0 and "STD, location goal" in out


def test_reach_check_exit_status(model_file, capsys):
    argv = ["reach", model_file, "--start", *START, "--target", *TARGET, "--step-cap", "1"]
    code, out, _ = run(capsys, *argv)
    assert code == 0 and "failed (step_cap)" in out
    code, out, _ = run(capsys, *argv, "--check")
    assert code == 1


def test_reach_plot_and_animate(model_file, tmp_path, capsys):
    import matplotlib.image as mpimg
    from PIL import Image
    png, gif = tmp_path / "reach.png", tmp_path / "reach.gif"
    code, out, err = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET, "--step-cap", "8",
                         "--json", "--plot", png, "--animate", gif)
    assert code == 0
    d = json.loads(out)                                       # "wrote ..." goes to stderr with --json
    assert str(png) in err and str(gif) in err
    assert d["steps"] == 8
    img = mpimg.imread(png)
    assert img.ndim == 3 and min(img.shape[:2]) >= 300
    with Image.open(gif) as im:
        assert im.format == "GIF"
        assert 3 <= im.n_frames <= d["steps"] + 1
        assert min(im.size) >= 200


def _wrote(text):
    """The paths a command says it wrote ("wrote PATH" lines)."""
    return [l.split("wrote ", 1)[1].strip() for l in text.splitlines() if l.startswith("wrote ")]


def test_the_file_a_command_says_it_wrote_exists(model_file, tmp_path, capsys, monkeypatch):
    """Without a suffix Matplotlib appends one; the message must name the real file."""
    monkeypatch.chdir(tmp_path)
    code, out, _ = run(capsys, "plot", model_file, "--out", "networks")
    assert code == 0
    written = _wrote(out)
    assert written and all((tmp_path / w).is_file() for w in written), (written, sorted(p.name for p in tmp_path.iterdir()))
    code, out, err = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET, "--step-cap", "3",
                         "--plot", "movement")
    assert code == 0
    written = _wrote(out + err)
    assert written and all((tmp_path / w).is_file() for w in written), (written, sorted(p.name for p in tmp_path.iterdir()))


@pytest.mark.parametrize("opt, name, writes", [("--animate", "movie", "movie.gif"), ("--animate", "movie.xyz", None),
                                               ("--plot", "fig.xyz", None)])
def test_reach_figure_names_without_a_known_format(model_file, tmp_path, capsys, opt, name, writes):
    """A name without a suffix gets the format's (as the command says); an unknown suffix is
    one line and status 2."""
    out = tmp_path / name
    code = None
    try:
        code, stdout, err = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET,
                                "--step-cap", "3", opt, out)
    except Exception as exc:        # what the user would see as a traceback
        pytest.fail(f"{opt} {name}: {type(exc).__name__}: {exc} escaped as a traceback")
    if writes:
        assert code == 0
        written = [tmp_path / w for w in _wrote(stdout + err)]
        assert written == [tmp_path / writes] and written[0].is_file() and written[0].stat().st_size > 0
    else:
        assert_one_line_error(code, err)
        assert "unknown image format" in err and not out.exists()


def test_evaluate_json_equals_the_api(model_file, model, capsys):
    code, out, _ = run(capsys, "evaluate", model_file, "--json", "--seed", 1, "--tolerance", "0.15")
    assert code == 0
    r = json.loads(out)
    assert list(r) == ["STD"]
    assert sum(r["STD"]["reasons"].values()) == 702
    api = sr.evaluate(model, "STD", seed=1, params=sr.ReachParams(tolerance=0.15))
    assert r["STD"] == json.loads(json.dumps(api))
    code, out, _ = run(capsys, "evaluate", model_file, "--json", "--mode", "1act", "--mode", "NNEM",
                       "--goal", "posture")
    assert code == 0
    r = json.loads(out)
    assert list(r) == ["1ACT", "NNEM"]
    assert all(v["goal"] == "posture" and sum(v["reasons"].values()) == 702 for v in r.values())


def test_evaluate_text_table(model_file, capsys):
    code, out, _ = run(capsys, "evaluate", model_file, "--mode", "STD", "--mode", "1ACT")
    assert code == 0
    assert "| Successfully reached (of 702) |" in out and "STD ours" in out and "1ACT paper" in out
    assert "676.7" in out                                      # the paper's STD value beside ours


def test_demo_writes_everything(tmp_path, capsys):
    import matplotlib.image as mpimg
    out = tmp_path / "demo"
    code, stdout, _ = run(capsys, "demo", "--out", out, "--steps", 20000, "--runs", 1, "--quiet")
    assert code == 0
    for name in ("fig3_trajectories.png", "networks.png", "table1.json", "model.npz"):
        assert (out / name).is_file() and (out / name).stat().st_size > 0, name
    for name in ("fig3_trajectories.png", "networks.png"):
        img = mpimg.imread(out / name)
        assert img.ndim == 3 and min(img.shape[:2]) >= 300
    t = json.loads((out / "table1.json").read_text())
    assert t["paper"] == sr.PAPER_TABLE1
    assert len(t["runs"]) == 1 and list(t["runs"][0]) == list(sr.MODES)
    for m, r in t["runs"][0].items():
        assert r["mode"] == m and sum(r["reasons"].values()) == 702
        assert t["summary"][m]["reached"]["mean"] == r["reached"]
    m = sr.BodyModel.load(out / "model.npz")
    assert m.steps == 20000 and m.seed == 0
    assert t["runs"][0]["STD"] == json.loads(json.dumps(sr.evaluate(m, "STD", seed=0)))
    assert "Table 1" in stdout and "676.7" in stdout
    from surereach.cli import ALLACT_NOTE
    assert ALLACT_NOTE in stdout and "allact_readings" in ALLACT_NOTE     # where ALLACT's gap is explained


# --------------------------------------------------------------------------------------
# bad input: one line on stderr, status 2, no traceback; --debug raises
# --------------------------------------------------------------------------------------


def test_learn_bad_parameters(tmp_path, capsys):
    out = tmp_path / "never.npz"
    code, _, err = run(capsys, "learn", "--steps", 100, "--out", out, "--quiet", "--theta-p", "-1")
    assert_one_line_error(code, err, "theta_p")
    code, _, err = run(capsys, "learn", "--steps", 100, "--out", out, "--quiet", "--alpha", "1.5")
    assert_one_line_error(code, err, "alpha", "1.5")
    code, _, err = run(capsys, "learn", "--steps", -5, "--out", out, "--quiet")
    assert_one_line_error(code, err, "steps")
    code, _, err = run(capsys, "learn", "--steps", 100, "--out", out, "--quiet", "--lengths", "1.0", "-0.5")
    assert_one_line_error(code, err, "length")
    assert not out.exists()


def test_missing_and_corrupted_model_files(model_file, tmp_path, capsys):
    missing = tmp_path / "missing.npz"
    for cmd in (["info"], ["plot"], ["evaluate"], ["reach"]):
        extra = ["--start", *START, "--target", *TARGET] if cmd == ["reach"] else []
        code, _, err = run(capsys, *cmd, missing, *extra)
        assert_one_line_error(code, err, "missing.npz", "does not exist")
    bad = tmp_path / "random.npz"
    bad.write_bytes(np.random.default_rng(0).bytes(4096))
    code, _, err = run(capsys, "info", bad)
    assert_one_line_error(code, err, "random.npz")
    truncated = tmp_path / "truncated.npz"
    data = model_file.read_bytes()
    truncated.write_bytes(data[: len(data) // 2])
    code, _, err = run(capsys, "info", truncated)
    assert_one_line_error(code, err, "truncated.npz")
    flipped = tmp_path / "flipped.npz"
    b = bytearray(data)
    b[len(b) // 2] ^= 0xFF
    flipped.write_bytes(bytes(b))
    code, _, err = run(capsys, "info", flipped)
    assert_one_line_error(code, err, "flipped.npz")
    other = tmp_path / "other.npz"
    np.savez(other, a=np.arange(3))
    code, _, err = run(capsys, "info", other)
    assert_one_line_error(code, err, "not a surereach model")


def test_reach_bad_input(model_file, tmp_path, capsys):
    base = ["reach", model_file, "--start", *START]
    code, _, err = run(capsys, *base, "--target", "5", "0")
    assert_one_line_error(code, err, "outside the workspace")
    code, _, err = run(capsys, *base, "--target", "nan", "0")
    assert_one_line_error(code, err, "finite")
    code, _, err = run(capsys, "reach", model_file, "--start", "0", "0", "--target", *TARGET)
    assert_one_line_error(code, err, "3 joint angles")
    code, _, err = run(capsys, "reach", model_file, "--start", "0", "4", "0", "--target", *TARGET)
    assert_one_line_error(code, err, "joint limits")
    code, _, err = run(capsys, *base)
    assert_one_line_error(code, err, "--target")
    code, _, err = run(capsys, *base, "--target", *TARGET, "--obstacle", "0", "0", "0", "1")
    assert_one_line_error(code, err, "degenerate")
    code, _, err = run(capsys, *base, "--target", *TARGET, "--obstacle", "-0.1", "-0.1", "0.1", "0.1")
    assert_one_line_error(code, err, "covers the start posture")
    code, _, err = run(capsys, *base, "--target", *TARGET, "--tau", "2")
    assert_one_line_error(code, err, "tau")


def test_unwritable_outputs(model_file, tmp_path, capsys):
    nowhere = tmp_path / "no" / "such" / "dir"
    code, _, err = run(capsys, "learn", "--steps", 100, "--quiet", "--out", nowhere / "m.npz")
    assert_one_line_error(code, err, "does not exist")
    code, _, err = run(capsys, "plot", model_file, "--out", nowhere / "n.png")
    assert_one_line_error(code, err, "does not exist")
    for opt in ("--plot", "--animate"):
        code, _, err = run(capsys, "reach", model_file, "--start", *START, "--target", *TARGET, opt, nowhere / "x")
        assert_one_line_error(code, err, "does not exist")
    a_file = tmp_path / "file.txt"
    a_file.write_text("not a directory")
    code, _, err = run(capsys, "demo", "--steps", 100, "--quiet", "--out", a_file / "demo")
    assert_one_line_error(code, err, "demo")
    assert not nowhere.exists()


def test_evaluate_bad_input(model_file, capsys):
    code, _, err = run(capsys, "evaluate", model_file, "--sets", 0)
    assert_one_line_error(code, err, "sets")
    code, _, err = run(capsys, "evaluate", model_file, "--seed", -1)
    assert_one_line_error(code, err, "seed")


def test_debug_shows_the_exception(tmp_path, capsys):
    with pytest.raises(sr.SurereachError, match="does not exist"):
        main(["--debug", "info", str(tmp_path / "missing.npz")])
    with pytest.raises(sr.SurereachError, match="theta_p"):
        main(["--debug", "learn", "--steps", "10", "--quiet", "--out", str(tmp_path / "m.npz"), "--theta-p", "-1"])


ANNOUNCE = """
import sys
import numba
from surereach._cache import announce_compiling
announce_compiling(sys.stdout)
announce_compiling(sys.stdout)          # idempotent: one listener
print("before")
numba.njit(lambda x: x + 1)(1)
numba.njit(lambda x: x * 2)(1)
"""


def test_the_first_compile_is_announced_once_and_a_cached_run_says_nothing():
    r = subprocess.run([sys.executable, "-c", ANNOUNCE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0] == "before" and len(lines) == 2 and lines[1].startswith("compiling kernels (first run only")
    quiet = subprocess.run([sys.executable, "-c", ANNOUNCE.split("print(")[0]], capture_output=True, text=True,
                           timeout=300)
    assert quiet.returncode == 0 and quiet.stdout == ""


LONG_COMPILE = """
import sys
import numba
import numpy as np
import surereach._cache as cache
cache.LONG, cache.HEARTBEAT = 0.0, 0.005
cache.announce_compiling(sys.stdout)


@numba.njit
def helper(a):
    return np.sort(a)[::-1].cumsum()


@numba.njit
def slow_to_compile(a):
    out = 0.0
    for v in helper(a):
        out += np.sqrt(abs(v)) * np.sin(v)
    return out


slow_to_compile(np.arange(5.0))
"""


def test_a_long_compile_says_which_kernel_and_how_long_while_it_runs():
    r = subprocess.run([sys.executable, "-c", LONG_COMPILE], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    lines = r.stdout.splitlines()
    assert lines[0].startswith("compiling kernels (first run only")
    assert any(ln.startswith("  still compiling __main__.slow_to_compile (") for ln in lines[1:]), lines
    # the callee compiles inside its caller: one kernel named when done, the outermost
    done = [ln for ln in lines if ln.startswith("  compiled ")]
    assert len(done) == 1 and done[0].startswith("  compiled __main__.slow_to_compile in "), lines


def test_every_command_announces_compiling(monkeypatch, capsys, model_file):
    import surereach._cache as cache
    calls = []
    monkeypatch.setattr(cache, "announce_compiling", lambda *a: calls.append(a))
    assert run(capsys, "info", model_file)[0] == 0
    assert calls == [()]


def test_the_demo_compiles_the_straight_controller_with_a_model_of_a_learned_ones_types(small_model):
    """`surereach demo` compiles the straight controller's loops beside itself on the tiny
    shipped model (surereach._warm): that only helps if the kernels it compiles are the ones
    a learned model calls, i.e. every array and tuple the loops take has the same Numba type."""
    import numba as nb
    from surereach import _warm
    from surereach.control import prepare
    from surereach.evaluation import FIG3_OBSTACLES
    params = sr.ReachParams(controller="straight")
    tiny, learned = (prepare(m, "STD", FIG3_OBSTACLES, params) for m in (_warm.model(), small_model))
    for part in ("planner", "body", "cfg", "state", "rects"):
        assert nb.typeof(getattr(tiny, part)) == nb.typeof(getattr(learned, part)), part
    assert _warm.model().arm == sr.PlanarArm() and _warm.model().params == sr.LearningParams()


def test_reach_with_a_frozen_joint_and_a_joint_range(capsys, model_file, model):
    starts, goal_postures = sr.start_goal_set(model.arm, 3)
    start, goal = starts[0], goal_postures[0]
    target = model.arm.hand(goal)
    code, out, _ = run(capsys, "reach", model_file, "--start", *start, "--target", *target, "--freeze", 2,
                       "--joint-range", 1, goal[1] - 0.5, goal[1] + 0.5, "--json")
    assert code == 0
    d = json.loads(out)
    assert d["final_posture"][2] == start[2]
    if d["success"]:
        assert goal[1] - 0.5 <= d["final_posture"][1] <= goal[1] + 0.5
    code, _, err = run(capsys, "reach", model_file, "--start", *start, "--target", *target, "--joint-range", 1.5, 0, 1)
    assert_one_line_error(code, err, "joint index")
    code, _, err = run(capsys, "reach", model_file, "--start", *start, "--target", *target, "--freeze", 7)
    assert_one_line_error(code, err, "does not exist")
