"""Faults: killed learning resumes bit-identically; a killed experiment resumes without
losing or duplicating runs; determinism across processes, workers and Numba caches."""

from __future__ import annotations

import os
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

import surereach as sr

ENV = dict(os.environ, PYTHONUNBUFFERED="1")


def _cli(*args, **kw):
    return subprocess.Popen([sys.executable, "-m", "surereach", *map(str, args)], env=kw.pop("env", ENV),
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, **kw)


def _wait_for(predicate, proc, timeout=120.0):
    deadline = time.time() + timeout
    while time.time() < deadline:
        if predicate():
            return True
        if proc.poll() is not None:
            return False
        time.sleep(0.02)
    return False


def test_learning_killed_with_sigkill_resumes_bit_identically(tmp_path):
    steps, every = 1_500_000, 100_000
    out = tmp_path / "m.npz"
    ckpt = tmp_path / "m.ckpt.npz"
    proc = _cli("learn", "--steps", steps, "--checkpoint-every", every, "--out", out, "--quiet")
    assert _wait_for(ckpt.exists, proc), proc.communicate()
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    assert not out.exists()
    partial = sr.BodyModel.load(ckpt)
    assert 0 < partial.steps < steps and partial.steps % every == 0
    done = subprocess.run([sys.executable, "-m", "surereach", "learn", "--steps", str(steps), "--checkpoint-every",
                           str(every), "--out", str(out), "--resume", str(ckpt), "--quiet"],
                          capture_output=True, text=True, env=ENV)
    assert done.returncode == 0, done.stderr
    assert not ckpt.exists()
    resumed = sr.BodyModel.load(out)
    assert resumed.steps == steps
    assert resumed.fingerprint() == sr.learn(steps=steps, progress=False).fingerprint()
    assert not [p for p in tmp_path.iterdir() if p.name.endswith(".tmp")]


def test_resume_refuses_new_parameters_and_too_few_steps(tmp_path, capsys):
    from surereach.cli import main
    ckpt = sr.learn(steps=2_000, progress=False).save(tmp_path / "c.ckpt.npz")
    assert main(["learn", "--resume", str(ckpt), "--theta-p", "0.3", "--steps", "4000", "--out",
                 str(tmp_path / "m.npz")]) == 2
    assert "--resume continues the checkpoint" in capsys.readouterr().err
    assert main(["learn", "--resume", str(ckpt), "--steps", "1000", "--out", str(tmp_path / "m.npz")]) == 2
    assert "more than --steps" in capsys.readouterr().err
    assert not (tmp_path / "m.npz").exists()


def test_resume_continues_to_the_checkpoints_total_and_removes_it(tmp_path, capsys):
    from surereach.cli import main
    ckpt, out = tmp_path / "m.ckpt.npz", tmp_path / "m.npz"

    def interrupt(n, seen=[]):
        seen.append(n)
        if sum(seen) >= 3_000:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sr.BodyModel(seed=0).learn_more(5_000, checkpoint=ckpt, checkpoint_every=1_000, progress=interrupt)
    partial = sr.BodyModel.load(ckpt)
    assert (partial.steps, partial.learning_to) == (3_000, 5_000)
    assert main(["learn", "--resume", str(ckpt), "--out", str(out), "--quiet"]) == 0
    assert not ckpt.exists()
    assert sr.BodyModel.load(out).fingerprint() == sr.learn(steps=5_000, progress=False).fingerprint()
    assert sr.BodyModel.load(out).learning_to is None
    # a model file that is no checkpoint says nothing of a total: --steps is needed
    capsys.readouterr()
    assert main(["learn", "--resume", str(out), "--out", str(tmp_path / "more.npz"), "--quiet"]) == 2
    assert "give --steps" in capsys.readouterr().err
    assert out.exists()


def _rows(db):
    with sqlite3.connect(db) as con:
        return con.execute("SELECT config_hash, seed, result FROM runs ORDER BY config_hash, seed").fetchall()


def _strip(rows):
    import json
    out = []
    for h, s, r in rows:
        d = json.loads(r)
        d.pop("seconds")
        out.append((h, s, d))
    return out


def test_experiment_killed_with_sigkill_resumes_without_loss_or_duplicates(tmp_path):
    db = tmp_path / "r.db"
    args = ["experiment", "sweep", "--param", "theta_l", "--values", "0.3", "0.2", "--runs", "4", "--sets", "1",
            "--steps", "20000", "--db", db, "--out", tmp_path / "out", "--workers", "1", "--quiet"]
    proc = _cli(*args, start_new_session=True)

    def two_rows():
        try:
            return db.exists() and len(_rows(db)) >= 2
        except sqlite3.Error:
            return False

    assert _wait_for(two_rows, proc), proc.communicate()
    os.killpg(proc.pid, signal.SIGKILL)          # the driver and its local Dask workers
    proc.wait()
    n_killed = len(_rows(db))
    assert 2 <= n_killed < 8
    done = subprocess.run([sys.executable, "-m", "surereach", *map(str, args)], capture_output=True, text=True,
                          env=ENV)
    assert done.returncode == 0, done.stderr
    assert f"{8 - n_killed} run(s) done" in done.stdout
    rows = _rows(db)
    assert len(rows) == 8 and len({(h, s) for h, s, _ in rows}) == 8
    serial = tmp_path / "serial.db"
    ref = subprocess.run([sys.executable, "-m", "surereach", *map(str, args[:-5]), "--db", str(serial), "--out",
                          str(tmp_path / "out2"), "--serial", "--quiet"], capture_output=True, text=True, env=ENV)
    assert ref.returncode == 0, ref.stderr
    assert _strip(rows) == _strip(_rows(serial))


CHILD = """
import surereach as sr
m = sr.learn(steps=30_000, seed=5, progress=False)
r = sr.evaluate(m, "STD")
print(m.fingerprint(), r["reached"], r["qop"], r["mean_steps"])
"""


@pytest.mark.parametrize("cache", ["warm", "empty"])
def test_same_seed_same_model_and_metrics_in_other_processes(tmp_path, cache):
    env = dict(ENV)
    if cache == "empty":
        env["NUMBA_CACHE_DIR"] = str(tmp_path / "numba-cache")     # compiled afresh, into a new cache
    out = subprocess.run([sys.executable, "-c", CHILD], capture_output=True, text=True, env=env, timeout=600)
    assert out.returncode == 0, out.stderr
    m = sr.learn(steps=30_000, seed=5, progress=False)
    r = sr.evaluate(m, "STD")
    assert out.stdout.split() == [m.fingerprint(), repr(r["reached"]), repr(r["qop"]), repr(r["mean_steps"])]
    if cache == "empty":
        assert any(Path(env["NUMBA_CACHE_DIR"]).rglob("*.nbi"))
