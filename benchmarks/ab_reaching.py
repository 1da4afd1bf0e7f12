"""702-trial evaluation times of one model file in 2 threads, per mode (best of 5 in this
process, compilation excluded), with reach counts and total steps: run it alternately
against two source trees to compare them on the same model and the same machine state:

    for tree in OLD NEW OLD NEW; do PYTHONPATH=$tree/src python benchmarks/ab_reaching.py m7.npz; done
"""
import json, sys, time
import surereach as sr
m = sr.BodyModel.load(sys.argv[1])
S, GP = sr.evaluation.start_goal_set(m.arm, seed=0); G = m.arm.hand(GP)
out = {}
for mode in ["STD", "1ACT", "ALLACT", "NNEM", "straight"]:
    p = sr.ReachParams(controller="straight", tolerance=0.1) if mode == "straight" else None
    md = "STD" if mode == "straight" else mode
    r = sr.control.run_batch(m, S, G, "location", md, params=p, threads=2)
    ts = []
    for k in range(5):
        t = time.perf_counter(); r = sr.control.run_batch(m, S, G, "location", md, params=p, threads=2); ts.append(time.perf_counter() - t)
    out[mode] = [min(ts), int((r["reason"] == 0).sum()), int(r["steps"].sum())]
print(json.dumps(out))
