"""How often following an edge lands on the intended neighbour (STD, NNEM, motor="node").

    python benchmarks/edge_landing.py

Drives model.policy step by step on a third of the 702 trials (seed 0 model, 100,000
steps) and counts, each time an edge execution ends, whether the new current node is
the neighbour the controller aimed at. It reads the graph controller's state through
the policy's public `setup` (surereach.controllers.graph.Slot names its entries).
"""

import numpy as np

import surereach as sr
from surereach.controllers.graph import Slot

m = sr.learn(steps=100_000, progress=False)
arm = m.arm
rng = np.random.default_rng(0)
starts, gp = sr.start_goal_set(arm, 0)
goals = arm.hand(gp)
med = int(np.median(m.posture_net.edge_counts))
for mode, kw in (("STD", {}), ("NNEM", {}), ("STD", {"motor": "node"})):
    ended = landed = 0
    pol = m.policy(mode, sr.ReachParams(**kw))
    slots = pol.setup.state.slots
    for i in range(0, 702, 3):
        pol.reset()
        q = starts[i].copy()
        for k in range(2000):
            if np.linalg.norm(arm.hand(q) - goals[i]) <= 0.2:
                break
            aimed, following = slots[Slot.BEST], slots[Slot.IN_EDGE] == 1 and k > 0
            a = pol(np.concatenate([q, arm.hand(q), goals[i]]))
            # the edge followed before this call ended in it: a new edge started (its step
            # count is back at 0) or the movement ended
            if following and (slots[Slot.EDGE_STEPS] == 0 or pol.status is not None):
                ended += 1
                landed += int(slots[Slot.CUR] == aimed)
            if pol.status is not None:
                break
            q = arm.step(q, a.astype(float) * arm.max_step, rng)
    print(mode, kw, "edge executions", ended, "landed on the intended neighbour", round(landed / ended, 3))
print("median traversals per edge", med)
