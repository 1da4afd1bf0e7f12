"""Compile the straight controller's loops into Numba's disk cache in a process of their own.

`surereach demo` starts this (``python -m surereach._warm``) beside itself: on a first run
the straight controller's loops, the longest compile of the demo (about 40 s on one core),
then compile on the second core while the demo learns and evaluates with the graph
controller, and the demo loads them from the cache when it gets to them. The model it
compiles with is a tiny one shipped with the package (``data/warm.npz``), whose arrays have
the types of every learned model of the default arm, so the compiled code is the code the
demo runs. On a later run everything loads from the cache in a second or two.
"""

from __future__ import annotations

from importlib import resources


def model():
    """The tiny shipped model (300 babbling steps of the default arm, seed 0)."""
    from .body import BodyModel
    with resources.as_file(resources.files("surereach") / "data" / "warm.npz") as path:
        return BodyModel.load(path)


def compile_straight() -> None:
    """Run what the demo runs with the straight controller, on the tiny model."""
    from .evaluation import FIG3_OBSTACLES, FIG3_START, FIG3_TARGET, evaluate
    from .params import ReachParams
    m = model()
    params = ReachParams(controller="straight")
    evaluate(m, "STD", seed=0, params=params)
    m.reach(FIG3_START, FIG3_TARGET, obstacles=FIG3_OBSTACLES, params=params)


def beside():
    """Start `compile_straight` in a second process (its output discarded); None if it
    cannot start. Wait for it before the first use of the straight controller."""
    import os
    import subprocess
    import sys
    # LLVM's -O1 compiles these loops in a sixth less time than Numba's default -O3 and runs
    # them as fast (measured: 3 and 7 joints, graph and straight controllers); the numbers are
    # the same bits, as no fast-math is ever enabled
    env = {**os.environ, "NUMBA_OPT": os.environ.get("NUMBA_OPT", "1")}
    try:
        return subprocess.Popen([sys.executable, "-m", "surereach._warm"], stdout=subprocess.DEVNULL,
                                stderr=subprocess.DEVNULL, env=env)
    except OSError:
        return None


def joined(proc, timeout: float = 600.0) -> None:
    """Wait for a process `beside` started (a failed or slow one only costs the compile here)."""
    if proc is None:
        return
    try:
        proc.wait(timeout=timeout)
    except Exception:
        proc.kill()


if __name__ == "__main__":
    compile_straight()
