"""The calibration experiment: settings, objective and constraints, a tiny real search that
resumes without repeating a setting, validation and sensitivity phases, the report."""

from __future__ import annotations

import math

import numpy as np
import pytest

pytest.importorskip("optuna")

import surereach as sr  # noqa: E402
from surereach.evaluation import PAPER_TABLE1, evaluate  # noqa: E402
from surereach.experiments import ResultStore, report  # noqa: E402
from surereach.experiments.calibrate import (INITIAL, SPACE, Calibration, constraints, evaluate_setting,  # noqa: E402
                                             objective, propose, rounded_setting, run_calibration,
                                             sensitivity_settings,
                                             setting_arm, setting_learning)
from surereach.experiments.config import config_hash  # noqa: E402

TINY = dict(trials=4, batch=2, fit_runs=1, fit_sets=1, steps=2_000, startup=0, validate=0, sensitivity=0)


def _search_rows(db, calibration):
    store = ResultStore(db)
    try:
        return store.rows("calibrate", config_hash(calibration.search_config()))
    finally:
        store.close()


class Counting:
    """evaluate_setting, counting the settings it evaluates."""

    def __init__(self, feasible: bool = False):
        self.calls: list[dict] = []
        self.feasible = feasible

    def __call__(self, spec):
        self.calls.append(spec["params"])
        r = evaluate_setting(spec)
        if self.feasible:   # tiny budgets grow far fewer nodes than the paper; pretend they fit
            r["constraints"] = {k: -1.0 for k in r["constraints"]}
        return r


# -- settings, objective, constraints ------------------------------------------------------

def test_a_setting_describes_arm_and_babbling():
    p = {**INITIAL[0], "reach": 2.0, "ratio_2": 0.5, "ratio_3": 0.3, "wrist": "one-sided", "joint_limit": 2.5,
         "max_step": 0.12, "noise": 0.01, "babble_amplitude": 0.3, "babble_redraw": 0.15}
    arm = setting_arm(p)
    assert arm.reach == pytest.approx(2.0)
    l1, l2, l3 = arm.lengths
    assert l2 / l1 == pytest.approx(0.5) and l3 / l1 == pytest.approx(0.3)
    assert arm.joint_limits.tolist() == [[-2.5, 2.5], [-2.5, 2.5], [0.0, 2.5]]
    assert arm.max_step.tolist() == [0.12] * 3 and arm.noise == 0.01
    lp = setting_learning(p)
    assert (lp.babble_amplitude, lp.babble_redraw) == (0.3, 0.15)
    assert lp.replace(babble_amplitude=0.1, babble_redraw=0.2) == sr.LearningParams().replace(
        babble_amplitude=0.1, babble_redraw=0.2)
    with pytest.raises(sr.SurereachError, match="missing"):
        setting_arm({"reach": 2.0})


def test_objective_is_zero_at_the_paper_and_grows_with_each_distance():
    paper = dict(PAPER_TABLE1["STD"])
    assert objective(paper) == 0.0
    for key in ("mean_steps", "median_steps", "std_steps"):
        for factor in (0.7, 1.3):
            assert objective({**paper, key: paper[key] * factor}) > 0.05
    # fewer goals reached or a longer path count; more goals or a straighter path do not
    assert objective({**paper, "reached": 660.0}) > 0.1
    assert objective({**paper, "qop": 3.0}) > 0.05
    assert objective({**paper, "reached": 700.0}) == 0.0
    assert objective({**paper, "qop": 1.5}) == 0.0
    assert objective({**paper, "qop": float("nan")}) == 10.0
    # symmetric in the log of the step counts
    assert objective({**paper, "mean_steps": paper["mean_steps"] * 2}) == pytest.approx(
        objective({**paper, "mean_steps": paper["mean_steps"] / 2}))


def test_constraints_are_node_counts_within_15_percent():
    assert all(v <= 0 for v in constraints({0.4: 2000.0, 0.3: 4000.0}).values())
    assert all(v <= 0 for v in constraints({0.4: 1701.0, 0.3: 4599.0}).values())
    c = constraints({0.4: 1650.0, 0.3: 4000.0})
    assert c["nodes_0.4"] > 0 and c["nodes_0.3"] <= 0
    assert constraints({0.4: 2000.0, 0.3: 4700.0})["nodes_0.3"] > 0


def test_rounded_settings_are_written_in_round_numbers():
    p = {"reach": 1.6634, "ratio_2": 0.3832, "ratio_3": 0.3364, "joint_limit": 2.9712, "wrist": "one-sided",
         "babble_amplitude": 0.30612, "babble_redraw": 0.07893, "max_step": 0.09034, "noise": 0.00561}
    arm, lp = rounded_setting(p)
    exact = setting_arm(p)
    assert arm.lengths.tolist() == [round(v, 2) for v in exact.lengths.tolist()]
    assert arm.joint_limits.tolist() == [[-3.0, 3.0], [-3.0, 3.0], [0.0, 3.0]]
    assert arm.max_step.tolist() == [0.09] * 3 and arm.noise == 0.006
    assert (lp.babble_amplitude, lp.babble_redraw) == (0.31, 0.079)
    # a round setting stays as it is
    arm0, lp0 = rounded_setting(INITIAL[1])
    assert arm0 == setting_arm(INITIAL[1]) and lp0 == setting_learning(INITIAL[1])


def test_bad_calibration_settings_are_refused():
    for bad in (dict(trials=0), dict(batch=-1), dict(fit_runs=True), dict(seed=-1), dict(sensitivity=1)):
        with pytest.raises(sr.SurereachError):
            Calibration(**bad)


def test_sensitivity_varies_one_unknown_at_a_time():
    center = dict(INITIAL[1])
    settings = sensitivity_settings(center, 3)
    for key, s in settings:
        assert {k for k in SPACE if s[k] != center[k]} <= {key}
    assert {key for key, _ in settings} == set(SPACE)
    assert [s["wrist"] for key, s in settings if key == "wrist"] == ["symmetric", "one-sided"]
    lo, hi = SPACE["reach"][1], SPACE["reach"][2]
    reach_values = [s["reach"] for key, s in settings if key == "reach"]
    assert min(reach_values) == lo and max(reach_values) == hi and center["reach"] in reach_values


# -- the search on a small budget ----------------------------------------------------------

def test_objective_is_computed_from_real_runs(tmp_path):
    cal = Calibration(**TINY)
    run_calibration(cal, tmp_path / "c.db", serial=True, progress=False)
    rows = _search_rows(tmp_path / "c.db", cal)
    assert sorted(rows) == [0, 1, 2, 3]
    r = rows[1]
    assert r["params"] == INITIAL[1]
    protocol = cal.protocol()
    seed = protocol["seeds"][0]
    model = sr.learn(setting_arm(r["params"]), protocol["steps"], setting_learning(r["params"]), seed=seed,
                     progress=False)
    std = evaluate(model, "STD", sets=protocol["sets"], seed=protocol["set_seed"])
    assert r["runs"][0]["posture_nodes"] == model.posture_net.n_nodes
    for k in ("reached", "qop", "mean_steps", "median_steps", "std_steps"):
        assert r["std"][k] == pytest.approx(std[k]) or (math.isnan(r["std"][k]) and math.isnan(std[k]))
    assert r["objective"] == objective(r["std"])
    assert r["constraints"] == constraints({0.4: r["nodes"]["0.4"], 0.3: r["nodes"]["0.3"]})
    assert r["tolerance_fraction"] == pytest.approx(0.2 / 1.75)


def test_an_interrupted_search_resumes_without_repeating_a_setting(tmp_path):
    db = tmp_path / "c.db"
    first = Counting()
    run_calibration(Calibration(**TINY), db, serial=True, progress=False, evaluate=first)
    assert len(first.calls) == 4
    more = Counting()
    longer = Calibration(**{**TINY, "trials": 7})
    run_calibration(longer, db, serial=True, progress=False, evaluate=more)
    assert len(more.calls) == 3
    assert not any(p in first.calls for p in more.calls)
    rows = _search_rows(db, longer)
    assert sorted(rows) == list(range(7))
    again = Counting()
    run_calibration(longer, db, serial=True, progress=False, evaluate=again)
    assert again.calls == []
    # the same settings as a search never interrupted (proposals depend on the history only)
    fresh = Counting()
    run_calibration(longer, tmp_path / "fresh.db", serial=True, progress=False, evaluate=fresh)
    assert fresh.calls == first.calls + more.calls
    # TPE's proposals are new settings within the space
    for p in more.calls:
        for k, spec in SPACE.items():
            assert p[k] in spec[1] if spec[0] == "choice" else spec[1] <= p[k] <= spec[2]


def test_a_row_of_another_search_version_is_refused(tmp_path):
    db = tmp_path / "c.db"
    cal = Calibration(**TINY)
    run_calibration(cal, db, serial=True, progress=False)
    store = ResultStore(db)
    h = config_hash(cal.search_config())
    store._execute("UPDATE runs SET result = json_set(result, '$.params.reach', 9.0) WHERE seed = 3 AND "
                   "config_hash = ?", (h,))
    store.close()
    run_calibration(cal, db, serial=True, progress=False)      # batches already done are not proposed again
    store = ResultStore(db)
    store._execute("DELETE FROM runs WHERE seed = 2 AND config_hash = ?", (h,))   # batch 1 (trials 2, 3) to do
    store.close()
    with pytest.raises(sr.SurereachError, match="another setting"):
        run_calibration(cal, db, serial=True, progress=False)


def test_proposals_differ_within_a_batch():
    cal = Calibration(**{**TINY, "trials": 12, "batch": 6})
    props = propose(cal, {}, 1)
    assert sorted(props) == list(range(6, 12))
    assert len({tuple(sorted(p.items())) for p in props.values()}) == 6


def test_validation_and_sensitivity_phases_and_report(tmp_path):
    db = tmp_path / "c.db"
    cal = Calibration(**{**TINY, "validate": 2, "validate_runs": 1, "validate_sets": 1, "sensitivity": 2})
    ev = Counting(feasible=True)
    ran = run_calibration(cal, db, serial=True, progress=False, evaluate=ev)
    assert ran["search"] == 4
    assert ran["sensitivity"] == len(sensitivity_settings(INITIAL[0], 2)) > len(SPACE)
    store = ResultStore(db)
    try:
        validated = store.results("calibrate-validate")
    finally:
        store.close()
    assert set(validated[0]["result"]["modes"]) == set(sr.MODES)
    assert validated[0]["seed"] == cal.validate_seed
    # validated: the 0.1 defaults (trial 0), and the two best feasible settings as found and rounded
    rows = _search_rows(db, cal)
    best = sorted(rows, key=lambda n: (rows[n]["objective"], n))[:2]
    expected = {(0, False)} | {(n, False) for n in best} | {(n, True) for n in best if n > 3}  # 0-3 are round
    assert {(v["config"]["trial"], v["config"]["rounded"]) for v in validated} == expected
    assert ran["validate"] == len(validated) == len(expected)

    md, files = report(db, tmp_path / "out")
    names = {f.name for f in files}
    assert {"calibration.md", "calibration.csv", "calibration_search.png", "calibration_sensitivity.png"} <= names
    assert "Fit and validation side by side" in md and "Sensitivity" in md
    assert np.all([f.stat().st_size > 0 for f in files])
    # a rerun repeats nothing
    again = Counting(feasible=True)
    assert run_calibration(cal, db, serial=True, progress=False, evaluate=again) == {
        "search": 0, "validate": 0, "sensitivity": 0}
    assert again.calls == []


def test_cli_calibrate(tmp_path, capsys):
    from surereach.cli import main
    db, out = tmp_path / "c.db", tmp_path / "out"
    assert main(["experiment", "calibrate", "--trials", "2", "--batch", "2", "--runs", "1", "--sets", "1",
                 "--steps", "1500", "--serial", "--quiet", "--db", str(db), "--out", str(out)]) == 0
    text = capsys.readouterr().out
    assert "2 search" in text and "Calibration search" in text
    assert (out / "calibration.md").is_file()
    assert main(["experiment", "table1", "--trials", "3", "--db", str(db)]) == 2
    assert "--trials belong" in capsys.readouterr().err


def test_the_documented_command_finds_the_committed_calibration_done(tmp_path, monkeypatch):
    """`surereach experiment calibrate --trials 240 --db results/calibration.db` on the committed
    database has nothing left to run: the search's identity does not follow the babbling
    defaults the calibration itself moved (a mutant hashing today's defaults redoes it all)."""
    import shutil
    from pathlib import Path
    import surereach.experiments.runner as runner
    from surereach.cli import build_parser, _calibration_from_args
    committed = Path(__file__).resolve().parent.parent / "results" / "calibration.db"
    db = tmp_path / "calibration.db"
    shutil.copy(committed, db)

    def refuse(*args, **kwargs):
        raise AssertionError("the committed calibration would be computed again")
    monkeypatch.setattr(runner, "run_task", refuse)
    args = build_parser().parse_args(["experiment", "calibrate", "--trials", "240", "--db", str(db)])
    ran = run_calibration(_calibration_from_args(args), db, serial=True, progress=False, evaluate=refuse)
    assert ran == {"search": 0, "validate": 0, "sensitivity": 0}
