"""Speed and memory of learning and reaching, printed with the machine it ran on.

    python benchmarks/bench_core.py [--quick] [--json out.json]

Measures, in one process (compilation excluded, best of several repeats):
- 100,000 learning steps at the paper's defaults (target: <= 0.3 s);
- the large setting, theta_P = 0.2, theta_L = 0.05, 500,000 steps (target: <= 10 s and
  1 GB), its peak memory measured in a child process (VmHWM);
- the 702-trial evaluation per mode at defaults (target: <= 0.2 s per mode);
- `surereach demo` end to end in a child process with an empty Numba cache, so that
  compilation is included (target: < 60 s).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path


def print_report(text: str, md: str | None, title: str) -> None:
    """Print a benchmark's Markdown report and, given a path, write it there under `title`."""
    print(text)
    if md:
        Path(md).write_text(f"# {title}\n\n" + text)


def machine() -> dict:
    info = {"python": platform.python_version(), "platform": platform.platform(),
            "processor": platform.processor() or platform.machine(), "cores": os.cpu_count()}
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    info["cpu"] = line.split(":", 1)[1].strip()
                    break
        with open("/proc/meminfo") as f:
            info["memory_gib"] = round(int(f.readline().split()[1]) / 2**20, 1)
    except OSError:
        pass
    import numba
    import numpy
    info["numpy"], info["numba"] = numpy.__version__, numba.__version__
    return info


def best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t)
    return min(times)


LARGE_CHILD = """
import time, json, surereach as sr
sr.learn(steps=2000, params=sr.LearningParams(theta_p=0.2, theta_l=0.05), progress=False)
t = time.perf_counter()
m = sr.learn(steps=500_000, params=sr.LearningParams(theta_p=0.2, theta_l=0.05), progress=False)
dt = time.perf_counter() - t
# The child's own peak (VmHWM): ru_maxrss would include the parent's memory copied at fork.
hwm = next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM"))
print(json.dumps({"seconds": dt, "peak_rss_mb": hwm / 1024,
                  "posture_nodes": m.posture_net.n_nodes, "hand_nodes": m.location_net.n_nodes}))
"""


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no demo run")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args()
    import surereach as sr

    rep = 2 if args.quick else 5
    res: dict = {"machine": machine()}
    print("machine:", json.dumps(res["machine"]))

    sr.learn(steps=2000, progress=False)  # compile
    res["learn_100k_defaults_s"] = best_of(lambda: sr.learn(steps=100_000, progress=False), rep)
    print(f"learning, 100,000 steps at defaults: {res['learn_100k_defaults_s']:.3f} s "
          f"({100_000 / res['learn_100k_defaults_s']:,.0f} steps/s)")

    out = subprocess.run([sys.executable, "-c", LARGE_CHILD], capture_output=True, text=True, check=True)
    res["large"] = json.loads(out.stdout.strip().splitlines()[-1])
    L = res["large"]
    print(f"learning, 500,000 steps at theta_P 0.2 / theta_L 0.05: {L['seconds']:.2f} s, peak RSS "
          f"{L['peak_rss_mb']:.0f} MB, {L['posture_nodes']} posture / {L['hand_nodes']} hand nodes")

    model = sr.learn(steps=100_000, progress=False)
    res["evaluate_702_s"] = {}
    for mode in sr.MODES:
        sr.evaluate(model, mode)  # compile / warm
        t = best_of(lambda: sr.evaluate(model, mode), rep)
        res["evaluate_702_s"][mode] = t
        print(f"evaluation, 702 trials, {mode}: {t:.3f} s")

    if not args.quick:
        with tempfile.TemporaryDirectory() as d:
            env = dict(os.environ, NUMBA_CACHE_DIR=os.path.join(d, "numba-cache"))
            t = time.perf_counter()
            subprocess.run([sys.executable, "-m", "surereach", "demo", "--quiet", "--out", os.path.join(d, "out")],
                           env=env, check=True, capture_output=True)
            res["demo_cold_s"] = time.perf_counter() - t
        print(f"surereach demo end to end, empty Numba cache (compilation included): {res['demo_cold_s']:.1f} s")

    if args.json:
        with open(args.json, "w") as f:
            json.dump(res, f, indent=2)


if __name__ == "__main__":
    main()
