"""Gymnasium's unmodified Reacher-v5, scored by its own reward: the agent that learns its body
from babbling (surereach.gym_agents) beside SAC and TD3, a scripted true-model IK+PD, zero and
random actions.

    python benchmarks/reacher.py --seeds 100 101 102 --json benchmarks/reacher/reacher_agent.json
    python benchmarks/reacher.py --from-json benchmarks/reacher/reacher_agent.json --md benchmarks/reacher.md \
        --json benchmarks/reacher/reacher.json --rl benchmarks/reacher/sac_seed0.json benchmarks/reacher/td3_seed0.json

Every controller is scored on the same 100 evaluation episodes (Reacher-v5 reset with seeds
10,000 .. 10,099; benchmarks/reacher_rl.py scores SAC and TD3 on them too): the return, the
environment's reward summed over its 50 steps, and the final fingertip-target distance. The
agent's parameters (AgentParams' defaults) and the scripted PD's gains were chosen on learning
seed 1 and episodes 1,000 .. 1,029, apart from these. The agent babbles 2,000 / 5,000 / 20,000
environment steps (every step counts, resets included) for each learning seed and plans with
the straight controller or the paper's graph controller (STD). Learning time is that of
BodyModel.learn_from and the dynamics' fit on the recording (the environment's own stepping
excluded: ObservedArm.from_observations, BodyModel.learn_from, identify and the agent's setup),
after a warm-up that compiles.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from bench_core import machine, print_report  # noqa: E402  (benchmarks/ is the script's directory)

BUDGETS = (2_000, 5_000, 20_000)
CONFIGS = (("straight", 12), ("STD", 12), ("straight", 0), ("STD", 0))
"""(planning controller, goal candidates): AgentParams' default (12: the goal is the cheapest
to track of the plan's and 12 posture nodes'), and the plan's own goal (0)."""
EVAL_SEED, EPISODES = 10_000, 100
TUNE_SEEDS = range(1_000, 1_030)
PUBLISHED_TD3 = (-4.0, 0.3)
"""TD3 on Reacher-v2 (the same reward), 10 seeds, as TD3-JAX (github.com/tesslerc/TD3-JAX) reports it."""
LENGTHS = (0.1, 0.11)
"""The true model: Reacher's link and fingertip offsets (its reacher.xml), for the scripted IK only."""


def score(act, reset, episodes: int = EPISODES, eval_seed: int = EVAL_SEED) -> dict:
    import gymnasium as gym
    env = gym.make("Reacher-v5")
    returns, final = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=eval_seed + k)
        reset()
        total, done = 0.0, False
        while not done:
            obs, r, term, trunc, _ = env.step(act(obs))
            total += float(r)
            done = term or trunc
        returns.append(total)
        final.append(float(np.hypot(obs[8], obs[9])))
    env.close()
    return {"return_mean": float(np.mean(returns)), "return_sd": float(np.std(returns, ddof=1)),
            "final_distance_mean": float(np.mean(final)), "returns": returns}


class ScriptedIK:
    """The true model: analytic inverse kinematics (the elbow branch nearer the start) and a
    PD with hand-set gains on the joint error, u = -kp e - kd qdot."""

    def __init__(self, kp: float, kd: float) -> None:
        self.kp, self.kd = kp, kd
        self.reset()

    def reset(self) -> None:
        self.goal = None

    def act(self, obs):
        from surereach.gym_agents import reacher_observation, wrap_angles
        o = reacher_observation(obs)
        if self.goal is None:
            self.goal = self.ik(o.target, o.q)
        e = wrap_angles(o.q - self.goal)
        return np.clip(-self.kp * e - self.kd * o.qdot, -1, 1).astype(np.float32)

    @staticmethod
    def ik(x, q):
        from surereach.gym_agents import wrap_angles
        l1, l2 = LENGTHS
        c = np.clip((x @ x - l1 * l1 - l2 * l2) / (2 * l1 * l2), -1.0, 1.0)
        best = None
        for s in (1.0, -1.0):
            q1 = s * np.arccos(c)
            q0 = np.arctan2(x[1], x[0]) - np.arctan2(l2 * np.sin(q1), l1 + l2 * np.cos(q1))
            cand = wrap_angles(np.array([q0, q1]))
            d = np.abs(wrap_angles(cand - q)).sum()
            if best is None or d < best[0]:
                best = (d, cand)
        return best[1]


def scripted(tune_episodes=TUNE_SEEDS) -> dict:
    """The scripted IK+PD with the gains best on the tuning episodes."""
    grid = [(kp, kd) for kp in (0.1, 0.15, 0.2, 0.3, 0.5) for kd in (0.02, 0.03, 0.05, 0.08)]
    tuned = []
    for kp, kd in grid:
        c = ScriptedIK(kp, kd)
        tuned.append((score(c.act, c.reset, len(tune_episodes), tune_episodes[0])["return_mean"], kp, kd))
    _, kp, kd = max(tuned)
    c = ScriptedIK(kp, kd)
    return {"kp": kp, "kd": kd, **score(c.act, c.reset)}


def agent_runs(seeds, budgets=BUDGETS, configs=CONFIGS) -> list[dict]:
    import gymnasium as gym

    import surereach.gym_agents as ga

    env = gym.make("Reacher-v5")
    ga.learn_agent(env, 500, seed=0)                   # compile the learning kernels
    runs = []
    for seed in seeds:
        for steps in budgets:
            log = ga.babble(env, steps, np.random.default_rng(seed))     # learn_agent(env, steps, seed)'s
            for mode, cands in configs:
                t0 = time.perf_counter()
                agent = ga.agent_from_log(log, ga.action_box(env), ga.reacher_observation, seed,
                                          ga.AgentParams(mode=mode, candidates=cands))
                learn_s = time.perf_counter() - t0
                model = agent.model
                t1 = time.perf_counter()
                s = score(agent.act, agent.reset)
                s.update(seed=seed, steps=steps, mode=mode, candidates=cands, learn_seconds=learn_s,
                         act_seconds=time.perf_counter() - t1, posture_nodes=model.posture_net.n_nodes,
                         hand_location_nodes=model.location_net.n_nodes)
                runs.append(s)
                print(f"agent seed {seed}, {steps:,} babbling steps, {mode}, {cands} candidates: return {s['return_mean']:.2f} "
                      f"± {s['return_sd']:.2f}, final distance {1000 * s['final_distance_mean']:.1f} mm "
                      f"(learned in {learn_s:.2f} s)", flush=True)
    return runs


def report(res: dict) -> str:
    m = res["machine"]
    rebuilt = f" Report rebuilt with `{res['rebuilt']}`." if res.get("rebuilt") else ""
    lines = [f"Machine: {m.get('cpu', m['processor'])}, {m['cores']} cores, Python {m['python']}, NumPy "
             f"{m['numpy']}, Numba {m['numba']}. Command: `{res['command']}`.{rebuilt}", "",
             f"{EPISODES} evaluation episodes (Reacher-v5 seeds {EVAL_SEED:,} .. {EVAL_SEED + EPISODES - 1:,}), "
             "the same for every row; return = the environment's reward summed over the episode "
             f"(its threshold -3.75). Agent: learning seeds {', '.join(map(str, res['seeds']))}; "
             "return mean ± sd over the 100 episodes of each seed's agent, then the mean and sd of those "
             "means over the seeds.", "",
             "| controller | environment steps to learn | return (mean ± sd) | final distance (mm) |",
             "|---|---:|---:|---:|"]
    runs = res["agent"]
    for mode, cands in CONFIGS:
        for steps in BUDGETS:
            rs = [r for r in runs if r["mode"] == mode and r["steps"] == steps and r["candidates"] == cands]
            if not rs:
                continue
            means = np.array([r["return_mean"] for r in rs])
            sds = np.array([r["return_sd"] for r in rs])
            name = ("straight" if mode == "straight" else "graph (STD)") + (
                f", goal: cheapest of the plan's and {cands} nodes'" if cands else ", goal: the plan's")
            spread = f" (seeds: ± {means.std(ddof=1):.2f})" if len(rs) > 1 else ""
            lines.append(f"| surereach agent, {name} | {steps:,} | {means.mean():.2f} ± {sds.mean():.2f}{spread} | "
                         f"{1000 * np.mean([r['final_distance_mean'] for r in rs]):.1f} |")
    for rl in res.get("rl", []):
        for c in rl["checkpoints"]:
            lines.append(f"| {rl['algo'].upper()} (stable-baselines3, seed {rl['seed']}) | {c['steps']:,} | "
                         f"{c['return_mean']:.2f} ± {c['return_sd']:.2f} | {1000 * c['final_distance_mean']:.1f} |")
    s = res["scripted"]
    lines += [f"| scripted IK + PD, true model (kp {s['kp']}, kd {s['kd']}) | 0 | {s['return_mean']:.2f} ± "
              f"{s['return_sd']:.2f} | {1000 * s['final_distance_mean']:.1f} |",
              f"| zero action | 0 | {res['zero']['return_mean']:.2f} ± {res['zero']['return_sd']:.2f} | "
              f"{1000 * res['zero']['final_distance_mean']:.1f} |",
              f"| random action | 0 | {res['random']['return_mean']:.2f} ± {res['random']['return_sd']:.2f} | "
              f"{1000 * res['random']['final_distance_mean']:.1f} |",
              f"| TD3, published (Reacher-v2, 10 seeds) | 1,000,000 | {PUBLISHED_TD3[0]:.1f} ± {PUBLISHED_TD3[1]:.1f} | |",
              ""]
    learn = [r["learn_seconds"] for r in runs if r["steps"] == 20_000]
    if learn:
        lines.append(f"Learning from 20,000 observed steps (BodyModel.learn_from and the dynamics' fit): "
                     f"{np.mean(learn):.2f} s mean, {np.max(learn):.2f} s at most. Acting: "
                     f"{np.mean([r['act_seconds'] for r in runs]):.1f} s per 100 episodes (5,000 steps) on average.")
    if any(r["steps"] == 20_000 for r in runs) and res.get("rl"):
        agent20 = np.mean([r["return_mean"] for r in runs if r["steps"] == 20_000 and r["mode"] == "straight"
                           and r["candidates"] == CONFIGS[0][1]])
        for rl in res["rl"]:
            caught = [c["steps"] for c in rl["checkpoints"] if c["return_mean"] >= agent20]
            at20 = [c for c in rl["checkpoints"] if c["steps"] == 20_000]
            gap = f" at 20,000 steps {at20[0]['return_mean']:.2f} against the agent's {agent20:.2f};" if at20 else ""
            lines.append(f"{rl['algo'].upper()}:{gap} " + (f"reaches the agent's 20,000-step return (straight) by "
                         f"{caught[0]:,} steps." if caught else
                         f"below the agent's 20,000-step return (straight) at every checkpoint up to "
                         f"{rl['checkpoints'][-1]['steps']:,} steps."))
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    import sys
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[100, 101, 102], help="learning seeds of the agent")
    ap.add_argument("--rl", nargs="*", default=[], help="benchmarks/reacher_rl.py results (JSON)")
    ap.add_argument("--from-json", help="rebuild the report from an earlier --json (agent and baselines)")
    ap.add_argument("--json", help="write every result here")
    ap.add_argument("--md", help="write the report as Markdown here")
    a = ap.parse_args(argv)
    if a.from_json:
        res = json.loads(open(a.from_json).read())
        res["rebuilt"] = "python benchmarks/reacher.py " + " ".join(sys.argv[1:] if argv is None else argv)
    else:
        res = {"machine": machine(), "seeds": a.seeds, "command": "python benchmarks/reacher.py " + " ".join(
            sys.argv[1:] if argv is None else argv)}
        res["agent"] = agent_runs(a.seeds)
        res["scripted"] = scripted()
        res["zero"] = score(lambda o: np.zeros(2, np.float32), lambda: None)
        rng = np.random.default_rng(0)
        res["random"] = score(lambda o: rng.uniform(-1, 1, 2).astype(np.float32), lambda: None)
    res["rl"] = [json.loads(open(p).read()) for p in a.rl] or res.get("rl", [])
    if a.json:
        with open(a.json, "w") as f:
            json.dump(res, f, indent=1)
    print_report(report(res), a.md, "Gymnasium's Reacher-v5: a body model learned from babbling, beside RL")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
