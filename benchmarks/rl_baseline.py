"""A model-free RL baseline on the same task and budget as the learned body model.

    /tmp/rl-venv/bin/python benchmarks/rl_baseline.py [--algo sac|ppo ...] [--timesteps 100000] [--out rl.json]

(the virtualenv made as benchmarks/requirements-rl.txt says: a CPU build of torch first,
then surereach and stable-baselines3).

The body model learns from 100,000 steps of motor babbling and is then evaluated on the
paper's 702 start-goal trials (`surereach.evaluate(model, "STD")`). Here a standard
model-free agent from stable-baselines3 (SAC and/or PPO, their default hyperparameters
but for --sac-train-freq)
trains on `surereach/PlanarReach-v0` with the same arm (motor noise included) and the
same 100,000-step interaction budget: every episode a random start posture and a random
reachable target, reward minus the hand-target distance, termination within tolerance
0.2, episodes truncated after --train-episode steps. It is then evaluated,
deterministically, on the very same 702 trials (`surereach.start_goal_set(arm, seed)`:
starts, and targets = arm.hand(goal postures)), each run in the environment from its start
with its target for at most --eval-steps steps. Reported for both, as Table 1 does: trials
reached (hand within 0.2 of the target), QoP = hand path length / start-target distance
(mean over successful trials), mean and median steps of successful trials, and the mean
final hand-target distance over all trials. The body model is also run as a Gymnasium
policy (`model.policy(mode="STD")`) through the same environment loop and step limit as
the agents, as a check that the two evaluations agree.

The agent's interaction budget counts every environment step it takes; the body model's
counts every babbling step. Neither sees the evaluation trials while learning.
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


@dataclass
class Config:
    """One run of the baseline (saved beside its results)."""

    algos: list = field(default_factory=lambda: ["sac"])
    """stable-baselines3 algorithms to train, each on its own: "sac", "ppo"."""
    timesteps: int = 100_000
    """Environment steps each agent may take while learning (the body model's babbling budget)."""
    seed: int = 0
    """Seed of the agent, its environment and the body model; also of the 702-trial set."""
    train_episode: int = 100
    """Episode step limit while training (a random start and target every episode)."""
    eval_steps: int = 2000
    """Step limit of one evaluation trial (the body model's: ReachParams.step_cap). Successes
    within --train-episode steps are reported too."""
    tolerance: float = 0.2
    """A trial succeeds when the hand gets this close to the target (ReachParams' default)."""
    sac_train_freq: int = 1
    """SAC takes one gradient step every this many environment steps (SB3's default 1).
    The interaction budget stays the same; a larger value only saves compute."""
    tolerances: list = field(default_factory=lambda: [0.2])
    """Tolerances the trained agents are evaluated at (the first is also the training one)."""
    sets: int = 1
    """Draws of the 702 trials evaluated, trial seeds trial_seed .. trial_seed + sets - 1."""
    trial_seed: int | None = None
    """Seed of the first trial set (default: seed; benchmarks/straight_report.py uses 10 * seed)."""
    threads: int = 1
    """torch threads. One: with two, on this 2-core machine, a small network's update took
    about 20x longer (the threads fight each other and whatever else runs)."""


def save_paths(path, r, starts, targets):
    """The hand paths of one evaluation (float32, flat with offsets), for the comparison figure."""
    lengths = np.array([len(h) for h in r["hands"]])
    np.savez_compressed(path, starts=starts.astype(np.float32), targets=targets.astype(np.float32),
                        hands=np.concatenate(r["hands"]).astype(np.float32),
                        offsets=np.concatenate([[0], np.cumsum(lengths)]), success=r["success"])


def trial_set(arm, seed):
    import surereach as sr
    starts, goal_postures = sr.start_goal_set(arm, seed)
    return starts, arm.hand(goal_postures)


def run_trials(act, arm, starts, targets, cfg: Config, seed: int) -> dict:
    """Run every trial in the environment at once (one batched policy call per step).

    act(obs_batch) -> action_batch. Returns per-trial success, steps, path, straight, final."""
    from surereach.env import ReachEnv
    n = len(starts)
    envs = [ReachEnv(arm, tolerance=cfg.tolerance, max_steps=cfg.eval_steps) for _ in range(n)]
    obs = np.empty((n, envs[0].observation_space.shape[0]), np.float32)
    hand = np.empty((n, arm.dim))
    for i, env in enumerate(envs):
        obs[i], _ = env.reset(seed=seed + i, options={"start": starts[i], "target": targets[i]})
        hand[i] = arm.hand(starts[i])
    straight = np.linalg.norm(hand - targets, axis=1)
    path = np.zeros(n)
    steps = np.zeros(n, np.int64)
    success = np.zeros(n, bool)
    final = straight.copy()
    hands = [[h.copy()] for h in hand]
    live = np.ones(n, bool)
    while live.any():
        idx = np.flatnonzero(live)
        actions = np.asarray(act(obs[idx]))
        for k, i in enumerate(idx):
            o, _, terminated, truncated, info = envs[i].step(actions[k])
            h = arm.hand(envs[i].posture)
            path[i] += np.linalg.norm(h - hand[i])
            hand[i] = h
            hands[i].append(h)
            obs[i] = o
            steps[i] += 1
            final[i] = info["distance"]
            if terminated or truncated:
                live[i] = False
                success[i] = info["is_success"]
    return {"success": success, "steps": steps, "path": path, "straight": straight, "final": final,
            "hands": [np.array(h) for h in hands]}


def run_policy_trials(policy, arm, starts, targets, cfg: Config, seed: int) -> dict:
    """The body model's controller as a Gymnasium policy (model.policy) on the same trials,
    in the same environment, one trial at a time; a trial also ends when the controller
    gives up (policy.status: stuck or dead end)."""
    from surereach.env import ReachEnv
    n = len(starts)
    env = ReachEnv(arm, tolerance=cfg.tolerance, max_steps=cfg.eval_steps)
    out = {"success": np.zeros(n, bool), "steps": np.zeros(n, np.int64), "path": np.zeros(n),
           "straight": np.linalg.norm(arm.hand(starts) - targets, axis=1), "final": np.zeros(n)}
    for i in range(n):
        obs, info = env.reset(seed=seed + i, options={"start": starts[i], "target": targets[i]})
        policy.reset()
        hand = arm.hand(starts[i])
        while True:
            obs, _, terminated, truncated, info = env.step(policy(obs))
            h = arm.hand(env.posture)
            out["path"][i] += np.linalg.norm(h - hand)
            hand = h
            out["steps"][i] += 1
            if terminated or truncated or policy.status is not None:
                break
        out["success"][i] = info["is_success"]
        out["final"][i] = info["distance"]
    return out


def summarise(r: dict, within: int) -> dict:
    ok = r["success"]
    qop = r["path"][ok] / r["straight"][ok]
    return {"reached": int(ok.sum()), "of": int(len(ok)), f"reached_within_{within}": int((ok & (r["steps"] <= within)).sum()),
            "qop": float(qop.mean()) if ok.any() else float("nan"),
            "mean_steps": float(r["steps"][ok].mean()) if ok.any() else float("nan"),
            "median_steps": float(np.median(r["steps"][ok])) if ok.any() else float("nan"),
            "mean_final_distance": float(r["final"].mean())}


def train(algo: str, cfg: Config, arm):
    import gymnasium as gym
    import torch
    from stable_baselines3 import PPO, SAC
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor

    import surereach.env  # noqa: F401  registers surereach/Reach-v0

    torch.set_num_threads(cfg.threads)
    env = Monitor(gym.make("surereach/Reach-v0", arm=arm, tolerance=cfg.tolerance,
                           max_steps=cfg.train_episode))
    cls = {"sac": SAC, "ppo": PPO}[algo]
    kwargs = {"train_freq": cfg.sac_train_freq, "gradient_steps": 1} if algo == "sac" else {}
    agent = cls("MlpPolicy", env, seed=cfg.seed, verbose=0, device="cpu", **kwargs)
    t0 = time.perf_counter()

    class Progress(BaseCallback):
        def _on_step(self) -> bool:
            if self.num_timesteps % 10_000 == 0:
                print(f"  {algo}: {self.num_timesteps:,} steps, {time.perf_counter() - t0:.0f} s", flush=True)
            return True

    agent.learn(total_timesteps=cfg.timesteps, callback=Progress())
    seconds = time.perf_counter() - t0
    episodes = env.get_episode_rewards()
    lengths = env.get_episode_lengths()
    return agent, {"train_seconds": seconds, "train_episodes": len(episodes),
                   "train_env_steps": int(np.sum(lengths)),
                   "last_100_episode_mean_length": float(np.mean(lengths[-100:])) if lengths else float("nan")}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", action="append", choices=("sac", "ppo", "none"),
                    help="repeatable (default sac); none: only the body model")
    ap.add_argument("--timesteps", type=int, default=Config.timesteps)
    ap.add_argument("--seed", type=int, default=Config.seed)
    ap.add_argument("--train-episode", type=int, default=Config.train_episode)
    ap.add_argument("--eval-steps", type=int, default=Config.eval_steps)
    ap.add_argument("--sac-train-freq", type=int, default=Config.sac_train_freq,
                    help="SAC: one gradient step every N environment steps (default 1, SB3's)")
    ap.add_argument("--tolerances", type=float, nargs="+", default=[0.2],
                    help="evaluate at each (the first also trains; default 0.2)")
    ap.add_argument("--sets", type=int, default=1, help="trial sets evaluated (default 1)")
    ap.add_argument("--trial-seed", type=int, default=None,
                    help="seed of the first trial set (default: --seed)")
    ap.add_argument("--save", metavar="DIR", help="save each trained agent (SB3 .zip) into DIR")
    ap.add_argument("--paths", metavar="DIR", help="save each agent's hand paths on the first trial "
                    "set at the first tolerance (.npz) into DIR")
    ap.add_argument("--out", default=None, help="write the results as JSON here")
    ap.add_argument("--no-policy", action="store_true", help="skip the body model run as a policy in the environment")
    ap.add_argument("--arm", default="planar", help="planar (default), pusher or an MJCF/URDF file "
                    "(surereach.arms.named_arm); learning and reaching parameters are for_arm's")
    a = ap.parse_args(argv)
    cfg = Config(algos=[x for x in (a.algo or ["sac"]) if x != "none"], timesteps=a.timesteps, seed=a.seed, train_episode=a.train_episode,
                 eval_steps=a.eval_steps, sac_train_freq=a.sac_train_freq,
                 tolerances=a.tolerances, sets=a.sets, trial_seed=a.trial_seed, tolerance=a.tolerances[0])

    import surereach as sr
    from bench_core import machine
    from surereach.params import ReachParams

    arm = sr.arms.named_arm(a.arm)
    trial_seed = cfg.seed if cfg.trial_seed is None else cfg.trial_seed
    starts, targets = trial_set(arm, trial_seed)
    results = {"config": asdict(cfg), "machine": machine()}

    t0 = time.perf_counter()
    model = sr.learn(arm, steps=cfg.timesteps, params=sr.LearningParams.for_arm(arm), seed=cfg.seed, progress=False)
    learn_s = time.perf_counter() - t0
    ev = sr.evaluate(model, "STD", seed=trial_seed, params=ReachParams.for_arm(arm, tolerance=cfg.tolerance))
    results["body_model"] = {"reached": ev["reached"], "of": 702, "qop": ev["qop"], "mean_steps": ev["mean_steps"],
                             "median_steps": ev["median_steps"], "mean_final_distance": ev["mean_final_distance"],
                             "learn_seconds": learn_s,
                             "posture_nodes": model.posture_net.n_nodes,
                             "hand_location_nodes": model.location_net.n_nodes}
    print(f"body model (STD, {cfg.timesteps:,} babbling steps, {learn_s:.1f} s): {ev['reached']:.0f}/702 reached, "
          f"QoP {ev['qop']:.2f}, mean steps {ev['mean_steps']:.1f}", flush=True)

    if not a.no_policy:
        t0 = time.perf_counter()
        s = summarise(run_policy_trials(model.policy(mode="STD"), arm, starts, targets, cfg, trial_seed),
                      cfg.train_episode)
        s["eval_seconds"] = time.perf_counter() - t0
        results["body_model_policy"] = s
        print(f"body model as a policy in the environment (STD, at most {cfg.eval_steps} steps): "
              f"{s['reached']}/702 reached, QoP {s['qop']:.2f}, mean steps {s['mean_steps']:.1f}; "
              f"{s[f'reached_within_{cfg.train_episode}']} within {cfg.train_episode} steps", flush=True)

    for algo in cfg.algos:
        import torch
        agent, info = train(algo, cfg, arm)
        if a.save:
            agent.save(Path(a.save) / f"{algo}_{cfg.timesteps}_seed{cfg.seed}.zip")
        results[algo] = dict(info)
        for tol in cfg.tolerances:
            runs = []
            t0 = time.perf_counter()
            for k in range(cfg.sets):
                st, tg = trial_set(arm, trial_seed + k)
                with torch.no_grad():
                    r = run_trials(lambda o: agent.predict(o, deterministic=True)[0], arm, st, tg,
                                   replace(cfg, tolerance=tol), trial_seed + k)
                if a.paths and k == 0 and tol == cfg.tolerances[0]:
                    save_paths(Path(a.paths) / f"{algo}_{cfg.timesteps}_seed{cfg.seed}_paths.npz", r, st, tg)
                runs.append(summarise(r, cfg.train_episode))
            s = {key: float(np.mean([x[key] for x in runs])) for key in runs[0]}
            s["per_set_reached"] = [x["reached"] for x in runs]
            s["eval_seconds"] = time.perf_counter() - t0
            if tol == cfg.tolerances[0]:   # the training tolerance's numbers also at the top level
                results[algo].update(s)
            results[algo].setdefault("by_tolerance", {})[str(tol)] = s
            print(f"{algo.upper()} ({cfg.timesteps:,} env steps, {info['train_seconds']:.0f} s, "
                  f"{info['train_episodes']} episodes), tolerance {tol}: {s['reached']:.1f}/702 reached, "
                  f"QoP {s['qop']:.3f}, mean steps {s['mean_steps']:.1f}, mean final distance "
                  f"{s['mean_final_distance']:.3f}; {s[f'reached_within_{cfg.train_episode}']:.1f} within "
                  f"{cfg.train_episode} steps", flush=True)
        if a.out:  # nothing lost if a later agent fails
            Path(a.out).write_text(json.dumps(results, indent=2))

    if a.out:
        Path(a.out).write_text(json.dumps(results, indent=2))
        print(f"wrote {a.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
