"""The Gymnasium environment surereach/PlanarReach-v0: Gymnasium's own checker without a
warning, the spaces, seeding, actions and rewards, termination, truncation, obstacles
(refused movements end the episode) and rgb_array rendering."""

from __future__ import annotations

import importlib.metadata
import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import surereach as sr
from surereach.env import ENV_ID, PlanarReachEnv

# A noise-free arm: a step then moves every joint by exactly action * max_step.
# The mechanics below are checked on a 2.4-long arm with +-3 rad joints and max step 0.1
# (the numbers in them are for it), noise-free unless said.
LONG = dict(lengths=(1.0, 0.8, 0.6), joint_limits=(-3.0, 3.0))
EXACT = sr.PlanarArm(**LONG, max_step=0.1, noise=0.0)


def no_warnings(fn, *args, **kwargs):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = fn(*args, **kwargs)
    assert not caught, [str(w.message) for w in caught]
    return out


# --------------------------------------------------------------------------------------
# registration and Gymnasium's checker
# --------------------------------------------------------------------------------------


@pytest.mark.parametrize("render_mode", [None, "rgb_array"])
def test_check_env_passes_without_warnings(render_mode):
    env = gym.make(ENV_ID, render_mode=render_mode)
    no_warnings(check_env, env.unwrapped)
    env.close()


def test_check_env_with_obstacles_and_another_arm():
    env = gym.make(ENV_ID, arm=sr.PlanarArm([1.0, 0.5]), obstacles=[sr.Obstacle.square(0.8, 0.8, 0.2)])
    no_warnings(check_env, env.unwrapped)


def test_registered_under_its_id_and_by_module_syntax():
    assert ENV_ID == "surereach/PlanarReach-v0"
    assert ENV_ID in gym.registry
    env = gym.make("surereach.env:surereach/PlanarReach-v0")
    assert isinstance(env.unwrapped, PlanarReachEnv)
    assert env.unwrapped.spec.id == ENV_ID


def test_entry_point_declared_for_gymnasium_plugins():
    eps = importlib.metadata.entry_points(group="gymnasium.envs")
    ours = [ep for ep in eps if ep.name == "surereach"]
    assert len(ours) == 1 and ours[0].value == "surereach.env:register_envs"
    ours[0].load()()          # idempotent: registering again changes nothing, warns nothing
    no_warnings(ours[0].load())


# --------------------------------------------------------------------------------------
# spaces, observations, actions, rewards
# --------------------------------------------------------------------------------------


def test_spaces_have_finite_float32_bounds():
    arm = sr.PlanarArm()
    env = PlanarReachEnv(arm)
    ob, ac = env.observation_space, env.action_space
    assert ob.dtype == np.float32 and ob.shape == (arm.n_joints + 4,)
    assert np.all(np.isfinite(ob.low)) and np.all(np.isfinite(ob.high))
    np.testing.assert_allclose(ob.low[:3], arm.joint_limits[:, 0])
    np.testing.assert_allclose(ob.high[3:], arm.reach, rtol=1e-6)
    assert ac.dtype == np.float32 and ac.shape == (3,)
    assert np.all(ac.low == -1) and np.all(ac.high == 1)
    two = PlanarReachEnv(sr.PlanarArm([1.0, 1.0], max_step=0.05))
    assert two.observation_space.shape == (6,) and two.action_space.shape == (2,)


def test_observation_layout_and_reward_is_minus_hand_distance():
    env = PlanarReachEnv()
    obs, info = env.reset(seed=3)
    q, hand, target = env.split(obs)
    np.testing.assert_allclose(q, env.posture, atol=1e-6)
    np.testing.assert_allclose(hand, env.arm.hand(env.posture), atol=1e-6)
    np.testing.assert_allclose(target, env.target, atol=1e-6)
    assert info["distance"] == pytest.approx(np.linalg.norm(env.arm.hand(env.posture) - env.target))
    for _ in range(20):
        obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert obs in env.observation_space
        assert reward == pytest.approx(-np.linalg.norm(env.arm.hand(env.posture) - env.target))
        assert reward == pytest.approx(-info["distance"])
        assert info["is_success"] == terminated


def test_action_is_scaled_to_max_step_and_clipped():
    env = PlanarReachEnv(sr.PlanarArm(**LONG, noise=0.0, max_step=[0.1, 0.05, 0.02]))
    q0 = np.array([0.3, -0.4, 0.5])
    env.reset(seed=0, options={"start": q0, "target": [-2.0, 0.0]})
    env.step(np.array([0.5, -1.0, 1.0], np.float32))
    np.testing.assert_allclose(env.posture, q0 + [0.05, -0.05, 0.02])
    env.step(np.array([7.0, -7.0, 0.0], np.float32))            # outside [-1, 1]: clipped
    np.testing.assert_allclose(env.posture, q0 + [0.15, -0.10, 0.02])


def test_joint_limits_hold():
    env = PlanarReachEnv(sr.PlanarArm(**LONG, max_step=0.1, noise=0.0), max_steps=50)
    env.reset(seed=0, options={"start": [2.95, -2.95, 0.0], "target": [0.0, 1.0]})
    for _ in range(3):
        obs, *_ = env.step(np.array([1.0, -1.0, 0.0], np.float32))
    np.testing.assert_allclose(env.posture[:2], [3.0, -3.0])
    assert obs in env.observation_space


# --------------------------------------------------------------------------------------
# seeding
# --------------------------------------------------------------------------------------


def rollout(seed, n=30, **kw):
    env = PlanarReachEnv(**kw)
    env.action_space.seed(seed)
    obs, _ = env.reset(seed=seed)
    out = [obs]
    for _ in range(n):
        obs, r, term, trunc, _ = env.step(env.action_space.sample())
        out.append(obs)
        if term or trunc:
            obs, _ = env.reset()
            out.append(obs)
    return np.array(out)


def test_same_seed_same_episode_other_seed_other_episode():
    a, b, c = rollout(7), rollout(7), rollout(8)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a[0], c[0])


def test_reset_without_seed_continues_the_generator():
    env = PlanarReachEnv()
    first, _ = env.reset(seed=1)
    second, _ = env.reset()
    assert not np.array_equal(first, second)
    again, _ = env.reset(seed=1)
    np.testing.assert_array_equal(first, again)


def test_motor_noise_comes_from_np_random():
    env = PlanarReachEnv(sr.PlanarArm(**LONG, max_step=0.1, noise=0.01))
    q0 = [0.1, 0.2, 0.3]
    env.reset(seed=0, options={"start": q0, "target": [-2.0, 0.0]})
    env.step(np.zeros(3, np.float32))
    moved = env.posture - q0
    assert 0 < np.abs(moved).max() < 0.05
    env.reset(seed=0, options={"start": q0, "target": [-2.0, 0.0]})
    env.step(np.zeros(3, np.float32))
    np.testing.assert_array_equal(env.posture - q0, moved)


def test_random_targets_are_reachable_and_not_already_reached():
    env = PlanarReachEnv()
    for s in range(50):
        obs, info = env.reset(seed=s)
        assert np.hypot(*env.target) <= env.arm.reach
        assert info["distance"] > env.tolerance and not info["is_success"]


# --------------------------------------------------------------------------------------
# termination and truncation
# --------------------------------------------------------------------------------------


def test_terminates_within_tolerance():
    env = PlanarReachEnv(EXACT, tolerance=0.2)
    q0 = np.array([0.4, 0.3, -0.2])
    action = np.array([1.0, -1.0, 1.0], np.float32)
    goal = EXACT.hand(q0 + 0.1 * action * 3)                     # three steps away
    obs, info = env.reset(seed=0, options={"start": q0, "target": goal})
    assert not info["is_success"]
    done_at = None
    for t in range(1, 10):
        obs, reward, terminated, truncated, info = env.step(action)
        assert not truncated
        if terminated:
            done_at = t
            break
    assert done_at is not None and done_at <= 3
    assert info["is_success"] and not info["collision"] and info["distance"] <= 0.2
    assert reward == pytest.approx(-info["distance"])


def test_truncates_at_the_step_limit():
    env = PlanarReachEnv(EXACT, max_steps=5)
    env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "target": [-2.0, 0.0]})
    flags = [env.step(np.zeros(3, np.float32))[2:4] for _ in range(5)]
    assert flags[:4] == [(False, False)] * 4
    assert flags[4] == (False, True)


def test_make_passes_constructor_arguments():
    env = gym.make(ENV_ID, max_steps=3, tolerance=0.05)
    assert env.unwrapped.max_steps == 3 and env.unwrapped.tolerance == 0.05


# --------------------------------------------------------------------------------------
# obstacles
# --------------------------------------------------------------------------------------

# The stretched arm along +x, turned by +0.1 rad at the shoulder, sweeps into this box.
BOX = (1.5, 0.1, 2.0, 0.3)


def test_movement_into_an_obstacle_is_refused_and_ends_the_episode():
    env = PlanarReachEnv(EXACT, max_steps=100)
    obs0, _ = env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "target": [0.0, 2.0], "obstacles": [BOX]})
    assert not env.arm.collides(env.posture, [BOX])
    obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert terminated and not truncated
    assert info["collision"] and not info["is_success"]
    np.testing.assert_array_equal(obs, obs0)                      # the arm stayed where it was
    d = np.hypot(2.4 - 0.0, 0.0 - 2.0)
    assert info["distance"] == pytest.approx(d)
    assert reward == pytest.approx(-d * 100)                      # standing still for the 99 steps left + this one


def test_collision_penalty_option():
    env = PlanarReachEnv(EXACT, collision_penalty=5.0)
    env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "target": [0.0, 2.0], "obstacles": [BOX]})
    _, reward, terminated, *_ = env.step(np.array([1.0, 0.0, 0.0], np.float32))
    assert terminated and reward == pytest.approx(-np.hypot(2.4, 2.0) - 5.0)


def test_moving_away_from_an_obstacle_is_allowed():
    env = PlanarReachEnv(EXACT)
    env.reset(seed=0, options={"start": [0.0, 0.0, 0.0], "target": [0.0, -2.0], "obstacles": [BOX]})
    _, _, terminated, _, info = env.step(np.array([-1.0, 0.0, 0.0], np.float32))
    assert not terminated and not info["collision"]


def test_no_observed_posture_ever_touches_an_obstacle():
    obstacles = [sr.Obstacle.square(-0.6, -0.6, 0.4), sr.Obstacle.square(0.9, 0.6, 0.4)]
    env = PlanarReachEnv(obstacles=obstacles, max_steps=60)
    env.action_space.seed(0)
    collisions = 0
    for ep in range(15):
        env.reset(seed=ep)
        assert not env.arm.collides(env.posture, obstacles)
        while True:
            _, _, terminated, truncated, info = env.step(env.action_space.sample())
            assert not env.arm.collides(env.posture, obstacles)
            collisions += info["collision"]
            if terminated or truncated:
                break
    assert collisions > 0                                         # the test did exercise refusals


def test_reset_options_obstacles_hold_for_one_episode():
    env = PlanarReachEnv(obstacles=[BOX])
    env.reset(seed=0, options={"obstacles": []})
    assert env.obstacles.shape == (0, 4)
    env.reset(seed=1, options={"obstacles": [sr.Obstacle(-1.0, 1.0, -0.5, 1.5)]})
    np.testing.assert_allclose(env.obstacles, [[-1.0, 1.0, -0.5, 1.5]])
    env.reset(seed=2)
    np.testing.assert_allclose(env.obstacles, [BOX])


@pytest.mark.parametrize("options, fragment", [
    ({"target": [3.0, 0.0]}, "outside the workspace"),
    ({"target": [1.0]}, "two numbers"),
    ({"start": [0.0, 0.0]}, "3 joint angles"),
    ({"start": [4.0, 0.0, 0.0]}, "outside the joint limits"),
    ({"start": [0.0, 0.0, 0.0], "obstacles": [(1.0, -0.1, 1.2, 0.1)]}, "covers the start"),
    ({"obstacles": [(-0.1, -0.1, 0.1, 0.1)]}, "base"),
    ({"obstacles": [(0.0, 0.0, 1.0)]}, "not 4"),
    ({"goal": [0, 0]}, "unknown reset option"),
])
def test_bad_reset_options_are_answered_clearly(options, fragment):
    env = PlanarReachEnv()
    with pytest.raises(sr.SurereachError, match=fragment):
        env.reset(seed=0, options=options)


@pytest.mark.parametrize("kwargs", [{"tolerance": 0}, {"max_steps": 0}, {"render_mode": "human"},
                                    {"arm": "arm"}, {"collision_penalty": -1.0}, {"render_size": 5}])
def test_bad_constructor_arguments(kwargs):
    with pytest.raises(sr.SurereachError):
        PlanarReachEnv(**kwargs)


def test_bad_actions():
    env = PlanarReachEnv()
    env.reset(seed=0)
    with pytest.raises(sr.SurereachError, match="3 components"):
        env.step(np.zeros(2))
    with pytest.raises(sr.SurereachError, match="finite"):
        env.step(np.array([np.nan, 0.0, 0.0]))


# --------------------------------------------------------------------------------------
# rendering
# --------------------------------------------------------------------------------------


def test_render_returns_an_rgb_frame_of_the_right_shape():
    env = gym.make(ENV_ID, render_mode="rgb_array", obstacles=[BOX])
    env.reset(seed=0)
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.dtype == np.uint8
    env.step(env.action_space.sample())
    frame2 = env.render()
    assert frame2.shape == (400, 400, 3)
    assert frame.std() > 0 and not np.array_equal(frame, frame2)
    # the target is drawn in Okabe-Ito vermillion (#D55E00)
    assert np.any(np.all(np.abs(frame.astype(int) - [0xD5, 0x5E, 0x00]) < 8, axis=-1))
    env.close()
    env.close()                                                   # closing twice is allowed


def test_render_size_and_no_render_mode():
    env = PlanarReachEnv(render_mode="rgb_array", render_size=128)
    env.reset(seed=0)
    assert env.render().shape == (128, 128, 3)
    quiet = PlanarReachEnv()
    quiet.reset(seed=0)
    assert quiet.render() is None


# --------------------------------------------------------------------------------------
# the learned model as a policy in the environment
# --------------------------------------------------------------------------------------


def test_policy_in_the_environment_reaches_targets_at_the_rate_evaluate_reports():
    from surereach.control import run_batch
    model = sr.learn(steps=30_000, seed=3, progress=False)
    starts, goal_postures = sr.start_goal_set(model.arm, 0)
    targets = model.arm.hand(goal_postures)
    trials = np.arange(0, 702, 4)
    batch = run_batch(model, starts[trials], targets[trials], "location")
    expected = np.mean(batch["reason"] == 0)
    env = gym.make(ENV_ID, arm=model.arm, max_steps=sr.ReachParams().step_cap)
    policy = model.policy("STD")
    reached = 0
    for k, i in enumerate(trials):
        obs, _ = env.reset(seed=int(k), options={"start": starts[i], "target": targets[i]})
        policy.reset()
        for _ in range(sr.ReachParams().step_cap):
            action = policy(obs)
            if policy.status is not None:
                break
            obs, _, terminated, truncated, _ = env.step(action)
            if terminated or truncated:
                reached += terminated
                break
    env.close()
    rate = reached / len(trials)
    # the motor noise draws differ (the environment's np_random), so the rates agree only roughly
    assert expected > 0.5
    assert abs(rate - expected) <= 0.08, (rate, expected)
