// mrcps view: draws the frames the server pushes (server-sent events). Plain JS and canvas, no libraries.
"use strict";
(function () {
  const $ = (id) => document.getElementById(id);
  const frames = [];          // in arrival (step) order
  const where = new Map();    // step -> index in frames
  let header = null, cur = -1, playing = true, done = false, timer = null, wanted = null;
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
    if (i < 0 || i >= frames.length) return;
    cur = i;
    const f = frames[i];
    $("step").textContent = String(f.step);
    $("last").textContent = String(frames[frames.length - 1].step);
    $("scrubber").max = String(frames.length - 1);
    $("scrubber").value = String(i);
    drawList(f);
    drawActs(f);
    drawArena(f);
    drawPlot(i);
  }

  function drawList(f) {
    const body = $("list").tBodies[0];
    body.replaceChildren();
    f.messages.forEach((bits, k) => {
      const d = (f.decoded && f.decoded[k]) || { robot: null, kind: "unknown", payload: bits, meaning: "" };
      const tr = document.createElement("tr");
      tr.dataset.bits = bits;
      tr.style.background = segmentColour(d);
      const seg = d.robot ? `robot ${d.robot} ${d.kind}` : d.kind;
      for (const text of [bits, seg, d.payload, d.meaning]) {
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
    const names = (header && header.names) || [];
    for (const [j, r] of Object.entries(f.robots || {})) {
      const tr = document.createElement("tr");
      const parts = [];
      if (r.fired.length) parts.push("fired " + r.fired.join(", "));
      if (r.commands.length) parts.push("commands " + r.commands.join(", "));
      if (r.refused.length) parts.push("refused " + r.refused.join("; "));
      for (const text of [`${j} ${names[j - 1] || ""}`, parts.join(" | ")]) {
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
    const a = (header && header.arena) || { width: 100, height: 100, grid: [1, 1], cone: 45, range: 50, robot_radius: 2 };
    const s = Math.min(c.width / a.width, c.height / a.height);
    const X = (x) => x * s, Y = (y) => c.height - y * s;
    ctx.clearRect(0, 0, c.width, c.height);
    const [gx, gy] = a.grid, qw = a.width / gx, qh = a.height / gy;
    if (f.locks) {
      f.locks.forEach((holder, q) => {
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
    const world = f.world || { robots: [], occupants: [] };
    for (const [kind, x, y] of world.occupants) {
      ctx.fillStyle = KIND_COLOUR[kind] || "#999";
      ctx.beginPath(); ctx.arc(X(x), Y(y), Math.max(2, (KIND_RADIUS[kind] || 1) * s), 0, 2 * Math.PI); ctx.fill();
    }
    const cones = world.robots.length <= 64;
    world.robots.forEach(([x, y, h], k) => {
      const j = k + 1, r = Math.max(2, a.robot_radius * s);
      if (h !== null && h !== undefined) {
        const rad = (-h * Math.PI) / 180, half = (a.cone * Math.PI) / 180;
        if (cones) {
          ctx.fillStyle = robotColour(j, 60).replace("hsl", "hsla").replace("%)", "%, 0.12)");
          ctx.beginPath(); ctx.moveTo(X(x), Y(y)); ctx.arc(X(x), Y(y), a.range * s, rad - half, rad + half); ctx.closePath(); ctx.fill();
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
    const names = ((header && header.metrics) || []).filter((m) => frames.some((f) => f.metrics && f.metrics[m]));
    const legend = $("legend");
    legend.replaceChildren();
    const n = Math.max(1, frames.length - 1);
    ctx.strokeStyle = "#eee";
    ctx.strokeRect(0.5, 0.5, c.width - 1, c.height - 1);
    names.forEach((m, k) => {
      const vals = frames.slice(0, i + 1).map((f) => (f.metrics && f.metrics[m]) || 0);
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
      span.append(box, `${m} ${vals[vals.length - 1]}`);
      legend.appendChild(span);
    });
  }

  function tick() {
    if (!playing) return;
    if (cur + 1 < frames.length) show(cur + 1);
    else if (done) pause();
  }
  function play() { playing = true; if (!timer) timer = setInterval(tick, RATE_MS); status(); }
  function pause() { playing = false; if (timer) { clearInterval(timer); timer = null; } status(); }
  function status(text) {
    $("status").textContent = text || `${playing ? "playing" : "paused"}${done ? "" : " (live)"}, ${frames.length} steps`;
  }

  function add(f) {
    const k = where.get(f.step);
    if (k === undefined) { where.set(f.step, frames.length); frames.push(f); }
    else { frames[k] = f; if (k === cur) show(cur); }
    if (wanted !== null && f.step === wanted) { show(where.get(wanted)); wanted = null; }
    else if (cur < 0 && wanted === null) show(0);
    if (cur >= 0) { $("last").textContent = String(frames[frames.length - 1].step); $("scrubber").max = String(frames.length - 1); }
  }

  $("play").addEventListener("click", play);
  $("pause").addEventListener("click", pause);
  $("next").addEventListener("click", () => { pause(); show(Math.min(cur + 1, frames.length - 1)); });
  $("prev").addEventListener("click", () => { pause(); show(Math.max(cur - 1, 0)); });
  $("scrubber").addEventListener("input", (e) => { pause(); show(parseInt(e.target.value, 10)); });

  fetch("/api/header").then((r) => r.json()).then((h) => {
    header = h;
    $("robots").textContent = String(h.robots);
    $("title").textContent = `mrcps view: ${h.scenario || h.source}`;
    const events = new EventSource("/api/events?from=0");
    events.addEventListener("frame", (e) => { add(JSON.parse(e.data)); status(); });
    events.addEventListener("done", () => { done = true; events.close(); status(); });
    if (playing) play(); else status();
  });
})();
