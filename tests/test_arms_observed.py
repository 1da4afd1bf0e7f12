"""surereach.arms.observed: a body known only by a recording, and learning from recordings
with continuous joints and resets (BodyModel.learn_from's starts, pooled slopes across pi)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import surereach as sr
from surereach.arms import ObservedArm, SerialArm, arm_from_dict
from surereach.geometry import wrap_angles
from surereach.forward import pooled_moments


def _two_link_log(T=6000, seed=0, wrap=True):
    """A 2-link planar arm (lengths 0.1, 0.11) whose first joint turns freely: a random walk
    recorded with joint 0 wrapped into [-pi, pi) (as atan2 reads it)."""
    rng = np.random.default_rng(seed)
    q = np.cumsum(rng.uniform(-0.15, 0.15, (T, 2)), axis=0)
    q[:, 1] = 2.5 * np.sin(q[:, 1] / 2.5)                      # joint 1 stays within +-2.5
    hand = np.stack([0.1 * np.cos(q[:, 0]) + 0.11 * np.cos(q.sum(1)),
                     0.1 * np.sin(q[:, 0]) + 0.11 * np.sin(q.sum(1))], axis=1)
    if wrap:
        q[:, 0] = wrap_angles(q[:, 0])
    return q, hand[:, None]


def test_from_observations_finds_the_continuous_joint_the_ranges_and_the_workspace():
    q, x = _two_link_log()
    arm = ObservedArm.from_observations(q, x)
    assert arm.continuous.tolist() == [True, False]
    np.testing.assert_allclose(arm.joint_limits[1], [q[:, 1].min(), q[:, 1].max()])
    assert arm.n_points == 1 and arm.dim == 2 and arm.point_names == ("hand",)
    assert np.linalg.norm(arm.base) < 0.02 and 0.2 < arm.reach < 0.22
    steps = np.abs(wrap_angles(np.diff(q, axis=0)))
    np.testing.assert_allclose(arm.max_step, np.quantile(steps, 0.9, axis=0))
    # unwrapped, joint 0 never jumps: say it is continuous
    qu, xu = _two_link_log(wrap=False)
    assert ObservedArm.from_observations(qu, xu).continuous.tolist() == [False, False]
    assert ObservedArm.from_observations(qu, xu, continuous=[0]).continuous.tolist() == [True, False]


def test_an_observed_arm_round_trips_and_refuses_to_be_simulated():
    arm = ObservedArm([None, (-3.0, 3.0)], [0.2, 0.1], [0.0, 0.0], 0.21)
    assert arm_from_dict(arm.to_dict()) == arm
    with pytest.raises(sr.SurereachError, match="kinematics are unknown"):
        arm.forward([0.0, 0.0])
    np.testing.assert_allclose(arm.step([3.1, 0.0], [0.2, 0.0]), [3.3 - 2 * math.pi, 0.0])
    q, x = _two_link_log(3000)
    model = sr.BodyModel(ObservedArm.from_observations(q, x), seed=1)
    model.learn_from(q, x)
    with pytest.raises(sr.SurereachError, match="cannot simulate"):
        model.reach([0.0, 0.5], [0.1, 0.1])
    with pytest.raises(sr.SurereachError, match="cannot simulate"):
        sr.control.run_batch(model, np.zeros((1, 2)), np.array([[0.1, 0.1]]), "location")


def test_a_model_of_an_observed_arm_saves_loads_and_describes_itself(tmp_path, capsys):
    from surereach.cli import main
    q, x = _two_link_log(3000)
    model = sr.BodyModel(ObservedArm.from_observations(q, x), seed=1).learn_from(q, x)
    model.save(tmp_path / "m.npz")
    back = sr.BodyModel.load(tmp_path / "m.npz")
    assert back.arm == model.arm and back.fingerprint() == model.fingerprint()
    assert main(["info", str(tmp_path / "m.npz")]) == 0
    assert "arm: observed (kinematics learned only), 2 joints" in capsys.readouterr().out


@pytest.mark.parametrize("bad, match", [
    (dict(joint_limits=[(1.0, 0.0)]), "low < high"),
    (dict(centre=[0.0]), "centre must be 2 or 3"),
    (dict(radius=0.0), "radius must be positive"),
    (dict(point_names=("tip",)), "the last 'hand'"),
])
def test_an_observed_arm_refuses_bad_descriptions_in_one_line(bad, match):
    kw = dict(joint_limits=[None], max_step=0.1, centre=[0.0, 0.0], radius=1.0, point_names=("hand",)) | bad
    with pytest.raises(sr.SurereachError, match=match):
        ObservedArm(**kw)


def test_learn_from_starts_no_edge_or_trace_across_a_reset():
    # three recordings one after the other: the arm jumps at each start
    logs = [_two_link_log(n, seed) for n, seed in ((1500, 0), (1100, 1), (1400, 2))]
    q, x = np.concatenate([g[0] for g in logs]), np.concatenate([g[1] for g in logs])
    arm = ObservedArm.from_observations(q, x)
    params = sr.LearningParams.for_arm(arm)
    starts = np.array([0, 1500, 2600])
    assert all(np.abs(wrap_angles(q[k] - q[k - 1])).max() > 3 * arm.max_step.max() for k in (1500, 2600))
    whole = sr.BodyModel(arm, params, seed=2).learn_from(q, x, starts=starts)
    parts = sr.BodyModel(arm, params, seed=2)
    for a, b in ((0, 1500), (1500, 2600), (2600, 4000)):
        parts._break_succession()
        parts.learn_from(q[a:b], x[a:b], np.diff(q[a:b], axis=0, prepend=q[a:a + 1]) * [0, 1]
                         + wrap_angles(np.diff(q[a:b], axis=0, prepend=q[a:a + 1])) * [1, 0], threads=1)
    assert whole.fingerprint() == parts.fingerprint()
    # the activity traces start afresh at a start: after one step there, only its winners are active
    last = sr.BodyModel(arm, params, seed=2).learn_from(q[:300], x[:300], starts=[0, 299])
    assert last._trace.n_active[0] == 1 and last._location_traces["hand"].n_active[0] <= 1
    # no edge joins the winner before a reset to the one after it (unless they are neighbours anyway)
    net = sr.BodyModel(arm, params, seed=2)
    jumped = np.concatenate([q[:1000], q[:1000] + [0.0, 0.0]])      # the same walk again: a jump back
    mask = np.zeros(2000, bool)
    mask[1000] = True
    net.learn_from(jumped, np.concatenate([x[:1000], x[:1000]]), starts=mask)
    w_end, _ = net.posture_net.nearest(q[999][None])
    w_start, _ = net.posture_net.nearest(q[0][None])
    e = {tuple(sorted(p)) for p in net.posture_net.edges.tolist()}
    if np.linalg.norm(q[999] - q[0]) > 2 * params.theta_p:
        assert tuple(sorted((int(w_end[0]), int(w_start[0])))) not in e


def test_learn_from_starts_are_checked():
    q, x = _two_link_log(100)
    m = sr.BodyModel(ObservedArm.from_observations(q, x))
    with pytest.raises(sr.SurereachError, match="starts must be step indices 0 to 99"):
        m.learn_from(q, x, starts=[100])
    with pytest.raises(sr.SurereachError, match=r"starts as a mask must have shape \(100,\)"):
        m.learn_from(q, x, starts=np.zeros(5, bool))


def test_pooled_slopes_join_neighbours_across_pi_the_near_way_round():
    """Moments pooled with a neighbour whose mean lies across pi equal those of the same
    samples unwrapped; without the wrap they would be 2 pi apart."""
    rng = np.random.default_rng(0)
    n = 2
    mean_q = np.array([[math.pi - 0.05, 0.3], [-math.pi + 0.05, 0.35]])
    shifted = mean_q.copy()
    shifted[1, 0] += 2 * math.pi
    count = np.array([40.0, 30.0])
    c_qq = np.stack([np.diag(rng.uniform(0.01, 0.02, 2)) * c for c in count])
    mean_x = rng.normal(size=(n, 2))
    c_xq = rng.normal(size=(n, 2, 2)) * 0.01
    pairs = np.array([[0, 1]])
    cont = np.array([True, False])
    got = pooled_moments(count, mean_q, c_qq, mean_x, c_xq, pairs, cont)
    want = pooled_moments(count, shifted, c_qq, mean_x, c_xq, pairs)
    for g, w in zip(got, want):
        np.testing.assert_allclose(g, w, rtol=1e-12, atol=1e-12)
    plain = pooled_moments(count, mean_q, c_qq, mean_x, c_xq, pairs)
    assert not np.allclose(plain[1], want[1])


def test_a_serial_arm_with_a_continuous_joint_draws_it_in_pi_and_babbles_it_round():
    arm = SerialArm(np.zeros((1, 3)), np.eye(3)[None], [[0.0, 0.0, 1.0]], [None], [(0, (0.1, 0.0, 0.0))])
    q = arm.random_postures(1000, np.random.default_rng(0))
    assert q.min() >= -math.pi and q.max() <= math.pi and np.ptp(q) > 6
    # the plant wraps it: babbling goes round and round, every posture within the network's [-pi, pi]
    two = SerialArm(np.array([[0, 0, 0], [0.1, 0, 0]]), np.tile(np.eye(3), (2, 1, 1)), [[0, 0, 1], [0, 0, 1]],
                    [None, (-2.0, 2.0)], [(1, (0.1, 0.0, 0.0))], max_step=0.3)
    m = sr.BodyModel(two, sr.LearningParams.for_arm(two), seed=0).learn_more(30_000)
    nodes = m.posture_net.nodes
    assert np.all(np.abs(nodes[:, 0]) <= math.pi) and np.ptp(nodes[:, 0]) > 6
    np.testing.assert_allclose(two.step([3.1, 0.0], [0.2, 0.0]), [3.3 - 2 * math.pi, 0.0])
