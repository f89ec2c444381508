// The desk's page: builds the layout's instruments, draws each frame the
// server sends (plotters from per-pixel min/max envelopes, displays, the
// run's state), sends its view (live or paused, zoom, plotter widths) and
// the calibrations a slider or an input field asks for. `window.desk`
// holds the last frame, the layout and the server's answers (the tests
// read them).
"use strict";

const COLOURS = ["#1565c0", "#c62828", "#2e7d32", "#ef6c00", "#6a1b9a", "#00838f", "#5d4037", "#455a64"];
const token = new URLSearchParams(location.search).get("token");
const desk = { frame: null, layout: null, answers: [], view: { live: true, end_tick: 0, zoom: 1 }, sent: 0 };
window.desk = desk;
let ws = null;
let instruments = [];

const $ = (id) => document.getElementById(id);
const el = (tag, cls, text) => {
  const e = document.createElement(tag);
  if (cls) e.className = cls;
  if (text !== undefined) e.textContent = text;
  return e;
};

function send(obj) {
  if (ws && ws.readyState === WebSocket.OPEN) ws.send(JSON.stringify(obj));
}

function sendView() {
  const widths = {};
  for (const inst of instruments) {
    if (inst.kind === "plotter") widths[inst.index] = Math.max(1, Math.round(inst.canvas.clientWidth));
  }
  send({ type: "view", live: desk.view.live, end_tick: desk.view.end_tick, zoom: desk.view.zoom, widths });
}

function build(layout) {
  desk.layout = layout;
  $("title").textContent = layout.title || "desk";
  const grid = $("grid");
  grid.innerHTML = "";
  grid.style.gridTemplateColumns = `repeat(${layout.columns}, minmax(0, 1fr))`;
  instruments = layout.instruments.map((spec, index) => {
    const box = el("section", "inst");
    box.style.gridColumn = `span ${spec.span}`;
    box.dataset.kind = spec.kind;
    box.dataset.index = index;
    box.appendChild(el("h2", null, spec.title));
    grid.appendChild(box);
    const inst = { kind: spec.kind, index, spec, box };
    if (spec.kind === "plotter") {
      const legend = el("div", "legend");
      spec.signals.forEach((s, i) => {
        const span = el("span", null, `${s.name} [${s.unit}]`);
        span.style.color = COLOURS[i % COLOURS.length];
        legend.appendChild(span);
      });
      inst.canvas = el("canvas");
      inst.canvas.addEventListener("wheel", (ev) => {
        ev.preventDefault();
        zoom(ev.deltaY < 0 ? 1.25 : 0.8);
      });
      box.append(legend, inst.canvas);
    } else if (spec.kind === "display") {
      inst.value = el("span", "value", "-");
      box.append(inst.value, el("span", "unit", spec.signal.unit));
    } else if (spec.kind === "slider" || spec.kind === "input") {
      buildSetting(inst);
    } else if (spec.kind === "state") {
      inst.table = el("table", "state");
      inst.events = el("ul", "events");
      box.append(inst.table, inst.events);
    }
    return inst;
  });
  sendView();
}

function buildSetting(inst) {
  const s = inst.spec.setting;
  inst.msg = el("div", "msg");
  inst.now = el("div", "msg", `now ${s.value} ${s.unit} (allowed ${s.range})`);
  const ask = (value) => {
    const id = ++desk.sent;
    inst.pending = id;
    inst.msg.className = "msg";
    inst.msg.textContent = "sent...";
    send({ type: "calibrate", id, name: s.name, value });
  };
  if (inst.kind === "slider") {
    inst.control = el("input", "cal");
    Object.assign(inst.control, { type: "range", min: s.min, max: s.max, step: inst.spec.step, value: s.value });
    inst.control.addEventListener("change", () => ask(Number(inst.control.value)));
    inst.box.append(inst.control, inst.now, inst.msg);
  } else {
    inst.control = el("input");
    Object.assign(inst.control, { type: "text", value: String(s.value), size: 12 });
    const button = el("button", null, "set");
    const go = () => ask(inst.control.value);
    button.addEventListener("click", go);
    inst.control.addEventListener("keydown", (ev) => { if (ev.key === "Enter") go(); });
    inst.box.append(inst.control, button, inst.now, inst.msg);
  }
}

function zoom(f) {
  desk.view.zoom = Math.min(1e5, Math.max(1, desk.view.zoom * f));
  sendView();
}

function drawPlot(inst, plot, frame) {
  const c = inst.canvas;
  const w = Math.max(1, Math.round(c.clientWidth)), h = Math.max(1, Math.round(c.clientHeight));
  if (c.width !== w || c.height !== h) { c.width = w; c.height = h; }
  const g = c.getContext("2d");
  g.clearRect(0, 0, w, h);
  let lo = Infinity, hi = -Infinity;
  for (const s of plot.series) {
    for (let i = 0; i < plot.columns; i++) {
      if (s.min[i] !== null) lo = Math.min(lo, s.min[i]);
      if (s.max[i] !== null) hi = Math.max(hi, s.max[i]);
    }
  }
  if (!(lo <= hi)) { lo = 0; hi = 1; }
  if (hi - lo < 1e-9) { hi += 0.5; lo -= 0.5; }
  const pad = 16, ph = h - 2 * pad;
  const y = (v) => pad + ph * (1 - (v - lo) / (hi - lo));
  const x = (i) => (i + 0.5) * w / plot.columns;
  // a column's bar fills its pixels (zoomed in, a column is several)
  const bar = Math.max(1, w / plot.columns);
  g.strokeStyle = "#e4e7eb";
  g.fillStyle = "#7b8794";
  g.font = "11px monospace";
  for (let k = 0; k <= 4; k++) {
    const v = lo + (hi - lo) * k / 4;
    g.beginPath(); g.moveTo(0, y(v)); g.lineTo(w, y(v)); g.stroke();
    g.fillText(v.toPrecision(4), 2, y(v) - 2);
  }
  g.fillText(`${(plot.t0 / 1000).toFixed(1)} s`, 2, h - 2);
  const end = `${(plot.t1 / 1000).toFixed(1)} s`;
  g.fillText(end, w - g.measureText(end).width - 2, h - 2);
  plot.series.forEach((s, n) => {
    const colour = COLOURS[n % COLOURS.length];
    g.strokeStyle = colour;
    g.fillStyle = colour;
    g.lineWidth = 1;
    for (let i = 0; i < plot.columns; i++) {
      // a column's whole min..max: a one-tick spike shows
      if (s.min[i] === null) continue;
      const top = y(s.max[i]), bottom = y(s.min[i]);
      g.fillRect(x(i) - bar / 2, top, bar, Math.max(1, bottom - top));
    }
  });
}

function showState(inst, f) {
  const st = f.state;
  const rows = [
    ["network", st.network || "(waiting for the run)"],
    ["tick", `${f.tick} / ${st.ticks_total}` + (st.over ? "  (over)" : "")],
    ["mode", `${f.mode}, ${st.realtime ? "real time" : "lockstep"}`],
    ["HVC", `${st.hvc_state}, engine ${st.engine_mode}`],
  ];
  if (st.realtime) {
    rows.push(["misses", Object.entries(st.misses).map(([u, m]) => `${u} ${m}`).join(", ")]);
    rows.push(["lost", st.lost.length ? st.lost.join(", ") : "none"]);
  }
  rows.push(["calibrations", String(f.calibrations.length)]);
  rows.push(["frames", `${f.stats.frames_sent} sent, ${f.stats.frames_dropped} dropped, ${f.stats.rows_missed} ticks missed`]);
  inst.table.innerHTML = "";
  for (const [k, v] of rows) {
    const tr = el("tr");
    tr.append(el("td", null, k), el("td", null, v));
    inst.table.appendChild(tr);
  }
  inst.events.innerHTML = "";
  for (const e of st.events) inst.events.appendChild(el("li", null, e));
}

function showFrame(f) {
  desk.frame = f;
  const over = f.state.over ? (f.mode === "recorded" ? "finished run (its record)" : "run over") : "live";
  $("status").textContent = `tick ${f.end_tick} ${f.live ? "" : "(paused) "}| ${over}`;
  const scroll = $("scroll");
  scroll.min = f.range[0];
  scroll.max = f.range[1];
  if (desk.view.live) scroll.value = f.range[1];
  for (const p of f.plots) if (instruments[p.index] && instruments[p.index].kind === "plotter") drawPlot(instruments[p.index], p, f);
  for (const d of f.displays) {
    const inst = instruments[d.index];
    const v = d.value;
    inst.value.textContent = v === null ? "-" : v.toFixed(inst.spec.decimals);
    inst.value.dataset.tick = d.tick;
    const lim = inst.spec.limits;
    inst.value.classList.toggle("out", v !== null && lim && (v < lim[0] || v > lim[1]));
  }
  for (const inst of instruments) {
    if (inst.kind === "state") showState(inst, f);
    if (inst.kind === "slider" || inst.kind === "input") {
      const s = inst.spec.setting;
      const v = f.settings[s.name];
      const last = [...f.calibrations].reverse().find((c) => c.name === s.name);
      inst.now.textContent = `now ${v} ${s.unit} (allowed ${s.range})` + (last ? `, set at tick ${last.tick}` : "");
    }
  }
}

// a frame's envelopes (the binary message after it) into its plots' series
function envelopes(f, buffer) {
  const all = new Float64Array(buffer);
  let at = 0;
  const take = (n) => Array.from(all.subarray(at, (at += n)), (v) => (Number.isNaN(v) ? null : v));
  for (const p of f.plots) {
    p.series = [];
    for (let s = 0; s < p.series_count; s++) p.series.push({ min: take(p.columns), max: take(p.columns) });
  }
  showFrame(f);
}

let waiting = null;

function answered(a) {
  if (a.type === "frame") {
    // its envelopes come next, as binary
    waiting = a;
    return;
  }
  desk.answers.push(a);
  if (a.type === "hello") {
    build(a.layout);
  } else if (a.type === "calibration") {
    for (const inst of instruments) {
      if (inst.pending !== a.id) continue;
      inst.msg.className = a.ok ? "msg" : "msg bad";
      inst.msg.textContent = a.ok ? "sent: applied at the next tick" : `refused: ${a.reason}`;
    }
  } else if (a.type === "layout") {
    const e = $("layout-error");
    e.hidden = a.ok;
    e.textContent = a.ok ? "" : a.reason;
    if (a.ok) build(a.layout);
  } else if (a.type === "error") {
    const e = $("layout-error");
    e.hidden = false;
    e.textContent = a.reason;
  }
}

function connect() {
  const q = token ? `?token=${encodeURIComponent(token)}` : "";
  ws = new WebSocket(`ws://${location.host}/ws${q}`);
  ws.onopen = () => { $("status").textContent = "connected"; };
  ws.binaryType = "arraybuffer";
  ws.onmessage = (m) => {
    if (typeof m.data === "string") answered(JSON.parse(m.data));
    else if (waiting) { envelopes(waiting, m.data); waiting = null; }
  };
  ws.onclose = () => {
    $("status").textContent = "disconnected (the desk has stopped, or the run is over)";
    desk.closed = true;
  };
}

$("pause").addEventListener("click", () => {
  desk.view.live = !desk.view.live;
  if (!desk.view.live && desk.frame) desk.view.end_tick = desk.frame.end_tick;
  $("pause").textContent = desk.view.live ? "pause" : "live";
  sendView();
});
$("zoom-in").addEventListener("click", () => zoom(2));
$("zoom-out").addEventListener("click", () => zoom(0.5));
$("scroll").addEventListener("input", () => {
  desk.view.live = false;
  desk.view.end_tick = Number($("scroll").value);
  $("pause").textContent = "live";
  sendView();
});
$("layout-file").addEventListener("change", async (ev) => {
  const file = ev.target.files[0];
  if (file) send({ type: "layout", name: file.name, text: await file.text() });
  ev.target.value = "";
});
window.addEventListener("resize", sendView);
connect();
