"""Pinned numbers: the node counts the README documents, and one model's fingerprint and
702-trial metrics at the defaults, bit for bit. Any change to learning or reaching that
moves a result fails here, so a refactoring that must keep every result proves it does; a
change meant to move results updates these pins (and the documents) in the same commit."""

from __future__ import annotations

import pytest
from conftest import pinned

import surereach as sr

pytestmark = pinned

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
}
PARAMS = {None: None, "node+approach": sr.ReachParams(motor="node", approach_steps=60)}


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
