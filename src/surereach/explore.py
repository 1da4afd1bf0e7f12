"""``surereach explore``: the model live in the browser.

A small local web server (Starlette on uvicorn, the ``surereach[explore]`` extra) and one
page shipped with the package (``explore_static/``: HTML, JavaScript and CSS, nothing
fetched from elsewhere). Every number the page shows is computed here, by the library:
the page sends what the user did (a target, obstacles, a start posture, constraints beside
the target, the mode and ReachParams) as JSON and draws what comes back (arm points, the goal manifold, the
propagated activity, the inhibited nodes, the hand location network, learning progress).

Only the explorer's own page is let in (`Guard`, as Jupyter does it): every API request
carries the token the server printed at start (``?token=...`` or ``Authorization: token
...``), its ``Host`` must name the address the server is bound to (no DNS rebinding), its
``Origin`` and ``Sec-Fetch-Site``, where sent, must be the server's own, and a request body
must be ``application/json`` (which another site's page cannot send without a preflight
the server never approves). Saving never replaces a file unless asked to.

Requests are validated with the library's own checks; a bad one gets a 4xx answer with
the library's one-line message and the server goes on serving. Work per request is
bounded (MAX_STEP_CAP, MAX_BATCH, MAX_BODY). Learning runs in a background thread in
chunks of LEARN_CHUNK steps; reaching requests run between chunks, never on a model that
is half-way through one.
"""

from __future__ import annotations

import hmac
import ipaddress
import json
import math
import secrets
import sys
import threading
import time
from importlib import resources
from pathlib import Path

import numpy as np

from .body import BodyModel
from .constraints import Frozen, JointRange
from .control import goal_set, reach, run_batch
from .controllers import names as controller_names
from .errors import FileExists, SurereachError
from .params import MODES, ReachParams, check_mode
from .validation import check_int, check_target

__all__ = ["Explorer", "Guard", "create_app", "serve", "new_token", "is_loopback", "MAX_STEP_CAP", "MAX_BATCH",
           "MAX_BODY", "MAX_DRAWN", "MAX_CONSTRAINTS", "LEARN_CHUNK"]

MAX_STEP_CAP = 5000
"""Most steps one reaching trial may take on the server."""
MAX_BATCH = 2000
"""Most trials one batch request may run."""
MAX_BODY = 1 << 20
"""Largest request body, in bytes."""
MAX_DRAWN = 4000
"""Most posture nodes sent for drawing (a spread-out sample of a larger network)."""
MAX_CONSTRAINTS = 32
"""Most held joints, and most joint ranges, one request may give."""
MAX_GHOSTS = 60
"""Most goal-manifold postures sent as ghost arms (the strongest weights first)."""
LEARN_CHUNK = 2000
"""Learning steps between two looks at the model (and between two redraws)."""
STATIC = "explore_static"


class BadRequest(SurereachError):
    """A request the server refuses (answered with this status and message)."""

    def __init__(self, message: str, status: int = 400) -> None:
        super().__init__(message)
        self.status = status


class _RWLock:
    """Many readers (reaching requests) or one writer (a learning chunk)."""

    def __init__(self) -> None:
        self._cond = threading.Condition()
        self._readers = 0
        self._writing = False

    def read(self):
        return _Held(self, False)

    def write(self):
        return _Held(self, True)


class _Held:
    def __init__(self, lock: _RWLock, write: bool) -> None:
        self.lock, self.write = lock, write

    def __enter__(self):
        c = self.lock._cond
        with c:
            if self.write:
                c.wait_for(lambda: not self.lock._writing and self.lock._readers == 0)
                self.lock._writing = True
            else:
                c.wait_for(lambda: not self.lock._writing)
                self.lock._readers += 1

    def __exit__(self, *exc):
        c = self.lock._cond
        with c:
            if self.write:
                self.lock._writing = False
            else:
                self.lock._readers -= 1
            c.notify_all()


def _field(body: dict, name: str, default=None, required: bool = False):
    if name not in body:
        if required:
            raise BadRequest(f"missing field {name!r}")
        return default
    return body[name]


def _array(name: str, value, shape_tail: tuple[int, ...], max_rows: int | None = None) -> np.ndarray:
    """A finite float array of shape shape_tail or (rows, *shape_tail)."""
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise BadRequest(f"{name} must be numbers, got {json.dumps(value)[:60]}") from None
    if a.shape != shape_tail and (a.ndim != len(shape_tail) + 1 or a.shape[1:] != shape_tail):
        want = "x".join(map(str, shape_tail))
        raise BadRequest(f"{name} must have shape ({want}) or (n, {want}), got {a.shape}")
    if max_rows is not None and a.ndim > len(shape_tail) and a.shape[0] > max_rows:
        raise BadRequest(f"{name}: at most {max_rows} rows per request, got {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise BadRequest(f"{name} must be finite numbers")
    return a


class Explorer:
    """The server's state: one model, learning in the background on request.

    model: a learned BodyModel, or None to learn one from scratch (`learn_to` steps,
    started at once). save_dir: where "save" writes model files.
    """

    def __init__(self, model: BodyModel | None = None, learn_to: int = 100_000, save_dir=".") -> None:
        if model is not None and not model.arm.planar_chain:
            raise SurereachError(f"the explorer draws planar chains (PlanarArm) only, and this model's arm is of "
                                 f"kind {model.arm.kind!r}: use surereach reach and surereach figure for it")
        self.lock = _RWLock()
        self.model = model if model is not None else BodyModel()
        self.learn_to = check_int("learn_to", learn_to, 0)
        self.save_dir = Path(save_dir)
        self.rate = 0.0
        self.version = 0
        self.error: str | None = None
        self._running = threading.Event()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._learn_loop, name="surereach-explore-learn", daemon=True)
        self._thread.start()
        if model is None and self.learn_to > 0:
            self._running.set()

    # -- learning ---------------------------------------------------------------------
    def _learn_loop(self) -> None:
        while not self._stop.is_set():
            if not self._running.wait(0.1):
                continue
            n = min(LEARN_CHUNK, self.learn_to - self.model.steps)
            if n <= 0:
                self._running.clear()
                continue
            t = time.perf_counter()
            try:
                with self.lock.write():
                    self.model.learn_more(n, threads=1)
                    self.version += 1
            except Exception as e:  # a failing chunk stops learning and says why; serving goes on
                self.error = f"learning stopped: {e}"
                self._running.clear()
                continue
            self.rate = n / max(time.perf_counter() - t, 1e-9)

    def learn(self, action: str, steps=None) -> dict:
        """Start (optionally to a new total of `steps`), pause or continue learning."""
        if action not in ("start", "pause"):
            raise BadRequest(f"learn action must be 'start' or 'pause', got {action!r}")
        if action == "pause":
            self._running.clear()
        else:
            if steps is not None:
                self.learn_to = check_int("steps", steps, 0)
            if self.learn_to <= self.model.steps:
                self.learn_to = self.model.steps + 100_000
            self.error = None
            self._running.set()
        return self.state()

    def close(self) -> None:
        self._stop.set()
        self._running.clear()
        self._thread.join(timeout=5)

    # -- what the page reads ----------------------------------------------------------
    def state(self) -> dict:
        m = self.model
        return {"steps": m.steps, "learn_to": self.learn_to, "learning": self._running.is_set(),
                "rate": round(self.rate), "version": self.version, "error": self.error,
                "posture_nodes": m.posture_net.n_nodes, "hand_nodes": m.location_net.n_nodes,
                "arm": {"lengths": m.arm.lengths.tolist(), "limits": m.arm.joint_limits.tolist(),
                        "reach": float(m.arm.reach), "n_joints": m.arm.n_joints},
                "modes": list(MODES), "controllers": list(controller_names()),
                "max_step_cap": MAX_STEP_CAP}

    def params(self, body: dict) -> dict:
        """The parameters the chosen controller reads (ReachParams.describe), for the page's form."""
        name = _field(body, "controller", "graph")
        described = ReachParams.describe(name)      # an unknown name: a SurereachError, answered 400
        for d in described:          # this server's bound on the step cap
            if d["name"] == "step_cap":
                d["hi"] = min(d["hi"], MAX_STEP_CAP)
        return {"controller": name, "params": described}

    def _drawn(self) -> np.ndarray:
        n = self.model.posture_net.n_nodes
        if n <= MAX_DRAWN:
            return np.arange(n)
        return np.linspace(0, n - 1, MAX_DRAWN).astype(np.int64)

    def networks(self) -> dict:
        """The hand location network (nodes, edges) and the drawn posture nodes' hands."""
        with self.lock.read():
            m = self.model
            hand = m.location_net
            drawn = self._drawn()
            hands = m.arm.hand(m.posture_net.nodes[drawn]) if drawn.size else np.zeros((0, 2))
            return {"version": self.version, "steps": m.steps, "hand_nodes": np.round(hand.nodes, 4).tolist(),
                    "hand_edges": hand.edges.tolist(), "posture_hands": np.round(hands, 4).tolist()}

    def arm_points(self, body: dict) -> dict:
        m = self.model
        try:
            q = m.arm.check_postures(_array("posture", _field(body, "posture", required=True), (m.arm.n_joints,)))
        except SurereachError as e:
            raise BadRequest(str(e)) from None
        pts = m.arm.forward(q)
        return {"points": np.round(pts, 5).tolist()}

    # -- reaching ---------------------------------------------------------------------
    @staticmethod
    def _constraints(body: dict) -> list:
        """The request's constraints beside the target: {"freeze": [joints], "ranges": [[joint,
        lo, hi], ...]} (surereach.constraints: Frozen, JointRange); their own checks refuse bad
        ones, the reach call refuses a joint the arm does not have."""
        raw = _field(body, "constraints", {})
        if not isinstance(raw, dict) or set(raw) - {"freeze", "ranges"}:
            raise BadRequest('constraints must be an object {"freeze": [joints], "ranges": [[joint, lo, hi], ...]}')
        out = []
        freeze = raw.get("freeze", [])
        if not isinstance(freeze, list) or len(freeze) > MAX_CONSTRAINTS:
            raise BadRequest(f"constraints.freeze must be a list of at most {MAX_CONSTRAINTS} joint indices")
        if freeze:
            out.append(Frozen(tuple(freeze)))
        ranges = raw.get("ranges", [])
        if not isinstance(ranges, list) or len(ranges) > MAX_CONSTRAINTS:
            raise BadRequest(f"constraints.ranges must be a list of at most {MAX_CONSTRAINTS} [joint, lo, hi]")
        for r in ranges:
            if not isinstance(r, list) or len(r) != 3 or any(isinstance(v, bool) for v in r):
                raise BadRequest(f"a joint range is [joint, lo, hi], got {json.dumps(r)[:60]}")
            out.append(JointRange(r[0], r[1], r[2]))
        return out

    def _params(self, body: dict) -> tuple[str, ReachParams, np.ndarray, list]:
        """A request's mode, reaching parameters, obstacles and constraints, checked."""
        mode = check_mode(_field(body, "mode", "STD"))
        raw = _field(body, "params", {})
        if not isinstance(raw, dict):
            raise BadRequest("params must be an object of ReachParams fields")
        params = ReachParams(**raw)     # refuses what the chosen controller does not read
        if params.step_cap > MAX_STEP_CAP:
            raise BadRequest(f"step_cap must be at most {MAX_STEP_CAP} here, got {params.step_cap}")
        obstacles = _field(body, "obstacles", [])
        if not isinstance(obstacles, list):
            raise BadRequest("obstacles must be a list of rectangles [x0, y0, x1, y1]")
        rects = _array("obstacles", obstacles, (4,), 50).reshape(-1, 4) if obstacles else np.zeros((0, 4))
        return mode, params, rects, self._constraints(body)

    def _plan_view(self, target, mode, params, rects, constraints=(), start=None) -> dict:
        """The goal manifold (ghost arms with their activation), the propagated activity
        and the inhibited nodes, of the drawn posture nodes (control.goal_set)."""
        m = self.model
        g = goal_set(m, target, mode, params, rects, constraints, start)
        act = g.activity
        drawn = self._drawn()
        ghosts = g.nodes[:MAX_GHOSTS]
        pts = m.arm.forward(m.posture_net.nodes[ghosts]) if ghosts.size else np.zeros((0, m.arm.n_joints, 2))
        top = float(act.max(initial=0.0)) or 1.0
        return {"ghosts": [{"points": np.round(p, 4).tolist(), "activation": round(float(g.a_ext[i]), 4)}
                           for p, i in zip(pts, ghosts)],
                "goal_nodes": int(g.nodes.size), "fallback": g.fallback,
                "location_node": np.round(m.location_net.nodes[g.location_node], 4).tolist(),
                "activity": np.round(act[drawn] / top, 3).tolist(),
                "inhibited": np.flatnonzero(g.inhibited[drawn]).tolist()}

    def plan(self, body: dict) -> dict:
        mode, params, rects, constraints = self._params(body)
        with self.lock.read():
            arm = self.model.arm
            target = check_target(arm.reach, _array("target", _field(body, "target", required=True), (2,)),
                                  inner=arm.inner_reach)
            start = _field(body, "start")
            start = None if start is None else _array("start", start, (arm.n_joints,))
            return self._plan_view(target, mode, params, rects, constraints, start)

    def _learned(self) -> BodyModel:
        if self.model.posture_net.n_nodes == 0:
            raise BadRequest("the model has no nodes yet: let it learn first", 409)
        return self.model

    def reach(self, body: dict) -> dict:
        mode, params, rects, constraints = self._params(body)
        seed = check_int("seed", _field(body, "seed", 0))
        with self.lock.read():
            m = self._learned()
            start = _array("start", _field(body, "start", required=True), (m.arm.n_joints,))
            target = check_target(m.arm.reach, _array("target", _field(body, "target", required=True), (2,)),
                                  inner=m.arm.inner_reach)
            t = reach(m, start, target, mode, rects, params, seed, constraints)
            out = {"points": np.round(m.arm.forward(t.postures), 5).tolist(), "success": t.success,
                   "reason": t.reason, "steps": t.steps,
                   "qop": None if not math.isfinite(t.qop) else round(t.qop, 4),
                   "path_length": round(t.path_length, 4), "fallback": t.fallback}
            if _field(body, "with_plan", True):
                out["plan"] = self._plan_view(target, mode, params, rects, constraints, start)
            return out

    def reach_batch(self, body: dict) -> dict:
        mode, params, rects, constraints = self._params(body)
        seed = check_int("seed", _field(body, "seed", 0))
        with self.lock.read():
            m = self._learned()
            starts = _array("starts", _field(body, "starts", required=True), (m.arm.n_joints,), MAX_BATCH)
            targets = _array("targets", _field(body, "targets", required=True), (2,), MAX_BATCH)
            r = run_batch(m, starts.reshape(-1, m.arm.n_joints), targets.reshape(-1, 2), "location", mode, rects,
                          params, seed=seed, threads=1, constraints=constraints)
        ok = r["reason"] == 0
        return {"trials": int(ok.size), "reached": int(ok.sum()),
                "qop": float(np.mean(r["qop"][ok])) if ok.any() else None,
                "steps": r["steps"].tolist(), "reason": r["reason"].tolist()}

    def save(self, body: dict) -> dict:
        """Write the model into save_dir; an existing file is replaced only with "overwrite": true."""
        name = _field(body, "filename", "surereach-explore.npz")
        if not isinstance(name, str) or not name.endswith(".npz") or Path(name).name != name or name.startswith("."):
            raise BadRequest(f"filename must be a plain file name ending in .npz, got {json.dumps(name)[:60]}")
        overwrite = _field(body, "overwrite", False)
        if not isinstance(overwrite, bool):
            raise BadRequest(f"overwrite must be true or false, got {json.dumps(overwrite)[:60]}")
        with self.lock.read():
            try:
                path = self.model.save(self.save_dir / name, overwrite=overwrite)
            except FileExists:
                raise BadRequest(f"{name} exists already; send \"overwrite\": true to replace it", 409) from None
        return {"path": str(path), "steps": self.model.steps}


# -- who may call ----------------------------------------------------------------------

def new_token() -> str:
    """A fresh random token (48 hex digits), as the server prints it in its URL."""
    return secrets.token_hex(24)


def is_loopback(host: str) -> bool:
    """Whether `host` (an address or "localhost") is reachable from this machine only."""
    if host.lower() == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def _is_wildcard(host: str) -> bool:
    return host.strip("[]") in ("", "0.0.0.0", "::")


def _host_port(value: str) -> tuple[str, int | None]:
    """A Host header's name and port ("[::1]:8765" -> ("::1", 8765)); port None if absent or bad."""
    value = value.strip().lower()
    if value.startswith("["):
        name, _, rest = value[1:].partition("]")
        port = rest[1:] if rest.startswith(":") else ""
    else:
        name, _, port = value.rpartition(":") if ":" in value else (value, "", "")
    return name, int(port) if port.isdigit() else None


class Guard:
    """ASGI middleware that lets in only the explorer's own page (and clients holding the token).

    Every request: its ``Host`` must name the address the server is bound to (loopback:
    also "localhost", "127.0.0.1" and "::1"; a wildcard bind accepts any name and relies on
    the token) and the port it listens on. Every ``/api/`` request besides: ``Origin``
    and ``Sec-Fetch-Site``, where sent, are the server's own; the token (None: not asked
    for) comes as ``?token=`` or ``Authorization: token ...``; a request with a body says
    ``Content-Type: application/json``. A refusal is a 403 with a one-line JSON error.
    """

    def __init__(self, app, bound_host: str, token: str | None) -> None:
        self.app, self.token = app, token
        host = bound_host.strip("[]").lower()
        if _is_wildcard(host):
            self.names = None
        elif is_loopback(host):
            self.names = {host, "localhost", "127.0.0.1", "::1"}
        else:
            self.names = {host}

    def refusal(self, scope) -> str | None:
        """Why this request is refused, in one line; None to let it in."""
        from starlette.datastructures import Headers, QueryParams
        headers = Headers(scope=scope)
        host = headers.get("host", "")
        name, port = _host_port(host)
        server = scope.get("server")
        if (self.names is not None and name not in self.names) or (server is not None and port != server[1]):
            return f"refused: Host {host!r} is not the address this server listens on"
        if not scope["path"].startswith("/api/"):
            return None                  # the page and its static files: the same for anyone
        origin = headers.get("origin")
        if origin is not None and origin.lower() != f"http://{host.lower()}":
            return f"refused: a request from another site's page (Origin {origin[:80]!r})"
        site = headers.get("sec-fetch-site")
        if site is not None and site not in ("same-origin", "none"):
            return f"refused: a request from another site's page (Sec-Fetch-Site {site[:40]!r})"
        if self.token is not None:
            given = QueryParams(scope.get("query_string", b"").decode("latin-1")).get("token")
            scheme, _, value = headers.get("authorization", "").partition(" ")
            if given is None and scheme.lower() == "token":
                given = value.strip()
            if given is None:
                return "refused: no token; open the URL the server printed (it ends in ?token=...)"
            if not hmac.compare_digest(given.encode("utf-8", "replace"), self.token.encode()):
                return "refused: wrong token; open the URL the server printed (it ends in ?token=...)"
        if scope["method"] not in ("GET", "HEAD"):
            media = headers.get("content-type", "").split(";")[0].strip().lower()
            if media != "application/json":
                return f"refused: a request body must be application/json, got {media[:60] or 'none'!r}"
        return None

    async def __call__(self, scope, receive, send) -> None:
        if scope["type"] == "http":
            why = self.refusal(scope)
            if why is not None:
                from starlette.responses import JSONResponse
                await JSONResponse({"error": why}, status_code=403)(scope, receive, send)
                return
        await self.app(scope, receive, send)


# -- the web application ---------------------------------------------------------------

def create_app(explorer: Explorer, token: str | None, host: str = "127.0.0.1"):
    """The Starlette application serving `explorer`, behind a `Guard` asking for `token`
    (None: none asked for) and a Host header naming `host`, the address it is bound to."""
    from starlette.applications import Starlette
    from starlette.concurrency import run_in_threadpool
    from starlette.requests import Request
    from starlette.responses import FileResponse, JSONResponse, Response
    from starlette.routing import Mount, Route
    from starlette.staticfiles import StaticFiles

    static = resources.files("surereach") / STATIC

    async def read_json(request: Request) -> dict:
        # read to the end even when too large (kept: MAX_BODY bytes), so that the client,
        # still sending, gets the answer rather than a reset connection
        chunks, size = [], 0
        async for chunk in request.stream():
            size += len(chunk)
            if size <= MAX_BODY:
                chunks.append(chunk)
        if size > MAX_BODY:
            raise BadRequest(f"request body larger than {MAX_BODY} bytes", 413)
        raw = b"".join(chunks)
        try:
            body = json.loads(raw or b"{}", parse_constant=lambda c: _reject_constant(c))
        except (ValueError, UnicodeDecodeError) as e:
            raise BadRequest(f"request body is not JSON: {e}") from None
        if not isinstance(body, dict):
            raise BadRequest("request body must be a JSON object")
        return body

    def answer(fn, *args):
        try:
            return JSONResponse(fn(*args))
        except BadRequest as e:
            return JSONResponse({"error": str(e)}, status_code=e.status)
        except SurereachError as e:
            return JSONResponse({"error": str(e)}, status_code=400)
        except Exception as e:       # a bug of ours: said in one line, and the server goes on
            return JSONResponse({"error": f"internal error: {type(e).__name__}: {e}"}, status_code=500)

    def post(fn):
        async def endpoint(request: Request) -> Response:
            try:
                body = await read_json(request)
            except BadRequest as e:
                return JSONResponse({"error": str(e)}, status_code=e.status)
            # the model work runs in a worker thread, so one request never holds up the others
            return await run_in_threadpool(answer, fn, body)
        return endpoint

    def get(fn):
        async def endpoint(request: Request) -> Response:
            return await run_in_threadpool(answer, fn)
        return endpoint

    async def index(request: Request) -> Response:
        return FileResponse(str(static / "index.html"))

    async def learn(request: Request) -> Response:
        try:
            body = await read_json(request)
        except BadRequest as e:
            return JSONResponse({"error": str(e)}, status_code=e.status)
        return answer(lambda b: explorer.learn(_field(b, "action", "start"), _field(b, "steps")), body)

    async def not_found(request: Request, exc) -> Response:
        status = getattr(exc, "status_code", 404)
        return JSONResponse({"error": f"{request.method} {request.url.path}: {getattr(exc, 'detail', 'not found')}"},
                            status_code=status)

    routes = [Route("/", index), Route("/api/state", get(explorer.state)), Route("/api/networks", get(explorer.networks)),
              Route("/api/arm", post(explorer.arm_points), methods=["POST"]),
              Route("/api/params", post(explorer.params), methods=["POST"]),
              Route("/api/plan", post(explorer.plan), methods=["POST"]),
              Route("/api/reach", post(explorer.reach), methods=["POST"]),
              Route("/api/reach_batch", post(explorer.reach_batch), methods=["POST"]),
              Route("/api/learn", learn, methods=["POST"]),
              Route("/api/save", post(explorer.save), methods=["POST"]),
              Mount("/static", StaticFiles(directory=str(static)), name="static")]
    return Guard(Starlette(routes=routes, exception_handlers={404: not_found, 405: not_found}), host, token)


def _reject_constant(name: str):
    raise ValueError(f"{name} is not a number this server accepts")


def serve(model_path=None, host: str = "127.0.0.1", port: int = 8765, open_browser: bool = True,
          learn_to: int = 100_000, ready=None, token: bool = True) -> None:
    """Run the explorer until Ctrl-C (port 0: any free port). `ready(url)` is called once
    the server listens, with the URL that carries the token. token=False (loopback only)
    lets in any program or user on this machine without one."""
    try:
        import uvicorn
    except ImportError:
        raise SurereachError("surereach explore needs the web server extra: pip install 'surereach[explore]'") from None
    loopback = is_loopback(host)
    if not token and not loopback:
        raise SurereachError(f"--no-token is for loopback only (127.0.0.1, localhost, ::1); serving on {host} "
                             "always asks for the token")
    port = check_int("port", port, 0)
    model = BodyModel.load(model_path) if model_path is not None else None
    secret = new_token() if token else None
    if not loopback:
        print(f"surereach explore: warning: serving on {host}, reachable from other machines: anyone who has the "
              "URL can reach, learn and save model files here, over plain HTTP", file=sys.stderr, flush=True)
    elif secret is None:
        print("surereach explore: no token: any program or user on this machine can use this server (web pages "
              "of other sites are still refused)", file=sys.stderr, flush=True)
    explorer = Explorer(model, learn_to)
    config = uvicorn.Config(create_app(explorer, secret, host), host=host, port=port, log_level="warning")
    server = uvicorn.Server(config)

    def announce():
        while not server.started:
            if server.should_exit:
                return
            time.sleep(0.05)
        bound = server.servers[0].sockets[0].getsockname()[1]        # port 0: the one the system chose
        shown = "127.0.0.1" if _is_wildcard(host) else (f"[{host}]" if ":" in host else host)
        url = f"http://{shown}:{bound}/" + (f"?token={secret}" if secret else "")
        print(f"surereach explore: serving on {url} (Ctrl-C stops)", flush=True)
        if ready is not None:
            ready(url)
        if open_browser:
            import webbrowser
            webbrowser.open(url)

    threading.Thread(target=announce, daemon=True).start()
    try:
        server.run()
    except KeyboardInterrupt:       # uvicorn shut down cleanly and passes Ctrl-C on: the normal way to stop
        pass
    finally:
        explorer.close()
    print("surereach explore: stopped", flush=True)
