"""SAC and TD3 (stable-baselines3) on Gymnasium's unmodified Reacher-v5, scored at checkpoints.

    /tmp/rl-venv/bin/python benchmarks/reacher_rl.py --algo sac --seed 0 --out benchmarks/reacher/sac_seed0.json

(the virtualenv benchmarks/requirements-rl.txt describes). One agent trains for the largest
checkpoint (default 300,000 environment steps); at each checkpoint (default 20,000, 100,000,
300,000) its deterministic policy is scored on the evaluation episodes: Reacher-v5 reset with
seeds --eval-seed .. --eval-seed + --episodes - 1 (benchmarks/reacher.py scores every other
controller on the same episodes), the return (the environment's own reward summed over its 50
steps) and the final fingertip-target distance. SB3's learning rates are constant, so the
checkpoint at N steps is the agent trained for N steps. The JSON is rewritten after every
checkpoint: a stopped run keeps what it measured.

Hyperparameters are SB3's defaults; TD3 adds Gaussian exploration noise of sd 0.1 (SB3's TD3
has none by default; 0.1 is the TD3 paper's and RL Zoo's setting for the MuJoCo tasks).
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

ENV_ID = "Reacher-v5"


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--algo", choices=("sac", "td3"), required=True)
    ap.add_argument("--seed", type=int, default=0, help="seed of the agent and its training environment")
    ap.add_argument("--checkpoints", type=int, nargs="+", default=[20_000, 100_000, 300_000])
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--eval-seed", type=int, default=10_000, help="seed of the first evaluation episode")
    ap.add_argument("--threads", type=int, default=1, help="torch threads (default 1)")
    ap.add_argument("--out", required=True, help="JSON written after every checkpoint")
    a = ap.parse_args(argv)

    import gymnasium as gym
    import torch
    from stable_baselines3 import SAC, TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    from bench_core import machine
    from reacher import score        # the same episodes and scoring as every other controller

    torch.set_num_threads(a.threads)
    env = gym.make(ENV_ID)
    env.reset(seed=a.seed)
    if a.algo == "sac":
        agent = SAC("MlpPolicy", env, seed=a.seed, verbose=0, device="cpu")
    else:
        agent = TD3("MlpPolicy", env, seed=a.seed, verbose=0, device="cpu",
                    action_noise=NormalActionNoise(np.zeros(2), 0.1 * np.ones(2)))
    checkpoints = sorted(set(a.checkpoints))
    out = {"algo": a.algo, "env": ENV_ID, "seed": a.seed, "episodes": a.episodes, "eval_seed": a.eval_seed,
           "machine": machine(), "checkpoints": []}
    t0 = time.perf_counter()
    train_s = [0.0]

    def act(obs):
        return agent.predict(obs, deterministic=True)[0]

    class Checkpoint(BaseCallback):
        def _on_step(self) -> bool:
            n = self.num_timesteps
            if n % 10_000 == 0:
                print(f"{a.algo}: {n:,} steps, {time.perf_counter() - t0:.0f} s", flush=True)
            if n in checkpoints:
                train_s[0] = time.perf_counter() - t0 - sum(c["eval_seconds"] for c in out["checkpoints"])
                t1 = time.perf_counter()
                s = score(act, lambda: None, a.episodes, a.eval_seed)
                s.update(steps=n, train_seconds=train_s[0], eval_seconds=time.perf_counter() - t1)
                out["checkpoints"].append(s)
                Path(a.out).parent.mkdir(parents=True, exist_ok=True)
                tmp = Path(a.out).with_suffix(".tmp")
                tmp.write_text(json.dumps(out, indent=1))
                tmp.replace(a.out)
                print(f"{a.algo} at {n:,} steps: return {s['return_mean']:.2f} ± {s['return_sd']:.2f}, "
                      f"final distance {s['final_distance_mean']:.4f}", flush=True)
            return True

    agent.learn(total_timesteps=checkpoints[-1], callback=Checkpoint())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
