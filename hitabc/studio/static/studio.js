// hitabc studio: draws the frames the server streams, sends the trainer's commands.
"use strict";

const token = new URLSearchParams(location.search).get("token") || "";
const $ = (id) => document.getElementById(id);
const canvas = $("canvas");
const ctx = canvas.getContext("2d");
const TYPE_COLOURS = ["#1f3a93", "#c0392b", "#117a65", "#7d3c98", "#b9770e", "#2e4053"];

const ui = {
  scene: null, frame: null, framesIn: 0, streamFps: 0, status: null, view: null, drawn: 0, fpsCount: 0, fps: 0,
  replay: null, replayIndex: 0, replayPlaying: false, svgFor: null, error: "",
};
window.studio = ui; // for tests and the curious

// -- talking to the server -------------------------------------------------------------
async function api(path, body) {
  const opts = { headers: { "X-Studio-Token": token } };
  if (body !== undefined) {
    opts.method = "POST";
    opts.headers["Content-Type"] = "application/json";
    opts.body = JSON.stringify(body);
  }
  const r = await fetch(path, opts);
  const type = r.headers.get("content-type") || "";
  const data = type.includes("json") ? await r.json() : await r.text();
  if (!r.ok) throw new Error((data && data.error) || String(data));
  return data;
}

async function command(op, args = {}) {
  try {
    const status = await api("api/command", { op, ...args });
    ui.error = "";
    applyStatus(status);
    return status;
  } catch (e) {
    ui.error = e.message;
    showMessages();
    return null;
  }
}

function applyStatus(status) {
  ui.status = status;
  if (status.scene) setScene(status.scene);
  if (status.frame) { status.frame.playing = status.playing; status.frame.speed = status.speed; ui.frame = status.frame; }
  if (status.samples) renderSamples(status.samples);
  if (status.explain !== undefined) $("explain").textContent = status.explain || "(not trained yet)";
  refreshSvg();
  renderPanel();
}

function connect() {
  const proto = location.protocol === "https:" ? "wss" : "ws";
  const ws = new WebSocket(`${proto}://${location.host}/ws?token=${encodeURIComponent(token)}`);
  ws.onmessage = (ev) => {
    const msg = JSON.parse(ev.data);
    if (msg.frame) {
      ui.framesIn++;
      const before = ui.frame;
      ui.frame = msg.frame;
      if (!before || before.samples !== msg.frame.samples || before.trained !== msg.frame.trained
          || before.episode !== msg.frame.episode) {
        refreshStatus();
      }
      renderPanel();
    }
  };
  ws.onclose = () => setTimeout(connect, 1000);
}

let refreshing = false;
async function refreshStatus() {
  if (refreshing) return;
  refreshing = true;
  try { applyStatus(await api("api/status")); } finally { refreshing = false; }
}

async function refreshSvg() {
  const s = ui.status;
  if (!s || !s.scene || !s.scene.behavior) { $("hfa").innerHTML = ""; return; }
  const key = `${s.scene.behavior}|${s.explain}`;
  if (ui.svgFor === key) return;
  ui.svgFor = key;
  const svg = await api("api/svg");
  $("hfa").innerHTML = svg.replace(/^<\?xml[^>]*>\s*/, "").replace(/<!DOCTYPE[^>]*>\s*/, "");
}

// -- the scene and the view --------------------------------------------------------------
function setScene(scene) {
  const changed = !ui.scene || ui.scene.episode !== scene.episode || ui.scene.behavior !== scene.behavior;
  ui.scene = scene;
  if (changed) ui.view = null;
  $("behavior").innerHTML = (scene.behaviors || []).map(
    (b) => `<option ${b === scene.behavior ? "selected" : ""}>${b}</option>`).join("");
  $("behavior-box").hidden = !(scene.behaviors || []).length;
  const training = scene.mode === "training" || scene.mode === "testing";
  for (const id of ["modes", "train", "save-demos", "buttons-box", "samples-box", "explain-box", "hfa-box"]) {
    $(id).hidden = !training;
  }
  $("save-library").hidden = $("library-path").hidden = !training;
  for (const b of document.querySelectorAll("#modes button")) {
    b.classList.toggle("active", b.dataset.mode === scene.mode);
  }
  $("buttons").innerHTML = (scene.buttons || []).map(
    (b) => `<button data-state="${b.state}" data-key="${b.key}"><kbd>${b.key}</kbd>${b.state}</button>`).join("");
  for (const b of document.querySelectorAll("#buttons button")) {
    b.onclick = () => press(b.dataset.state);
  }
  const ctl = scene.ctl_type || [];
  $("controllers").innerHTML = ctl.length ? "controllers: " + ctl.map(
    (t, i) => `<button data-ctl="${i}">${t} ${i}</button>`).join("") : "";
  for (const b of document.querySelectorAll("#controllers button")) {
    b.onclick = () => command("select", { kind: "controller", index: Number(b.dataset.ctl) });
  }
}

function worldBox(frame) {
  // the agents and markers, padded, at least 30 units across
  let x0 = Infinity, y0 = Infinity, x1 = -Infinity, y1 = -Infinity;
  const add = (x, y) => { x0 = Math.min(x0, x); y0 = Math.min(y0, y); x1 = Math.max(x1, x); y1 = Math.max(y1, y); };
  for (let i = 0; i < frame.x.length; i++) add(frame.x[i], frame.y[i]);
  for (const [, p] of Object.entries(ui.scene.markers || {})) add(p[0], p[1]);
  for (const o of ui.scene.obstacles || []) { add(o[0] - o[2], o[1] - o[2]); add(o[0] + o[2], o[1] + o[2]); }
  for (const b of ui.scene.boxes || []) { add(b[0], b[1]); add(b[2], b[3]); }
  if (!isFinite(x0)) { x0 = 0; y0 = 0; x1 = ui.scene.width || 100; y1 = ui.scene.height || 100; }
  const side = Math.max(30, x1 - x0, y1 - y0) * 1.25;
  return { cx: (x0 + x1) / 2, cy: (y0 + y1) / 2, side };
}

function updateView(frame) {
  const want = worldBox(frame);
  if (!ui.view) { ui.view = want; return; }
  const v = ui.view, k = 0.08;
  // grow at once (nothing leaves the picture), shrink and pan smoothly
  v.side = want.side > v.side ? want.side : v.side + (want.side - v.side) * k;
  v.cx += (want.cx - v.cx) * k * 2;
  v.cy += (want.cy - v.cy) * k * 2;
}

function toCanvas(x, y) {
  const v = ui.view, s = canvas.width / v.side;
  return [(x - v.cx) * s + canvas.width / 2, canvas.height / 2 - (y - v.cy) * s];
}

function fromCanvas(px, py) {
  const v = ui.view, s = canvas.width / v.side;
  return [(px - canvas.width / 2) / s + v.cx, v.cy - (py - canvas.height / 2) / s];
}

// -- drawing -------------------------------------------------------------------------------
function draw() {
  const frame = currentFrame();
  if (frame && ui.scene) {
    updateView(frame);
    drawFrame(frame);
    ui.fpsCount++;
  }
  requestAnimationFrame(draw);
}

function currentFrame() {
  if (ui.replay) return ui.replay.frames[ui.replayIndex];
  return ui.frame;
}

function drawFrame(f) {
  const scene = ui.scene;
  const s = canvas.width / ui.view.side;
  ctx.fillStyle = "#ffffff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  // field edge
  const [fx0, fy0] = toCanvas(0, scene.height || 0);
  const [fx1, fy1] = toCanvas(scene.width || 0, 0);
  ctx.strokeStyle = "#ddd";
  ctx.strokeRect(fx0, fy0, fx1 - fx0, fy1 - fy0);
  for (const o of scene.obstacles || []) {
    const [ox, oy] = toCanvas(o[0], o[1]);
    ctx.fillStyle = "#999";
    ctx.beginPath(); ctx.arc(ox, oy, o[2] * s, 0, 2 * Math.PI); ctx.fill();
  }
  for (const b of scene.boxes || []) {
    // an axis-aligned box (x0, y0, x1, y1): its top-left corner on the canvas is (x0, y1)
    const [bx, by] = toCanvas(b[0], b[3]);
    ctx.fillStyle = "#999";
    ctx.fillRect(bx, by, (b[2] - b[0]) * s, (b[3] - b[1]) * s);
  }
  for (const [name, p] of Object.entries(scene.markers || {})) {
    const [mx, my] = toCanvas(p[0], p[1]);
    ctx.strokeStyle = "#c0392b"; ctx.lineWidth = 2;
    ctx.beginPath(); ctx.moveTo(mx - 7, my - 7); ctx.lineTo(mx + 7, my + 7);
    ctx.moveTo(mx + 7, my - 7); ctx.lineTo(mx - 7, my + 7); ctx.stroke();
    ctx.fillStyle = "#c0392b"; ctx.font = "11px sans-serif"; ctx.fillText(name, mx + 9, my - 6);
  }
  const sel = f.selected;
  // controllers: each one's members joined to their centre
  const ctlOf = scene.controller || [];
  const centres = {};
  for (let i = 0; i < f.x.length; i++) {
    const c = ctlOf[i];
    if (c === undefined || c < 0) continue;
    (centres[c] = centres[c] || []).push(i);
  }
  ctx.lineWidth = 1;
  for (const [c, members] of Object.entries(centres)) {
    const mx = members.reduce((a, i) => a + f.x[i], 0) / members.length;
    const my = members.reduce((a, i) => a + f.y[i], 0) / members.length;
    const [cx, cy] = toCanvas(mx, my);
    const chosen = sel && sel.kind === "controller";
    ctx.strokeStyle = chosen ? "rgba(240,160,0,0.8)" : "rgba(0,0,0,0.08)";
    for (const i of members) {
      const [ax, ay] = toCanvas(f.x[i], f.y[i]);
      ctx.beginPath(); ctx.moveTo(cx, cy); ctx.lineTo(ax, ay); ctx.stroke();
    }
    ctx.fillStyle = chosen ? "#f0a000" : "#bbb";
    ctx.fillRect(cx - 4, cy - 4, 8, 8);
  }
  // the selected agent's targets
  if (sel && sel.kind === "agent" && sel.targets && sel.index < f.x.length) {
    const [ax, ay] = toCanvas(f.x[sel.index], f.y[sel.index]);
    ctx.setLineDash([4, 4]); ctx.strokeStyle = "#e67e22";
    for (const t of sel.targets) {
      const [tx, ty] = toCanvas(t.x, t.y);
      ctx.beginPath(); ctx.moveTo(ax, ay); ctx.lineTo(tx, ty); ctx.stroke();
      ctx.fillStyle = "#e67e22"; ctx.fillText(t.name, tx + 6, ty + 12);
    }
    ctx.setLineDash([]);
  }
  const r = Math.max(3, (scene.radius || 0.5) * s);
  const types = scene.type || [];
  const members = sel && sel.kind === "controller" ? new Set(sel.members || []) : null;
  for (let i = 0; i < f.x.length; i++) {
    const [x, y] = toCanvas(f.x[i], f.y[i]);
    ctx.fillStyle = f.palette[f.label[i]] || "#888";
    ctx.strokeStyle = TYPE_COLOURS[(types[i] || 0) % TYPE_COLOURS.length];
    ctx.lineWidth = 2;
    ctx.beginPath(); ctx.arc(x, y, r, 0, 2 * Math.PI); ctx.fill(); ctx.stroke();
    const h = f.h[i];
    ctx.beginPath(); ctx.moveTo(x, y); ctx.lineTo(x + Math.cos(h) * r * 2, y - Math.sin(h) * r * 2);
    ctx.stroke();
    if ((sel && sel.kind === "agent" && sel.index === i) || (members && members.has(i))) {
      ctx.strokeStyle = "#f0a000"; ctx.lineWidth = 3;
      ctx.beginPath(); ctx.arc(x, y, r + 4, 0, 2 * Math.PI); ctx.stroke();
    }
  }
  // legend of the states in view
  ctx.font = "11px sans-serif";
  let ly = 14;
  const counts = {};
  for (const l of f.label) counts[l] = (counts[l] || 0) + 1;
  for (const [label, n] of Object.entries(counts)) {
    ctx.fillStyle = f.palette[label] || "#888";
    ctx.fillRect(8, ly - 9, 10, 10);
    ctx.fillStyle = "#333"; ctx.fillText(`${label} (${n})`, 22, ly);
    ly += 14;
  }
  ctx.lineWidth = 1;
}

setInterval(() => {
  ui.fps = ui.fpsCount; ui.fpsCount = 0;
  ui.streamFps = ui.framesIn; ui.framesIn = 0;
  showInfo();
}, 1000);

function showInfo() {
  const f = currentFrame();
  if (!f) return;
  const parts = [`tick ${f.tick}`];
  if (ui.scene && ui.scene.seed !== undefined) parts.push(`seed ${ui.scene.seed}`, `episode ${f.episode}`);
  if (f.done) parts.push("done");
  if (f.samples !== undefined) parts.push(`${f.samples} samples`);
  parts.push(ui.replay ? `${ui.fps} fps` : `${ui.streamFps} frames/s streamed, ${ui.fps} drawn`);
  $("info").textContent = parts.join(" · ");
  $("play").textContent = f.playing ? "Pause" : "Play";
}

// -- the side panel ----------------------------------------------------------------------
function renderPanel() {
  showInfo();
  showMessages();
  const f = ui.frame;
  if (!f || ui.replay) return;
  const sel = f.selected;
  if (!sel) { $("panel").textContent = "click an agent"; return; }
  $("selected-title").textContent = `${sel.kind} ${sel.index} (${sel.type})${sel.done ? " · done" : ""}`;
  $("panel").innerHTML = sel.levels.map((lv, i) => `
    <div class="level ${i === sel.trained_level ? "trained" : ""}" data-level="${i}" data-behavior="${lv.behavior || ""}">
      <div><b>${i}</b> ${lv.instance} · <span class="state">${lv.state}</span></div>
      ${lv.features.map((ft) => `<div class="feature" data-name="${ft.name}" data-value="${ft.value}">${ft.name} = ${ft.value}</div>`).join("")}
    </div>`).join("") || "<i>no behavior running</i>";
  const current = sel.trained_level === null ? null : sel.levels[sel.trained_level].state;
  for (const b of document.querySelectorAll("#buttons button")) {
    b.classList.toggle("current", b.dataset.state === current);
  }
  lightSvg(current);
}

function lightSvg(state) {
  for (const g of document.querySelectorAll("#hfa g.node")) {
    const title = g.querySelector("title");
    const on = title && title.textContent === state;
    for (const shape of g.querySelectorAll("ellipse, polygon, path")) {
      if (on) shape.setAttribute("fill", "#f0c040");
      else if (shape.getAttribute("fill") === "#f0c040") shape.setAttribute("fill", "none");
    }
  }
}

function showMessages() {
  const f = ui.frame;
  const lines = (f && f.messages) || [];
  $("messages").innerHTML = (ui.error ? `<div class="error">${ui.error}</div>` : "")
    + lines.slice(-5).map((m) => `<div>${m}</div>`).join("");
}

function renderSamples(rows) {
  $("sample-count").textContent = `(${rows.length})`;
  const body = $("samples").querySelector("tbody");
  body.innerHTML = rows.slice().reverse().map((s) => `
    <tr class="${s.file ? "loaded" : "new"}" data-index="${s.index}" title="${s.file || "this session"}">
      <td>${s.index}</td><td>${s.episode}</td><td>${s.step}</td><td>${s.agent}</td>
      <td>${s.state} → ${s.next_state}</td><td>${s.kind}</td><td>${s.features.join(", ")}</td>
      <td><button data-delete="${s.index}" title="delete">✕</button></td></tr>`).join("");
  for (const b of body.querySelectorAll("button[data-delete]")) {
    b.onclick = () => command("delete", { index: Number(b.dataset.delete) });
  }
}

// -- the trainer's input ------------------------------------------------------------------
function press(state) { return command("press", { state }); }

function keyState(key) {
  const b = document.querySelector(`#buttons button[data-key="${key}"]`);
  return b ? b.dataset.state : null;
}

document.addEventListener("keydown", (ev) => {
  if (ev.target instanceof HTMLInputElement || ev.target instanceof HTMLSelectElement) return;
  if (ev.ctrlKey || ev.metaKey || ev.altKey) return;
  if (ui.replay) {
    if (ev.key === " ") { ev.preventDefault(); ui.replayPlaying = !ui.replayPlaying; }
    return;
  }
  const f = ui.frame;
  if (ev.key === " ") { ev.preventDefault(); command(f && f.playing ? "pause" : "play"); }
  else if (ev.key === ".") command("step");
  else if (ev.key === "Enter") { ev.preventDefault(); command("train"); }
  else if (ev.key === "Escape") command("mode", { mode: "training" });
  else if (ev.key === "Backspace") { ev.preventDefault(); command("undo"); }
  else if (ev.key === "R") command("reset");
  else {
    const state = keyState(ev.key);
    if (state) { ev.preventDefault(); press(state); }
  }
});

canvas.addEventListener("click", (ev) => {
  const f = currentFrame();
  if (!f || !ui.view || ui.replay) return;
  const rect = canvas.getBoundingClientRect();
  const [x, y] = fromCanvas((ev.clientX - rect.left) * canvas.width / rect.width,
    (ev.clientY - rect.top) * canvas.height / rect.height);
  let best = -1, bestD = Infinity;
  for (let i = 0; i < f.x.length; i++) {
    const d = Math.hypot(f.x[i] - x, f.y[i] - y);
    if (d < bestD) { bestD = d; best = i; }
  }
  if (best >= 0) command("select", { kind: "agent", index: best });
});

$("play").onclick = () => command(ui.frame && ui.frame.playing ? "pause" : "play");
$("step").onclick = () => command("step");
$("speed").onchange = () => command("speed", { speed: Number($("speed").value) });
$("reset").onclick = () => command("reset");
$("train").onclick = () => command("train");
$("save-demos").onclick = () => command("save_demos");
$("save-library").onclick = () => command("save_library", { path: $("library-path").value });
$("behavior").onchange = () => command("behavior", { behavior: $("behavior").value });
for (const b of document.querySelectorAll("#modes button")) {
  b.onclick = () => command("mode", { mode: b.dataset.mode });
}

// -- replays -------------------------------------------------------------------------------
async function startReplay() {
  const data = await api("api/replay");
  ui.replay = data;
  setScene(data.scene);
  $("scrub-box").hidden = false;
  for (const id of ["play", "step", "reset", "speed"]) $(id).hidden = true;
  $("speed").parentElement.hidden = true;
  $("panel").textContent = "replay of " + data.scene.path;
  const scrub = $("scrubber");
  scrub.max = String(data.frames.length - 1);
  scrub.oninput = () => { ui.replayIndex = Number(scrub.value); showTick(); };
  $("replay-play").onclick = () => { ui.replayPlaying = !ui.replayPlaying; };
  setInterval(() => {
    if (!ui.replayPlaying) return;
    ui.replayIndex = (ui.replayIndex + 1) % data.frames.length;
    scrub.value = String(ui.replayIndex);
    showTick();
  }, 1000 / 30);
  showTick();
}

function showTick() {
  const f = ui.replay.frames[ui.replayIndex];
  $("scrub-tick").textContent = `tick ${f.tick}`;
  $("replay-play").textContent = ui.replayPlaying ? "Pause" : "Play";
  showInfo();
}

async function start() {
  const status = await api("api/status");
  if (status.scene && status.scene.replay) {
    await startReplay();
  } else {
    applyStatus(status);
    connect();
  }
  requestAnimationFrame(draw);
}

start();

// a clicked button gives the focus back, so that Space and Enter stay the studio's keys
document.addEventListener("click", (ev) => {
  const b = ev.target instanceof Element ? ev.target.closest("button") : null;
  if (b) b.blur();
});
