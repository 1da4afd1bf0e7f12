"""The readings search (experiments/readings.py): its grid, objective and adoption rule, a tiny
real search that resumes and reports, and the readings reaching the controller."""

from __future__ import annotations

import pytest

import surereach as sr
import surereach.experiments.readings as rd
from surereach.evaluation import PAPER_TABLE1, TABLE1_METRICS
from surereach.experiments.config import config_hash
from surereach.experiments.report import report
from surereach.experiments.store import ResultStore
from surereach.params import MODES

TINY = dict(fit_runs=1, fit_sets=1, steps=3000, validate=1, validate_runs=1, validate_sets=1)


def paper_rows(**changes) -> dict:
    rows = {m: dict(PAPER_TABLE1[m]) for m in MODES}
    for key, value in changes.items():
        mode, metric = key.split("__")
        rows[mode][metric] = value
    return rows


def test_the_grid_holds_the_defaults_and_no_reading_twice():
    settings = rd.grid_settings()
    defaults = {k: rd.DEFAULT_READING[k] for k in rd.GRID}
    assert defaults in settings
    # every setting is a different controller: equal ReachParams would be evaluated twice
    params = [sr.ReachParams(**s) for s in settings]
    assert len(set(params)) == len(params)
    assert not any(s["inhibition"] == 0.0 and s["inhibition_rule"] == "once" for s in settings)
    assert {s["inhibition_rule"] for s in settings if s["inhibition"] > 0} == {"visits", "once"}


def test_the_objective_counts_what_is_worse_than_the_paper():
    assert rd.readings_objective(paper_rows()) == 0.0
    longer = rd.readings_objective(paper_rows(NNEM__qop=3.72))
    assert longer > 0.0
    # straighter paths and more goals than the paper are not pushed back toward it
    assert rd.readings_objective(paper_rows(STD__qop=2.0, ALLACT__reached=700.0)) == 0.0
    # fewer goals count in every mode, STD's mean steps either way
    assert rd.readings_objective(paper_rows(ALLACT__reached=670.0)) > 0.0
    assert rd.readings_objective(paper_rows(STD__mean_steps=40.0)) > 0.0
    assert rd.readings_objective(paper_rows(NNEM__mean_steps=40.0)) == 0.0
    assert rd.readings_objective(paper_rows(STD__qop=float("nan"))) == 10.0


def test_adoption_needs_a_lower_objective_and_no_lost_goal_or_step():
    base = paper_rows(NNEM__qop=3.8)
    better = paper_rows(NNEM__qop=3.5)
    ok, why = rd.adoptable(better, base)
    assert ok and why == []
    ok, why = rd.adoptable(base, base)
    assert not ok and "objective" in why[0]
    lost = paper_rows(NNEM__qop=3.5, **{"1ACT__reached": PAPER_TABLE1["1ACT"]["reached"] - 1.5})
    ok, why = rd.adoptable(lost, base)
    assert not ok and any(w.startswith("1ACT reaches") for w in why)
    within = paper_rows(NNEM__qop=3.5, **{"1ACT__reached": PAPER_TABLE1["1ACT"]["reached"] - 0.5})
    assert rd.adoptable(within, base)[0]
    slower = paper_rows(NNEM__qop=3.5, ALLACT__mean_steps=PAPER_TABLE1["ALLACT"]["mean_steps"] + 2.0)
    ok, why = rd.adoptable(slower, base)
    assert not ok and any(w.startswith("ALLACT takes") for w in why)


def test_a_reading_is_evaluated_with_the_controller_it_names():
    search = rd.Readings(**TINY)
    reading = {"transition_distance": "aim", "distance_scale": 0.8, "inhibition": 0.25, "inhibition_rule": "once"}
    got = rd.evaluate_reading({"params": reading, "protocol": search.protocol()})
    model = sr.learn(steps=TINY["steps"], seed=search.fit_seed, progress=False)
    for mode in MODES:
        want = sr.evaluate(model, mode, sets=1, seed=search.fit_seed, params=sr.ReachParams(**reading))
        assert got["runs"][0][mode] == {k: want[k] for k in TABLE1_METRICS}, mode
    assert got["objective"] == rd.readings_objective(got["modes"])


def test_bad_readings_and_searches_are_refused():
    with pytest.raises(sr.SurereachError, match="unknown"):
        rd.reach_params({"gamma": 0.5})
    with pytest.raises(sr.SurereachError, match="graph controller"):
        rd.Readings(reach=sr.ReachParams(controller="straight"))
    for bad in (dict(fit_runs=0), dict(steps=-1), dict(validate=-1)):
        with pytest.raises(sr.SurereachError):
            rd.Readings(**bad)
    for bad in (dict(distance_scale=0.0), dict(transition_distance="far"), dict(inhibition_rule="never")):
        with pytest.raises(sr.SurereachError):
            sr.ReachParams(**bad)


def test_a_tiny_search_runs_resumes_and_reports(tmp_path, monkeypatch):
    monkeypatch.setattr(rd, "GRID", {"transition_distance": ("edge",), "distance_scale": (1.0, 0.8),
                                     "inhibition": (0.5,), "inhibition_rule": ("visits",)})
    monkeypatch.setattr(rd, "GUARD_VALUES", {"max_edge_steps": (5, 20)})
    calls = []

    def counted(spec):
        calls.append(spec["params"])
        return rd.evaluate_reading(spec)

    db = tmp_path / "c.db"
    search = rd.Readings(**TINY)
    ran = rd.run_readings(search, db, serial=True, progress=False, evaluate=counted)
    assert ran["grid"] == 2 and ran["guard"] == 2 and ran["validate"] >= 1
    assert len(calls) == 4
    again = rd.run_readings(search, db, serial=True, progress=False, evaluate=counted)
    assert again == {"grid": 0, "validate": 0, "guard": 0} and len(calls) == 4
    store = ResultStore(db, readonly=True)
    try:
        rows = store.rows(search.name, config_hash(search.search_config()))
        validations = {r["config"]["trial"] for r in store.results("calibrate-readings-validate")}
    finally:
        store.close()
    assert [rows[n]["params"]["distance_scale"] for n in sorted(rows)] == [1.0, 0.8]
    assert -1 in validations   # the defaults are validated beside every candidate
    md, files = report(db, tmp_path / "out", "calibrate-readings")
    assert "### Controller readings" in md and "#### Validation beside the defaults" in md
    assert "| defaults | 1 |" in md
    assert {f.name for f in files} == {"readings.md", "readings.csv", "readings.png"}
    # rows that another version of the grid's order wrote are not mixed in
    order = rd.grid_settings
    monkeypatch.setattr(rd, "grid_settings", lambda: order()[::-1])
    with pytest.raises(sr.SurereachError, match="another than this grid"):
        rd.run_readings(search, db, serial=True, progress=False, evaluate=counted)
