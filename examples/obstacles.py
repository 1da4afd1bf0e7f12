"""Reach the same target with and without two square obstacles (cf. the paper's Fig. 3).

    python examples/obstacles.py [OUT_DIR]

Obstacles inhibit the location nodes near them and the postures the mapping links to
those (and the postures whose predicted arm passes near them); the simulator refuses any
movement that would make the arm touch one. Writes obstacles.png and
obstacles_activity.png into OUT_DIR (default: the current directory).
"""

import sys
from pathlib import Path

import surereach as sr
from surereach.evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET
from surereach.plots import plot_activity, plot_trajectories

out = Path(sys.argv[1] if len(sys.argv) > 1 else ".")
out.mkdir(parents=True, exist_ok=True)

model = sr.learn(steps=100_000, seed=0, progress=False)
start, target = FIG3_START, FIG3_TARGET
obstacles = [sr.Obstacle.square(-0.425, -0.414, 0.3), sr.Obstacle.square(-0.395, -0.705, 0.3)]

free = model.reach(start, target)
blocked = model.reach(start, target, obstacles=obstacles)
for name, t in (("without obstacles", free), ("with two obstacles", blocked)):
    print(f"{name}: {t.reason} after {t.steps} steps, QoP {t.qop:.2f}")
assert not any(model.arm.collides(q, obstacles) for q in blocked.postures)   # never touched

# The 702 trials with the obstacles in place (start and goal postures touching one are redrawn).
r = sr.evaluate(model, "STD", obstacles=obstacles)
print(f"702 trials with obstacles: {r['reached']:.0f} reached, {r['reasons']['collision']:.0f} refused "
      f"movements (collisions), QoP {r['qop']:.2f}")

print("wrote", plot_trajectories(model, [free, blocked], ["(a) without obstacles", "(b) with two obstacles"],
                                 out / "obstacles.png", suptitle="Reaching the same target"))
print("wrote", plot_activity(model, target, out / "obstacles_activity.png", obstacles=obstacles, start=start))
