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

  function drawPlot(i) {
    const c = $("plot"), ctx = c.getContext("2d");
    ctx.clearRect(0, 0, c.width, c.height);
    const names = ((header && header.metrics) || []).filter((m) => steps.some((f) => f.metrics && f.metrics[m]));
    const legend = $("legend");
    legend.replaceChildren();
    const n = Math.max(1, steps.length - 1);
    ctx.strokeStyle = "#eee";
    ctx.strokeRect(0.5, 0.5, c.width - 1, c.height - 1);
    names.forEach((m, k) => {
      const vals = steps.slice(0, i + 1).map((f) => (f.metrics && f.metrics[m]) || 0);
      const lo = Math.min(0, ...vals), hi = Math.max(1e-9, ...vals);
      ctx.strokeStyle = PLOT_COLOURS[k % PLOT_COLOURS.length];
      ctx.beginPath();
      vals.forEach((v, t) => {
        const px = (t / n) * (c.width - 10) + 5, py = c.height - 5 - ((v - lo) / (hi - lo)) * (c.height - 10);
        if (t === 0) ctx.moveTo(px, py); else ctx.lineTo(px, py);
      });
      ctx.stroke();
      const span = document.createElement("span");
      const box = document.createElement("i");
      box.style.background = PLOT_COLOURS[k % PLOT_COLOURS.length];
      span.append(box, `${m} ${+vals[vals.length - 1].toFixed(3)}`);
      legend.appendChild(span);
    });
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
