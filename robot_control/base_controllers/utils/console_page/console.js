// The lab console: strip charts of topic fields (plotly.js) and the lab's controls.
// Data come over the websocket /console/ws, already decimated by the viewer node (about 60
// samples per second per field); requests go to /console/api/{plot,control} (same origin only).
"use strict";

const KEEP_SECONDS = 120;       // samples kept per field beyond the window, s of ROS time
const MIN_CHART_HEIGHT = 170;  // px
const REDRAW_MS = 200;          // chart refresh period, ms of wall time (plotly redraws whole charts)

const state = {
  groups: [],                   // one list of field specs per chart
  series: new Map(),            // spec -> {t: [], v: []}
  shown: {},                    // spec -> {t: [], v: []}: what the charts show now
  paused: false,
  dirty: false,
  received: 0,                  // samples received (all fields)
  latest: null,                 // newest ROS time received, s
  draws: 0,                     // chart refreshes so far, and the wall ms they took
  drawMs: 0,
};

const $ = (id) => document.getElementById(id);

function windowSeconds() {
  const w = Number($("window").value);
  return Number.isFinite(w) && w > 0 ? w : 10;
}

function setFields(message) {
  state.groups = message.groups || [];
  state.series = new Map();
  state.latest = null;
  for (const group of state.groups) for (const spec of group) state.series.set(spec, {t: [], v: []});
  if (document.activeElement !== $("fields")) $("fields").value = message.plot || "";
  $("plot-error").textContent = message.error || "";
  const charts = $("charts");
  for (const div of Array.from(charts.children)) Plotly.purge(div);
  charts.replaceChildren();
  const height = Math.max(MIN_CHART_HEIGHT, Math.floor(charts.clientHeight / Math.max(1, state.groups.length)) - 4);
  state.groups.forEach((group, index) => {
    const div = document.createElement("div");
    div.className = "chart";
    div.id = `chart-${index}`;
    div.style.height = `${height}px`;
    charts.appendChild(div);
    Plotly.newPlot(div, group.map((spec) => ({x: [], y: [], name: spec, mode: "lines", type: "scatter"})),
      layout([0, windowSeconds()]), {displaylogo: false, responsive: true});
  });
  state.shown = {};
  state.dirty = true;
}

function layout(range) {
  return {
    margin: {l: 55, r: 10, t: 10, b: 35},
    xaxis: {title: {text: "ROS time (s)"}, range: range, zeroline: false},
    legend: {orientation: "h", y: 1.02, yanchor: "bottom", x: 0},
    showlegend: true,
    uirevision: "keep",
  };
}

function addData(message) {
  for (const [spec, [times, values]] of Object.entries(message.series || {})) {
    const s = state.series.get(spec);
    if (!s) continue;
    for (let k = 0; k < times.length; k++) {
      if (s.t.length && times[k] < s.t[s.t.length - 1]) { s.t.length = 0; s.v.length = 0; }
      s.t.push(times[k]);
      s.v.push(values[k] === null ? NaN : values[k]);
      state.received++;
      if (state.latest === null || times[k] > state.latest) state.latest = times[k];
    }
    const oldest = s.t[s.t.length - 1] - Math.max(KEEP_SECONDS, windowSeconds());
    let cut = 0;
    while (cut < s.t.length && s.t[cut] < oldest) cut++;
    if (cut) { s.t.splice(0, cut); s.v.splice(0, cut); }
  }
  state.dirty = true;
}

function redraw() {
  if (state.paused || !state.dirty || state.latest === null) return;
  state.dirty = false;
  const started = performance.now();
  const hi = state.latest, lo = hi - windowSeconds();
  const shown = {};
  state.groups.forEach((group, index) => {
    const traces = group.map((spec) => {
      const s = state.series.get(spec);
      let first = 0;
      while (first < s.t.length && s.t[first] < lo) first++;
      shown[spec] = {t: s.t.slice(first), v: s.v.slice(first)};
      return {x: shown[spec].t, y: shown[spec].v, name: spec, mode: "lines", type: "scatter"};
    });
    Plotly.react($(`chart-${index}`), traces, layout([lo, hi]));
  });
  state.shown = shown;
  state.draws++;
  state.drawMs += performance.now() - started;
}

function csvText() {
  const specs = state.groups.flat().filter((spec, i, all) => all.indexOf(spec) === i);
  const rows = new Map();
  specs.forEach((spec, column) => {
    const s = state.shown[spec] || {t: [], v: []};
    s.t.forEach((t, k) => {
      if (!rows.has(t)) rows.set(t, new Array(specs.length).fill(""));
      rows.get(t)[column] = Number.isNaN(s.v[k]) ? "nan" : String(s.v[k]);
    });
  });
  const lines = [["time", ...specs].join(",")];
  for (const t of Array.from(rows.keys()).sort((a, b) => a - b)) lines.push([String(t), ...rows.get(t)].join(","));
  return lines.join("\n") + "\n";
}

function exportCsv() {
  const blob = new Blob([csvText()], {type: "text/csv"});
  const link = document.createElement("a");
  link.href = URL.createObjectURL(blob);
  link.download = "console.csv";
  link.click();
  setTimeout(() => URL.revokeObjectURL(link.href), 1000);
}

async function post(endpoint, body) {
  try {
    const response = await fetch(`/console/api/${endpoint}`, {
      method: "POST", headers: {"Content-Type": "application/json"}, body: JSON.stringify(body),
    });
    return await response.json();
  } catch (error) {
    return {ok: false, message: `refused: the console server does not answer (${error})`};
  }
}

async function control(body) {
  const status = $("control-status");
  status.textContent = `${body.action} ...`;
  status.className = "";
  const reply = await post("control", body);
  status.textContent = reply.message;
  status.className = reply.ok ? "" : "refused";
  return reply;
}

function connect() {
  const socket = new WebSocket(`ws://${location.host}/console/ws`);
  socket.onmessage = (event) => {
    const message = JSON.parse(event.data);
    if (message.type === "fields") setFields(message);
    else if (message.type === "data") addData(message);
  };
  socket.onclose = () => setTimeout(connect, 1000);
}

$("plot-form").addEventListener("submit", async (event) => {
  event.preventDefault();
  $("plot-error").textContent = "";
  const reply = await post("plot", {fields: $("fields").value});
  if (!reply.ok) $("plot-error").textContent = reply.message;
});
$("pause-chart").addEventListener("click", () => {
  state.paused = !state.paused;
  $("pause-chart").textContent = state.paused ? "Resume chart" : "Pause chart";
  state.dirty = true;
});
$("window").addEventListener("change", () => { state.dirty = true; });
$("export").addEventListener("click", exportCsv);
$("push").addEventListener("click", () => control({
  action: "push", force: [Number($("fx").value), Number($("fy").value), Number($("fz").value)],
  duration: Number($("push-duration").value),
}));
$("payload").addEventListener("click", () => control({action: "payload", mass: Number($("mass").value)}));
$("pause-physics").addEventListener("click", () => control({action: "pause"}));
$("resume-physics").addEventListener("click", () => control({action: "resume"}));
$("home").addEventListener("click", () => control({action: "home"}));

setInterval(redraw, REDRAW_MS);
connect();

// For tests and scripts: what the charts show, the CSV of it, the state.
window.l8console = {state, shown: () => state.shown, csv: csvText};
