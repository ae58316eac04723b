// mrcps view: plays the frames of a run. The server pushes each step's summary (server-sent events); the page
// fetches the frame it shows. Plain JS and canvas, no libraries.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const steps = [];           // the frames' summaries {step, messages, metrics}, in arrival (step) order
  const where = new Map();    // step -> index in steps
  let header = null, cur = -1, playing = true, done = false, timer = null, wanted = null;
  let asked = 0, loading = false;  // the newest frame request (older answers are ignored)
  const RATE_MS = 100;
  const KIND_COLOUR = { human: "#1e88e5", duck: "#fdd835", rat: "#6d4c41", elephant: "#757575" };
  const KIND_RADIUS = { human: 1.5, duck: 0.8, rat: 0.6, elephant: 4.0 };
  const PLOT_COLOURS = ["#e53935", "#8e24aa", "#3949ab", "#00897b", "#7cb342", "#fb8c00", "#6d4c41", "#546e7a", "#d81b60", "#00acc1", "#000000"];

  function robotColour(j, light) {
    const hue = (j * 137.508) % 360;
    return `hsl(${hue}, 65%, ${light || 45}%)`;
  }
  function segmentColour(d) {
    if (d.robot === null || d.robot === undefined) return d.kind === "global" ? "#eceff1" : "#ffffff";
    const light = { external: 92, internal: 86, control: 80, "posted-global": 74 }[d.kind] || 95;
    return robotColour(d.robot, light);
  }

  const params = new URLSearchParams(location.search);
  if (params.has("step")) { wanted = parseInt(params.get("step"), 10); playing = false; }

  function show(i) {
    if (i < 0 || i >= steps.length) return;
    const token = ++asked, step = steps[i].step;
    loading = true;
    fetch(`/api/frame?step=${step}`).then((r) => r.json()).then((f) => {
      loading = false;
      if (token !== asked) return;  // a newer request was made meanwhile
      cur = i;
      drawList(f);
      drawActs(f);
      drawArena(f);
      drawPlot(i);
      $("scrubber").max = String(steps.length - 1);
      $("scrubber").value = String(i);
      $("last").textContent = String(steps[steps.length - 1].step);
      $("step").textContent = String(f.step);
    }, () => { loading = false; });
  }

  function drawList(f) {
    const body = $("list").tBodies[0];
    body.replaceChildren();
    f.messages.forEach((bits, k) => {
      const d = (f.list && f.list[k]) || { robot: null, kind: null, segment: "?", payload: bits, meaning: "" };
      const tr = document.createElement("tr");
      tr.dataset.bits = bits;
      tr.style.background = segmentColour(d);
      for (const text of [bits, d.segment, d.payload, d.meaning]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      body.appendChild(tr);
    });
    $("dropped").textContent = (f.dropped || []).join(" ") || "(none)";
  }

  function drawActs(f) {
    const body = $("acts").tBodies[0];
    body.replaceChildren();
    const byRobot = new Map(((f.world && f.world.robots) || []).map((r) => [String(r.robot), r]));
    for (const [j, r] of Object.entries(f.robots || {})) {
      const w = byRobot.get(j) || {};
      const refused = (r.refused || []).map((x) => `${x.command} (${x.reason})`);
      const lost = w.conflicts_lost || [];
      const parts = [];
      if (r.fired.length) parts.push("fired " + r.fired.join(", "));
      if (r.commands.length) parts.push("commands " + r.commands.join(", "));
      if (refused.length) parts.push("refused " + refused.join("; "));
      if (lost.length) parts.push("lost a conflict " + lost.join(", "));
      if (!parts.length) continue;
      const tr = document.createElement("tr");
      for (const text of [`${j} ${r.name || ""}`, parts.join(" | ")]) {
        const td = document.createElement("td");
        td.textContent = text;
        tr.appendChild(td);
      }
      tr.style.background = robotColour(Number(j), 92);
      body.appendChild(tr);
    }
  }

  function drawArena(f) {
    const c = $("arena"), ctx = c.getContext("2d");
    const a = Object.assign({ width: 100, height: 100, grid: [1, 1], cone_half_angle: 45, vision_range: 50, robot_radius: 2 },
      (header && header.arena) || {});
    const radius = Object.assign({}, KIND_RADIUS, a.occupant_radius || {});
    const s = Math.min(c.width / a.width, c.height / a.height);
    const X = (x) => x * s, Y = (y) => c.height - y * s;
    ctx.clearRect(0, 0, c.width, c.height);
    const [gx, gy] = a.grid, qw = a.width / gx, qh = a.height / gy;
    const world = f.world || { robots: [], occupants: [], locks: [] };
    if (world.locks) {
      world.locks.forEach((holder, q) => {
        if (!holder) return;
        const col = q % gx, row = Math.floor(q / gx);
        ctx.fillStyle = robotColour(holder, 88);
        ctx.fillRect(X(col * qw), Y((row + 1) * qh), qw * s, qh * s);
        ctx.fillStyle = robotColour(holder, 35);
        ctx.font = "11px sans-serif";
        ctx.fillText(`q${q}: robot ${holder}`, X(col * qw) + 3, Y((row + 1) * qh) + 12);
      });
    }
    ctx.strokeStyle = "#cfd8dc";
    ctx.lineWidth = 1;
    for (let i = 0; i <= gx; i++) { ctx.beginPath(); ctx.moveTo(X(i * qw), Y(0)); ctx.lineTo(X(i * qw), Y(a.height)); ctx.stroke(); }
    for (let i = 0; i <= gy; i++) { ctx.beginPath(); ctx.moveTo(X(0), Y(i * qh)); ctx.lineTo(X(a.width), Y(i * qh)); ctx.stroke(); }
    for (const [kind, x, y] of world.occupants) {
      ctx.fillStyle = KIND_COLOUR[kind] || "#999";
      ctx.beginPath(); ctx.arc(X(x), Y(y), Math.max(2, (radius[kind] || 1) * s), 0, 2 * Math.PI); ctx.fill();
    }
    drawOccupants(world);
    const cones = world.robots.length <= 64;
    world.robots.forEach((robot, k) => {
      const j = robot.robot || k + 1, x = robot.x, y = robot.y, h = robot.heading;
      const r = Math.max(2, a.robot_radius * s);
      if (h !== null && h !== undefined) {
        const rad = (-h * Math.PI) / 180, half = (a.cone_half_angle * Math.PI) / 180;
        if (cones) {
          ctx.fillStyle = robotColour(j, 60).replace("hsl", "hsla").replace("%)", "%, 0.12)");
          ctx.beginPath(); ctx.moveTo(X(x), Y(y)); ctx.arc(X(x), Y(y), a.vision_range * s, rad - half, rad + half); ctx.closePath(); ctx.fill();
        }
        ctx.strokeStyle = "#000";
        ctx.beginPath(); ctx.moveTo(X(x), Y(y)); ctx.lineTo(X(x) + 2 * r * Math.cos(rad), Y(y) + 2 * r * Math.sin(rad)); ctx.stroke();
      }
      ctx.fillStyle = robotColour(j);
      ctx.beginPath(); ctx.arc(X(x), Y(y), r, 0, 2 * Math.PI); ctx.fill();
    });
  }

  // The metrics as small multiples: one panel per metric (those not 0 throughout), each with its own
  // y scale (from 0, or below it), both axes ticked and labelled. SVG, so the ticks are text the page (and a test) can read.
  const SVG = "http://www.w3.org/2000/svg";
  const PANEL = { w: 272, h: 90, left: 40, right: 14, top: 6, bottom: 18 };
  function svg(tag, attrs, text) {
    const e = document.createElementNS(SVG, tag);
    for (const [k, v] of Object.entries(attrs || {})) e.setAttribute(k, String(v));
    if (text !== undefined) e.textContent = text;
    return e;
  }
  function niceTicks(lo, hi, most) {
    // round ticks (1, 2 or 5 times a power of ten) covering [lo, hi], at most `most` of them
    if (!(hi > lo)) hi = lo + 1;
    const raw = (hi - lo) / Math.max(1, most - 1), mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => s >= raw);
    const ticks = [];
    for (let t = Math.floor(lo / step) * step; t <= hi + step * 1e-9; t += step) ticks.push(+t.toPrecision(12));
    if (ticks[ticks.length - 1] < hi) ticks.push(+(ticks[ticks.length - 1] + step).toPrecision(12));
    return ticks;
  }
  function label(v) {
    const a = Math.abs(v);
    if (a >= 1e6 || (a > 0 && a < 1e-3)) return v.toExponential(1);
    if (a >= 1e4) return `${+(v / 1e3).toFixed(1)}k`;
    return String(+v.toFixed(3));
  }
  function panel(m, colour, xs, vals, x0, x1) {
    const P = PANEL, iw = P.w - P.left - P.right, ih = P.h - P.top - P.bottom;
    const yt = niceTicks(Math.min(0, ...vals), Math.max(0, ...vals), 4), ylo = yt[0], yhi = yt[yt.length - 1];
    const X = (s) => P.left + (x1 > x0 ? ((s - x0) / (x1 - x0)) * iw : 0), Y = (v) => P.top + ih - ((v - ylo) / (yhi - ylo)) * ih;
    const fig = document.createElement("figure");
    fig.className = "metric";
    fig.dataset.metric = m;
    const cap = document.createElement("figcaption");
    const name = document.createElement("span"), value = document.createElement("span");
    name.textContent = m;
    name.style.color = colour;
    value.className = "value";
    value.textContent = label(vals[vals.length - 1]);
    cap.append(name, value);
    const root = svg("svg", { width: P.w, height: P.h, role: "img", "aria-label": `${m} by step` });
    const grid = svg("g", { class: "grid" }), yAxis = svg("g", { class: "axis y" }), xAxis = svg("g", { class: "axis x" });
    yAxis.append(svg("line", { x1: P.left, y1: P.top, x2: P.left, y2: P.top + ih }));
    for (const t of yt) {
      const y = Y(t).toFixed(1);
      grid.append(svg("line", { x1: P.left, y1: y, x2: P.left + iw, y2: y }));
      const g = svg("g", { class: "tick" });
      g.append(svg("line", { x1: P.left - 3, y1: y, x2: P.left, y2: y }),
        svg("text", { x: P.left - 5, y: Number(y) + 3, "text-anchor": "end" }, label(t)));
      yAxis.append(g);
    }
    xAxis.append(svg("line", { x1: P.left, y1: P.top + ih, x2: P.left + iw, y2: P.top + ih }));
    const xt = x1 > x0 ? niceTicks(x0, x1, 5).filter((t) => t >= x0 && t <= x1 && Number.isInteger(t)) : [x0];
    for (const t of xt) {
      const x = X(t).toFixed(1), g = svg("g", { class: "tick" });
      g.append(svg("line", { x1: x, y1: P.top + ih, x2: x, y2: P.top + ih + 3 }),
        svg("text", { x, y: P.top + ih + 13, "text-anchor": "middle" }, label(t)));
      xAxis.append(g);
    }
    // at most about one point a pixel: a long run is drawn from a sample of its steps
    const every = Math.max(1, Math.floor(xs.length / iw));
    const pts = [];
    for (let t = 0; t < xs.length; t += every) pts.push(`${X(xs[t]).toFixed(1)},${Y(vals[t]).toFixed(1)}`);
    if ((xs.length - 1) % every) pts.push(`${X(xs[xs.length - 1]).toFixed(1)},${Y(vals[vals.length - 1]).toFixed(1)}`);
    const line = svg("polyline", { class: "line", points: pts.join(" ") });
    line.style.stroke = colour;
    root.append(grid, yAxis, xAxis, line);
    fig.append(cap, root);
    return fig;
  }
  function drawPlot(i) {
    const names = ((header && header.metrics) || []).filter((m) => steps.some((f) => f.metrics && f.metrics[m]));
    const shown = steps.slice(0, i + 1), xs = shown.map((f) => f.step);
    const x0 = steps.length ? steps[0].step : 0, x1 = steps.length ? steps[steps.length - 1].step : 0;
    $("plots").replaceChildren(...names.map((m, k) =>
      panel(m, PLOT_COLOURS[k % PLOT_COLOURS.length], xs, shown.map((f) => (f.metrics && f.metrics[m]) || 0), x0, x1)));
  }

  function drawOccupants(world) {
    // the legend of the arena: each kind of occupant (its colour and how many there are now), and the robots
    const kinds = new Map(Object.keys(((header && header.arena) || {}).occupant_radius || KIND_COLOUR).map((k) => [k, 0]));
    for (const [kind] of world.occupants || []) kinds.set(kind, (kinds.get(kind) || 0) + 1);
    const entries = [...kinds].map(([kind, n]) => [kind, KIND_COLOUR[kind] || "#999", n]);
    const r = (world.robots || []).length;
    entries.push(["robot", r > 1 ? `linear-gradient(90deg, ${robotColour(1)}, ${robotColour(2)}, ${robotColour(3)})` : robotColour(1), r]);
    $("occupants").replaceChildren(...entries.map(([kind, colour, n]) => {
      const span = document.createElement("span"), dot = document.createElement("i"), count = document.createElement("span");
      span.className = "occupant";
      span.dataset.kind = kind;
      dot.className = "swatch";
      dot.style.background = colour;
      count.className = "count";
      count.textContent = String(n);
      span.append(dot, kind, count);
      return span;
    }));
  }

  function tick() {
    if (!playing || loading) return;
    if (cur + 1 < steps.length) show(cur + 1);
    else if (done) pause();
  }
  function play() { playing = true; if (!timer) timer = setInterval(tick, RATE_MS); status(); }
  function pause() {
    playing = false;
    asked++;  // a frame still on its way is not shown: the step on screen stays
    if (timer) { clearInterval(timer); timer = null; }
    status();
  }
  function status(text) {
    $("status").textContent = text || `${playing ? "playing" : "paused"}${done ? "" : " (live)"}, ${steps.length} steps`;
  }

  function add(summary) {
    const k = where.get(summary.step);
    if (k === undefined) { where.set(summary.step, steps.length); steps.push(summary); }
    else { steps[k] = summary; if (k === cur) show(cur); }
    if (wanted !== null && summary.step === wanted) { wanted = null; show(where.get(summary.step)); }
    else if (cur < 0 && wanted === null && steps.length === 1) show(0);
    $("last").textContent = String(steps[steps.length - 1].step);
    $("scrubber").max = String(steps.length - 1);
  }

  $("play").addEventListener("click", play);
  $("pause").addEventListener("click", pause);
  $("next").addEventListener("click", () => { pause(); show(Math.min(cur + 1, steps.length - 1)); });
  $("prev").addEventListener("click", () => { pause(); show(Math.max(cur - 1, 0)); });
  $("scrubber").addEventListener("input", (e) => { pause(); show(parseInt(e.target.value, 10)); });

  fetch("/api/header").then((r) => r.json()).then((h) => {
    header = h;
    $("robots").textContent = h.robots === null || h.robots === undefined ? "?" : String(h.robots);
    $("title").textContent = `mrcps view: ${h.scenario || h.source}`;
    const events = new EventSource("/api/events?from=0");
    events.addEventListener("step", (e) => { add(JSON.parse(e.data)); status(); });
    events.addEventListener("done", () => { done = true; events.close(); status(); });
    if (playing) play(); else status();
  });
})();
