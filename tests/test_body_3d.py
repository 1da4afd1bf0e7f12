"""A body model of an arm in 3-D (Gymnasium's Pusher arm): learning, reaching with every
controller that reads 3-D hands, obstacles as boxes, model files, and the one-line errors
of targets of the wrong dimension."""

from __future__ import annotations

import numpy as np
import pytest

import reference as ref
import surereach as sr
from surereach.arms import SerialArm, arm_from_dict, named_arm, pusher

pytest.importorskip("mujoco")

PARAMS = sr.LearningParams(theta_p=0.5, theta_l=0.106)
TOL = sr.ReachParams(tolerance=0.106)


@pytest.fixture(scope="module")
def model():
    return sr.learn(pusher(), steps=30_000, params=PARAMS, seed=3, progress=False)


def test_it_learns_location_spaces_of_3d_points(model):
    assert model.arm.dim == 3 and list(model.location_nets) == ["shoulder", "elbow", "wrist", "hand"]
    hand = model.location_net.nodes
    assert hand.shape[1] == 3 and model.location_net.n_nodes > 100
    # every hand node lies where the hand went: within the reach of the base
    assert np.all(np.linalg.norm(hand - model.arm.base, axis=1) <= model.arm.reach + 1e-9)
    assert model.predict(model.posture_net.nodes[:5], slopes="fit").shape == (5, 4, 3)


@pytest.mark.parametrize("controller", ["graph", "approach"])
def test_it_reaches_3d_targets(model, controller):
    r = sr.evaluate(model, "STD", params=TOL.replace(controller=controller))
    assert r["trials_per_set"] == 702
    assert r["reached"] >= (450 if controller == "graph" else 500), r
    assert r["mean_final_distance"] < 0.25


def test_the_straight_controller_reaches_in_3d_with_near_slopes_refined_by_its_steps(model):
    rp = sr.ReachParams.for_arm(model.arm, controller="straight")
    assert (rp.slopes, rp.jacobian, rp.tolerance, rp.clearance, rp.node_clearance) == (
        "near", "refined", 0.106, 0.0265, 0.0529)
    r = sr.evaluate(model, "STD", params=rp)
    # 30,000 steps leave a node few samples: the slopes pooled over its graph neighbours wander
    # (QoP 4.6 at this seed), those over its nearest nodes go nearly straight (1.57), and
    # refined by the executed steps straighter still (1.37)
    alone = sr.evaluate(model, "STD", params=rp.replace(jacobian="model"))
    graph = sr.evaluate(model, "STD", params=rp.replace(jacobian="model", slopes="pooled"))
    assert r["reached"] == alone["reached"] == 702 and graph["reached"] >= 690, (r, alone, graph)
    assert r["qop"] < 1.5 and alone["qop"] > 1.1 * r["qop"] and graph["qop"] > 2 * alone["qop"], (
        r["qop"], alone["qop"], graph["qop"])
    # a corridor: back onto the line from where it set out, so the hand wanders less off it
    starts, goals = sr.start_goal_set(model.arm, 5)
    targets = model.arm.hand(goals)

    def wander(line):
        off = []
        for q0, x in zip(starts[::20], targets[::20]):
            h = model.reach(q0, x, params=rp.replace(line=line)).hands
            ab = x - h[0]
            t = np.clip((h - h[0]) @ ab / (ab @ ab), 0.0, 1.0)
            off.append(np.linalg.norm(h - (h[0] + t[:, None] * ab), axis=1).max())
        return np.median(off)
    assert wander("corridor") < 0.75 * wander("target")


def test_one_reach_ends_within_tolerance_and_the_hands_are_the_arms(model):
    starts, goals = sr.start_goal_set(model.arm, 5)
    for i in range(0, 702, 100):
        t = model.reach(starts[i], model.arm.hand(goals[i]), params=TOL.replace(controller="approach"), seed=i)
        assert t.hands.shape == (t.steps + 1, 3)
        np.testing.assert_array_equal(t.hands, model.arm.hand(t.postures))
        if t.success:
            assert np.linalg.norm(t.hands[-1] - model.arm.hand(goals[i])) <= TOL.tolerance


def test_the_protocol_keeps_hands_a_fraction_of_the_reach_apart():
    arm = pusher()
    starts, goals = sr.start_goal_set(arm, 0)
    hands = arm.hand(np.unique(starts, axis=0))
    d = np.linalg.norm(hands[:, None] - hands[None], axis=2)[np.triu_indices(27, 1)]
    assert len(hands) == 27 and d.min() >= sr.evaluation.SEPARATION_OF_REACH * arm.reach


def test_a_box_is_never_entered(model):
    starts, goals = sr.start_goal_set(model.arm, 7)
    hands = model.arm.hand(goals)
    centre = np.median(hands, axis=0)
    box = sr.Obstacle.box(centre - 0.06, centre + 0.06)
    free = [i for i in range(0, 702, 9)
            if not model.arm.collides(starts[i], [box])
            and not (np.all(hands[i] >= box.lo) and np.all(hands[i] <= box.hi))]
    spec = model.arm.spec()
    boxes = model.arm.obstacles([box])
    entered = 0
    for i in free[:40]:
        t = model.reach(starts[i], hands[i], obstacles=[box], params=TOL, seed=i)
        # judged exactly, apart from the simulator's own collision test (arm_hits)
        entered += sum(ref.arm_meets_boxes(p, spec.base, boxes) for p in model.arm.forward(t.postures))
    assert entered == 0
    # the box is where the arm goes: without the refusal some movement would enter it
    t_all = [model.reach(starts[i], hands[i], params=TOL, seed=i) for i in free[:40]]
    assert any(model.arm.collides(q, [box]) for t in t_all for q in t.postures)


def test_a_3d_model_saves_loads_and_continues_learning_identically(model, tmp_path):
    path = model.save(tmp_path / "pusher.npz")
    again = sr.BodyModel.load(path)
    assert again.fingerprint() == model.fingerprint() and again.arm == model.arm
    assert isinstance(again.arm, SerialArm)
    a = sr.learn(pusher(), steps=6_000, params=PARAMS, seed=5, progress=False)
    b = sr.learn(pusher(), steps=3_000, params=PARAMS, seed=5, progress=False)
    b.save(tmp_path / "half.npz")
    b = sr.BodyModel.load(tmp_path / "half.npz").learn_more(3_000)
    assert a.fingerprint() == b.fingerprint()


def test_a_model_file_of_another_arm_is_refused(model, tmp_path):
    """The metadata's arm is checked against what was learned: a file whose arm was swapped
    for a longer one is inconsistent."""
    from surereach import model_file
    arrays, meta = model_file.read(model.save(tmp_path / "pusher.npz"))
    arm = meta["arm"]
    arm["frame_pos"][3] = [0.8, 0.0, 0.0]             # a much longer upper arm
    assert arm_from_dict(arm) != model.arm
    meta["arm"] = arm
    model_file.write(tmp_path / "swapped.npz", arrays, meta, True)
    with pytest.raises(sr.SurereachError, match="do not follow from its metadata's arm"):
        sr.BodyModel.load(tmp_path / "swapped.npz")


def test_targets_of_the_wrong_dimension_are_one_line_errors(model):
    start = sr.start_goal_set(model.arm, 0)[0][0]
    with pytest.raises(sr.SurereachError, match=r"three numbers \(x, y, z\).*a target in the plane, for an arm in 3-D"):
        model.reach(start, (0.3, 0.2))
    planar = sr.learn(steps=2_000, seed=0, progress=False)
    with pytest.raises(sr.SurereachError, match=r"two numbers \(x, y\).*a target in 3-D, for a planar arm"):
        planar.reach((0.1, 0.2, 0.3), (0.5, 0.5, 0.1))
    with pytest.raises(sr.SurereachError, match="outside the workspace"):
        model.reach(start, model.arm.base + np.array([0.0, 0.0, 2.0]))
    with pytest.raises(sr.SurereachError, match="is a rectangle, but the arm moves in 3-D"):
        model.reach(start, model.arm.hand(start), obstacles=[sr.Obstacle(0, 0, 1, 1)])


def test_what_reads_the_plane_only_refuses_a_3d_arm_in_one_line(model):
    start = sr.start_goal_set(model.arm, 0)[0][0]
    with pytest.raises(sr.SurereachError, match="hinge slopes read the learned points as a planar chain"):
        model.reach(start, model.arm.hand(start), params=sr.ReachParams(controller="straight"))
    with pytest.raises(sr.SurereachError, match="hinge slopes read the learned points as a planar chain"):
        model.local_models("hinge")


def test_named_arms():
    assert named_arm("planar") == sr.PlanarArm() and named_arm("pusher", noise=0.0) == pusher(noise=0.0)
    assert named_arm("planar", max_step=0.05).max_step.tolist() == [0.05] * 3
    with pytest.raises(sr.SurereachError, match="unknown arm 'robot'"):
        named_arm("robot")
    with pytest.raises(sr.SurereachError, match="nothing.xml"):
        named_arm("nothing.xml")


def test_the_environment_and_the_policy_run_a_3d_arm(model):
    import gymnasium as gym
    from gymnasium.utils.env_checker import check_env
    from surereach.env import ENV_ID_ANY, ReachEnv
    env = gym.make(ENV_ID_ANY, arm=model.arm, tolerance=0.106, max_steps=300, render_mode="rgb_array")
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=3)
    assert obs.shape == (7 + 3 + 3,) and env.unwrapped.split(obs)[1].shape == (3,)
    pol = model.policy(params=sr.ReachParams.for_arm(model.arm, controller="straight"))
    reached = 0
    for episode in range(5):
        obs, info = env.reset(seed=episode)
        pol.reset()
        done = False
        while not done:
            obs, reward, term, trunc, info = env.step(pol(obs))
            done = term or trunc
        reached += info["is_success"]
    assert reached >= 4
    frame = env.render()
    assert frame.shape == (400, 400, 3) and frame.std() > 0
    box = sr.Obstacle.box(model.arm.base - 0.05, model.arm.base + 0.05)
    with pytest.raises(sr.SurereachError, match="an obstacle covers the arm's base"):
        ReachEnv(model.arm, obstacles=[box]).reset(seed=0)


def test_figures_of_a_3d_arm(model, tmp_path):
    from surereach import plots
    starts, goals = sr.start_goal_set(model.arm, 2)
    box = sr.Obstacle.box(model.arm.hand(goals[3]) + 0.05, model.arm.hand(goals[3]) + 0.15)
    t = model.reach(starts[3], model.arm.hand(goals[3]), obstacles=[box], params=TOL.replace(controller="approach"))
    for path in (plots.plot_trajectory(model, t, tmp_path / "t.png"), plots.plot_networks(model, tmp_path / "n.png")):
        assert path.stat().st_size > 10_000
    with pytest.raises(sr.SurereachError, match="the goal manifold figure draws a planar arm"):
        plots.plot_goal_manifold(model, model.arm.hand(goals[3]), tmp_path / "g.png")


def _distance_to_the_moving_goal(babbler, arm, steps=300):
    d = []
    for _ in range(steps):
        babbler.run(1)
        d.append(np.linalg.norm(babbler.path[:3] - arm.hand(babbler.posture)))
    return float(np.median(d))


@pytest.mark.parametrize("strategy", ["goal", "curiosity"])
def test_goal_babbling_moves_the_hand_toward_3d_goals(strategy, tmp_path):
    arm = pusher()
    lp = sr.LearningParams.for_arm(arm, exploration=strategy, explore_every=1000)
    assert lp.goal_speed == 0.0265 and lp.goal_expand == 0.212
    m = sr.learn(arm, steps=6_000, params=lp, seed=2, progress=False)
    b = m._babbler
    assert b.snapshot.hand_x.shape[1] == 3 and b.snapshot.targets.shape[1] == 3 and b.path.shape == (7,)
    assert b.path[6] == 1.0 and np.isfinite(b._errors).sum() > 500
    half = sr.learn(arm, steps=3_000, params=lp, seed=2, progress=False)
    half.save(tmp_path / "g.npz")
    assert sr.BodyModel.load(tmp_path / "g.npz").learn_more(3_000).fingerprint() == m.fingerprint()


def test_the_explorer_s_inverse_step_follows_the_goal_in_3d():
    """Without the random share the hand follows the moving goal (the learned 3-D hand model
    and the inverse step point the right way); with only the random share it does not."""
    arm = pusher()
    near = {}
    for share in (0.0, 1.0):
        lp = sr.LearningParams.for_arm(arm, exploration="goal", explore_every=1000, explore_noise=share)
        near[share] = _distance_to_the_moving_goal(sr.learn(arm, steps=20_000, params=lp, seed=2,
                                                            progress=False)._babbler, arm)
    assert near[0.0] < 0.3 < near[1.0], near


def test_the_plant_never_lets_the_arm_into_a_box_judged_exactly():
    """Whatever the commands, the plant refuses a move whose arm would meet a box (the
    episode ends there): every posture it reaches is judged by an exact segment test, apart
    from the simulator's own collision test."""
    from surereach.env import ReachEnv
    arm = pusher(noise=0.0)
    rng = np.random.default_rng(5)
    env = ReachEnv(arm, max_steps=400)
    stopped = 0
    for _ in range(40):
        q0, q1 = arm.random_postures(2, rng)
        mid = arm.forward(0.5 * (q0 + q1))                   # a box on the joint-space line's way
        box = sr.Obstacle.box(mid[-2] - 0.05, mid[-2] + 0.05)
        if arm.collides(q0, [box]):
            continue
        env.reset(seed=0, options={"start": q0, "target": arm.hand(q1), "obstacles": [box]})
        boxes = arm.obstacles([box])
        done = False
        while not done:
            q = env.posture
            _, _, terminated, truncated, info = env.step(np.clip((q1 - q) / arm.max_step, -1.0, 1.0))
            assert not ref.arm_meets_boxes(arm.forward(env.posture), arm.base, boxes)
            done = terminated or truncated or np.abs(q1 - env.posture).max() < 1e-9
        stopped += bool(info.get("collision"))
    assert stopped >= 10                                     # the boxes were in the way
