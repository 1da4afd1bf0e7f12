// surereach explore: the page draws what the server computes and sends what the user does.
// No part of the model runs here: arm points, goal manifolds, activity and trajectories
// all come from the server (surereach.explore).
"use strict";

// the fields of the chosen controller's ReachParams, as the server describes them (/api/params)
let PARAMS = [];
const $ = (id) => document.getElementById(id);
const canvas = $("workspace");
const ctx = canvas.getContext("2d");

const view = {
  state: null, nets: null, start: null, startPoints: null, target: null, obstacles: [],
  plan: null, reach: null, frame: -1, drawing: null, dragJoint: -1, netVersion: -1, painted: false,
};

// the token the server printed in this page's URL; every API call carries it
const TOKEN = new URLSearchParams(window.location.search).get("token");

async function api(path, body) {
  const headers = TOKEN ? {"Authorization": "token " + TOKEN} : {};
  const opts = body === undefined ? {headers} : {method: "POST", body: JSON.stringify(body),
                                                 headers: {...headers, "Content-Type": "application/json"}};
  const r = await fetch(path, opts);
  const data = await r.json();
  if (!r.ok) {
    $("error").textContent = data.error || ("error " + r.status);
    const e = new Error(data.error);
    e.status = r.status;
    throw e;
  }
  $("error").textContent = "";
  return data;
}

// -- coordinates: the workspace square [-reach, reach]^2 fills the canvas ---------------
function scale() { return canvas.width / (2.1 * view.state.arm.reach); }
function toPx(p) { const s = scale(); return [canvas.width / 2 + p[0] * s, canvas.height / 2 - p[1] * s]; }
function toWorld(e) {
  const r = canvas.getBoundingClientRect();
  const x = (e.clientX - r.left) * canvas.width / r.width, y = (e.clientY - r.top) * canvas.height / r.height;
  const s = scale();
  return [(x - canvas.width / 2) / s, (canvas.height / 2 - y) / s];
}

function heat(a) {  // activity 0..1 -> a blue-to-yellow colour
  const h = 240 - 190 * a;
  return `hsl(${h}, 85%, ${35 + 25 * a}%)`;
}

function drawArm(points, style, width) {
  ctx.strokeStyle = style; ctx.lineWidth = width; ctx.beginPath();
  let p = toPx([0, 0]); ctx.moveTo(p[0], p[1]);
  for (const q of points) { p = toPx(q); ctx.lineTo(p[0], p[1]); }
  ctx.stroke();
}

function draw() {
  if (!view.state) return;
  ctx.clearRect(0, 0, canvas.width, canvas.height);
  const reachPx = view.state.arm.reach * scale(), c = toPx([0, 0]);
  ctx.strokeStyle = "#eee"; ctx.lineWidth = 1;
  ctx.beginPath(); ctx.arc(c[0], c[1], reachPx, 0, 2 * Math.PI); ctx.stroke();
  const nets = view.nets;
  if (nets && $("show-network").checked) {
    ctx.strokeStyle = "#d8d8d8"; ctx.lineWidth = 1; ctx.beginPath();
    for (const [i, j] of nets.hand_edges) {
      const a = toPx(nets.hand_nodes[i]), b = toPx(nets.hand_nodes[j]);
      ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]);
    }
    ctx.stroke();
    ctx.fillStyle = "#aaa";
    for (const n of nets.hand_nodes) { const p = toPx(n); ctx.fillRect(p[0] - 1.5, p[1] - 1.5, 3, 3); }
  }
  const plan = view.plan;
  if (nets && plan && $("show-activity").checked && plan.activity.length === nets.posture_hands.length) {
    nets.posture_hands.forEach((h, k) => {
      const a = plan.activity[k];
      if (a <= 0) return;
      const p = toPx(h); ctx.fillStyle = heat(a); ctx.fillRect(p[0] - 2, p[1] - 2, 4, 4);
    });
  }
  if (nets && plan && $("show-inhibited").checked) {
    ctx.fillStyle = "rgba(200, 0, 0, 0.6)";
    for (const k of plan.inhibited) { const p = toPx(nets.posture_hands[k]); ctx.fillRect(p[0] - 1.5, p[1] - 1.5, 3, 3); }
  }
  if (plan && $("show-ghosts").checked) {
    const top = Math.max(...plan.ghosts.map((g) => g.activation), 1e-9);
    for (const g of plan.ghosts) drawArm(g.points, `rgba(30, 120, 60, ${0.15 + 0.5 * g.activation / top})`, 2);
  }
  ctx.fillStyle = "rgba(90, 90, 110, 0.55)";
  for (const o of view.obstacles.concat(view.drawing ? [view.drawing] : [])) {
    const a = toPx([Math.min(o[0], o[2]), Math.max(o[1], o[3])]), b = toPx([Math.max(o[0], o[2]), Math.min(o[1], o[3])]);
    ctx.fillRect(a[0], a[1], b[0] - a[0], b[1] - a[1]);
  }
  const r = view.reach;
  if (r && view.frame >= 0) {
    ctx.strokeStyle = "#c60"; ctx.lineWidth = 1.5; ctx.beginPath();
    for (let s = 0; s <= view.frame; s++) {
      const h = toPx(r.points[s][r.points[s].length - 1]);
      if (s === 0) ctx.moveTo(h[0], h[1]); else ctx.lineTo(h[0], h[1]);
    }
    ctx.stroke();
    drawArm(r.points[view.frame], "#24323f", 4);
  } else if (view.startPoints) {
    drawArm(view.startPoints, "#24323f", 4);
    ctx.fillStyle = "#24323f";
    for (const q of view.startPoints) { const p = toPx(q); ctx.beginPath(); ctx.arc(p[0], p[1], 4, 0, 2 * Math.PI); ctx.fill(); }
  }
  if (view.target) {
    const t = toPx(view.target); ctx.strokeStyle = "#d00"; ctx.lineWidth = 2.5; ctx.beginPath();
    ctx.moveTo(t[0] - 8, t[1] - 8); ctx.lineTo(t[0] + 8, t[1] + 8); ctx.moveTo(t[0] - 8, t[1] + 8); ctx.lineTo(t[0] + 8, t[1] - 8);
    ctx.stroke();
  }
  if (!view.painted && nets) {
    view.painted = true;
    document.body.dataset.firstPaintMs = performance.now().toFixed(0);
  }
}

// -- talking to the server -------------------------------------------------------------
function requestBody() {
  const params = {controller: $("controller").value};
  for (const p of PARAMS) {
    const v = $("p-" + p.name).value;
    if (v === "" || String(v) === String(p.default)) continue;   // the server fills in defaults
    params[p.name] = p.kind === "choice" ? v : p.kind === "integer" ? parseInt(v, 10) : parseFloat(v);
  }
  return {mode: $("mode").value, params, obstacles: view.obstacles.map(normRect),
          seed: parseInt($("seed").value || "0", 10), constraints: constraintsBody()};
}
// "2 0" -> [2, 0]; "1 0.5 1.5; 2 -1 0" -> [[1, 0.5, 1.5], [2, -1, 0]]: the server checks them
function numbers(text) { return text.trim() === "" ? [] : text.trim().split(/[\s,]+/).map(Number); }
function constraintsBody() {
  const ranges = $("ranges").value.split(";").map(numbers).filter((r) => r.length > 0);
  return {freeze: numbers($("freeze").value), ranges};
}
function normRect(o) { return [Math.min(o[0], o[2]), Math.min(o[1], o[3]), Math.max(o[0], o[2]), Math.max(o[1], o[3])]; }

async function setStart(q) {
  const r = await api("/api/arm", {posture: q});
  view.start = q; view.startPoints = r.points; view.reach = null; view.frame = -1;
  $("start").value = q.map((a) => a.toFixed(3)).join(", ");
  draw();
}

async function updatePlan() {
  if (!view.target || !view.state.posture_nodes) return;
  const body = requestBody(); body.target = view.target; body.start = view.start;
  try { view.plan = await api("/api/plan", body); } catch (e) { view.plan = null; }
  draw();
}

async function doReach() {
  if (!view.target) { $("error").textContent = "set a target first (tool: target, click in the workspace)"; return; }
  const t0 = performance.now();
  const body = requestBody(); body.start = view.start; body.target = view.target;
  document.body.dataset.anim = "waiting";
  $("outcome").textContent = "";
  let r;
  try { r = await api("/api/reach", body); } catch (e) { document.body.dataset.anim = "error"; return; }
  view.reach = r; view.plan = r.plan; view.frame = 0;
  document.body.dataset.reachLatencyMs = (performance.now() - t0).toFixed(0);
  document.body.dataset.anim = "running";
  document.body.dataset.reason = r.reason;
  document.body.dataset.steps = r.steps;
  const perFrame = Math.max(1, Math.ceil(r.steps / 150));
  const step = () => {
    if (view.reach !== r) return;
    view.frame = Math.min(view.frame + perFrame, r.steps);
    draw();
    if (view.frame < r.steps) { requestAnimationFrame(step); return; }
    const qop = r.qop === null ? "n/a" : r.qop.toFixed(2);
    $("outcome").textContent = `${r.reason}: ${r.steps} steps, QoP ${qop}`;
    document.body.dataset.anim = "done";
  };
  draw();
  requestAnimationFrame(step);
}

async function poll() {
  try {
    const s = await api("/api/state");
    const first = view.state === null;
    view.state = s;
    $("status").textContent = `${s.steps.toLocaleString()} learning steps · ${s.posture_nodes} posture nodes · `
      + `${s.hand_nodes} hand nodes` + (s.learning ? ` · learning ${s.rate.toLocaleString()} steps/s` : "");
    $("learn").textContent = s.learning ? "Pause" : "Learn";
    $("learn-state").textContent = s.error || (s.learning ? `to ${s.learn_to.toLocaleString()}` : "");
    if (first) await setup(s);
    if (s.version !== view.netVersion && (!s.learning || performance.now() - (view.netTime || 0) > 800)) {
      view.netVersion = s.version; view.netTime = performance.now();
      view.nets = await api("/api/networks");
      if (view.target && !view.reach) await updatePlan(); else draw();
    }
  } catch (e) {
    if (e.status === 403) { $("status").textContent = "the server refused this page (below)"; return; }
    $("status").textContent = "server not answering";
  }
  setTimeout(poll, view.state && view.state.learning ? 400 : 1000);
}

async function setup(s) {
  for (const m of s.modes) $("mode").add(new Option(m, m));
  for (const c of s.controllers) $("controller").add(new Option(c, c));
  $("learn-to").value = s.learn_to;
  await showParams();
  await setStart(Array(s.arm.n_joints).fill(0).map((_, j) => (j === 0 ? 0.3 : 0.5)));
}

// the form of the chosen controller's parameters; a value typed for a field the next
// controller also reads is kept
async function showParams() {
  const r = await api("/api/params", {controller: $("controller").value});
  const box = $("params"), kept = {};
  for (const p of PARAMS) kept[p.name] = $("p-" + p.name).value;
  box.replaceChildren();
  PARAMS = r.params;
  for (const p of PARAMS) {
    const label = document.createElement("label");
    label.textContent = p.name + " ";
    label.title = p.owner === "shared" ? "every controller's" : "the " + p.owner + " controller's own";
    let input;
    if (p.kind === "choice") {
      input = document.createElement("select");
      for (const c of p.choices) input.add(new Option(c, c));
    } else {
      input = document.createElement("input");
      input.type = "number"; input.step = p.kind === "integer" ? "1" : "any";
      if (p.lo !== null) input.min = p.lo;
      if (p.hi !== null) input.max = p.hi;
    }
    input.id = "p-" + p.name;
    input.value = kept[p.name] !== undefined ? kept[p.name] : p.default;
    input.addEventListener("change", updatePlan);
    label.appendChild(input); box.appendChild(label);
  }
}

// -- the user's input -----------------------------------------------------------------
function tool() { return document.querySelector("input[name=tool]:checked").value; }

canvas.addEventListener("mousedown", (e) => {
  const w = toWorld(e);
  if (tool() === "obstacle") view.drawing = [w[0], w[1], w[0], w[1]];
  if (tool() === "start" && view.startPoints) {
    let best = -1, bd = 0.15;
    view.startPoints.forEach((p, k) => { const d = Math.hypot(p[0] - w[0], p[1] - w[1]); if (d < bd) { bd = d; best = k; } });
    view.dragJoint = best;
  }
});
canvas.addEventListener("mousemove", (e) => {
  const w = toWorld(e);
  if (view.drawing) { view.drawing[2] = w[0]; view.drawing[3] = w[1]; draw(); }
  if (view.dragJoint >= 0) {
    // turn joint k so its segment points at the mouse; the server computes the arm
    const k = view.dragJoint, pts = view.startPoints, base = k === 0 ? [0, 0] : pts[k - 1];
    const before = k === 0 ? 0 : view.start.slice(0, k).reduce((a, b) => a + b, 0);
    const q = view.start.slice();
    q[k] = Math.atan2(w[1] - base[1], w[0] - base[0]) - before;
    q[k] = Math.atan2(Math.sin(q[k]), Math.cos(q[k]));
    const [lo, hi] = view.state.arm.limits[k];
    q[k] = Math.min(Math.max(q[k], lo), hi);
    setStart(q).catch(() => {});
  }
});
canvas.addEventListener("mouseup", (e) => {
  const w = toWorld(e);
  if (view.drawing) {
    const o = view.drawing; view.drawing = null;
    if (Math.abs(o[2] - o[0]) < 0.02 && Math.abs(o[3] - o[1]) < 0.02) {
      // a click: remove the obstacle under it
      view.obstacles = view.obstacles.filter((r) => { const n = normRect(r); return !(w[0] >= n[0] && w[0] <= n[2] && w[1] >= n[1] && w[1] <= n[3]); });
    } else view.obstacles.push(o);
    updatePlan();
  } else if (view.dragJoint >= 0) {
    view.dragJoint = -1;
  } else if (tool() === "target") {
    view.target = w; view.reach = null; view.frame = -1;
    updatePlan();
  }
});

$("reach").addEventListener("click", doReach);
$("mode").addEventListener("change", updatePlan);
for (const id of ["freeze", "ranges"]) $(id).addEventListener("change", updatePlan);
$("controller").addEventListener("change", () => showParams().then(updatePlan).catch(() => {}));
for (const id of ["show-network", "show-activity", "show-ghosts", "show-inhibited"]) $(id).addEventListener("change", draw);
$("clear-obstacles").addEventListener("click", () => { view.obstacles = []; updatePlan(); });
$("set-start").addEventListener("click", () => {
  const q = $("start").value.split(/[ ,]+/).filter((x) => x).map(Number);
  setStart(q).catch(() => {});
});
$("random-start").addEventListener("click", () => {
  const q = view.state.arm.limits.map(([lo, hi]) => lo + Math.random() * (hi - lo));
  setStart(q).catch(() => {});
});
$("learn").addEventListener("click", async () => {
  const s = view.state;
  const to = parseInt($("learn-to").value || "0", 10);
  await api("/api/learn", s.learning ? {action: "pause"} : {action: "start", steps: to});
});
$("save").addEventListener("click", async () => {
  const filename = $("filename").value;
  let r;
  try {
    r = await api("/api/save", {filename});
  } catch (e) {
    if (e.status !== 409 || !window.confirm(`${filename} exists already. Replace it?`)) return;
    r = await api("/api/save", {filename, overwrite: true});
  }
  $("saved").textContent = `saved ${r.path} (${r.steps.toLocaleString()} steps)`;
});

poll();
