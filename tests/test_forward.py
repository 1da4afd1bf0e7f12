"""forward.py: the learned forward model's statistics equal a batch least-squares fit of
each node's samples, its predictions approach the true arm, and it is saved, loaded and
learned on like the rest of the body model."""

from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

import surereach as sr
from surereach.errors import SurereachError
from surereach.forward import RIDGE, ForwardModel, hinge_jacobians


@functools.lru_cache(maxsize=None)
def model():
    return sr.learn(steps=20_000, seed=2, progress=False)


def batch_fit(winners, postures, points):
    """Per node: count, mean posture, mean points, co-moments, by NumPy over its samples."""
    out = {}
    flat = points.reshape(len(points), -1)
    for w in np.unique(winners):
        Q, X = postures[winners == w], flat[winners == w]
        dq, dx = Q - Q.mean(0), X - X.mean(0)
        out[int(w)] = (len(Q), Q.mean(0), X.mean(0), dq.T @ dq, dx.T @ dq)
    return out


def test_the_statistics_are_those_of_a_batch_fit_of_each_nodes_samples():
    rng = np.random.default_rng(0)
    T, nj = 500, 3
    winners = rng.integers(0, 7, T).astype(np.int32)
    postures = rng.uniform(-2, 2, (T, nj))
    points = rng.normal(size=(T, nj, 2))
    commands = rng.uniform(-0.05, 0.05, (T, nj))
    fm = ForwardModel(nj, nj, capacity=2)
    fm.ensure_rows(7)
    fm.update(winners[:200], postures[:200], points[:200], commands[:200])   # in two chunks
    fm.update(winners[200:], postures[200:], points[200:], commands[200:])
    for w, (n, mq, mx, cqq, cxq) in batch_fit(winners, postures, points).items():
        assert fm.count[w] == n
        np.testing.assert_allclose(fm.mean_q[w], mq, atol=1e-12)
        np.testing.assert_allclose(fm.mean_x[w], mx, atol=1e-12)
        np.testing.assert_allclose(fm.c_qq[w], cqq, atol=1e-9)
        np.testing.assert_allclose(fm.c_xq[w], cxq, atol=1e-9)
    np.testing.assert_array_equal(fm.q_lo, postures.min(0))
    np.testing.assert_array_equal(fm.q_hi, postures.max(0))
    np.testing.assert_array_equal(fm.step, np.abs(commands).max(0))
    lm = fm.local_models("fit")
    n, mq, mx, cqq, cxq = batch_fit(winners, postures, points)[3]
    J = cxq @ np.linalg.inv(cqq + RIDGE * n * np.eye(nj))
    np.testing.assert_allclose(lm.jac[3], J, atol=1e-6)


def test_pooled_slopes_are_the_fit_of_the_samples_of_a_node_and_its_neighbours():
    rng = np.random.default_rng(4)
    T, nj, P = 600, 3, 2
    winners = rng.integers(0, 6, T).astype(np.int32)
    postures = rng.uniform(-2, 2, (T, nj)) + winners[:, None]        # nodes apart, as a network's are
    points = rng.normal(size=(T, P, 3))
    fm = ForwardModel(nj, P, 3)
    fm.ensure_rows(6)
    fm.update(winners, postures, points, np.zeros((T, nj)))
    pairs = np.array([[0, 1], [1, 2], [0, 3], [4, 5]])
    lm = fm.local_models("pooled", pairs)
    neighbours = {0: {0, 1, 3}, 1: {1, 0, 2}, 2: {2, 1}, 3: {3, 0}, 4: {4, 5}, 5: {5, 4}}
    for c, group in neighbours.items():
        mine = np.isin(winners, sorted(group))
        n, mq, mx, cqq, cxq = batch_fit(np.zeros(mine.sum(), np.int32), postures[mine],
                                        points[mine].reshape(-1, P, 3))[0]
        J = cxq @ np.linalg.inv(cqq + RIDGE * n * np.eye(nj))
        np.testing.assert_allclose(lm.jac[c], J, atol=1e-9)
        np.testing.assert_array_equal(lm.mean_q[c], fm.mean_q[c])        # centred at the node's own means
    with pytest.raises(SurereachError, match="pooled slopes need the posture graph's node pairs"):
        fm.local_models("pooled")


def test_near_slopes_are_the_fit_of_the_samples_of_a_node_and_its_nearest_nodes():
    rng = np.random.default_rng(5)
    T, nj, P = 800, 3, 2
    winners = rng.integers(0, 8, T).astype(np.int32)
    postures = rng.uniform(-1, 1, (T, nj)) + 2.0 * winners[:, None]
    postures[:, 1] = (postures[:, 1] + np.pi) % (2 * np.pi) - np.pi        # a wrapping joint
    points = rng.normal(size=(T, P, 3))
    fm = ForwardModel(nj, P, 3)
    fm.ensure_rows(8)
    fm.update(winners, postures, points, np.zeros((T, nj)))
    near = np.array([[(c + 1) % 8, (c + 3) % 8] for c in range(8)])
    cont = np.array([False, True, False])
    lm = fm.local_models("near", continuous=cont, near=near)
    for c in range(8):
        mine = np.isin(winners, [c, *near[c]])
        q = postures[mine].copy()
        # a neighbour across pi taken where it is, the nearer way round: its samples shifted by
        # the turn that brings its mean nearest the node's
        d = fm.mean_q[winners[mine], 1] - fm.mean_q[c, 1]
        q[:, 1] += (d + np.pi) % (2 * np.pi) - np.pi - d
        n, mq, mx, cqq, cxq = batch_fit(np.zeros(mine.sum(), np.int32), q, points[mine].reshape(-1, P, 3))[0]
        J = cxq @ np.linalg.inv(cqq + RIDGE * n * np.eye(nj))
        np.testing.assert_allclose(lm.jac[c], J, atol=1e-8)
        np.testing.assert_array_equal(lm.mean_q[c], fm.mean_q[c])
    with pytest.raises(SurereachError, match="near slopes need each node's nearest nodes"):
        fm.local_models("near")


def test_an_exactly_linear_arm_is_predicted_exactly():
    """Points that are an affine function of the posture are fitted without error (ridge aside)."""
    rng = np.random.default_rng(1)
    A = rng.normal(size=(4, 2))
    postures = rng.uniform(-1, 1, (300, 2))
    points = (postures @ A.T + 0.5).reshape(300, 2, 2)
    fm = ForwardModel(2, 2)
    fm.ensure_rows(1)
    fm.update(np.zeros(300, np.int32), postures, points, np.zeros((300, 2)))
    lm = fm.local_models("fit")
    np.testing.assert_allclose(lm.jac[0], A, rtol=1e-3)
    q = np.array([0.3, -0.2])
    np.testing.assert_allclose(lm.mean_x[0] + lm.jac[0] @ (q - lm.mean_q[0]), A @ q + 0.5, atol=1e-3)


@pytest.mark.parametrize("n_joints", [1, 3, 7])
def test_hinge_slopes_at_the_true_points_are_the_true_jacobian(n_joints):
    rng = np.random.default_rng(n_joints)
    arm = sr.PlanarArm(lengths=rng.uniform(0.1, 1.0, n_joints))
    q = arm.random_postures(20, rng)
    jac = hinge_jacobians(arm.forward(q).reshape(20, -1))
    eps = 1e-6
    for j in range(n_joints):
        d = np.zeros(n_joints)
        d[j] = eps
        fd = (arm.forward(q + d) - arm.forward(q - d)).reshape(20, -1) / (2 * eps)
        np.testing.assert_allclose(jac[:, :, j], fd, atol=1e-6)


@pytest.mark.parametrize("slopes", ["hinge", "fit"])
def test_predictions_approach_the_true_arm_and_beat_the_nearest_nodes_own_points(slopes):
    m = model()
    q = m.arm.random_postures(4000, np.random.default_rng(3))
    truth = m.arm.forward(q)
    err = np.linalg.norm(m.predict(q, slopes) - truth, axis=-1)
    c, _ = m.posture_net.nearest(q)
    piecewise_constant = np.linalg.norm(m.arm.forward(m.posture_net.nodes[c]) - truth, axis=-1)
    assert err.shape == (4000, 3) and np.all(np.isfinite(err))
    assert np.median(err[:, -1]) < 0.06
    assert err.mean() < 0.6 * piecewise_constant.mean()
    np.testing.assert_allclose(m.local_models().q_lo, m.arm.joint_limits[:, 0], atol=1e-9)
    np.testing.assert_allclose(m.local_models().step, m.arm.max_step, atol=1e-9)


def test_predict_checks_its_postures():
    with pytest.raises(SurereachError, match="joint limits"):
        model().predict([9.0, 0.0, 0.0])
    with pytest.raises(SurereachError, match="slopes must be one of"):
        model().predict([0.0, 0.0, 0.0], slopes="spline")
    with pytest.raises(SurereachError, match="no forward model yet"):
        sr.BodyModel().predict([0.0, 0.0, 0.0])


def test_the_forward_model_is_saved_and_loaded(tmp_path):
    m = model()
    back = sr.BodyModel.load(m.save(tmp_path / "m.npz"))
    q = m.arm.random_postures(50, np.random.default_rng(4))
    np.testing.assert_array_equal(back.predict(q), m.predict(q))
    assert back.summary()["forward_model"] == m.summary()["forward_model"] == {
        "nodes_with_samples": m.posture_net.n_nodes, "samples": 20_000}


def test_a_format_1_file_loads_without_a_forward_model_and_learning_fills_it():
    m = sr.BodyModel.load(Path(__file__).parent / "data" / "model-0.1-defaults.npz")
    assert m.forward.empty
    with pytest.raises(SurereachError, match="needs the learned forward model"):
        m.reach([0.0, 0.0, 0.0], [0.5, 0.5], params=sr.ReachParams(controller="straight"))
    m.learn_more(2000)
    assert not m.forward.empty and m.forward.count.sum() == 2000


def test_with_few_samples_per_node_hinge_slopes_beat_the_fit():
    """7 joints: a few samples per node are too few to fit 14 slopes; the mean points are enough."""
    arm = sr.PlanarArm(lengths=[0.25] * 7, joint_limits=[(-2.0, 2.0)] * 7)
    m = sr.learn(arm, steps=20_000, params=sr.LearningParams(theta_p=0.61), seed=0, progress=False)
    fm = m.forward
    n = m.posture_net.n_nodes
    assert np.median(fm.count[:n]) < 15
    known = fm.count[:n] > 0
    q = fm.mean_q[:n][known]
    eps = 1e-6
    truth = np.stack([(arm.hand(q + eps * e) - arm.hand(q - eps * e)) / (2 * eps) for e in np.eye(7)], axis=-1)

    def error(slopes):
        jac = fm.local_models(slopes).jac[known][:, -2:]
        return np.median(np.linalg.norm(jac - truth, axis=(1, 2)) / np.linalg.norm(truth, axis=(1, 2)))

    assert error("hinge") < 0.1 < 0.5 < error("fit")
