"""The figures of issue 6 (goal manifold, propagated activity, learning curves): every
`surereach figure` command writes a non-empty image that opens with the size we expect,
and the data behind the figures is what planning does."""

from __future__ import annotations

import matplotlib.image as mpimg
import numpy as np
import pytest

import surereach as sr
from surereach import plots
from surereach.cli import main
from surereach.control import goal_set
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET, learning_curve
from surereach.planning import GoalKind, plan

TARGET = list(FIG3_TARGET)
START = list(FIG3_START)


@pytest.fixture(scope="module")
def model():
    return sr.learn(steps=20_000, seed=0, progress=False)


@pytest.fixture(scope="module")
def model_file(model, tmp_path_factory):
    return model.save(tmp_path_factory.mktemp("plots") / "model.npz")


def assert_image(path, min_h=300, min_w=500):
    assert path.is_file() and path.stat().st_size > 10_000, path
    img = mpimg.imread(path)
    assert img.ndim == 3 and img.shape[2] in (3, 4), img.shape
    assert img.shape[0] >= min_h and img.shape[1] >= min_w, img.shape
    assert img[..., :3].std() > 0.01                 # not a blank canvas
    return img.shape


def run(capsys, *argv):
    code = main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


# --------------------------------------------------------------------------------------
# the figure commands
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("kind, extra", [
    ("manifold", ["--target", *TARGET]),
    ("manifold", ["--target", "1.0", "1.0", "--mode", "allact"]),
    ("activity", ["--target", *TARGET, "--start", *START, "--obstacle", *[str(v) for v in FIG3_OBSTACLES[0]]]),
    ("activity", []),
])
def test_figure_commands_write_images(capsys, tmp_path, model_file, kind, extra):
    out = tmp_path / f"{kind}.png"
    code, stdout, err = run(capsys, "figure", kind, model_file, "--out", out, *extra)
    assert code == 0, err
    assert f"wrote {out}" in stdout
    h, w, _ = assert_image(out)
    assert w > h                                       # two panels side by side


def test_learning_curve_from_a_model_file(capsys, tmp_path, model_file):
    out = tmp_path / "curve.png"
    code, _, err = run(capsys, "figure", "learning-curve", model_file, "--out", out, "--every", "5000",
                       "--evaluate-every", "10000", "--quiet")
    assert code == 0, err
    h, w, _ = assert_image(out)
    assert w > 1.5 * h                                 # sizes and success panels


def test_learning_curve_from_steps(capsys, tmp_path):
    out = tmp_path / "sizes"                           # no suffix: .png is added
    code, _, err = run(capsys, "figure", "learning-curve", "--steps", "6000", "--every", "2000", "--out", out,
                       "--quiet")
    assert code == 0, err
    assert_image(tmp_path / "sizes.png", min_w=400)


@pytest.mark.parametrize("argv, fragment", [
    (["figure", "manifold"], "needs a model file"),
    (["figure", "learning-curve"], "needs a model file"),
    (["figure", "activity", "MODEL", "--target", "5", "5"], "outside the workspace"),
    (["figure", "manifold", "MODEL", "--out", "/no/such/dir/x.png"], "does not exist"),
    (["figure", "manifold", "MODEL", "--out", "x.bmp"], "unknown image format"),
    (["figure", "activity", "MODEL", "--start", "9", "0", "0"], "outside the joint limits"),
    (["figure", "learning-curve", "MODEL", "--seed", "3"], "seed 0"),
])
def test_figure_mistakes_are_one_line_errors(capsys, model_file, argv, fragment):
    code, _, err = run(capsys, *[model_file if a == "MODEL" else a for a in argv])
    assert code == 2
    assert err.startswith("surereach: error: ") and len(err.strip().splitlines()) == 1
    assert fragment in err and "Traceback" not in err


# --------------------------------------------------------------------------------------
# what the figures show
# --------------------------------------------------------------------------------------


def test_goal_set_is_what_planning_activates(model):
    params = sr.ReachParams()
    std = goal_set(model, TARGET, "STD")
    one = goal_set(model, TARGET, "1ACT")
    allact = goal_set(model, TARGET, "ALLACT")
    l_star = std.location_node
    assert l_star == int(np.argmin(np.linalg.norm(model.location_net.nodes - TARGET, axis=1)))
    indptr, col_p, col_w = model.planning_graph().cols["hand"]
    column = dict(zip(col_p[indptr[l_star]:indptr[l_star + 1]], col_w[indptr[l_star]:indptr[l_star + 1]]))
    assert set(allact.nodes.tolist()) == set(column)
    if not std.fallback:
        assert set(std.nodes.tolist()) == {p for p, w in column.items() if w >= params.tau}
    assert len(one.nodes) == 1 and one.weights[0] == max(column.values())
    assert set(std.nodes) <= set(allact.nodes)
    np.testing.assert_allclose(std.a_ext[std.nodes], std.weights * params.xi + 1.0)
    assert np.all(np.diff(std.weights) <= 0)        # strongest first
    # the activity is what the reaching loops propagate for that goal
    act = np.zeros(model.posture_net.n_nodes)
    su = std.setup
    plan(np.asarray(TARGET, float), GoalKind.LOCATION, su.planner, su.body.graph, su.body.index, act)
    np.testing.assert_array_equal(std.activity, act)


def test_obstacles_inhibit_postures_in_the_activity(model):
    free = goal_set(model, TARGET, "STD")
    blocked = goal_set(model, TARGET, "STD", obstacles=[FIG3_OBSTACLES[0]])
    assert not free.inhibited.any() and blocked.inhibited.any()
    assert not np.any(blocked.activity[blocked.inhibited])


def test_learning_curve_ends_at_the_model_learned_in_one_go():
    curve = learning_curve(12_000, every=5_000, seed=2, evaluate_every=6_000)
    whole = sr.learn(steps=12_000, seed=2, progress=False)
    assert curve["steps"] == [0, 5_000, 6_000, 11_000, 12_000]
    assert curve["model"].fingerprint() == whole.fingerprint()
    assert curve["nodes"]["posture"][-1] == whole.posture_net.n_nodes
    assert curve["nodes"]["hand"][-1] == whole.location_net.n_nodes
    assert np.all(np.diff(curve["nodes"]["posture"]) >= 0)   # TGNG never removes nodes
    assert curve["eval_steps"] == [6_000, 12_000]
    assert len(curve["reached"]) == len(curve["qop"]) == 2
    assert all(0 <= r <= 702 for r in curve["reached"])


def test_learning_curve_rejects_nonsense():
    with pytest.raises(sr.SurereachError):
        learning_curve(0)
    with pytest.raises(sr.SurereachError):
        learning_curve(1000, every=0)


def test_api_functions_return_the_written_path(tmp_path, model):
    p = plots.plot_goal_manifold(model, TARGET, tmp_path / "m.png", mode="1ACT")
    assert p == tmp_path / "m.png"
    assert_image(p)
    curve = learning_curve(4_000, every=2_000)
    assert_image(plots.plot_learning_curves(curve, tmp_path / "c.png"), min_w=400)
