"""explore.py: the explorer's server (a real uvicorn server on loopback, spoken to over
HTTP) and its page in a real browser (headless Chromium, driven by Playwright)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest

import surereach as sr
from surereach.control import reach, run_batch

pytest.importorskip("starlette", reason="the explorer needs the explore extra (pip install -e '.[test]')")
uvicorn = pytest.importorskip("uvicorn", reason="the explorer needs the explore extra (pip install -e '.[test]')")

from surereach.explore import MAX_STEP_CAP, Explorer, create_app, new_token  # noqa: E402


class Server:
    """An explorer served on a free loopback port in a thread, asking for a token."""

    def __init__(self, explorer: Explorer, token: str | None = "") -> None:
        self.explorer = explorer
        self.token = new_token() if token == "" else token
        self.server = uvicorn.Server(uvicorn.Config(create_app(explorer, self.token), host="127.0.0.1", port=0,
                                                    log_level="error"))
        self.thread = threading.Thread(target=self.server.run, daemon=True)
        self.thread.start()
        deadline = time.time() + 30
        while not self.server.started:
            assert time.time() < deadline, "server did not start"
            time.sleep(0.02)
        self.url = f"http://127.0.0.1:{self.server.servers[0].sockets[0].getsockname()[1]}"
        self.page_url = self.url + "/" + (f"?token={self.token}" if self.token else "")
        """The URL the server prints: the page, with the token."""

    def call(self, path, body=None, raw: bytes | None = None, method=None, headers=None, token=True):
        """Status and JSON answer of a request; with the token in an Authorization header
        (token=False: none) and JSON's Content-Type unless `headers` say otherwise."""
        data = raw if raw is not None else (None if body is None else json.dumps(body).encode())
        sent = {"Content-Type": "application/json"}
        if token and self.token:
            sent["Authorization"] = f"token {self.token}"
        sent.update(headers or {})
        req = urllib.request.Request(self.url + path, data=data, method=method, headers=sent)
        try:
            with urllib.request.urlopen(req, timeout=600) as r:
                return r.status, json.loads(r.read())
        except urllib.error.HTTPError as e:
            return e.code, json.loads(e.read())

    def close(self):
        self.server.should_exit = True
        self.thread.join(timeout=10)
        self.explorer.close()


@pytest.fixture(scope="module")
def model():
    return sr.learn(steps=6000, seed=3, progress=False)


@pytest.fixture(scope="module")
def server(model, tmp_path_factory):
    s = Server(Explorer(model, save_dir=tmp_path_factory.mktemp("saved")))
    yield s
    s.close()


START = [0.3, 0.5, 0.5]
TARGET = [0.4, 1.2]


def test_state_and_networks_describe_the_model(server, model):
    status, s = server.call("/api/state")
    assert status == 200 and s["steps"] == model.steps and s["posture_nodes"] == model.posture_net.n_nodes
    assert s["arm"]["n_joints"] == 3 and s["modes"] == list(sr.MODES) and "straight" in s["controllers"]
    status, n = server.call("/api/networks")
    assert status == 200
    np.testing.assert_allclose(n["hand_nodes"], model.location_net.nodes, atol=1e-4)
    np.testing.assert_allclose(n["posture_hands"], model.arm.hand(model.posture_net.nodes), atol=1e-4)
    status, a = server.call("/api/arm", {"posture": START})
    np.testing.assert_allclose(a["points"], model.arm.forward(np.array(START)), atol=1e-5)


@pytest.mark.parametrize("controller", ["graph", "approach", "straight"])
def test_the_server_says_which_parameters_a_controller_reads(server, controller):
    status, r = server.call("/api/params", {"controller": controller})
    assert status == 200 and r["controller"] == controller
    want = json.loads(json.dumps(sr.ReachParams.describe(controller)))
    for d in want:
        if d["name"] == "step_cap":
            d["hi"] = MAX_STEP_CAP        # what this server allows
    assert r["params"] == want
    names = [p["name"] for p in r["params"]]
    assert names[:len(sr.params.SHARED)] == list(sr.params.SHARED)
    assert ("inhibition" in names) == (controller != "straight") and ("slopes" in names) == (controller == "straight")


def test_a_parameter_the_controller_does_not_read_is_refused_by_the_server(server):
    status, r = server.call("/api/params", {"controller": "curved"})
    assert status == 400 and "controller must be one of" in r["error"]
    status, r = server.call("/api/reach", {"start": START, "target": TARGET,
                                           "params": {"controller": "straight", "inhibition": 0.3}})
    assert status == 400 and r["error"].startswith("the straight controller does not read inhibition")


@pytest.mark.parametrize("mode,controller", [("STD", "graph"), ("NNEM", "graph"), ("STD", "straight")])
def test_reach_is_the_librarys(server, model, mode, controller):
    body = {"start": START, "target": TARGET, "mode": mode, "params": {"controller": controller, "tolerance": 0.1},
            "obstacles": [[0.6, 0.3, 0.9, 0.6]], "seed": 4}
    status, r = server.call("/api/reach", body)
    assert status == 200
    t = reach(model, START, TARGET, mode, [(0.6, 0.3, 0.9, 0.6)], sr.ReachParams(controller=controller, tolerance=0.1),
              seed=4)
    assert (r["reason"], r["steps"], r["success"]) == (t.reason, t.steps, t.success)
    np.testing.assert_allclose(np.array(r["points"])[:, -1], t.hands, atol=1e-5)
    plan = r["plan"]
    assert plan["goal_nodes"] > 0 and len(plan["ghosts"]) <= plan["goal_nodes"]
    assert len(plan["activity"]) == model.posture_net.n_nodes and max(plan["activity"]) == 1.0
    assert plan["inhibited"], "the obstacle must inhibit some posture nodes"


def test_reach_batch_is_run_batch(server, model):
    starts, goals = sr.evaluation.start_goal_set(model.arm, seed=2)
    starts, targets = starts[:60], model.arm.hand(goals[:60])
    status, r = server.call("/api/reach_batch", {"starts": starts.tolist(), "targets": targets.tolist(),
                                                 "mode": "ALLACT", "seed": 1})
    assert status == 200
    ref = run_batch(model, starts, targets, "location", "ALLACT", seed=1)
    assert r["steps"] == ref["steps"].tolist() and r["reason"] == ref["reason"].tolist()
    assert r["reached"] == int((ref["reason"] == 0).sum())


def test_reach_and_batch_take_constraints_as_the_library_does(server, model):
    cons = {"freeze": [2], "ranges": [[1, -1.0, 1.5]]}
    status, r = server.call("/api/reach", {"start": START, "target": TARGET, "constraints": cons, "seed": 3})
    assert status == 200
    lib = [sr.Frozen(2), sr.JointRange(1, -1.0, 1.5)]
    t = reach(model, START, TARGET, seed=3, constraints=lib)
    assert (r["reason"], r["steps"]) == (t.reason, t.steps)
    np.testing.assert_allclose(np.array(r["points"])[:, -1], t.hands, atol=1e-5)
    starts, goals = sr.evaluation.start_goal_set(model.arm, seed=2)
    starts, targets = starts[:20], model.arm.hand(goals[:20])
    status, b = server.call("/api/reach_batch", {"starts": starts.tolist(), "targets": targets.tolist(),
                                                 "constraints": {"freeze": [0]}})
    ref = run_batch(model, starts, targets, "location", constraints=[sr.Frozen(0)])
    assert status == 200 and b["reason"] == ref["reason"].tolist() and b["steps"] == ref["steps"].tolist()
    # the plan shows the constrained goal manifold and the held joint's inhibited nodes
    _, free = server.call("/api/plan", {"target": TARGET})
    _, held = server.call("/api/plan", {"target": TARGET, "start": START, "constraints": {"freeze": [0]}})
    assert len(held["inhibited"]) > len(free["inhibited"]) and held["goal_nodes"] < free["goal_nodes"]
    assert server.call("/api/plan", {"target": TARGET, "constraints": {"freeze": [0]}})[0] == 400


BAD = [
    ("/api/reach", b"{not json", 400, "not JSON"),
    ("/api/reach", b'{"start": [NaN, 0, 0], "target": [0.4, 1.2]}', 400, "NaN"),
    ("/api/reach", b"[1, 2, 3]", 400, "JSON object"),
    ("/api/reach", {"start": [0.3, 0.5], "target": TARGET}, 400, "shape"),
    ("/api/reach", {"start": START, "target": [0.4]}, 400, "shape"),
    ("/api/reach", {"start": START, "target": [40.0, 1.0]}, 400, "outside the workspace"),
    ("/api/reach", {"start": START, "target": ["a", 1.0]}, 400, "numbers"),
    ("/api/reach", {"start": START}, 400, "missing field 'target'"),
    ("/api/reach", {"start": [9.0, 0.0, 0.0], "target": TARGET}, 400, "limit"),
    ("/api/reach", {"start": START, "target": TARGET, "mode": "BEST"}, 400, "mode"),
    ("/api/reach", {"start": START, "target": TARGET, "params": {"step_cap": 10 ** 9}}, 400, "step_cap"),
    ("/api/reach", {"start": START, "target": TARGET, "params": {"step_cap": MAX_STEP_CAP + 1}}, 400, "at most"),
    ("/api/reach", {"start": START, "target": TARGET, "params": {"speed": 2}}, 400, "unknown ReachParams"),
    ("/api/reach", {"start": START, "target": TARGET, "params": {"tau": -1}}, 400, "tau"),
    ("/api/reach", {"start": START, "target": TARGET, "params": [1]}, 400, "params must be"),
    ("/api/reach", {"start": START, "target": TARGET, "obstacles": [[0, 0, 1]]}, 400, "obstacles"),
    ("/api/reach", {"start": START, "target": TARGET, "obstacles": [[2.0, 2.0, 2.1, 2.1]] * 51}, 400, "at most 50"),
    ("/api/reach", {"start": START, "target": TARGET, "seed": -3}, 400, "seed"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": [2]}, 400, "constraints must be an object"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": {"freeze": [7]}}, 400, "joint"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": {"freeze": ["w"]}}, 400, "joint"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": {"ranges": [[1, 2.0, 1.0]]}}, 400, "below hi"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": {"ranges": [[1, 0.5]]}}, 400, "[joint, lo, hi]"),
    ("/api/reach", {"start": START, "target": TARGET, "constraints": {"ranges": [[0, -1, 1]] * 33}}, 400,
     "at most 32"),
    ("/api/reach", b"x" * (2 << 20), 413, "larger"),
    ("/api/reach_batch", {"starts": [START] * 2001, "targets": [TARGET] * 2001}, 400, "at most 2000"),
    ("/api/plan", b'{"target": [1e400, 0]}', 400, "finite"),
    ("/api/arm", {"posture": "up"}, 400, "numbers"),
    ("/api/learn", {"action": "dance"}, 400, "learn action"),
    ("/api/save", {"filename": "../evil.npz"}, 400, "plain file name"),
    ("/api/save", {"filename": "model.pkl"}, 400, "plain file name"),
    ("/api/nothing", {}, 404, "not found"),
]


@pytest.mark.parametrize("path,body,status,words", BAD, ids=[f"{p} {w}" for p, _, _, w in BAD])
def test_malformed_requests_get_a_4xx_with_one_line_and_the_server_goes_on(server, path, body, status, words):
    raw = body if isinstance(body, bytes) else json.dumps(body).encode()
    got, answer = server.call(path, raw=raw)
    assert got == status, answer
    assert words.lower() in answer["error"].lower() and "\n" not in answer["error"]
    assert server.call("/api/state")[0] == 200


def test_wrong_method_is_405(server):
    status, answer = server.call("/api/reach", method="GET")
    assert status == 405 and "GET /api/reach" in answer["error"]


def test_concurrent_clients_all_get_their_answers(server, model):
    bodies = [{"start": START, "target": [0.2 + 0.05 * k, 1.0], "seed": k, "with_plan": False} for k in range(16)]
    with ThreadPoolExecutor(8) as pool:
        answers = list(pool.map(lambda b: server.call("/api/reach", b), bodies))
    for b, (status, r) in zip(bodies, answers):
        assert status == 200
        assert r["steps"] == reach(model, START, b["target"], seed=b["seed"]).steps


def test_save_writes_a_model_file_that_loads(server, model):
    status, r = server.call("/api/save", {"filename": "explored.npz"})
    assert status == 200
    loaded = sr.BodyModel.load(r["path"])
    assert loaded.fingerprint() == model.fingerprint()


def test_save_never_replaces_a_file_unless_asked(server, model):
    target = server.explorer.save_dir / "mine.npz"
    target.write_bytes(b"the user's own file")
    status, r = server.call("/api/save", {"filename": "mine.npz"})
    assert status == 409 and "exists" in r["error"] and "overwrite" in r["error"] and "\n" not in r["error"]
    assert target.read_bytes() == b"the user's own file"
    assert not [p.name for p in target.parent.iterdir() if p.name.startswith(".")], "a temporary file was left"
    status, r = server.call("/api/save", {"filename": "mine.npz", "overwrite": "yes"})
    assert status == 400 and "overwrite must be" in r["error"]
    status, r = server.call("/api/save", {"filename": "mine.npz", "overwrite": True})
    assert status == 200 and sr.BodyModel.load(target).fingerprint() == model.fingerprint()


def test_library_save_without_overwrite_refuses_an_existing_file(model, tmp_path):
    path = tmp_path / "m.npz"
    model.save(path, overwrite=False)
    assert sr.BodyModel.load(path).fingerprint() == model.fingerprint()
    path.write_bytes(b"other")
    with pytest.raises(sr.errors.FileExists, match="exists"):
        model.save(path, overwrite=False)
    assert path.read_bytes() == b"other" and sorted(p.name for p in tmp_path.iterdir()) == ["m.npz"]


# -- who may call: only the explorer's own page -------------------------------------------

EVIL = "http://evil.example"
REFUSED = [
    # what any web page the user visits can send without a preflight: a "simple" cross-origin POST
    ("save, cross-origin text/plain", "/api/save", {"Origin": EVIL, "Content-Type": "text/plain"}, True, "another site"),
    ("learn, cross-origin text/plain", "/api/learn", {"Origin": EVIL, "Content-Type": "text/plain"}, True,
     "another site"),
    ("save, text/plain from no page", "/api/save", {"Content-Type": "text/plain"}, True, "application/json"),
    ("learn, form-encoded", "/api/learn", {"Content-Type": "application/x-www-form-urlencoded"}, True,
     "application/json"),
    ("save, cross-site fetch", "/api/save", {"Sec-Fetch-Site": "cross-site"}, True, "another site"),
    ("learn, same-site other port", "/api/learn", {"Origin": "http://127.0.0.1:1"}, True, "another site"),
    ("state, forged Host (DNS rebinding)", "/api/state", {"Host": "evil.example"}, True, "host"),
    ("save, forged Host", "/api/save", {"Host": "evil.example:80"}, True, "host"),
    ("state, Host of another port", "/api/state", {"Host": "127.0.0.1:1"}, True, "host"),
    ("save, no token", "/api/save", {}, False, "no token"),
    ("learn, no token", "/api/learn", {}, False, "no token"),
    ("state, no token", "/api/state", {}, False, "no token"),
    ("save, wrong token", "/api/save", {"Authorization": "token 0123"}, False, "wrong token"),
]


@pytest.fixture
def guarded(tmp_path):
    """A server that is not learning, with a file of the user's in its directory."""
    s = Server(Explorer(sr.learn(steps=500, seed=1, progress=False), save_dir=tmp_path))
    (tmp_path / "mine.npz").write_bytes(b"the user's own file")
    yield s
    s.close()


@pytest.mark.parametrize("what,path,headers,token,words", REFUSED, ids=[r[0] for r in REFUSED])
def test_requests_not_from_the_page_are_refused_and_change_nothing(guarded, what, path, headers, token, words):
    body = {"filename": "mine.npz", "overwrite": True} if path == "/api/save" else {"action": "start", "steps": 10 ** 6}
    steps = guarded.explorer.model.steps
    status, r = guarded.call(path, None if path == "/api/state" else body, headers=headers, token=token)
    assert status == 403, r
    assert words in r["error"].lower() and r["error"].startswith("refused") and "\n" not in r["error"]
    time.sleep(0.2)
    assert (guarded.explorer.save_dir / "mine.npz").read_bytes() == b"the user's own file"
    assert not guarded.explorer._running.is_set() and guarded.explorer.model.steps == steps
    assert guarded.call("/api/state")[0] == 200, "the server must answer the page after a refusal"


ALLOWED = [
    ("token in the query", "/api/state?token={token}", {}, False),
    ("token in the header, the page's Origin", "/api/state", {"Origin": "{url}", "Sec-Fetch-Site": "same-origin"}, True),
    ("localhost names the loopback server", "/api/state", {"Host": "localhost:{port}"}, True),
    ("Content-Type with a charset", "/api/arm", {"Content-Type": "application/json; charset=utf-8"}, True),
]


@pytest.mark.parametrize("what,path,headers,token", ALLOWED, ids=[a[0] for a in ALLOWED])
def test_the_page_and_token_holders_are_let_in(guarded, what, path, headers, token):
    port = guarded.url.rsplit(":", 1)[1]
    fill = {"token": guarded.token, "url": guarded.url, "port": port}
    status, r = guarded.call(path.format(**fill), {"posture": START} if path == "/api/arm" else None,
                             headers={k: v.format(**fill) for k, v in headers.items()}, token=token)
    assert status == 200, r


def test_the_page_itself_needs_no_token_but_a_true_host(guarded):
    with urllib.request.urlopen(guarded.url + "/", timeout=30) as r:
        assert r.status == 200 and b'id="workspace"' in r.read()
    req = urllib.request.Request(guarded.url + "/static/explore.js", headers={"Host": "evil.example"})
    with pytest.raises(urllib.error.HTTPError) as e:
        urllib.request.urlopen(req, timeout=30)
    assert e.value.code == 403


def test_no_token_server_still_refuses_other_sites(tmp_path):
    s = Server(Explorer(sr.learn(steps=500, seed=1, progress=False), save_dir=tmp_path), token=None)
    try:
        assert s.page_url == s.url + "/"
        assert s.call("/api/state")[0] == 200
        status, r = s.call("/api/learn", {"action": "start"}, headers={"Origin": EVIL, "Content-Type": "text/plain"})
        assert status == 403 and not s.explorer._running.is_set()
        assert s.call("/api/state", headers={"Host": "rebound.example"})[0] == 403
    finally:
        s.close()


def test_hosts_a_server_accepts():
    from surereach.explore import Guard, _host_port, is_loopback
    assert _host_port("[::1]:8765") == ("::1", 8765) and _host_port("LocalHost:80") == ("localhost", 80)
    assert _host_port("example") == ("example", None) and _host_port("a:b") == ("a", None)
    assert is_loopback("127.0.0.2") and is_loopback("::1") and is_loopback("localhost")
    assert not is_loopback("0.0.0.0") and not is_loopback("192.168.1.5") and not is_loopback("example.org")
    assert Guard(None, "0.0.0.0", "t").names is None
    assert Guard(None, "192.168.1.5", "t").names == {"192.168.1.5"}
    assert "localhost" in Guard(None, "127.0.0.1", None).names


def test_learning_runs_live_pauses_and_stays_bit_identical():
    """No model: the explorer learns from scratch in chunks; paused, it stops; the model it
    learns equals learning in one go (chunking does not change it)."""
    s = Server(Explorer(None, learn_to=6000))
    try:
        deadline = time.time() + 120
        while s.call("/api/state")[1]["steps"] < 6000:
            assert time.time() < deadline, "learning did not finish"
            time.sleep(0.1)
        state = s.call("/api/state")[1]
        assert not state["learning"] and state["posture_nodes"] > 0
        assert s.explorer.model.fingerprint() == sr.learn(steps=6000, progress=False).fingerprint()
        s.call("/api/learn", {"action": "start", "steps": 10_000_000})
        time.sleep(0.3)
        s.call("/api/learn", {"action": "pause"})
        time.sleep(0.3)
        paused = s.call("/api/state")[1]["steps"]
        time.sleep(0.5)
        assert s.call("/api/state")[1]["steps"] == paused and paused > 6000
    finally:
        s.close()


# -- the page in a browser ---------------------------------------------------------------

def chromium_path() -> str | None:
    """The system's Chromium; installed with apt where this process may (CI's fresh machine)."""
    for name in ("chromium", "chromium-browser", "google-chrome"):
        if shutil.which(name):
            return shutil.which(name)
    if shutil.which("apt-get") and hasattr(os, "geteuid") and os.geteuid() == 0:
        subprocess.run(["apt-get", "install", "-y", "-q", "chromium"], capture_output=True, timeout=900,
                       env={**os.environ, "DEBIAN_FRONTEND": "noninteractive"})
        return shutil.which("chromium")
    return None


@pytest.fixture(scope="module")
def browser():
    sync_api = pytest.importorskip("playwright.sync_api", reason="playwright is part of the test extra")
    path = chromium_path()
    if path is None:
        pytest.skip("no Chromium on this machine and no way to install it (apt-get as root)")
    with sync_api.sync_playwright() as p:
        b = p.chromium.launch(executable_path=path, args=["--no-sandbox"])
        yield b
        b.close()


def _canvas_xy(page, world):
    """Page coordinates of a workspace point (the page maps [-1.05 reach, 1.05 reach]^2 onto the canvas)."""
    box = page.locator("#workspace").bounding_box()
    reach_ = page.evaluate("view.state.arm.reach")
    s = box["width"] / (2.1 * reach_)
    return box["x"] + box["width"] / 2 + world[0] * s, box["y"] + box["height"] / 2 - world[1] * s


def test_page_reaches_for_a_clicked_target_and_an_obstacle_changes_the_path(server, model, browser, capsys):
    page = browser.new_page(viewport={"width": 1100, "height": 800})
    page.goto(server.page_url)
    page.wait_for_function("document.body.dataset.firstPaintMs !== undefined", timeout=30_000)
    first_paint = float(page.evaluate("document.body.dataset.firstPaintMs"))
    page.mouse.click(*_canvas_xy(page, TARGET))
    page.wait_for_function("view.plan !== null", timeout=30_000)
    np.testing.assert_allclose(page.evaluate("view.target"), TARGET, atol=0.02)
    page.click("#reach")
    page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
    latency = float(page.evaluate("document.body.dataset.reachLatencyMs"))
    sent = page.evaluate("view.target")
    start = page.evaluate("view.start")
    t = reach(model, start, sent, "STD", seed=0)
    outcome = page.inner_text("#outcome")
    assert outcome.startswith(f"{t.reason}: {t.steps} steps")
    assert page.evaluate("view.frame") == t.steps
    free = np.array(page.evaluate("view.reach.points"))[:, -1]
    np.testing.assert_allclose(free, t.hands, atol=1e-4)

    # an obstacle across the middle of that path, drawn with the mouse
    mid = free[len(free) // 2]
    page.check("input[name=tool][value=obstacle]")
    page.mouse.move(*_canvas_xy(page, mid - 0.08))
    page.mouse.down()
    page.mouse.move(*_canvas_xy(page, mid + 0.08), steps=5)
    page.mouse.up()
    assert len(page.evaluate("view.obstacles")) == 1
    page.click("#reach")
    page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
    rect = np.array(page.evaluate("view.obstacles.map(normRect)[0]"))
    t2 = reach(model, start, sent, "STD", [tuple(rect)], seed=0)
    blocked = np.array(page.evaluate("view.reach.points"))[:, -1]
    np.testing.assert_allclose(blocked, t2.hands, atol=1e-4)
    assert blocked.shape != free.shape or not np.allclose(blocked, free), "the obstacle did not change the path"
    # the start posture: drag the hand (the last joint) to turn the last joint
    before = page.evaluate("view.start")
    hand = page.evaluate("view.startPoints")[-1]
    elbow = page.evaluate("view.startPoints")[-2]
    turned = np.array(elbow) + np.array([[0.0, -1.0], [1.0, 0.0]]) @ (np.array(hand) - np.array(elbow))
    page.check("input[name=tool][value=start]")
    page.mouse.move(*_canvas_xy(page, hand))
    page.mouse.down()
    page.mouse.move(*_canvas_xy(page, turned), steps=4)
    page.mouse.up()
    page.wait_for_function(f"Math.abs(view.start[{len(before) - 1}] - {before[-1]}) > 0.5", timeout=30_000)
    after = page.evaluate("view.start")
    assert after[:-1] == before[:-1]
    page.wait_for_timeout(300)
    np.testing.assert_allclose(page.evaluate("view.startPoints"), model.arm.forward(np.array(page.evaluate("view.start"))),
                               atol=1e-4)
    with capsys.disabled():
        print(f"\nexplorer page: first paint {first_paint:.0f} ms after navigation, reach answered and animation "
              f"started {latency:.0f} ms after pressing Reach")
    page.close()


def test_the_page_sends_the_constraints_it_is_given(server, model, browser):
    page = browser.new_page(viewport={"width": 1100, "height": 800})
    page.goto(server.page_url)
    page.wait_for_function("document.body.dataset.firstPaintMs !== undefined", timeout=30_000)
    page.fill("#freeze", "2")
    page.fill("#ranges", "1 -1 1.5")
    page.mouse.click(*_canvas_xy(page, TARGET))
    page.wait_for_function("view.plan !== null", timeout=30_000)
    page.click("#reach")
    page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
    start, sent = page.evaluate("view.start"), page.evaluate("view.target")
    t = reach(model, start, sent, seed=0, constraints=[sr.Frozen(2), sr.JointRange(1, -1.0, 1.5)])
    assert page.inner_text("#outcome").startswith(f"{t.reason}: {t.steps} steps")
    np.testing.assert_allclose(np.array(page.evaluate("view.reach.points"))[:, -1], t.hands, atol=1e-4)
    page.fill("#freeze", "9")                     # a joint the arm lacks: the server's words, on the page
    page.click("#reach")
    page.wait_for_function("document.getElementById('error').textContent.includes('joint')", timeout=30_000)
    page.close()


def test_the_page_shows_the_chosen_controllers_parameters(server, model, browser):
    page = browser.new_page(viewport={"width": 1100, "height": 800})
    page.goto(server.page_url)
    page.wait_for_function("document.body.dataset.firstPaintMs !== undefined", timeout=30_000)
    shown = lambda: page.evaluate("[...document.querySelectorAll('#params [id^=p-]')].map(e => e.id.slice(2))")
    assert shown() == [p["name"] for p in sr.ReachParams.describe("graph")]
    page.fill("#p-tolerance", "0.1")
    page.fill("#p-inhibition", "0.3")
    assert page.evaluate("requestBody().params") == {"controller": "graph", "tolerance": 0.1, "inhibition": 0.3}
    page.select_option("#controller", "straight")
    page.wait_for_function("document.getElementById('p-slopes') !== null", timeout=30_000)
    assert shown() == [p["name"] for p in sr.ReachParams.describe("straight")]
    # what both controllers read is kept; what the straight one does not read is not sent
    assert page.evaluate("requestBody().params") == {"controller": "straight", "tolerance": 0.1}
    page.select_option("#p-slopes", "fit")
    page.mouse.click(*_canvas_xy(page, TARGET))
    page.wait_for_function("view.plan !== null", timeout=30_000)
    page.click("#reach")
    page.wait_for_function("document.body.dataset.anim === 'done'", timeout=60_000)
    t = reach(model, page.evaluate("view.start"), page.evaluate("view.target"), "STD",
              params=sr.ReachParams(controller="straight", tolerance=0.1, slopes="fit"), seed=0)
    assert page.inner_text("#outcome").startswith(f"{t.reason}: {t.steps} steps")
    assert page.inner_text("#error") == ""
    page.close()


def test_the_page_fetches_nothing_from_elsewhere():
    """Works offline: no file of the page names another host."""
    from importlib import resources
    static = resources.files("surereach") / "explore_static"
    names = sorted(p.name for p in static.iterdir())
    assert names == ["explore.css", "explore.js", "index.html"]
    for p in static.iterdir():
        text = p.read_text()
        assert "http://" not in text and "https://" not in text and "//cdn" not in text, p.name


class CliServer:
    """`surereach explore MODEL --no-browser --port 0 FLAGS` in a subprocess: its URL on
    entering; Ctrl-C on leaving, then its exit status and stderr in `code` and `err`."""

    def __init__(self, model_path, *flags) -> None:
        self.argv = [sys.executable, "-m", "surereach", "explore", str(model_path), "--no-browser", "--port", "0",
                     *flags]

    def __enter__(self) -> str:
        self.proc = subprocess.Popen(self.argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
        line = self.proc.stdout.readline()
        if "serving on http://127.0.0.1:" not in line:
            self.proc.kill()
            raise AssertionError(line + self.proc.stderr.read())
        return line.split("serving on ")[1].split()[0]

    def __exit__(self, *exc) -> None:
        import signal
        try:
            self.proc.send_signal(signal.SIGINT)
            _, self.err = self.proc.communicate(timeout=30)
            self.code = self.proc.returncode
        finally:
            if self.proc.poll() is None:
                self.proc.kill()


def test_cli_serves_the_page_and_stops_cleanly_on_ctrl_c(model, tmp_path):
    server = CliServer(model.save(tmp_path / "m.npz"))
    with server as url:
        base, _, token = url.partition("/?token=")
        assert len(token) == 48, url
        with urllib.request.urlopen(url, timeout=30) as r:
            assert r.status == 200 and b'id="workspace"' in r.read()
        with urllib.request.urlopen(f"{base}/api/state?token={token}", timeout=30) as r:
            assert json.loads(r.read())["steps"] == model.steps
        with pytest.raises(urllib.error.HTTPError) as refused:
            urllib.request.urlopen(f"{base}/api/state", timeout=30)
        assert refused.value.code == 403
    assert server.code == 0, server.err
    assert "Traceback" not in server.err


def test_cli_no_token_only_on_loopback_and_says_what_it_gives_up(model, tmp_path):
    r = subprocess.run([sys.executable, "-m", "surereach", "explore", "--no-browser", "--no-token", "--host", "0.0.0.0",
                        "--port", "0"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "loopback only" in r.stderr and len(r.stderr.splitlines()) == 1, r.stderr
    server = CliServer(model.save(tmp_path / "m.npz"), "--no-token")
    with server as url:
        assert "token" not in url
        with urllib.request.urlopen(url + "api/state", timeout=30) as r:
            assert json.loads(r.read())["steps"] == model.steps
    assert "no token: any program or user on this machine" in server.err


def test_cli_warns_when_serving_beyond_this_machine(model, tmp_path):
    server = CliServer(model.save(tmp_path / "m.npz"), "--host", "0.0.0.0")
    with server as url:
        assert "?token=" in url
    assert "warning: serving on 0.0.0.0, reachable from other machines" in server.err


def test_cli_refuses_a_bad_model_file_before_serving(tmp_path):
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"not a model")
    r = subprocess.run([sys.executable, "-m", "surereach", "explore", str(bad), "--no-browser"],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and r.stderr.startswith("surereach: error:") and len(r.stderr.splitlines()) == 1


def test_a_model_in_3d_is_refused_in_one_line():
    pytest.importorskip("mujoco")
    from surereach.explore import Explorer
    m = sr.BodyModel(sr.arms.pusher())
    with pytest.raises(sr.SurereachError, match="the explorer draws planar chains .* this model's arm is of kind 'serial'"):
        Explorer(m, learn_to=0)


def test_an_observed_arm_is_refused_in_one_line_not_at_its_missing_lengths():
    # an observed body moves in the plane but has no segments to draw (a Reacher agent's model)
    from surereach.explore import Explorer
    arm = sr.arms.ObservedArm([None, (-3.0, 3.0)], 0.1, (0.0, 0.0), 0.21)
    with pytest.raises(sr.SurereachError) as err:
        Explorer(sr.BodyModel(arm), learn_to=0)
    assert "kind 'observed'" in str(err.value) and len(str(err.value).splitlines()) == 1
