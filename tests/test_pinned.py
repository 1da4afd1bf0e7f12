"""Pinned numbers: the node counts the README documents, and one model's fingerprint and
702-trial metrics at the defaults, bit for bit. Any change to learning or reaching that
moves a result fails here, so a refactoring that must keep every result proves it does; a
change meant to move results updates these pins (and the documents) in the same commit.

The pins hold on every x86-64 CPU: no result goes through NumPy's CPU-dispatched math
(its SIMD sin and cos round differently with AVX-512) or through BLAS and LAPACK (OpenBLAS
picks its kernels by CPU); the last tests check both."""

from __future__ import annotations

import json
import os
import subprocess
import sys

import numpy as np
import pytest

import surereach as sr

# seed 0, 100,000 steps, defaults: the README's node counts and the model's fingerprint (format 3:
# the mappings stored as sparse rows; every network, mapping weight and metric below kept, checked
# against format 2's dense weights)
FINGERPRINT = "7abf96cab1c178589b035a31658654891fceab6684da8eb6a28e69abca51a0a3"

# evaluate(model, mode, seed=0): reached, QoP, mean, median and sd of steps
METRICS = {
    ("STD", "location", None): (668.0, 2.775813886365974, 46.48652694610779, 37.0, 65.53886353033653),
    ("1ACT", "location", None): (593.0, 3.7793222413106786, 58.989881956155145, 56.0, 39.876113786889),
    ("ALLACT", "location", None): (688.0, 2.4965852873325436, 42.41424418604651, 36.0, 34.97663132669624),
    ("NNEM", "location", None): (626.0, 3.502789832752407, 54.284345047923324, 36.0, 113.22067983713002),
    ("STD", "posture", None): (702.0, 2.8800480105667843, 88.34757834757835, 73.0, 89.39511187363173),
    ("STD", "location", "node+approach"): (702.0, 1.7259404326871954, 31.82336182336182, 31.0,
                                           15.996531713930427),
    ("STD", "location", "straight"): (702.0, 1.0433072664829446, 42.611111111111114, 38.0, 28.70403133716148),
    ("STD", "location", "straight-fit"): (702.0, 1.0707208275610687, 44.99287749287749, 38.0, 35.58691788001129),
}
PARAMS = {None: None, "node+approach": sr.ReachParams(controller="approach", motor="node", approach_steps=60),
          "straight": sr.ReachParams(controller="straight"),
          "straight-fit": sr.ReachParams(controller="straight", slopes="fit")}


@pytest.fixture(scope="module")
def model():
    return sr.learn(steps=100_000, seed=0, progress=False)


def test_the_documented_node_counts(model):
    assert (model.posture_net.n_nodes, model.location_net.n_nodes) == (1964, 221)
    fine = sr.learn(steps=100_000, params=sr.LearningParams(theta_p=0.3), seed=0, progress=False)
    assert fine.posture_net.n_nodes == 4070


def test_the_fingerprint_of_the_default_model(model):
    assert model.fingerprint() == FINGERPRINT


@pytest.mark.parametrize("mode,goal,params", list(METRICS), ids=["-".join(map(str, k)) for k in METRICS])
def test_the_702_trial_metrics_of_the_default_model(model, mode, goal, params):
    r = sr.evaluate(model, mode, seed=0, goal=goal, params=PARAMS[params])
    assert (r["reached"], r["qop"], r["mean_steps"], r["median_steps"], r["std_steps"]) == METRICS[(mode, goal, params)]


# NumPy functions whose results depend on the CPU: SIMD loops chosen at run time (AVX2,
# AVX-512) for the transcendental ufuncs, OpenBLAS kernels chosen by CPU for the rest
CPU_DISPATCHED = ["sin", "cos", "tan", "arcsin", "arccos", "arctan", "arctan2", "sinh", "cosh", "tanh", "exp",
                  "exp2", "expm1", "log", "log2", "log10", "log1p", "power", "float_power", "cbrt", "dot", "vdot",
                  "inner", "matmul", "tensordot", "einsum_path"]
LAPACK = ["solve", "inv", "lstsq", "cholesky", "eigh", "eig", "svd", "det", "pinv", "qr"]


def _every_result():
    """Learning (random and goal babbling), evaluation in every mode, posture goals,
    obstacles, the straight controller (both slopes) and the forward model's prediction."""
    for exploration in ("random", "goal"):
        model = sr.learn(steps=3000, seed=2, params=sr.LearningParams(exploration=exploration), progress=False)
    for mode in sr.MODES:
        sr.evaluate(model, mode, seed=0)
    sr.evaluate(model, "STD", seed=0, goal="posture")
    sr.evaluate(model, "STD", seed=0, obstacles=[sr.Obstacle.square(-0.5, 0.1, 0.2)])
    for slopes in ("hinge", "fit"):
        sr.evaluate(model, "STD", seed=0, params=sr.ReachParams(controller="straight", slopes=slopes))
    model.predict([0.3, 0.5, 0.5])


def test_no_result_goes_through_cpu_dispatched_numpy_math(monkeypatch):
    """Every result computed again with those NumPy functions made to raise: none may be
    called. (Operators such as @ are not caught: none is used. Run once first, so that Numba,
    which reads these names while it compiles, has compiled every kernel.)"""
    _every_result()

    def refuse(name):
        def f(*args, **kwargs):
            raise AssertionError(f"np.{name} was called: its result depends on the CPU")
        return f
    for name in CPU_DISPATCHED:
        monkeypatch.setattr(np, name, refuse(name))
    for name in LAPACK:
        monkeypatch.setattr(np.linalg, name, refuse("linalg." + name))
    _every_result()


PORTABLE = """
import json, surereach as sr
model = sr.learn(steps=100_000, seed=0, progress=False)
out = {"fingerprint": model.fingerprint(), "metrics": {}}
for key, params in [("STD", None), ("straight", sr.ReachParams(controller="straight"))]:
    r = sr.evaluate(model, "STD", seed=0, params=params)
    out["metrics"][key] = [r[k] for k in ("reached", "qop", "mean_steps", "median_steps", "std_steps")]
print(json.dumps(out))
"""


def test_the_pins_hold_with_numpys_simd_and_openblas_cpu_kernels_switched_off():
    """In a fresh process with every SIMD extension NumPy dispatches at run time switched off
    (NPY_DISABLE_CPU_FEATURES: its loops fall back to the baseline build, as on an older
    CPU) and OpenBLAS told to use its plainest x86-64 kernels, the pinned model and metrics
    come out bit for bit."""
    from numpy._core._multiarray_umath import __cpu_dispatch__
    env = {**os.environ, "NPY_DISABLE_CPU_FEATURES": " ".join(__cpu_dispatch__), "OPENBLAS_CORETYPE": "Prescott"}
    r = subprocess.run([sys.executable, "-c", PORTABLE], capture_output=True, text=True, env=env, timeout=900)
    assert r.returncode == 0, r.stderr
    got = json.loads(r.stdout.splitlines()[-1])
    assert got["fingerprint"] == FINGERPRINT
    assert tuple(got["metrics"]["STD"]) == METRICS[("STD", "location", None)]
    assert tuple(got["metrics"]["straight"]) == METRICS[("STD", "location", "straight")]
