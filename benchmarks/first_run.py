"""What a newcomer waits for: the README's two set-up commands, each from a fresh clone.

    python benchmarks/first_run.py [--rev REV] [--suite quiet loaded] [--no-pip-cache]
                                   [--md benchmarks/first_run.md] [--json out.json]

Runs, in a temporary directory, exactly the commands README.md gives (read from it, split
at their ``&&`` so each part is timed on its own):
- the first one (venv, ``pip install .``, ``surereach demo``) in a fresh clone of REV, so
  the demo starts with an empty Numba cache (target: demo <= 45 s on the project's 2-core
  machine), then the demo once more, from the cache;
- the second one (venv, ``pip install -e ".[test]"``, the test suite), the one CI runs, in
  another fresh clone: on a quiet machine and ("loaded") with one core kept busy by a
  spinning process for the whole suite (target: <= 8 min loaded).

Each part's wall time and the CPU time (user + system) of everything it started are
reported. The speed of these machines drifts from day to day (up to 2x between days), so a
fixed pure-Python loop is timed at the start and the end: two reports are comparable in
CPU seconds relative to that loop, not in seconds. ``--no-pip-cache`` downloads every
package as a fresh machine does (pip's cache otherwise makes installing faster).
"""

from __future__ import annotations

import argparse
import json
import os
import re
import resource
import subprocess
import sys
import tempfile
import time
from datetime import datetime, timezone
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_core import machine, print_report  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CI_MARKER = "<!-- ci:test-command -->"


def readme_commands(readme: str) -> tuple[str, str]:
    """The README's demo command (the first bash block running ``surereach demo``) and its
    test command (the block after the CI marker, as ``.ci/run`` reads it)."""
    blocks = [(m.start(), m.group(1).strip()) for m in re.finditer(r"```bash\n(.*?)```", readme, re.S)]
    demo = next((b for _, b in blocks if "surereach demo" in b), None)
    at = readme.find(CI_MARKER)
    test = next((b for start, b in blocks if start > at), None) if at >= 0 else None
    if demo is None or test is None:
        raise SystemExit("README.md: no demo command or no test command after " + CI_MARKER)
    return demo, test


def cpu_of_children() -> float:
    ru = resource.getrusage(resource.RUSAGE_CHILDREN)
    return ru.ru_utime + ru.ru_stime


def timed(cmd: str, cwd: Path, env: dict, log: Path) -> dict:
    """Run one shell command to its end: its wall time, its CPU time and, for a test run, pytest's summary."""
    start = log.stat().st_size if log.exists() else 0
    cpu, t = cpu_of_children(), time.perf_counter()
    with open(log, "a") as f:
        f.write(f"$ {cmd}\n")
        f.flush()
        rc = subprocess.run(["bash", "-euo", "pipefail", "-c", cmd], cwd=cwd, env=env, stdout=f,
                            stderr=subprocess.STDOUT).returncode
    out = {"command": cmd, "wall_s": round(time.perf_counter() - t, 1), "cpu_s": round(cpu_of_children() - cpu, 1)}
    with open(log) as f:
        f.seek(start)
        tail = f.read().splitlines()[-3:]           # of this command's output only
    if rc:
        raise SystemExit(f"{cmd!r} failed (exit {rc}); the end of its output:\n" + "\n".join(tail))
    summary = re.search(r"\d+ passed.* in [\d.]+s", "\n".join(tail))
    if summary:
        out["pytest"] = summary.group(0)
    return out


def reference_loop() -> float:
    """Seconds of a fixed pure-Python loop, best of three: the machine's speed on the day."""
    best = float("inf")
    for _ in range(3):
        t = time.perf_counter()
        s = 0
        for i in range(5_000_000):
            s += i * i
        best = min(best, time.perf_counter() - t)
    return round(best, 3)


def clone(rev: str, into: Path) -> str:
    subprocess.run(["git", "clone", "-q", str(ROOT), str(into)], check=True)
    subprocess.run(["git", "checkout", "-q", rev], cwd=into, check=True)
    return subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=into, check=True, capture_output=True,
                          text=True).stdout.strip()


def fresh_env(no_pip_cache: bool) -> dict:
    # A caller's own Numba cache or venv would make the first run not a first run
    env = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "VIRTUAL_ENV", "PYTHONPATH")}
    if no_pip_cache:
        env["PIP_NO_CACHE_DIR"] = "1"
    return env


def spinner() -> subprocess.Popen:
    """A process that keeps one core busy until killed."""
    return subprocess.Popen([sys.executable, "-c", "while True: pass"])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--rev", default="HEAD", help="the commit to clone (default HEAD)")
    ap.add_argument("--suite", nargs="*", choices=["quiet", "loaded"], default=["quiet", "loaded"],
                    help="how to run the test command (none: skip it)")
    ap.add_argument("--no-pip-cache", action="store_true", help="install as a fresh machine does, downloading all")
    ap.add_argument("--md", help="write the Markdown report here")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args()

    res: dict = {"machine": machine(), "date": datetime.now(timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
                 "pip_cache": not args.no_pip_cache, "reference_loop_s": [reference_loop()]}
    env = fresh_env(args.no_pip_cache)
    with tempfile.TemporaryDirectory(prefix="surereach-first-run-") as tmp:
        tmp = Path(tmp)
        log = tmp / "log.txt"
        try:
            res["commit"] = clone(args.rev, tmp / "demo")
            demo, test = readme_commands((tmp / "demo" / "README.md").read_text())
            res["demo"] = [timed(part, tmp / "demo", env, log) for part in demo.split(" && ")]
            res["demo"].append(timed(demo.split(" && ")[-1], tmp / "demo", env, log))       # from the cache
            for how in args.suite:
                clone(args.rev, tmp / how)
                parts = test.split(" && ")
                steps = [timed(part, tmp / how, env, log) for part in parts[:-1]]
                hog = spinner() if how == "loaded" else None
                try:
                    steps.append(timed(parts[-1], tmp / how, env, log))
                finally:
                    if hog is not None:
                        hog.kill()
                        hog.wait()
                res[f"suite_{how}"] = steps
        except BaseException:
            keep = Path(tempfile.gettempdir()) / "surereach-first-run.log"
            if log.exists():
                keep.write_text(log.read_text())
                print(f"the commands' output is in {keep}", file=sys.stderr)
            raise
    res["reference_loop_s"].append(reference_loop())

    m = res["machine"]
    rows = ["| step | command | wall (s) | CPU, user + system (s) |", "|---|---|---|---|"]
    names = ["venv", "install", "demo, empty Numba cache", "demo again, from the cache"]
    for name, step in zip(names, res["demo"]):
        rows.append(f"| {name} | `{step['command']}` | {step['wall_s']} | {step['cpu_s']} |")
    for how in args.suite:
        for name, step in zip(["venv", "install with the test extras", f"test suite, {how}"], res[f"suite_{how}"]):
            extra = f" ({step['pytest']})" if "pytest" in step else ""
            rows.append(f"| {name} | `{step['command']}` | {step['wall_s']}{extra} | {step['cpu_s']} |")
    text = (f"`python benchmarks/first_run.py{' --no-pip-cache' if args.no_pip_cache else ''}` at commit "
            f"{res['commit']}, {res['date']}, {m.get('cpu', m['processor'])}, {m['cores']} cores, "
            f"Python {m['python']}; pip's cache {'used' if res['pip_cache'] else 'off (every package downloaded)'}"
            + ('; "loaded": one core kept busy by a spinning process during the suite'
               if "loaded" in args.suite else "")
            + ".\n\n" + "\n".join(rows) +
            f"\n\nThe fixed pure-Python loop (machine speed): {res['reference_loop_s'][0]} s before, "
            f"{res['reference_loop_s'][1]} s after.\n")
    print_report(text, args.md, "first_run.py")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == "__main__":
    main()
