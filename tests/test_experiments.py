"""Experiments: configurations, the SQLite store, the Dask runner (with a killed worker), reports."""

from __future__ import annotations

import json
import sqlite3
import threading
import time

import numpy as np
import pytest

import surereach as sr
from surereach.experiments import (EXPERIMENTS, BodyChange, Exploration, Large, Obstacles, ResultStore, Sweep,
                                   Table1, report, run_experiment, run_task)
from surereach.experiments.runner import pending
from surereach.params import ReachParams

TINY = dict(runs=4, sets=1, steps=8_000)


def _rows(db):
    """{(experiment, config_hash, seed): result without its timing}."""
    store = ResultStore(db)
    try:
        out = {}
        for r in store.results():
            res = dict(r["result"])
            res.pop("seconds")
            out[(r["experiment"], r["config_hash"], r["seed"])] = res
        return out
    finally:
        store.close()


def _count_rows(db):
    with sqlite3.connect(db) as con:
        return con.execute("SELECT COUNT(*), COUNT(DISTINCT experiment || config_hash || seed) FROM runs").fetchone()


# -- configurations -----------------------------------------------------------------------

def test_defaults_are_the_papers_settings():
    t = Table1()
    assert (t.runs, t.sets, t.steps) == (100, 20, 100_000)
    assert t.modes == sr.MODES and t.learning == sr.LearningParams()
    assert Sweep(param="alpha").values[0] == 0.04 and Sweep(param="alpha").values[-1] == 1.0
    big = Large()
    assert (big.steps, big.learning.theta_p, big.learning.theta_l) == (500_000, 0.2, 0.05)
    assert set(EXPERIMENTS) == {"table1", "sweep", "obstacles", "large", "exploration", "body-change",
                                "flexibility", "modular"}  # calibrate: own runner


def test_tasks_are_one_per_run_and_setting_with_distinct_keys():
    s = Sweep(param="theta_p", values=(0.5, 0.4), runs=3, sets=1)
    tasks = s.tasks()
    assert len(tasks) == 6
    assert len({t.key for t in tasks}) == 6
    assert [t.seed for t in tasks] == [0, 1, 2, 0, 1, 2]
    assert {t.config["learning"]["theta_p"] for t in tasks} == {0.5, 0.4}
    assert len({t.config_hash for t in tasks}) == 2
    # the hash is of the whole run configuration: any change makes a new one
    other = Sweep(param="theta_p", values=(0.5, 0.4), runs=3, sets=2).tasks()
    assert not {t.config_hash for t in tasks} & {t.config_hash for t in other}



def test_a_configurations_hash_is_of_its_normalized_form_however_it_is_written():
    """config_hash remembers what it hashed; the same configuration written with tuples,
    NumPy numbers or keys in another order has the same hash, and any change another."""
    from surereach.experiments.config import config_hash, normalize
    import hashlib
    cfg = Sweep(param="theta_p", values=(0.5,), runs=1, sets=1).tasks()[0].config
    plain = hashlib.sha256(json.dumps(normalize(cfg), sort_keys=True).encode()).hexdigest()[:16]
    assert config_hash(cfg) == config_hash(json.loads(json.dumps(cfg))) == plain
    reordered = dict(reversed(list(cfg.items())))
    numpy = {**cfg, "learning": {**cfg["learning"], "theta_p": np.float32(0.5)}}   # not JSON
    tuples = {**cfg, "arm": {k: tuple(v) if isinstance(v, list) else v for k, v in cfg["arm"].items()}}
    assert config_hash(reordered) == config_hash(numpy) == config_hash(tuples) == plain
    assert config_hash({**cfg, "learning": {**cfg["learning"], "theta_p": 0.4}}) != plain


@pytest.mark.parametrize("bad, match", [
    (dict(runs=0), "runs"), (dict(sets=-1), "sets"), (dict(steps=1.5), "steps"), (dict(seed=-1), "seed")])
def test_bad_experiment_settings_are_refused(bad, match):
    with pytest.raises(sr.SurereachError, match=match):
        Table1(**bad)


def test_bad_sweep_is_refused():
    with pytest.raises(sr.SurereachError, match="--param"):
        Sweep(param="gamma")
    with pytest.raises(sr.SurereachError, match="alpha"):
        Sweep(param="alpha", values=(0.1, 1.5))


# -- the store ----------------------------------------------------------------------------

def test_store_never_duplicates_a_row(tmp_path):
    db = tmp_path / "r.db"
    store = ResultStore(db)
    store.register("table1", "h", {"name": "table1"}, {"kind": "table1"})
    assert store.insert("table1", "h", 0, {"x": 1})
    assert not store.insert("table1", "h", 0, {"x": 2})
    assert store.done("table1", "h") == {0}
    assert store.results()[0]["result"] == {"x": 1}
    store.close()
    assert _count_rows(db) == (1, 1)


def test_store_errors_are_clear(tmp_path):
    bad = tmp_path / "bad.db"
    bad.write_bytes(b"this is not a database at all" * 100)
    with pytest.raises(sr.SurereachError, match="not a usable surereach results database"):
        ResultStore(bad)
    with pytest.raises(sr.SurereachError, match="does not exist"):
        ResultStore(tmp_path / "missing" / "r.db")
    db = tmp_path / "locked.db"
    ResultStore(db).close()
    holder = sqlite3.connect(db)
    holder.execute("BEGIN EXCLUSIVE")
    try:
        with pytest.raises(sr.SurereachError, match="locked"):
            ResultStore(db, timeout=0.1).insert("table1", "h", 0, {})
    finally:
        holder.rollback()
        holder.close()


# -- runs ---------------------------------------------------------------------------------

def test_a_run_depends_only_on_its_configuration_and_seed():
    spec = Table1(**TINY).tasks()[1].to_dict()
    a, b = run_task(spec), run_task(json.loads(json.dumps(spec)))
    a.pop("seconds"), b.pop("seconds")
    assert a == b
    other = run_task({**spec, "seed": spec["seed"] + 1})
    other.pop("seconds")
    assert other != a


def test_serial_rerun_skips_what_is_done_and_resumes(tmp_path):
    db = tmp_path / "r.db"
    exp = Table1(**TINY)
    assert run_experiment(Table1(**{**TINY, "runs": 2}), db, serial=True, progress=False) == 2
    assert run_experiment(exp, db, serial=True, progress=False) == 2      # only the two missing runs
    assert run_experiment(exp, db, serial=True, progress=False) == 0
    assert _count_rows(db) == (4, 4)
    fresh = tmp_path / "fresh.db"
    run_experiment(exp, fresh, serial=True, progress=False)
    assert _rows(db) == _rows(fresh)


def test_one_and_two_workers_give_the_serial_numbers(tmp_path):
    exp = Table1(**{**TINY, "modes": ("STD", "NNEM")})
    run_experiment(exp, tmp_path / "serial.db", serial=True, progress=False)
    run_experiment(exp, tmp_path / "w1.db", workers=1, progress=False)
    run_experiment(exp, tmp_path / "w2.db", workers=2, progress=False)
    serial = _rows(tmp_path / "serial.db")
    assert len(serial) == 4
    assert _rows(tmp_path / "w1.db") == serial
    assert _rows(tmp_path / "w2.db") == serial


def test_a_worker_killed_mid_run_loses_and_duplicates_nothing(tmp_path):
    from distributed import Client, LocalCluster

    exp = Table1(runs=8, sets=1, steps=20_000)
    db = tmp_path / "killed.db"
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        import os
        import signal
        with Client(cluster) as client:            # closed before the run: one client per process, as
            pids = client.run(os.getpid)           # users have (two clients' loops raced here once)
        killed = []

        def busy_workers():
            try:                                   # the scheduler runs in this process; read its state
                return [w.address for w in list(cluster.scheduler.workers.values()) if w.processing]
            except RuntimeError:                   # changed while read: try again
                return []

        def kill_one_busy_worker():
            deadline = time.time() + 120
            while time.time() < deadline and not killed:
                busy = [w for w in busy_workers() if w in pids]
                done = db.exists() and _count_rows(db)[0] >= 1
                if busy and done:
                    os.kill(pids[busy[0]], signal.SIGKILL)      # mid-run; the nanny starts a new worker
                    killed.append(busy[0])
                time.sleep(0.05)

        t = threading.Thread(target=kill_one_busy_worker)
        t.start()
        n = run_experiment(exp, db, scheduler=cluster.scheduler_address, progress=False)
        t.join()
    assert killed, "no worker was killed: the test did not test anything"
    assert n == 8
    assert _count_rows(db) == (8, 8)
    serial = tmp_path / "serial.db"
    run_experiment(exp, serial, serial=True, progress=False)
    assert _rows(db) == _rows(serial)


def test_unreachable_scheduler_is_a_clear_error(tmp_path):
    with pytest.raises(sr.SurereachError, match="cannot reach the Dask scheduler"):
        run_experiment(Table1(**TINY), tmp_path / "r.db", scheduler="tcp://127.0.0.1:9", progress=False,
                       timeout=1)


# -- reports ------------------------------------------------------------------------------

def test_report_rebuilds_every_table_and_figure_from_the_database(tmp_path):
    import matplotlib.image as mpimg
    db = tmp_path / "r.db"
    run_experiment(Table1(**{**TINY, "runs": 2}), db, serial=True, progress=False)
    run_experiment(Sweep(param="alpha", values=(0.15, 1.0), runs=2, sets=1, steps=8_000), db, serial=True,
                   progress=False)
    run_experiment(Obstacles(runs=2, sets=1, steps=8_000), db, serial=True, progress=False)
    run_experiment(Large(runs=1, sets=1, steps=16_000, checkpoints=2), db, serial=True, progress=False)
    md, files = report(db, tmp_path / "out")
    names = {f.name for f in files}
    assert {"table1.md", "table1.csv", "fig2_alpha.png", "obstacles.md", "fig3_obstacles.png", "fig4_large.png",
            "fig5_large.png", "large.csv"} <= names
    for f in files:
        assert f.stat().st_size > 0
        if f.suffix == ".png":
            h, w = mpimg.imread(f).shape[:2]
            assert h > 200 and w > 200
    assert "676.7" in md and "Fig. 2: alpha" in md and "large run" in md
    # the numbers in the report are the stored ones
    rows = [r for r in ResultStore(db).results("table1")]
    mean = np.mean([r["result"]["modes"]["STD"]["reached"] for r in rows])
    assert f"{mean:.1f} ±" in (tmp_path / "out" / "table1.md").read_text()


def test_report_of_an_empty_or_missing_database(tmp_path):
    with pytest.raises(sr.SurereachError, match="does not exist"):
        report(tmp_path / "none.db", tmp_path / "out")
    ResultStore(tmp_path / "empty.db").close()
    with pytest.raises(sr.SurereachError, match="no finished runs"):
        report(tmp_path / "empty.db", tmp_path / "out")


def test_cli_experiment_and_report(tmp_path, capsys):
    from surereach.cli import main
    db, out = tmp_path / "r.db", tmp_path / "out"
    args = ["experiment", "table1", "--runs", "2", "--sets", "1", "--steps", "8000", "--db", str(db), "--out",
            str(out), "--serial", "--quiet"]
    assert main(args) == 0
    assert "2 run(s) done" in capsys.readouterr().out
    assert main(args) == 0
    assert "0 run(s) done" in capsys.readouterr().out
    assert main(["report", "--db", str(db), "--out", str(tmp_path / "again")]) == 0
    assert (tmp_path / "again" / "table1.md").read_text() == (out / "table1.md").read_text()
    assert main(["experiment", "table1", "--param", "alpha", "--db", str(db)]) == 2
    assert "--param" in capsys.readouterr().err


@pytest.mark.parametrize("name", ["table1", "sweep", "obstacles", "large"])
def test_cli_experiment_reaching_options_reach_every_run(name):
    from surereach.cli import _experiment_from_args, build_parser
    args = build_parser().parse_args(["experiment", name, "--controller", "straight", "--tolerance", "0.1"])
    for task in _experiment_from_args(args).tasks():
        reach = ReachParams.from_dict(task.config["reach"])
        assert (reach.controller, reach.tolerance, reach.tau) == ("straight", 0.1, ReachParams().tau)
    plain = _experiment_from_args(build_parser().parse_args(["experiment", name]))
    assert plain.reach == ReachParams()


@pytest.mark.parametrize("name", ["table1", "sweep", "obstacles", "large"])
def test_cli_experiment_runs_on_any_arm_and_learning_parameters(name):
    from surereach.cli import _experiment_from_args, build_parser
    argv = ["experiment", name, "--lengths", *["0.3428"] * 7, "--joint-limit", "2", "--theta-p", "0.61"]
    experiment = _experiment_from_args(build_parser().parse_args(argv))
    default = EXPERIMENTS[name]()
    arm = sr.PlanarArm([0.3428] * 7, joint_limits=(-2, 2))
    for task in experiment.tasks():
        assert sr.PlanarArm.from_dict(task.config["arm"]) == arm
        learning = sr.LearningParams.from_dict(task.config["learning"])
        # the option replaces one field of the experiment's own defaults (the large run keeps its theta_L)
        swept = {"alpha": task.config["value"]} if name == "sweep" else {}
        assert learning == default.learning.replace(theta_p=0.61, **swept)


def test_pending_registers_every_configuration(tmp_path):
    store = ResultStore(tmp_path / "r.db")
    todo = pending(Sweep(param="lambda", values=(0.4, 0.6), runs=2, sets=1, steps=8_000), store)
    assert len(todo) == 4
    assert store._execute("SELECT COUNT(*) FROM experiments")[0][0] == 2
    store.close()


def test_a_report_never_pools_runs_of_different_configurations(tmp_path):
    db = tmp_path / "r.db"
    run_experiment(Table1(**{**TINY, "runs": 2}), db, serial=True, progress=False)
    run_experiment(Table1(**{**TINY, "runs": 1, "steps": 6_000}), db, serial=True, progress=False)
    md, files = report(db, tmp_path / "out")
    assert "2 configurations" in md and "steps" in md
    tables = sorted(f for f in files if f.name == "table1.md")
    assert len(tables) == 2
    runs = sorted(t.read_text().split("Runs: STD ")[1].split(",")[0] for t in tables)
    assert runs == ["1", "2"]
    # a sweep's values are one table, but a sweep of other steps is not pooled into it
    run_experiment(Sweep(param="alpha", values=(0.15, 1.0), runs=1, sets=1, steps=6_000), db, serial=True,
                   progress=False)
    md, _ = report(db, tmp_path / "out2", "sweep")
    assert "configurations" not in md and "| 0.15 | 1 |" in md and "| 1 | 1 |" in md
    run_experiment(Sweep(param="alpha", values=(0.15,), runs=1, sets=1, steps=7_000), db, serial=True,
                   progress=False)
    md, _ = report(db, tmp_path / "out3", "sweep")
    assert "sweep alpha: 2 configurations" in md


def test_rows_of_an_older_configuration_format_stay_valid(tmp_path):
    """A parameter added later with a default that changes nothing must not orphan old rows."""
    import hashlib
    db = tmp_path / "r.db"
    exp = Table1(**{**TINY, "runs": 2})
    run_experiment(exp, db, serial=True, progress=False)
    before = _rows(db)
    # rewrite the store as an older version wrote it: no obstacle_rule, hash of the raw config
    store = ResultStore(db)
    for _, h, cfg in store._execute("SELECT experiment, config_hash, config FROM experiments"):
        old = json.loads(cfg)
        del old["reach"]["obstacle_rule"]
        old_hash = hashlib.sha256(json.dumps(old, sort_keys=True).encode()).hexdigest()[:16]
        store._execute("UPDATE experiments SET config_hash = ?, config = ? WHERE config_hash = ?",
                       (old_hash, json.dumps(old, sort_keys=True), h))
        store._execute("UPDATE runs SET config_hash = ? WHERE config_hash = ?", (old_hash, h))
    store.close()
    assert set(k[1] for k in _rows(db)) != set(k[1] for k in before)
    assert run_experiment(exp, db, serial=True, progress=False) == 0      # nothing recomputed
    assert _rows(db) == before and _count_rows(db) == (2, 2)


# -- the experiments beyond the paper -------------------------------------------------------

def test_exploration_and_body_change_settings():
    e = Exploration(runs=2, steps=6000, checkpoints=(1000, 3000, 9000), checkpoints_more=(2000, 4000),
                    joints=(3, 5))
    tasks = e.tasks()
    assert len(tasks) == 2 * 3 * 2 and len({t.key for t in tasks}) == len(tasks)
    for t in tasks:
        c = t.config
        arm, learning = sr.PlanarArm.from_dict(c["arm"]), sr.LearningParams.from_dict(c["learning"])
        assert learning.exploration == c["strategy"] and arm.n_joints == c["joints"]
        assert c["checkpoints"] == ([1000, 3000, 6000] if c["joints"] == 3 else [2000, 4000])
        if c["joints"] == 5:
            assert arm == sr.PlanarArm([0.48] * 5, joint_limits=(-2, 2))
            assert learning.theta_p == pytest.approx(0.4 * np.sqrt(5 / 3))
    b = BodyChange(runs=1, changes=("tool", "range"), recovery=(0.0, 0.3, 0.5))
    settings = b.settings()
    assert len(settings) == 2 * (3 + 1)
    tool = [s for s in settings if s["change"] == "tool" and not s["scratch"]][0]
    assert sr.PlanarArm.from_dict(tool["new_arm"]).lengths[-1] == pytest.approx(sr.PlanarArm().lengths[-1] + 0.3)
    scratch = [s for s in settings if s["change"] == "range" and s["scratch"]][0]
    lim = sr.PlanarArm.from_dict(scratch["arm"]).joint_limits
    assert np.allclose(lim[1], [-1.45, 1.45]) and np.allclose(lim[[0, 2]], sr.PlanarArm().joint_limits[[0, 2]])


@pytest.mark.parametrize("cls, bad, match", [
    (Exploration, dict(strategies=("greedy",)), "strategies"), (Exploration, dict(joints=(1,)), "joints"),
    (Exploration, dict(strategies=()), "strategy"), (Exploration, dict(checkpoints=(0,)), "checkpoints"),
    (BodyChange, dict(changes=("wings",)), "change"), (BodyChange, dict(recovery=(1.5,)), "alpha_recovery"),
    (BodyChange, dict(shorter=0.5), "shortening"), (BodyChange, dict(factor=1.0), "factor"),
    (BodyChange, dict(joint=3), "joint"), (BodyChange, dict(after=(-5,)), "after")])
def test_bad_settings_of_the_experiments_beyond_the_paper(cls, bad, match):
    with pytest.raises(sr.SurereachError, match=match):
        cls(**bad)


def test_exploration_and_body_change_run_and_report(tmp_path, capsys):
    import matplotlib.image as mpimg
    from surereach.cli import main
    db, out = tmp_path / "r.db", tmp_path / "out"
    assert main(["experiment", "exploration", "--runs", "1", "--steps", "3000", "--joints", "3", "--strategies",
                 "random", "goal", "--db", str(db), "--out", str(out), "--serial", "--quiet"]) == 0
    assert main(["experiment", "body-change", "--runs", "1", "--steps", "3000", "--changes", "tool",
                 "--recovery", "0", "0.5", "--db", str(db), "--out", str(out), "--serial", "--quiet"]) == 0
    capsys.readouterr()
    rows = ResultStore(db).results()
    expl = [r for r in rows if r["experiment"] == "exploration"]
    assert len(expl) == 2 and [c["steps"] for c in expl[0]["result"]["checkpoints"]] == [2000, 3000]
    body = [r for r in rows if r["experiment"] == "body-change"]
    assert len(body) == 3
    for r in body:
        after = [c["after"] for c in r["result"]["checkpoints"]]
        assert after == ([] if r["config"]["scratch"] else [0]) + list(BodyChange().after)
    md, files = report(db, tmp_path / "again")
    assert {"exploration.md", "exploration.png", "body_change.md", "body_change.png"} <= {f.name for f in files}
    for f in files:
        if f.suffix == ".png":
            assert min(mpimg.imread(f).shape[:2]) > 200
    # one report per experiment, every setting in it; the numbers are the stored ones
    assert "configurations" not in md
    goal = [r for r in expl if r["config"]["strategy"] == "goal"][0]["result"]["checkpoints"][-1]
    assert "| 3,000 | " in md and f"{goal['location']['reached']:.1f} ± 0.0" in md
    before = [r for r in body if r["config"]["learning"]["alpha_recovery"] == 0.5][0]["result"]["before"]
    assert f"{before['location']['reached']:.1f} ± 0.0 / {before['location']['qop']:.2f}" in md
    assert main(["experiment", "table1", "--joints", "3", "--db", str(db)]) == 2
    assert "--joints belongs to `surereach experiment exploration`" in capsys.readouterr().err
    assert main(["experiment", "exploration", "--recovery", "0.5", "--db", str(db)]) == 2
    assert "--recovery belongs to `surereach experiment body-change`" in capsys.readouterr().err
    assert main(["experiment", "calibrate", "--strategies", "goal", "--db", str(db)]) == 2
    assert "--strategies" in capsys.readouterr().err
    # the same experiment on another arm in the same database is refused, not pooled
    run_experiment(Exploration(runs=1, steps=2000, joints=(3,), strategies=("random",), checkpoints=(1000,),
                               arm=sr.PlanarArm([1.0, 0.5, 0.3])), db, serial=True, progress=False)
    with pytest.raises(sr.SurereachError, match="separate databases"):
        report(db, tmp_path / "mixed")


def test_flexibility_runs_and_reports_from_the_database(tmp_path, capsys):
    from surereach.cli import main
    from surereach.experiments import Flexibility
    db = tmp_path / "f.db"
    exp = Flexibility(runs=1, steps=20_000, controllers=("straight",), samples=500, sequences=2,
                      ceiling_samples=3_000)
    assert exp.tasks()[0].seed == 300                   # not the seeds kappa was chosen on
    run_experiment(exp, db, serial=True, progress=False)
    (row,) = ResultStore(db).results()
    res = row["result"]
    assert set(res["controllers"]["straight"]) == {"free", "frozen", "range"}
    frozen = res["controllers"]["straight"]["frozen"]
    assert frozen["honoured"] == frozen["reached"] and 0 < frozen["feasible"] < 702
    assert res["controllers"]["straight"]["range"]["feasible"] == 702
    assert res["sequences"]["triples"] == 2 and res["ceiling"]["best_steps"] <= res["ceiling"]["greedy_steps"]
    md, files = report(db, tmp_path / "out")
    assert {"flexibility.md", "flexibility.png", "flexibility.csv"} == {f.name for f in files}
    assert f"| straight | a frozen joint | {frozen['feasible']:.1f} ± 0.0 | {frozen['reached']:.1f} ± 0.0 |" in md
    seq = res["sequences"]
    assert f"| total steps | {seq['greedy']['steps']:.0f} ± 0 | {seq['anticipation']['steps']:.0f} ± 0 |" in md
    assert main(["experiment", "table1", "--controllers", "graph", "--db", str(db)]) == 2
    assert "--controllers belongs to `surereach experiment flexibility`" in capsys.readouterr().err
    with pytest.raises(sr.SurereachError, match="controllers must be among"):
        Flexibility(controllers=("telepathy",))


def test_modular_runs_both_models_on_the_same_seeds_and_reports_from_the_database(tmp_path):
    from surereach.experiments import Modular
    db = tmp_path / "m.db"
    exp = Modular(runs=1, steps=15_000, checkpoints=(5_000,))
    tasks = exp.tasks()
    assert [t.config["modules"] for t in tasks] == ["none", "auto"] and {t.seed for t in tasks} == {0}
    assert tasks[1].config["learning"]["posture_modules"] == "auto" and tasks[0].config["learning"]["posture_modules"] is None
    run_experiment(exp, db, serial=True, progress=False)
    rows = {r["config"]["modules"]: r["result"] for r in ResultStore(db).results()}
    assert [c["steps"] for c in rows["auto"]["checkpoints"]] == [5_000, 15_000]
    single, modules = rows["none"]["checkpoints"][-1], rows["auto"]["checkpoints"][-1]
    assert modules["posture_nodes"] * 3 < single["posture_nodes"]
    assert set(modules["modes"]) == set(sr.MODES) | {"straight"}
    md, files = report(db, tmp_path / "out")
    assert {"modular.md", "modular.png", "modular.csv"} == {f.name for f in files}
    std = modules["modes"]["STD"]
    assert (f"| posture modules (auto) | 15,000 | 1 | {modules['posture_nodes']:,.0f} ± 0 |" in md
            and f"| STD | {std['reached']:.1f} ± 0.0 | {std['qop']:.2f} ± 0.00 |" in md)
    with pytest.raises(sr.SurereachError, match="modules must be among"):
        Modular(modules=("telepathy",))


def _aged(db) -> None:
    """Make db look written by an older version: its configurations under other hashes,
    the way a parameter added since moves today's hash."""
    con = sqlite3.connect(db)
    with con:
        con.execute("UPDATE experiments SET config_hash = 'old-' || config_hash")
        con.execute("UPDATE runs SET config_hash = 'old-' || config_hash")
    con.close()


def test_report_only_reads_its_database_and_upgrade_rekeys_it(tmp_path, capsys):
    import hashlib
    import shutil
    from surereach.cli import main
    db = tmp_path / "r.db"
    run_experiment(Table1(**TINY), db, serial=True, progress=False)
    md_new, _ = report(db, tmp_path / "new")
    _aged(db)
    before = hashlib.sha256(db.read_bytes()).hexdigest()
    md_old, _ = report(db, tmp_path / "old")
    assert hashlib.sha256(db.read_bytes()).hexdigest() == before, "report wrote to the database it read"
    assert md_old == md_new
    assert {r["config_hash"][:4] for r in ResultStore(db, readonly=True).results()} == {"old-"}
    store = ResultStore(db, readonly=True)
    with pytest.raises(sqlite3.OperationalError, match="readonly"):
        store._db.execute("DELETE FROM runs")
    store.close()
    copy = tmp_path / "copy.db"
    shutil.copy(db, copy)
    assert main(["db", "upgrade", str(copy)]) == 0
    assert "1 configuration(s) re-keyed" in capsys.readouterr().out
    assert not any(r["config_hash"].startswith("old-") for r in ResultStore(copy, readonly=True).results())
    assert main(["db", "upgrade", str(copy)]) == 0 and "nothing changed" in capsys.readouterr().out
    assert main(["db", "upgrade", str(tmp_path / "none.db")]) == 2
    assert "does not exist" in capsys.readouterr().err and not (tmp_path / "none.db").exists()


def test_the_rows_already_under_todays_hash_win_as_the_upgrade_keeps_them(tmp_path):
    from surereach.experiments.config import config_hash
    from surereach.experiments.report import _rekeyed
    db = tmp_path / "r.db"
    run_experiment(Table1(**TINY), db, serial=True, progress=False)
    con = sqlite3.connect(db)
    with con:      # the same configuration stored once more, under an old hash, with other numbers
        con.execute("INSERT INTO experiments SELECT experiment, 'old', description, config, created - 1 FROM "
                    "experiments")
        con.execute("INSERT INTO runs SELECT experiment, 'old', seed, '{\"marker\": 1}', finished FROM runs")
    con.close()
    rows = ResultStore(db, readonly=True).results()
    assert len(rows) == 2 * TINY["runs"]
    kept = _rekeyed(rows)
    store = ResultStore(db)
    store.rekey(config_hash)
    upgraded = store.results()
    store.close()
    assert [(r["config_hash"], r["seed"], r["result"]) for r in kept] == \
        [(r["config_hash"], r["seed"], r["result"]) for r in upgraded]
    assert not any("marker" in r["result"] for r in kept)


def test_cli_experiments_on_an_arm_in_3d_take_its_scale_or_refuse_in_one_line():
    pytest.importorskip("mujoco")
    from surereach.cli import _experiment_from_args, build_parser
    args = build_parser().parse_args(["experiment", "table1", "--arm", "pusher", "--theta-p", "0.5"])
    experiment = _experiment_from_args(args)
    arm = sr.arms.pusher()
    assert experiment.arm == arm
    assert experiment.learning == sr.LearningParams.for_arm(arm, theta_p=0.5)
    assert experiment.reach == ReachParams.for_arm(arm)
    task = experiment.tasks()[0]
    assert sr.arms.arm_from_dict(task.config["arm"]) == arm
    for name in ("obstacles", "exploration", "body-change"):
        with pytest.raises(sr.SurereachError, match=f"the {name} experiment needs a planar chain .*this arm is of kind 'serial'"):
            _experiment_from_args(build_parser().parse_args(["experiment", name, "--arm", "pusher"]))


def test_the_table_report_reads_rows_stored_before_a_reason_existed(tmp_path):
    from surereach.experiments.report import _metric_table
    metrics = {"reached": 600.0, "qop": 2.5, "mean_steps": 40.0, "median_steps": 30.0, "std_steps": 9.0}
    new = metrics | {"reasons": {k: 2.0 for k in sr.REASONS}}
    old = metrics | {"reasons": {k: 2.0 for k in sr.REASONS if k != "infeasible"}}
    md, _ = _metric_table({"STD": [new, old]}, None, "t", tmp_path, "t")
    assert "infeasible 1" in md and "reached 2" in md
