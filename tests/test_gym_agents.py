"""surereach.gym_agents: a body model learned inside Gymnasium's Reacher-v5 from its observations."""

from __future__ import annotations

import math

import numpy as np
import pytest

import reference as ref
import surereach as sr
import surereach.gym_agents as ga
from surereach.arms import ObservedArm
from surereach.geometry import wrap_angles

pytest.importorskip("mujoco")
gym = pytest.importorskip("gymnasium")


class ObservationsOnly:
    """Reacher-v5 as an agent may see it: reset, step, the action space and the id. The
    simulator runs in another process (reference.serve_env), so nothing here holds it: an
    agent cannot reach MuJoCo's data through this object, and any other attribute it asks
    for fails the test."""

    __slots__ = ("_conn", "_process", "spec", "action_space")

    def __init__(self, env_id: str = "Reacher-v5") -> None:
        import multiprocessing as mp
        ctx = mp.get_context("spawn")
        here, there = ctx.Pipe()
        process = ctx.Process(target=ref.serve_env, args=(there, env_id), daemon=True)
        process.start()
        for name, value in zip(self.__slots__, (here, process, *here.recv())):
            object.__setattr__(self, name, value)

    def reset(self, **kw):
        self._conn.send(("reset", kw))
        return self._conn.recv()

    def step(self, action):
        self._conn.send(("step", np.asarray(action)))
        return self._conn.recv()

    def close(self):
        self._conn.send(("close", None))
        self._process.join(10)

    def __getattr__(self, name):
        raise AssertionError(f"the agent read env.{name}")


def _reacher():
    try:
        return gym.make("Reacher-v5")
    except Exception as e:           # gymnasium's MuJoCo environments need its mujoco extra
        pytest.skip(f"Reacher-v5 unavailable: {e}")


def _episodes(act, reset, seeds):
    env = _reacher()
    returns, final = [], []
    for s in seeds:
        obs, _ = env.reset(seed=s)
        reset()
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += r
            done = term or trunc
        returns.append(total)
        final.append(math.hypot(obs[8], obs[9]))
    return np.array(returns), np.array(final)


@pytest.fixture(scope="module")
def agent():
    _reacher()                                   # skips where Reacher-v5 cannot be made
    env = ObservationsOnly()
    try:
        return ga.learn_agent(env, steps=3000, seed=4, keep_log=True)
    finally:
        env.close()


def test_an_agent_learned_from_3000_babbling_steps_reaches_reachers_targets(agent):
    """The short version of benchmarks/reacher.py: 5 episodes (not the benchmark's nor the
    tuning's), against zero actions on the same episodes."""
    seeds = range(50_000, 50_005)
    ret, final = _episodes(agent.act, agent.reset, seeds)
    zero, _ = _episodes(lambda o: np.zeros(2, np.float32), lambda: None, seeds)
    assert np.all(final < 0.02), final
    assert ret.mean() > -5.5 and ret.mean() > zero.mean() + 4, (ret, zero)


def test_the_agent_sees_only_observations(agent):
    """Babbling and acting went through ObservationsOnly (the fixture): nothing else was read,
    and the guard holds nothing a policy could reach the simulator through."""
    env = ObservationsOnly()
    try:
        obs, _ = env.reset(seed=3)
        agent.reset()
        for _ in range(5):
            obs, *_ = env.step(agent.act(obs))
        for name in ("unwrapped", "_env", "env", "data", "model", "__dict__"):
            with pytest.raises((AssertionError, AttributeError)):
                getattr(env, name)
        held = [getattr(env, n) for n in env.__slots__]
        assert not any(hasattr(v, "unwrapped") or hasattr(v, "data") for v in held)
    finally:
        env.close()


def test_the_agents_body_is_what_babbling_showed(agent):
    arm = agent.model.arm
    assert isinstance(arm, ObservedArm) and arm.n_joints == 2 and arm.dim == 2
    # joint 0 turns freely; joint 1 stops near +-3 rad, but MuJoCo's soft limit lets it past pi
    # now and then, so its reading wraps too
    assert arm.continuous[0]
    assert arm.continuous[1] or (2.8 < -arm.joint_limits[1, 0] and 2.8 < arm.joint_limits[1, 1])
    assert 0.2 < arm.reach < 0.22                         # the fingertip is 0.21 from the base at most
    # Reacher: armature 1, damping 1, gear 200, two substeps of 0.01 s: qdot' ~ (1 - 0.02) qdot + 4 u
    V = agent.dynamics.V
    np.testing.assert_allclose(np.diag(V[:, :2]), 0.98, atol=0.06)
    np.testing.assert_allclose(np.diag(V[:, 2:4]), 3.9, atol=0.25)
    # the learned forward model predicts the sensed fingertip of postures it has not seen
    log = agent.log
    pred = agent.model.predict(log.q[-200:], "pooled")[:, -1]
    assert np.nanmedian(np.linalg.norm(pred - log.hand[-200:], axis=1)) < 0.01


def test_reacher_observation_reads_angles_hand_and_target():
    q, qd, target = np.array([3.0, -1.2]), np.array([0.5, -2.0]), np.array([0.05, -0.1])
    hand = np.array([0.1 * np.cos(q[0]) + 0.11 * np.cos(q.sum()), 0.1 * np.sin(q[0]) + 0.11 * np.sin(q.sum())])
    obs = np.concatenate([np.cos(q), np.sin(q), target, qd, hand - target])
    o = ga.reacher_observation(obs)
    np.testing.assert_allclose(o.q, q, atol=1e-12)
    np.testing.assert_allclose(o.qdot, qd)
    np.testing.assert_allclose(o.hand, hand, atol=1e-15)
    np.testing.assert_allclose(o.target, target)
    v4 = ga.reacher_observation(np.concatenate([obs, [0.0]]))           # Reacher-v4 adds z
    np.testing.assert_allclose(v4.hand, hand, atol=1e-15)
    with pytest.raises(sr.SurereachError, match="10 .v5. or 11 .v4. finite numbers"):
        ga.reacher_observation(obs[:9])


def _linear_log(T=4000, seed=0):
    """A made-up 2-joint plant exactly linear in (qdot, u): what identify must recover."""
    rng = np.random.default_rng(seed)
    P = np.array([[0.02, 0.001, 0.04, 0.0, 0.0], [0.0, 0.019, 0.002, 0.038, 0.0]])
    V = np.array([[0.97, 0.01, 3.9, 0.1, 0.0], [0.02, 0.93, 0.0, 3.7, 0.0]])
    q, qd = np.zeros((T, 2)), np.zeros((T, 2))
    u = rng.uniform(-1, 1, (T, 2))
    for t in range(T - 1):
        z = np.r_[qd[t], u[t], 1.0]
        q[t + 1] = wrap_angles(q[t] + P @ z)
        qd[t + 1] = V @ z
        q[t + 1, 1] = np.clip(q[t + 1, 1], -2.5, 2.5)
    start = np.zeros(T, bool)
    start[0] = True
    return ga.Babbling(q, qd, np.zeros((T, 2)), u, start), P, V


def test_identify_recovers_a_linear_plant_across_the_wrap():
    log, P, V = _linear_log()
    arm = ObservedArm([None, (-2.5, 2.5)], 0.1, [0.0, 0.0], 1.0)
    assert np.ptp(log.q[:, 0]) > 6                    # joint 0 went round: steps across pi are in the fit
    d = ga.identify(log, arm, limit_margin=0.2)
    np.testing.assert_allclose(d.V, V, atol=1e-9)
    # joint 1's rows near its clipped limits are left out, so its steps are linear too
    np.testing.assert_allclose(d.P, P, atol=1e-9)


def test_the_tracking_gains_solve_the_riccati_equation_and_stabilise():
    log, _, _ = _linear_log()
    d = ga.identify(log, ObservedArm([None, (-2.5, 2.5)], 0.1, [0.0, 0.0], 1.0), limit_margin=0.2)
    J = np.array([[-0.1, -0.05], [0.2, 0.1]])
    K, Pm = ga.tracking_lqr(d, J.T @ J, 30.0)
    A, B = d.matrices()
    Q = np.zeros((4, 4))
    Q[:2, :2] = 30.0 * (J.T @ J) + 1e-6 * 30.0 * np.trace(J.T @ J) * np.eye(2)
    np.testing.assert_allclose(Pm, Q + A.T @ Pm @ A - A.T @ Pm @ B @ np.linalg.solve(np.eye(2) + B.T @ Pm @ B,
                                                                                     B.T @ Pm @ A), rtol=1e-6)
    assert np.max(np.abs(np.linalg.eigvals(A - B @ K))) < 1.0
    # more weight on the hand, stiffer gains
    K2, _ = ga.tracking_lqr(d, J.T @ J, 300.0)
    assert np.linalg.norm(K2[:, :2]) > np.linalg.norm(K[:, :2])


def test_agent_parameters_are_validated():
    with pytest.raises(sr.SurereachError, match="mode"):
        ga.AgentParams(mode="fastest")
    with pytest.raises(sr.SurereachError, match="tracking_weight"):
        ga.AgentParams(tracking_weight=0.0)
    env = _reacher()
    with pytest.raises(sr.SurereachError, match="steps must be a positive integer"):
        ga.learn_agent(env, steps=0)
    with pytest.raises(sr.SurereachError, match="params must be an AgentParams"):
        ga.learn_agent(env, steps=100, params=sr.ReachParams())


def test_an_environment_without_a_known_reader_is_refused_in_one_line():
    env = gym.make("Pendulum-v1")
    with pytest.raises(sr.SurereachError, match="no observation reader for 'Pendulum'.*give read="):
        ga.learn_agent(env, steps=10)
