"""Learn a body model from scratch by motor babbling, then reach for a target with it.

    python examples/learn_and_reach.py [OUT_DIR]

Writes reach.png (the movement), manifold.png (the target's goal manifold as ghost arms)
and reach.gif (the movement as an animation) into OUT_DIR (default: the current directory).
"""

import sys
from pathlib import Path

import surereach as sr
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
from surereach.plots import animate_trajectory, plot_goal_manifold, plot_trajectory

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)

model = sr.learn(steps=100_000, seed=0)                       # about a second
print(model)                                                  # ~2,000 posture and ~390 hand location nodes

start, target = FIG3_START, FIG3_TARGET
traj = model.reach(start, target, mode="STD")
print(f"reached: {traj.success} ({traj.reason}) in {traj.steps} steps, QoP {traj.qop:.2f}, "
      f"final hand {traj.hands[-1].round(3).tolist()}")

result = sr.evaluate(model, mode="STD")                       # the paper's 702 start-goal trials
print(f"702 trials: {result['reached']:.0f} reached, QoP {result['qop']:.2f}, "
      f"mean steps {result['mean_steps']:.1f}")

print("wrote", plot_trajectory(model, traj, out / "reach.png"))
print("wrote", plot_goal_manifold(model, target, out / "manifold.png"))
print("wrote", animate_trajectory(model, traj, out / "reach.gif"))
