"""controllers/straight.py: straight hand paths from the learned model alone, the graph's
route where the line stalls, its distance field against a NumPy Dijkstra, and no arm
geometry read by its kernels."""

from __future__ import annotations

import functools
import heapq

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import surereach as sr
from surereach.control import prepare, run_batch
from surereach.evaluation import FIG3_OBSTACLES
from surereach.planning import GoalKind, plan
from surereach.constraints import unconstrained
from surereach.simulator import CONTINUE, REASONS, Body, Task
from surereach.controllers.straight import (DROP_RADIUS, SEED_WEIGHT, StraightSlot, drop_seeds, executed_step,
                                            refined_jacobian)

STRAIGHT = sr.ReachParams(controller="straight")


@functools.lru_cache(maxsize=None)
def model():
    return sr.learn(steps=20_000, seed=1, progress=False)


@functools.lru_cache(maxsize=None)
def evaluated(controller: str, mode: str = "STD", goal: str = "location", obstacles=()):
    return sr.evaluate(model(), mode, goal=goal, obstacles=obstacles, params=sr.ReachParams(controller=controller))


def test_straight_reaches_more_than_the_graph_with_far_straighter_paths():
    s, g = evaluated("straight"), evaluated("graph")
    assert s["reached"] >= max(g["reached"], 680)
    assert s["qop"] < 1.7 < g["qop"]


@pytest.mark.parametrize("mode", ["1ACT", "ALLACT", "NNEM"])
def test_every_goal_activation_mode_reaches(mode):
    s = evaluated("straight", mode)
    assert s["reached"] >= 670 and s["qop"] < 2.2


def test_posture_goals_are_reached_straight_in_joint_space():
    s = evaluated("straight", goal="posture")
    assert s["reached"] == 702 and s["qop"] < 1.0


def test_around_obstacles_it_reaches_more_than_the_graph_and_never_touches_them():
    obstacles = tuple(map(tuple, FIG3_OBSTACLES))
    s, g = evaluated("straight", obstacles=obstacles), evaluated("graph", obstacles=obstacles)
    assert s["reached"] > g["reached"]
    assert s["reasons"]["collision"] <= 2
    m = model()
    starts, goal_postures = sr.start_goal_set(m.arm, 0, obstacles=obstacles)
    for i in range(0, 702, 35):
        t = m.reach(starts[i], m.arm.hand(goal_postures[i]), obstacles=obstacles, params=STRAIGHT)
        assert not any(m.arm.collides(q, obstacles) for q in t.postures)


def ref_distance_field(m, goal, kind, inhibited, cfg, dropped=None):
    """Dijkstra by heapq over the posture graph's reversed edges; dropped nodes are no goal."""
    nodes = m.posture_net.nodes
    hand = cfg.node_hand
    n = len(nodes)
    dist = np.full(n, np.inf)
    heap = []
    if kind == GoalKind.LOCATION:
        su = prepare(m, "STD", (), STRAIGHT)
        l, _ = m.location_net.nearest(np.asarray(goal)[None])
        cols = cfg.planner.cols
        a, b = cols.indptr[l[0]], cols.indptr[l[0] + 1]
        keep = cols.weight[a:b] >= su.params.tau
        sources = cols.posture[a:b][keep] if keep.any() else cols.posture[a:a + 1]
        for p in sources:
            if not inhibited[p] and (dropped is None or not dropped[p]):
                dist[p] = SEED_WEIGHT * np.hypot(*(hand[p] - goal))
                heap.append((dist[p], p))
    else:
        g, _ = m.posture_net.nearest(np.asarray(goal)[None])
        dist[g[0]] = np.linalg.norm(nodes[g[0]] - goal)
        heap.append((dist[g[0]], g[0]))
    heapq.heapify(heap)
    edges = m.posture_net.edges
    into = {}
    for u, v in edges:
        into.setdefault(int(v), []).append(int(u))
    while heap:
        d, s = heapq.heappop(heap)
        if d > dist[s]:
            continue
        for p in into.get(int(s), []):
            if inhibited[p]:
                continue
            cost = np.hypot(*(hand[p] - hand[s])) if kind == GoalKind.LOCATION else np.linalg.norm(nodes[p] - nodes[s])
            if d + cost < dist[p]:
                dist[p] = d + cost
                heapq.heappush(heap, (dist[p], p))
    return dist


def free(m):
    """The Bounds of no constraint for model m."""
    return unconstrained(m.arm.n_joints, m.arm.n_points, m.arm.dim)


def started(kind=GoalKind.LOCATION, obstacles=(), trial=5):
    m = model()
    su = prepare(m, "STD", obstacles, STRAIGHT)
    starts, goal_postures = sr.start_goal_set(m.arm, 2)
    goal = m.arm.hand(goal_postures[trial]) if kind == GoalKind.LOCATION else goal_postures[trial]
    act = np.zeros(m.posture_net.n_nodes)
    goal_node, _ = plan(goal, int(kind), su.planner, su.body.graph, su.body.index, act)
    task = Task(goal, int(kind), goal_node, 0.2, act, act.max(initial=0.0), su.planner.inhibited,
                free(m), m.arm.continuous.copy())
    q = starts[trial].copy()
    su.controller.loops.start(q, m.arm.forward(q), task, su.body, su.cfg, su.state)
    return m, su, task, goal


@pytest.mark.parametrize("kind,obstacles", [(GoalKind.LOCATION, ()), (GoalKind.LOCATION, FIG3_OBSTACLES),
                                            (GoalKind.POSTURE, ())])
def test_the_distance_field_is_dijkstras(kind, obstacles):
    m, su, task, goal = started(kind, obstacles)
    want = ref_distance_field(m, goal, kind, su.cfg.planner.inhibited, su.cfg)
    np.testing.assert_allclose(su.state.dist, want, rtol=1e-12)
    assert np.isfinite(want).mean() > 0.5


def test_a_stall_drops_the_manifold_nodes_near_it_and_plans_again_without_them():
    m, su, task, goal = started()
    st = su.state
    seeds = np.flatnonzero(st.seeded)
    assert len(seeds) > 3
    nodes = m.posture_net.nodes
    q = nodes[seeds[0]] + 0.01
    near = np.linalg.norm(nodes[seeds] - q, axis=1) < DROP_RADIUS * m.params.theta_p
    assert 0 < near.sum() < len(seeds)
    drop_seeds(q, -1, task, su.body, su.cfg, st)
    np.testing.assert_array_equal(np.flatnonzero(st.dropped), np.sort(seeds[near]))
    np.testing.assert_array_equal(np.flatnonzero(st.seeded), np.sort(seeds[~near]))
    want = ref_distance_field(m, goal, GoalKind.LOCATION, su.cfg.planner.inhibited, su.cfg, st.dropped)
    np.testing.assert_allclose(st.dist, want, rtol=1e-12)
    assert st.slots[StraightSlot.PLANNED] == 0      # the next trial plans its own field
    # the route's end the line set out from is dropped wherever the stall was
    far = np.full(3, 50.0)
    launch = int(np.flatnonzero(st.seeded)[0])
    drop_seeds(far, launch, task, su.body, su.cfg, st)
    assert st.dropped[launch] and not st.seeded[launch] and st.dropped.sum() == near.sum() + 1
    # never the last of the manifold: a stall near all that is left drops nothing
    before = st.dist.copy()
    for p in np.flatnonzero(st.seeded):
        drop_seeds(nodes[p], -1, task, su.body, su.cfg, st)
    assert st.seeded.any() and np.isfinite(st.dist).any()
    # the next start of the same goal plans the whole manifold again
    su.controller.loops.start(nodes[seeds[0]].copy(), m.arm.forward(nodes[seeds[0]]), task, su.body, su.cfg, st)
    np.testing.assert_array_equal(np.flatnonzero(st.seeded), seeds)
    assert not st.dropped.any() and not np.array_equal(before, st.dist)


@pytest.mark.parametrize("tol", [0.2, 0.05])
def test_no_trial_runs_into_the_step_cap(tol):
    # a learning seed and trial sets on which a route that followed the current node's
    # successor chattered between two nodes (2000 steps at a joint limit) in 8 trials
    m = sr.learn(steps=100_000, seed=1, progress=False)
    for trial_set in (11, 12):
        starts, goal_postures = sr.start_goal_set(m.arm, trial_set)
        r = run_batch(m, starts, m.arm.hand(goal_postures), "location",
                      params=sr.ReachParams(controller="straight", tolerance=tol))
        assert not np.any(r["reason"] == REASONS.index("step_cap"))


def test_its_inhibition_is_the_forward_models_arm_at_each_node_against_the_grown_obstacles():
    from surereach.arms.kinematics import arm_hits
    from surereach.controllers.straight import NODE_CLEARANCE
    m = model()
    su = prepare(m, "STD", FIG3_OBSTACLES, STRAIGHT)
    grown = np.asarray(FIG3_OBSTACLES) + np.array([-1, -1, 1, 1]) * NODE_CLEARANCE
    predicted = m.predict(m.posture_net.nodes)
    want = np.array([arm_hits(np.ascontiguousarray(p), np.zeros(2), grown) for p in predicted])
    np.testing.assert_array_equal(su.cfg.planner.inhibited, want)
    assert 0.05 < want.mean() < 0.5
    assert not prepare(m, "STD", (), STRAIGHT).cfg.planner.inhibited.any()


def drive(m, su, body, q0, goal, seed=0, cap=400):
    """The plant in Python (the true arm) around the controller's kernels (given `body`)."""
    act = np.zeros(m.posture_net.n_nodes)
    goal_node, _ = plan(goal, 0, su.planner, su.body.graph, su.body.index, act)
    task = Task(goal, 0, goal_node, 0.1, act, act.max(initial=0.0), su.planner.inhibited,
                free(m), m.arm.continuous.copy())
    rng = np.random.default_rng(seed)
    q = q0.copy()
    pts = np.zeros((m.arm.n_joints, 2))
    pts[-1] = m.arm.hand(q)       # the sensed hand; no other point is sensed
    cmd = np.zeros(m.arm.n_joints)
    loops = su.controller.loops
    loops.start(q, pts, task, body, su.cfg, su.state)
    commands = []
    for _ in range(cap):
        code = loops.command(q, pts, task, body, su.cfg, su.state, cmd)
        if code != CONTINUE:
            return REASONS[code], np.array(commands)
        commands.append(cmd.copy())
        qp = q.copy()
        q = m.arm.step(q, cmd, rng)
        pts[-1] = m.arm.hand(q)
        if np.hypot(*(pts[-1] - goal)) <= 0.1:
            return "reached", np.array(commands)
        loops.moved(q, qp, pts, task, body, su.cfg, su.state)
    return "step_cap", np.array(commands)


def test_its_kernels_read_no_arm_geometry():
    """A Body whose arm is all NaN (lengths, limits, step, noise) gives the same commands
    bit for bit: the kernels read the learned model and the sensed hand only."""
    m = model()
    su = prepare(m, "STD", (), STRAIGHT)
    def nan():      # read-only, as a model's arrays are: the same kernel types, so no compile of their own
        a = np.full(m.arm.n_joints, np.nan)
        a.setflags(write=False)
        return a
    blind = Body(su.body.graph, su.body.index, su.body.arm._replace(lengths=nan(), lo=nan(), hi=nan(),
                                                                     max_step=nan(), noise=float("nan")))
    starts, goal_postures = sr.start_goal_set(m.arm, 1)
    reached = 0
    for i in range(0, 702, 70):
        goal = m.arm.hand(goal_postures[i])
        r1, c1 = drive(m, su, su.body, starts[i], goal, seed=i)
        r2, c2 = drive(m, su, blind, starts[i], goal, seed=i)
        assert r1 == r2
        np.testing.assert_array_equal(c1, c2)
        reached += r1 == "reached"
    assert reached >= 9


def test_the_builder_reads_the_arm_for_its_number_of_joints_dimension_and_base_only():
    m = model()

    class Joints:
        n_joints, dim, base = m.arm.n_joints, m.arm.dim, m.arm.base

        def __getattr__(self, name):
            raise AssertionError(f"the straight controller's builder read arm.{name}")

    arm, m.arm = m.arm, Joints()
    try:
        cfg, state = sr.controllers.get("straight").build(m, STRAIGHT, "STD", np.zeros((0, 4)))
    finally:
        m.arm = arm
    assert state.dist.shape == (m.posture_net.n_nodes,)


def test_the_policy_runs_the_straight_controller():
    m = model()
    pol = m.policy(controller="straight")
    assert pol.setup.controller.name == "straight"
    env_like_q = np.array([0.5, -1.0, 0.8])
    target = np.array([0.6, 0.9])
    obs = np.concatenate([env_like_q, m.arm.hand(env_like_q), target])
    a = pol(obs)
    assert a.shape == (3,) and np.all(np.abs(a) <= 1.0) and np.any(a != 0)


@pytest.mark.parametrize("slopes", ["hinge", "fit"])
def test_the_lines_jacobian_is_the_hinges_where_the_model_puts_them(slopes):
    from surereach.controllers.straight import _hand_jacobian
    m = model()
    su = prepare(m, "STD", (), sr.ReachParams(controller="straight", slopes=slopes))
    lm = su.cfg.models
    rng = np.random.default_rng(5)
    for q in m.arm.random_postures(20, rng):
        c = int(m.posture_net.nearest(q[None])[0][0])
        hand = rng.normal(size=2)
        got = _hand_jacobian(q, hand, c, su.cfg, np.zeros((2, 3))).copy()
        if slopes == "fit":
            want = lm.jac[c, -2:]
        else:
            pts = (lm.mean_x[c] + lm.jac[c] @ (q - lm.mean_q[c])).reshape(3, 2)
            pivots = np.vstack([np.zeros(2), pts[:-1]])
            r = hand - pivots
            want = np.vstack([-r[:, 1], r[:, 0]])
        np.testing.assert_allclose(got, want, atol=1e-12)


def test_the_null_space_pull_gets_what_the_step_leaves_and_the_hand_step_is_kept():
    from surereach.controllers.straight import DAMPING, HAND_STEP, NULL_GAIN, _line_location
    rng = np.random.default_rng(6)
    nj = 4
    nodes = rng.uniform(-1, 1, (3, nj))
    step = np.full(nj, 0.1)
    scaled = 0
    for _ in range(200):
        q = rng.uniform(-0.5, 0.5, nj)
        J = rng.normal(scale=0.5, size=(2, nj))
        hand, goal = rng.normal(size=2), rng.normal(size=2)
        cmd = np.zeros(nj)
        _line_location(q, hand, goal, 1, J, np.full(nj, -9.0), np.full(nj, 9.0), step, np.zeros((2, nj)),
                       np.ones(nj, np.bool_), nodes, cmd, np.zeros(nj, np.bool_), hand.copy(), False)
        e = goal - hand
        e *= min(1.0, HAND_STEP / np.linalg.norm(e))
        A = J @ J.T + DAMPING * np.eye(2)
        task = J.T @ np.linalg.solve(A, e)
        z = NULL_GAIN * (nodes[1] - q)
        null = z - J.T @ np.linalg.solve(A, J @ z)
        with np.errstate(divide="ignore", invalid="ignore"):
            room = np.where(null != 0, (step - np.where(null > 0, task, -task)) / np.abs(null), np.inf)
        a = float(np.clip(room.min(), 0.0, 1.0))
        scaled += a < 1.0
        np.testing.assert_allclose(cmd, task + a * null, atol=1e-12)
        if np.all(np.abs(task) <= step):
            assert np.all(np.abs(cmd) <= step + 1e-12)
    assert 20 < scaled < 200        # both cases were seen


def test_the_line_is_taken_against_anticipation_only_where_the_route_is_a_long_detour():
    from surereach.controllers.straight import DETOUR, line_is_free
    m = model()
    su = prepare(m, "STD", (), STRAIGHT)
    starts, goal_postures = sr.start_goal_set(m.arm, 2)
    st = su.state
    for i in range(702):     # a trial whose anticipated line fails, on a near route
        goal = m.arm.hand(goal_postures[i])
        act = np.zeros(m.posture_net.n_nodes)
        goal_node, _ = plan(goal, int(GoalKind.LOCATION), su.planner, su.body.graph, su.body.index, act)
        task = Task(goal, int(GoalKind.LOCATION), goal_node, 0.2, act, act.max(initial=0.0),
                    su.planner.inhibited, free(m), m.arm.continuous.copy())
        q = starts[i].copy()
        pts = m.arm.forward(q)
        su.controller.loops.start(q, pts, task, su.body, su.cfg, st)
        c = st.slots[StraightSlot.CUR]
        if not line_is_free(q, task, su.cfg, st, su.body) and np.isfinite(st.dist[c]):
            break
    assert st.slots[StraightSlot.ROUTE] == 1
    # the same goal again (its field is kept) with every route DETOUR times longer than now
    straight = np.hypot(*(pts[-1] - goal))
    assert st.dist[c] <= DETOUR * straight
    st.dist[:] *= 1.01 * DETOUR * straight / st.dist[c]
    su.controller.loops.start(q, pts, task, su.body, su.cfg, st)
    assert st.slots[StraightSlot.ROUTE] == 0


def test_the_clearances_are_parameters_the_config_reads():
    m = model()
    rect = np.array([[0.5, 0.5, 0.7, 0.7]])
    for clearance, node_clearance in ((0.05, 0.1), (0.02, 0.3)):
        params = sr.ReachParams(controller="straight", clearance=clearance, node_clearance=node_clearance)
        cfg, _ = sr.controllers.get("straight").build(m, params, "STD", rect)
        np.testing.assert_allclose(cfg.rects, rect + [-clearance, -clearance, clearance, clearance])
        wide = sr.controllers.get("straight").inhibit(m, m.planning_graph(), rect, params)
        assert np.array_equal(cfg.planner.inhibited, wide)
    narrow = sr.controllers.get("straight").inhibit(m, m.planning_graph(), rect, params.replace(node_clearance=0.0))
    assert wide.sum() > narrow.sum() and not np.any(narrow & ~wide)


# --- the line's Jacobian refined by the executed steps (StraightParams.jacobian "refined") ---

def _twin_refined(jh, sqq, sxq, prior):
    """NumPy twin of refined_jacobian: the ridge fit (prior J_model + S_xq)(prior I + S_qq)^-1."""
    return (prior * jh + sxq) @ np.linalg.inv(prior * np.eye(jh.shape[1]) + sqq)


@given(st.integers(2, 7), st.integers(2, 3), st.integers(0, 12), st.floats(1e-4, 1.0), st.integers(0, 2 ** 32 - 1))
@settings(max_examples=60, deadline=None)
def test_the_refined_jacobian_is_the_ridge_fit_of_the_steps(nj, dim, steps, prior, seed):
    rng = np.random.default_rng(seed)
    jh = rng.normal(size=(dim, nj))
    dq = rng.normal(scale=0.1, size=(steps, nj))
    dh = dq @ rng.normal(size=(nj, dim))
    w = rng.uniform(0.1, 1.0, steps)
    sqq, sxq = (w[:, None] * dq).T @ dq, (w[:, None] * dh).T @ dq
    out = jh.copy()
    refined_jacobian(out, sqq, sxq, prior, np.zeros((nj, nj)))
    np.testing.assert_allclose(out, _twin_refined(jh, sqq, sxq, prior), rtol=1e-7, atol=1e-9)
    if steps == 0:
        np.testing.assert_allclose(out, jh, rtol=1e-12)       # no steps: the model's own


def test_steps_of_a_linear_body_teach_its_jacobian_whatever_the_model_says():
    rng = np.random.default_rng(4)
    nj, dim = 7, 3
    true = rng.normal(size=(dim, nj))
    state = sr.controllers.straight.StraightState.new(10, nj, 1.0, 3, dim)
    q = np.zeros(nj)
    wrap = np.zeros(nj, np.bool_)
    state.prev_hand[:] = true @ q
    for _ in range(12):
        qp = q.copy()
        q = q + rng.normal(scale=0.05, size=nj)
        executed_step(q, qp, true @ q, wrap, 10.0, state)
    garbage = rng.normal(size=(dim, nj))
    out = garbage.copy()
    refined_jacobian(out, state.sqq, state.sxq, 1e-6, state.chol)
    assert np.abs(out - true).max() < 1e-3 < np.abs(garbage - true).max()


@given(st.integers(1, 5), st.floats(0.05, 5.0), st.integers(0, 2 ** 32 - 1))
@settings(max_examples=40, deadline=None)
def test_executed_steps_weigh_less_the_farther_the_posture_has_moved(n, span, seed):
    rng = np.random.default_rng(seed)
    nj, dim = 3, 2
    state = sr.controllers.straight.StraightState.new(4, nj, 1.0, 3, dim)
    wrap = np.array([False, True, False])
    qs = [rng.uniform(-3.1, 3.1, nj)]
    hands = [rng.normal(size=dim)]
    state.prev_hand[:] = hands[0]
    sqq, sxq = np.zeros((nj, nj)), np.zeros((dim, nj))
    for _ in range(n):
        qs.append(rng.uniform(-3.1, 3.1, nj))
        hands.append(rng.normal(size=dim))
        executed_step(qs[-1], qs[-2], hands[-1], wrap, span, state)
        dq = qs[-1] - qs[-2]
        dq[1] = (dq[1] + np.pi) % (2 * np.pi) - np.pi            # a wrapping joint the short way
        fade = np.exp(-np.linalg.norm(dq) / span)
        sqq = fade * sqq + np.outer(dq, dq)
        sxq = fade * sxq + np.outer(hands[-1] - hands[-2], dq)
    np.testing.assert_allclose(state.sqq, sqq, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(state.sxq, sxq, rtol=1e-10, atol=1e-12)
    np.testing.assert_array_equal(state.prev_hand, hands[-1])


def test_for_arm_refines_the_jacobian_of_a_body_in_3d_only():
    from surereach.arms import SerialArm
    assert sr.ReachParams.for_arm(sr.PlanarArm(), controller="straight").jacobian == "model"
    arm3 = SerialArm([[0, 0, 0], [0, 0, 0.3], [0.3, 0, 0]], [np.eye(3)] * 3, [[0, 0, 1], [0, 1, 0], [0, 1, 0]],
                     [(-2, 2)] * 3, [(2, (0.3, 0.0, 0.0))])
    assert sr.ReachParams.for_arm(arm3, controller="straight").jacobian == "refined"
    assert sr.ReachParams.for_arm(arm3, controller="straight", jacobian="model").jacobian == "model"
    assert sr.ReachParams(controller="straight", jacobian="refined").stored()["jacobian"] == "refined"
    assert "jacobian" not in sr.ReachParams(controller="straight").stored()  # old files keep their bytes


def test_a_corridor_line_steers_back_onto_the_line_from_where_it_set_out():
    from surereach.controllers.straight import HAND_STEP, _line_location
    q = np.zeros(2)
    hand, origin, goal = np.array([0.5, 0.3]), np.zeros(2), np.array([1.0, 0.0])
    jh = np.eye(2)
    args = (q, hand, goal, 0, jh, np.full(2, -9.0), np.full(2, 9.0), np.full(2, 1.0), np.zeros((2, 2)),
            np.ones(2, np.bool_), q[None].copy())
    cmd = {}
    for corridor in (False, True):
        cmd[corridor] = np.zeros(2)
        _line_location(*args, cmd[corridor], np.zeros(2, np.bool_), origin, corridor)
    # J = I: the hand moves by the command (damped by mu^2 = 0.01)
    toward_goal = (goal - hand) / np.linalg.norm(goal - hand) * HAND_STEP / 1.01
    np.testing.assert_allclose(cmd[False], toward_goal, rtol=1e-9)
    aim = np.array([0.5 + HAND_STEP, 0.0]) - hand                   # HAND_STEP beyond the projection
    np.testing.assert_allclose(cmd[True], aim / np.linalg.norm(aim) * HAND_STEP / 1.01, rtol=1e-9)
    assert cmd[True][1] < cmd[False][1] < 0.0                     # more of the step back onto the line
