"""A bounded load test of `surereach explore` on loopback, and the page's screenshots.

Starts the explorer's server on a free port with a learned model (default: 100,000 steps
of the default arm, seed 0), then
1. `--clients` concurrent clients (threads, one HTTP connection per request) each issue
   702-trial reach batches (the evaluation's start-goal set, a different seed each time)
   for `--seconds`; every answer must be 200, and the latency of each is recorded;
2. `--malformed` malformed requests (bad JSON, NaN, wrong lengths, a target outside the
   workspace, a huge step cap, an unknown mode, ...), each must get a 4xx, and the server
   must answer a good request afterwards;
3. with `--screenshots DIR`: the page in headless Chromium, after a target click, an
   obstacle and a reach, saved as DIR/explore.png.

    python benchmarks/explore_load.py --md benchmarks/explore_load.md --screenshots docs/screenshots
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import sys
import threading
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), "..", "tests"))

import surereach as sr  # noqa: E402
from surereach.evaluation import start_goal_set  # noqa: E402

MALFORMED = [
    b"{not json", b'{"start": [NaN, 0, 0], "target": [0.4, 1.2]}', b"[1, 2]", b"",
    json.dumps({"start": [0.3, 0.5], "target": [0.4, 1.2]}).encode(),
    json.dumps({"start": [0.3, 0.5, 0.5], "target": [40.0, 1.0]}).encode(),
    json.dumps({"start": [0.3, 0.5, 0.5], "target": [0.4, 1.2], "params": {"step_cap": 10 ** 8}}).encode(),
    json.dumps({"start": [0.3, 0.5, 0.5], "target": [0.4, 1.2], "mode": "BEST"}).encode(),
    json.dumps({"start": [0.3, 0.5, 0.5], "target": [0.4, 1.2], "params": {"tau": "high"}}).encode(),
    json.dumps({"start": [0.3, 0.5, 0.5], "target": [0.4, 1.2], "obstacles": "box"}).encode(),
    json.dumps({"starts": [[0, 0, 0]] * 3000, "targets": [[0.4, 1.2]] * 3000}).encode(),
]


def call(server, path, raw: bytes):
    """Status and answer of a POST, carrying the server's token as the page does."""
    req = urllib.request.Request(server.url + path, data=raw, headers={"Content-Type": "application/json",
                                                                      "Authorization": f"token {server.token}"})
    try:
        with urllib.request.urlopen(req, timeout=120) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as e:
        return e.code, json.loads(e.read())


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--model", help="model file (default: learn 100,000 steps, seed 0)")
    ap.add_argument("--clients", type=int, default=20)
    ap.add_argument("--seconds", type=float, default=30.0)
    ap.add_argument("--malformed", type=int, default=33)
    ap.add_argument("--md", help="write the report here")
    ap.add_argument("--screenshots", help="directory for the page's screenshot")
    args = ap.parse_args(argv)

    from test_explore import Server, _canvas_xy, chromium_path
    from surereach.explore import Explorer
    model = sr.BodyModel.load(args.model) if args.model else sr.learn(steps=100_000, seed=0, progress=False)
    server = Server(Explorer(model))
    starts, goals = start_goal_set(model.arm, seed=0)
    batch = {"starts": starts.tolist(), "targets": model.arm.hand(goals).tolist(), "mode": "STD"}
    call(server, "/api/reach_batch", json.dumps(batch).encode())          # compiled, planning graph built

    latencies, failures, lock = [], [], threading.Lock()
    stop_at = time.perf_counter() + args.seconds

    def client(k):
        n = 0
        while time.perf_counter() < stop_at:
            body = json.dumps({**batch, "seed": 1000 * k + n}).encode()
            t = time.perf_counter()
            status, r = call(server, "/api/reach_batch", body)
            dt = time.perf_counter() - t
            with lock:
                latencies.append(dt)
                if status != 200 or r.get("trials") != 702:
                    failures.append((status, r.get("error")))
            n += 1

    t0 = time.perf_counter()
    with ThreadPoolExecutor(args.clients) as pool:
        list(pool.map(client, range(args.clients)))
    wall = time.perf_counter() - t0

    bad = [MALFORMED[k % len(MALFORMED)] for k in range(args.malformed)]
    answers = [call(server, "/api/reach", raw) if b"starts" not in raw else call(server, "/api/reach_batch", raw)
               for raw in bad]
    fours = sum(400 <= s < 500 for s, _ in answers)
    after = call(server, "/api/reach", json.dumps({"start": [0.3, 0.5, 0.5], "target": [0.4, 1.2]}).encode())[0]

    shot = paint = None
    if args.screenshots:
        shot = screenshot(server, model, args.screenshots, chromium_path, _canvas_xy)
    server.close()
    if args.screenshots:
        paint = first_paint(model, Server, chromium_path)

    lines = [
        "# `surereach explore` under load",
        "",
        f"{cpu_name()}, {os.cpu_count()} cores; "
        f"`python benchmarks/explore_load.py {' '.join(argv if argv is not None else sys.argv[1:])}`",
        "",
        f"Model: {model.steps:,} learning steps, {model.posture_net.n_nodes:,} posture nodes. Each request: "
        "`POST /api/reach_batch` with the 702 start-goal trials of the evaluation (mode STD, a new noise seed each).",
        "",
        "| concurrent clients | seconds | requests | failed | median latency, s | 90th percentile, s | batches per second |",
        "|---|---|---|---|---|---|---|",
        f"| {args.clients} | {wall:.1f} | {len(latencies)} | {len(failures)} | {statistics.median(latencies):.3f} | "
        f"{np.percentile(latencies, 90):.3f} | {len(latencies) / wall:.1f} |",
        "",
        f"Malformed requests: {len(bad)} sent, {fours} answered 4xx; a good request afterwards: {after}.",
    ]
    if shot:
        lines += ["", f"Screenshot: `{shot}`."]
    if paint:
        lines += ["", f"A server started from the saved model file (loading it included) to the page's first paint "
                      f"with the networks in headless Chromium (already running): {paint[0]:.2f} s; a reach's answer "
                      f"and the start of its animation {paint[1] * 1000:.0f} ms after pressing Reach."]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.md:
        with open(args.md, "w") as f:
            f.write(text)
    return 0 if not failures and fours == len(bad) and after == 200 else 1


def cpu_name() -> str:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def first_paint(model, Server, chromium_path):
    """Seconds from starting a server on a saved model to the first paint, and from
    pressing Reach to the animation's start (as the page measures it)."""
    import tempfile
    from playwright.sync_api import sync_playwright
    from surereach.explore import Explorer
    with tempfile.TemporaryDirectory() as d, sync_playwright() as p:
        path = model.save(os.path.join(d, "m.npz"))
        b = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        page = b.new_page()
        t0 = time.perf_counter()
        server = Server(Explorer(sr.BodyModel.load(path)))
        page.goto(server.page_url)
        page.wait_for_function("document.body.dataset.firstPaintMs !== undefined", timeout=30_000)
        paint = time.perf_counter() - t0
        box = page.locator("#workspace").bounding_box()
        page.mouse.click(box["x"] + box["width"] * 0.4, box["y"] + box["height"] * 0.3)
        page.wait_for_function("view.plan !== null", timeout=30_000)
        page.click("#reach")
        page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
        latency = float(page.evaluate("document.body.dataset.reachLatencyMs")) / 1000
        b.close()
        server.close()
    return paint, latency


def screenshot(server, model, directory, chromium_path, canvas_xy) -> str:
    from playwright.sync_api import sync_playwright
    os.makedirs(directory, exist_ok=True)
    path = os.path.join(directory, "explore.png")
    with sync_playwright() as p:
        b = p.chromium.launch(executable_path=chromium_path(), args=["--no-sandbox"])
        page = b.new_page(viewport={"width": 1040, "height": 760})
        page.goto(server.page_url)
        page.wait_for_function("document.body.dataset.firstPaintMs !== undefined", timeout=30_000)
        page.check("input[name=tool][value=obstacle]")
        page.mouse.move(*canvas_xy(page, (0.5, 1.1)))
        page.mouse.down()
        page.mouse.move(*canvas_xy(page, (0.8, 1.35)), steps=5)
        page.mouse.up()
        page.check("input[name=tool][value=target]")
        page.mouse.click(*canvas_xy(page, (0.2, 1.4)))
        page.wait_for_function("view.plan !== null", timeout=30_000)
        page.click("#reach")
        page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
        page.screenshot(path=path)
        b.close()
    return path


if __name__ == "__main__":
    sys.exit(main())
