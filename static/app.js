// The landing page: list scenarios, run one headless, plot the paper's figures for its run.
// Everything comes from the JSON API of this server; plotly.js is served by it too.
"use strict";

const MODE_COLORS = {
  cruise: "#1f77b4", avoid: "#d62728", coast: "#ff7f0e", approach: "#2ca02c", arrived: "#7f7f7f",
};
const OBSTACLE_COLORS = ["#8c564b", "#9467bd", "#e377c2", "#17becf", "#bcbd22", "#7f7f7f"];
const PLOT_CONFIG = { responsive: true, displaylogo: false };
// Titles sit at the left and the toolbar stands upright at the right, so that the toolbar
// never covers a title.
const TITLE = (text) => ({ text, font: { size: 14 }, x: 0.01, xanchor: "left", xref: "container" });
const MODEBAR = { orientation: "v" };

const $ = (sel) => document.querySelector(sel);

function setState(state, message) {
  document.body.dataset.state = state;
  if (message !== undefined) $("#status").textContent = message;
}

async function api(path, options) {
  const response = await fetch(path, options);
  const text = await response.text();
  let body = null;
  try { body = text ? JSON.parse(text) : null; } catch { body = { detail: text }; }
  if (!response.ok) {
    const detail = body && body.detail ? body.detail : response.statusText;
    throw new Error(`${response.status}: ${detail}`);
  }
  return body;
}

function fmt(x, digits = 2) {
  return x === null || x === undefined ? "–" : Number(x).toFixed(digits);
}

function cell(row, text, cls) {
  const td = document.createElement("td");
  td.textContent = text;
  if (cls) td.className = cls;
  row.appendChild(td);
  return td;
}

function button(label, cls, onClick) {
  const b = document.createElement("button");
  b.type = "button";
  b.textContent = label;
  b.className = cls;
  b.addEventListener("click", onClick);
  return b;
}

// --- scenarios and runs ---------------------------------------------------------

async function loadHealth() {
  const health = await api("/api/health");
  if (health.viewer_url) {
    const link = $("#viewer-link");
    link.href = health.viewer_url;
    link.hidden = false;
  }
}

async function loadScenarios() {
  const items = await api("/api/scenarios");
  const body = $("#scenarios tbody");
  body.replaceChildren();
  for (const item of items) {
    const tr = document.createElement("tr");
    tr.dataset.name = item.name;
    cell(tr, item.name, "mono");
    cell(tr, item.error ? `broken: ${item.error}` : item.title, item.error ? "error" : "");
    cell(tr, String(item.obstacles));
    const actions = cell(tr, "");
    if (!item.error) {
      actions.appendChild(button("Run", "run", () => runHeadless(item.name)));
      actions.appendChild(button("Fly live", "live secondary", () => flyLive(item.name)));
    }
    body.appendChild(tr);
  }
  if (!items.length) body.innerHTML = '<tr><td colspan="4">The scenarios folder is empty.</td></tr>';
}

async function loadRecent() {
  const runs = await api("/api/runs?limit=20");
  const body = $("#recent tbody");
  body.replaceChildren();
  for (const run of runs) {
    const tr = document.createElement("tr");
    tr.dataset.id = run.id;
    const idCell = cell(tr, "", "mono");
    const a = document.createElement("a");
    a.href = `#run=${run.id}`;
    a.textContent = run.id;
    idCell.appendChild(a);
    cell(tr, run.created.replace("T", " ").replace("+00:00", ""));
    cell(tr, run.scenario, "mono");
    cell(tr, run.outcome, `outcome-${run.outcome}`);
    cell(tr, fmt(run.arrival_time));
    cell(tr, fmt(run.min_clearance, 3));
    const replay = cell(tr, "");
    replay.appendChild(button("Replay", "replay secondary", () => replayLive(run.id)));
    body.appendChild(tr);
  }
}

async function runHeadless(name) {
  setState("running", `Running ${name} headless…`);
  try {
    const run = await api("/api/runs", {
      method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify({ name }),
    });
    history.replaceState(null, "", `#run=${run.id}`);
    await showRun(run.id, run);
    loadRecent().catch(() => {});
  } catch (err) {
    setState("error", `Run failed: ${err.message}`);
  }
}

async function flyLive(name) {
  try {
    await api("/api/session/load", {
      method: "POST", headers: { "content-type": "application/json" },
      body: JSON.stringify({ name, play: true }),
    });
    setState(document.body.dataset.state === "ready" ? "ready" : "idle",
      `${name} is flying in the live session${$("#viewer-link").hidden ? "." : ": open the 3D viewer."}`);
  } catch (err) {
    setState("error", `Could not load ${name}: ${err.message}`);
  }
}

async function replayLive(id) {
  try {
    await api("/api/session/replay", {
      method: "POST", headers: { "content-type": "application/json" }, body: JSON.stringify({ run: id, play: true }),
    });
    const viewer = $("#viewer-link");
    setState(document.body.dataset.state === "ready" ? "ready" : "idle",
      `Run ${id} is replaying in the live session (read-only)${viewer.hidden ? "." : ": open the 3D viewer."}`);
    if (!viewer.hidden) window.open(viewer.href, "quadavoid-viewer");
  } catch (err) {
    setState("error", `Could not replay run ${id}: ${err.message}`);
  }
}

async function showRun(id, run) {
  setState("running", `Loading run ${id}…`);
  try {
    const rate = $("#rate").value;
    const [result, scenario, traj] = await Promise.all([
      run ? Promise.resolve(run) : api(`/api/runs/${id}`),
      api(`/api/runs/${id}/scenario`),
      api(`/api/runs/${id}/trajectory?format=json&rate=${rate}`),
    ]);
    window.currentRun = { id, result, scenario, traj };
    renderSummary(id, result);
    await loadPlotly();
    renderFigures(result, scenario, traj);
    setState("ready", `${result.scenario}: ${result.outcome}` +
      (result.arrival_time !== null ? ` at t = ${fmt(result.arrival_time)} s` : "") +
      ` (${traj.samples} samples at ${fmt(traj.rate, 0)} Hz)`);
  } catch (err) {
    setState("error", `Could not show run ${id}: ${err.message}`);
  }
}

function renderSummary(id, run) {
  $("#run-id").textContent = id;
  $("#result").hidden = false;
  const summary = $("#summary");
  summary.replaceChildren();
  const fields = [
    ["scenario", run.scenario], ["outcome", run.outcome],
    ["arrival time [s]", fmt(run.arrival_time)], ["min clearance [m]", fmt(run.min_clearance, 4)],
    ["path length [m]", fmt(run.path_length)], ["max speed [m/s]", fmt(run.max_speed)],
    ["max heading rate [deg/s]", fmt(run.max_yaw_rate_deg, 1)],
    ["gains within eqs. 30-32", run.gains_ok === false ? "no" : "yes"],
  ];
  for (const [label, value] of fields) {
    const div = document.createElement("div");
    div.dataset.field = label.split(" ")[0];
    const dt = document.createElement("dt");
    dt.textContent = label;
    const dd = document.createElement("dd");
    dd.textContent = value;
    div.append(dt, dd);
    summary.appendChild(div);
  }
  const events = $("#events tbody");
  events.replaceChildren();
  for (const ev of run.events) {
    const tr = document.createElement("tr");
    tr.dataset.type = ev.type;
    cell(tr, fmt(ev.t));
    cell(tr, ev.type);
    cell(tr, ev.obstacle || "");
    cell(tr, ev.side || "");
    cell(tr, ev.distance !== undefined ? fmt(ev.distance, 3) : "");
    cell(tr, ev.alpha_deg !== undefined ? fmt(ev.alpha_deg, 1) : "");
    events.appendChild(tr);
  }
  const warnings = $("#warnings");
  warnings.replaceChildren();
  for (const w of run.warnings || []) {
    const li = document.createElement("li");
    li.textContent = w;
    warnings.appendChild(li);
  }
  $("#csv-link").href = `/api/runs/${id}/trajectory?format=csv`;
  $("#json-link").href = `/api/runs/${id}/trajectory?format=json`;
  $("#mcap-link").href = `/api/runs/${id}/export?format=mcap`;
}

// --- figures --------------------------------------------------------------------

function columnsOf(traj) {
  const index = Object.fromEntries(traj.columns.map((c, i) => [c, i]));
  return (name) => traj.rows.map((r) => r[index[name]]);
}

function timeLayout(title, ytitle, events, extra = {}) {
  const shapes = events.map((e) => ({
    type: "line", xref: "x", yref: "paper", x0: e.t, x1: e.t, y0: 0, y1: 1,
    line: { color: "#bbb", width: 1, dash: "dot" },
  }));
  return {
    title: TITLE(title), modebar: MODEBAR,
    margin: { l: 55, r: 30, t: 40, b: 45 },
    xaxis: { title: { text: "t [s]" } },
    yaxis: { title: { text: ytitle } },
    legend: { orientation: "h", y: -0.25 },
    shapes: [...shapes, ...(extra.shapes || [])],
    ...Object.fromEntries(Object.entries(extra).filter(([k]) => k !== "shapes")),
  };
}

function hline(y, color, dash = "dash") {
  return { type: "line", xref: "paper", yref: "y", x0: 0, x1: 1, y0: y, y1: y, line: { color, width: 1, dash } };
}

function renderFigures(run, scenario, traj) {
  $("#figures-section").hidden = false;
  if (typeof Plotly === "undefined") {
    $("#figures").textContent = "The plotting library did not load (is plotly installed on the server?).";
    return;
  }
  const col = columnsOf(traj);
  const t = col("t");
  const events = run.events || [];
  const rVehicle = scenario.vehicle.radius;
  const ctrl = scenario.controller;
  const obstacles = scenario.obstacles;

  // Path in the plane, with each obstacle and its boundary sphere R = R_mc + R_ob.
  const shapes = [];
  obstacles.forEach((ob, j) => {
    const [x, y] = ob.position;
    const color = OBSTACLE_COLORS[j % OBSTACLE_COLORS.length];
    const R = ob.radius + rVehicle;
    shapes.push({ type: "circle", x0: x - ob.radius, x1: x + ob.radius, y0: y - ob.radius, y1: y + ob.radius,
      fillcolor: color, opacity: 0.35, line: { color } });
    shapes.push({ type: "circle", x0: x - R, x1: x + R, y0: y - R, y1: y + R, line: { color, dash: "dash" } });
  });
  const modes = col("mode");
  const path = [
    { x: col("x"), y: col("y"), type: "scatter", mode: "lines+markers", name: "path",
      line: { color: "#444", width: 1 },
      marker: { size: 4, color: modes.map((m) => MODE_COLORS[m] || "#000") },
      text: modes, hovertemplate: "x %{x:.2f} m<br>y %{y:.2f} m<br>%{text}<extra></extra>" },
    { x: [scenario.start.position[0]], y: [scenario.start.position[1]], mode: "markers", name: "start S",
      marker: { symbol: "circle", size: 10, color: "#1f77b4" } },
    { x: [scenario.target.position[0]], y: [scenario.target.position[1]], mode: "markers", name: "target T",
      marker: { symbol: "star", size: 13, color: "#2ca02c" } },
    { x: obstacles.map((o) => o.position[0]), y: obstacles.map((o) => o.position[1]), mode: "markers+text",
      name: "obstacles", text: obstacles.map((o) => o.id), textposition: "top center",
      marker: { symbol: "x", size: 8, color: "#555" } },
  ];
  // framed on what it shows (path, start, target, boundaries) at equal scales: the plot narrows
  // rather than the range widening (x spanned -20...40 for a path inside 0...20)
  const xs = [...col("x"), scenario.start.position[0], scenario.target.position[0]];
  const ys = [...col("y"), scenario.start.position[1], scenario.target.position[1]];
  obstacles.forEach((ob) => {
    const R = ob.radius + rVehicle;
    xs.push(ob.position[0] - R, ob.position[0] + R);
    ys.push(ob.position[1] - R, ob.position[1] + R);
  });
  const framed = (v) => {
    let lo = Infinity, hi = -Infinity;  // a loop: spreading 100 000 samples overflows the stack
    for (const a of v) {
      if (a !== null && Number.isFinite(a)) { lo = Math.min(lo, a); hi = Math.max(hi, a); }
    }
    const pad = Math.max(0.5, 0.06 * (hi - lo));
    return [lo - pad, hi + pad];
  };
  Plotly.react("plot-path", path, {
    title: TITLE("Path in the plane (colour: mode; dashed: boundary R)"), modebar: MODEBAR,
    margin: { l: 55, r: 30, t: 40, b: 45 }, shapes,
    xaxis: { title: { text: "x [m]" }, range: framed(xs), constrain: "domain" },
    yaxis: { title: { text: "y [m]" }, range: framed(ys), scaleanchor: "x", scaleratio: 1, constrain: "domain" },
    legend: { orientation: "h", y: -0.2 },
  }, PLOT_CONFIG);

  // Path in 3D, with each obstacle's outline and boundary circle at its height.
  const ring = (cx, cy, cz, r) => {
    const n = 64;
    const a = Array.from({ length: n + 1 }, (_, i) => (2 * Math.PI * i) / n);
    return { x: a.map((v) => cx + r * Math.cos(v)), y: a.map((v) => cy + r * Math.sin(v)), z: a.map(() => cz) };
  };
  const rings = [];
  obstacles.forEach((ob, j) => {
    const color = OBSTACLE_COLORS[j % OBSTACLE_COLORS.length];
    const [x, y, z] = ob.position;
    rings.push({ ...ring(x, y, z, ob.radius), type: "scatter3d", mode: "lines", name: ob.id,
      line: { color, width: 6 }, legendgroup: ob.id });
    rings.push({ ...ring(x, y, z, ob.radius + rVehicle), type: "scatter3d", mode: "lines",
      name: `${ob.id} boundary`, line: { color, width: 2, dash: "dash" }, legendgroup: ob.id,
      showlegend: false });
  });
  const zs = col("z").filter((v) => v !== null);
  const zmid = zs.reduce((a, b) => a + b, 0) / Math.max(1, zs.length);
  const span = (values) => {
    const v = values.filter((u) => u !== null);
    return Math.max(1e-6, Math.max(...v) - Math.min(...v));
  };
  const allX = [...col("x"), ...obstacles.flatMap((o) => [o.position[0] - o.radius, o.position[0] + o.radius])];
  const allY = [...col("y"), ...obstacles.flatMap((o) => [o.position[1] - o.radius, o.position[1] + o.radius])];
  const sx = span(allX), sy = span(allY), smax = Math.max(sx, sy);
  Plotly.react("plot-path3d", [
    { x: col("x"), y: col("y"), z: col("z"), type: "scatter3d", mode: "lines", name: "path",
      line: { color: "#1f77b4", width: 5 } },
    ...rings,
    { x: [scenario.start.position[0]], y: [scenario.start.position[1]], z: [scenario.start.position[2]],
      type: "scatter3d", mode: "markers", name: "start S", marker: { size: 4, color: "#1f77b4" } },
    { x: [scenario.target.position[0]], y: [scenario.target.position[1]], z: [scenario.target.position[2]],
      type: "scatter3d", mode: "markers", name: "target T", marker: { size: 5, color: "#2ca02c" } },
  ], {
    title: TITLE("Path in 3D"), modebar: MODEBAR, margin: { l: 0, r: 30, t: 40, b: 0 },
    legend: { orientation: "h", y: 0 },
    scene: { xaxis: { title: { text: "x [m]" } }, yaxis: { title: { text: "y [m]" } },
      zaxis: { title: { text: "z [m]" }, range: [zmid - 3, zmid + 3] },
      aspectmode: "manual", aspectratio: { x: sx / smax, y: sy / smax, z: 0.3 },
      camera: { eye: { x: -0.9, y: -1.1, z: 0.7 } } },
  }, PLOT_CONFIG);

  // Dt to each obstacle against its boundary radius, D_detect and D_active.
  const distTraces = traj.obstacles.map((id, j) => ({
    x: t, y: traj.distances.map((d) => d[j]), type: "scatter", mode: "lines", name: `Dt to ${id}`,
    line: { color: OBSTACLE_COLORS[j % OBSTACLE_COLORS.length] },
  }));
  const distShapes = [hline(ctrl.d_detect, "#999"), hline(ctrl.d_active, "#666")];
  obstacles.forEach((ob, j) => distShapes.push(hline(ob.radius + rVehicle,
    OBSTACLE_COLORS[j % OBSTACLE_COLORS.length], "dot")));
  Plotly.react("plot-distance", distTraces, timeLayout("Distance Dt to each obstacle (dotted: R; dashed: " +
    "D_detect, D_active)", "Dt [m]", events, {
    shapes: distShapes,
    annotations: events.filter((e) => e.type !== "detect").map((e) => ({
      x: e.t, y: 1, yref: "paper", text: e.type, showarrow: false, textangle: -90, xanchor: "right",
      font: { size: 9, color: "#888" },
    })),
  }), PLOT_CONFIG);

  const wmax = ctrl.max_yaw_rate_deg;
  Plotly.react("plot-yawrate", [
    { x: t, y: col("yaw_rate"), type: "scatter", mode: "lines", name: "heading rate" },
    { x: t, y: col("omega_cmd"), type: "scatter", mode: "lines", name: "omega set point",
      line: { dash: "dash" } },
  ], timeLayout("Heading rate", "[deg/s]", events, { shapes: [hline(wmax, "#c33"), hline(-wmax, "#c33")] }),
  PLOT_CONFIG);

  Plotly.react("plot-alphabeta", [
    { x: t, y: col("alpha"), type: "scatter", mode: "lines", name: "alpha" },
    { x: t, y: col("beta"), type: "scatter", mode: "lines", name: "beta (+ left, - right)" },
  ], timeLayout("Collision-detection angle alpha and cone edge beta", "[deg]", events), PLOT_CONFIG);

  Plotly.react("plot-e", [
    { x: t, y: col("e"), type: "scatter", mode: "lines", name: "e = beta - alpha" },
  ], timeLayout("Tracking error e", "[deg]", events), PLOT_CONFIG);

  Plotly.react("plot-speed", [
    { x: t, y: col("speed"), type: "scatter", mode: "lines", name: "speed" },
    { x: t, y: col("speed_cmd"), type: "scatter", mode: "lines", name: "set point", line: { dash: "dash" } },
  ], timeLayout("Speed", "[m/s]", events, { shapes: [hline(ctrl.max_speed, "#c33")] }), PLOT_CONFIG);

  Plotly.react("plot-attitude", [
    { x: t, y: col("roll"), type: "scatter", mode: "lines", name: "roll" },
    { x: t, y: col("pitch"), type: "scatter", mode: "lines", name: "pitch" },
    { x: t, y: col("yaw"), type: "scatter", mode: "lines", name: "yaw", yaxis: "y2" },
  ], timeLayout("Attitude", "roll, pitch [deg]", events, {
    // ticks of its own (round numbers), not the left axis' positions carried over
    yaxis2: { title: { text: "yaw [deg]" }, overlaying: "y", side: "right", tickmode: "auto", nticks: 6,
      showgrid: false, zeroline: false },
    margin: { l: 55, r: 90, t: 40, b: 45 },
  }), PLOT_CONFIG);
}

// --- start ----------------------------------------------------------------------

function runFromHash() {
  const m = /run=([0-9a-f]+)/.exec(location.hash);
  return m ? m[1] : null;
}

// plotly.js, fetched beside the data once the page is up: the lists fill in at once, the
// figures wait for it (a run's plots are the only ones)
let plotlyReady = null;
function loadPlotly() {
  if (!plotlyReady) {
    plotlyReady = new Promise((resolve) => {
      const script = document.createElement("script");
      script.src = "/vendor/plotly.min.js";
      script.onload = () => resolve(true);
      script.onerror = () => resolve(false);  // renderFigures says so
      document.head.appendChild(script);
    });
  }
  return plotlyReady;
}

async function init() {
  setState("loading", "Loading…");
  const data = Promise.all([loadHealth(), loadScenarios(), loadRecent()]);
  loadPlotly();
  try {
    await data;
  } catch (err) {
    setState("error", `The API did not answer: ${err.message}`);
    return;
  }
  $("#rate").addEventListener("change", () => {
    if (window.currentRun) showRun(window.currentRun.id, window.currentRun.result);
  });
  window.addEventListener("hashchange", () => {
    const id = runFromHash();
    if (id && (!window.currentRun || window.currentRun.id !== id)) showRun(id);
  });
  const id = runFromHash();
  if (id) await showRun(id);
  else setState("idle", "Pick a scenario and press Run.");
}

document.addEventListener("DOMContentLoaded", init);
