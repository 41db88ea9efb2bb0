// The dashboard's page (docs/dashboard.md): one WebSocket to ballwheel-link
// dashboard, which bridges it to the board. Telemetry arrives in batches of
// every tick (1 kHz) with the host's receive time; the wheel is drawn at the
// screen's frame rate from the latest tick, the scope (uPlot) from a ring of
// the last 60 s. window.dash exposes the counts the browser tests read.
"use strict";

(() => {
  const token = new URLSearchParams(location.search).get("token") || "";
  const $ = (id) => document.getElementById(id);
  const tq = (path) => `${path}${path.includes("?") ? "&" : "?"}token=${encodeURIComponent(token)}`;
  const now = () => performance.timeOrigin + performance.now();

  // ------------------------------------------------------------------ state
  const CAP = 60000;  // 60 s at 1 kHz
  class Ring {
    constructor() {
      this.n = 0; this.head = 0;
      this.cols = { t: new Float64Array(CAP), th1: new Float64Array(CAP), th2: new Float64Array(CAP),
                    w1: new Float64Array(CAP), w2: new Float64Array(CAP), u: new Float64Array(CAP), N: new Float64Array(CAP) };
    }
    push(t, th1, th2, w1, w2, u, N) {
      const i = this.head, c = this.cols;
      c.t[i] = t; c.th1[i] = th1; c.th2[i] = th2; c.w1[i] = w1; c.w2[i] = w2; c.u[i] = u; c.N[i] = N;
      this.head = (i + 1) % CAP;
      if (this.n < CAP) this.n++;
    }
    last() {
      if (this.n === 0) return null;
      const i = (this.head + CAP - 1) % CAP, c = this.cols;
      return { t: c.t[i], th1: c.th1[i], th2: c.th2[i], w1: c.w1[i], w2: c.w2[i], u: c.u[i], N: c.N[i] };
    }
    /// The samples with t in [t0, t1], oldest first, as arrays.
    window(t0, t1, step) {
      const out = { t: [], th1: [], th2: [], w1: [], w2: [], u: [], N: [] };
      const c = this.cols;
      for (let k = 0; k < this.n; k += step) {
        const i = (this.head + CAP - this.n + k) % CAP;
        const t = c.t[i];
        if (t < t0 || t > t1) continue;
        for (const key in out) out[key].push(c[key][i]);
      }
      return out;
    }
  }

  const live = new Ring();
  const dash = window.dash = {
    stats: { samples: 0, batches: 0, latencies: [], frames: 0, fps: 0, firstSampleMs: 0, lastSampleMs: 0, lostTicks: 0,
             arrivals: [] },  // arrivals: [page time ms, samples so far, last tick, its host receive time ms] of each batch
    hello: null, params: [], rig: null, link: null, mode: 0, fault: 0, pages: 0, replies: [], events: [],
  };
  /// The last `seconds` of live telemetry, as arrays (the browser tests read it).
  window.dashWindow = (seconds) => { const l = live.last(); return l ? live.window(l.t - seconds, l.t, 1) : null; };
  let period = 1e-3;
  let geom = { R: 0.1, r: 0.02, weight: 0.1, vmax: 20 };
  let latest = { th1: 0, th2: 0, u: 0, N: 0, mode: 0, fault: 0, k: 0 };
  let paused = false;
  let replay = null;  // {a: track, b: track|null, t, playing, lastFrame}

  // ------------------------------------------------------------------ socket
  let ws = null, nextId = 1;
  const pending = new Map();
  function connect() {
    ws = new WebSocket(`ws://${location.host}${tq("/ws")}`);
    ws.onopen = () => { $("lost").hidden = true; };
    ws.onclose = () => {
      $("lost").hidden = false;
      $("lost-text").textContent = "The page lost the dashboard. The board keeps doing what it did: if it was armed, "
        + "its loop is still balancing (it does not need the link). Reconnecting...";
      setLink(false, "page disconnected");
      setTimeout(connect, 1000);
    };
    ws.onmessage = (ev) => onMessage(JSON.parse(ev.data));
  }
  function request(op, body = {}) {
    return new Promise((resolve) => {
      const id = String(nextId++);
      pending.set(id, resolve);
      if (!ws || ws.readyState !== WebSocket.OPEN) {
        pending.delete(id);
        resolve({ ok: false, text: "no connection to the dashboard" });
        return;
      }
      ws.send(JSON.stringify({ id, op, ...body }));
    });
  }

  function onMessage(m) {
    switch (m.type) {
      case "tel": return onTelemetry(m);
      case "hello": return onHello(m);
      case "params": return onParams(m);
      case "link": return onLink(m);
      case "rig": return onRig(m);
      case "counters": return onCounters(m);
      case "pages": dash.pages = m.n; return updateBoard();
      case "event": dash.events.push(m.text); return;
      case "recording": return onRecording(m);
      case "recorded": return onRecorded(m);
      case "reply": {
        dash.replies.push(m);
        const r = pending.get(m.id);
        if (r) { pending.delete(m.id); r(m); }
        return;
      }
      default: return;
    }
  }

  function onTelemetry(m) {
    const t_page = now();
    const n = m.k.length;
    const s = dash.stats;
    for (let i = 0; i < n; ++i) {
      live.push(m.k[i] * period, m.th1[i], m.th2[i], m.w1[i], m.w2[i], m.u[i], m.N[i]);
      s.latencies.push(t_page - m.rx[i]);
    }
    if (s.latencies.length > 200000) s.latencies.splice(0, s.latencies.length - 100000);
    if (s.samples === 0) s.firstSampleMs = t_page;
    s.samples += n;
    s.batches += 1;
    s.lastSampleMs = t_page;
    const j = n - 1;
    if (n > 0 && latest.k && m.k[0] > latest.k + 1) s.lostTicks += m.k[0] - latest.k - 1;
    s.arrivals.push([performance.now(), s.samples, m.k[j], m.rx[j]]);
    if (s.arrivals.length > 4000) s.arrivals.splice(0, 2000);
    latest = { th1: m.th1[j], th2: m.th2[j], u: m.u[j], N: m.N[j], mode: m.mode[j], fault: m.fault[j], k: m.k[j] };
    if (latest.mode !== dash.mode || latest.fault !== dash.fault) {
      dash.mode = latest.mode;
      dash.fault = latest.fault;
      updateMode();
    }
  }

  // ------------------------------------------------------------------ board state
  function setLink(up, text) {
    const el = $("link");
    el.textContent = up ? "link: up" : "link: down";
    el.className = `pill ${up ? "pill-on" : "pill-off"}`;
    el.title = text || "";
  }
  function onLink(m) {
    dash.link = m;
    setLink(m.up, m.text);
    $("lost").hidden = m.up;
    if (!m.up) $("lost-text").textContent = `${m.text}. ${m.rule ? "The board's rule: " + m.rule + "." : ""}`;
  }
  function onHello(m) {
    dash.hello = m;
    period = (m.tick_period_us || 1000) * 1e-6;
    updateBoard();
  }
  function updateBoard() {
    const h = dash.hello;
    $("board").textContent = h ? `${h.image} on ${h.port}${dash.pages > 1 ? ` \u00b7 ${dash.pages} pages open` : ""}` : "no board yet";
  }
  function modeName(i) { return (dash.hello && dash.hello.mode_names[i]) || ["idle", "balancing", "fault"][i] || "?"; }
  function faultName(i) { return (dash.hello && dash.hello.fault_names[i]) || String(i); }
  function updateMode() {
    const el = $("mode");
    el.textContent = modeName(dash.mode);
    el.className = `pill pill-${["idle", "balancing", "fault"][dash.mode] || "idle"}`;
    $("fault").hidden = dash.mode !== 2;
    if (dash.mode === 2) $("fault-text").textContent = `${faultName(dash.fault)} (the motor is at 0 V, the amplifier off; Reset clears it)`;
    $("armed").hidden = dash.mode !== 1;
  }
  function onRig(m) {
    dash.rig = m;
    $("virtual").hidden = !m.available;
    const sel = $("fault-kind");
    sel.innerHTML = "";
    for (const f of m.faults) sel.append(new Option(f, f));
  }
  function onCounters(m) {
    dash.counters = m;
    const lat = dash.stats.latencies.slice(-5000).sort((a, b) => a - b);
    const med = lat.length ? lat[Math.floor(lat.length / 2)].toFixed(1) : "-";
    const lines = [
      `samples ${m.samples_per_s.toFixed(0)}/s \u00b7 latency tick\u2192page median ${med} ms \u00b7 animation ${dash.stats.fps} fps`,
      `missing ticks ${m.missing_ticks} \u00b7 ${m.host.line}`,
      `board: telemetry dropped ${m.board.telemetry_dropped}, bad frames received ${m.board.bad_frames}, nacks ${m.board.nacks}`,
    ];
    if (m.rig) lines.push(`virtual rig: ${m.rig.late_ticks} late ticks; ball ${m.rig.held ? "held by the hand" : "free"}`);
    $("counters").textContent = lines.join("\n");
  }

  // ------------------------------------------------------------------ parameters
  const edits = new Map();
  const refusals = new Map();
  function onParams(m) {
    dash.params = m.rows;
    $("params-source").textContent = `${m.rows.length} rows from ${m.source}, set hash ${m.hash}`;
    const byName = Object.fromEntries(m.rows.map((r) => [r.name, r]));
    const num = (name, fallback) => (byName[name] ? byName[name].value : fallback);
    geom = {
      R: num("controller.model.wheel_radius_m", 0.1), r: num("controller.model.ball_radius_m", 0.02),
      weight: num("controller.model.ball_mass_kg", 0.01) * num("controller.model.gravity_m_s2", 9.81),
      vmax: num("controller.saturation_v", 20),
    };
    renderParams();
  }
  function fmt(v, type) { return type === 0 ? String(Number(v.toPrecision(7))) : String(Math.round(v)); }
  function renderParams() {
    const body = $("params").tBodies[0];
    const filter = $("filter").value.trim();
    body.innerHTML = "";
    for (const p of dash.params) {
      if (filter && !p.name.includes(filter)) continue;
      const tr = document.createElement("tr");
      tr.dataset.name = p.name;
      if (edits.has(p.name)) tr.classList.add("edited");
      if (refusals.has(p.name)) tr.classList.add("refused");
      if (p.value !== p.default) tr.classList.add("changed-from-default");
      const cell = (text, cls) => { const td = document.createElement("td"); td.textContent = text; if (cls) td.className = cls; tr.append(td); return td; };
      cell(p.id);
      cell(p.name, "name").title = p.meaning || "";
      const vc = document.createElement("td");
      let input;
      if (p.choices) {
        input = document.createElement("select");
        p.choices.forEach((c, i) => input.append(new Option(c, String(i))));
        input.value = String(edits.has(p.name) ? edits.get(p.name) : p.value);
      } else {
        input = document.createElement("input");
        input.type = "number";
        input.step = p.type === 0 ? "any" : "1";
        input.value = edits.has(p.name) ? String(edits.get(p.name)) : fmt(p.value, p.type);
      }
      input.setAttribute("aria-label", p.name);
      input.addEventListener("change", () => {
        const v = Number(input.value);
        if (input.value === "" || !Number.isFinite(v)) return;
        if (v === p.value) edits.delete(p.name); else edits.set(p.name, v);
        tr.classList.toggle("edited", edits.has(p.name));
      });
      vc.append(input);
      tr.append(vc);
      cell(p.unit);
      cell(`${fmt(p.min, p.type)} .. ${fmt(p.max, p.type)}`);
      cell(p.choices ? p.choices[p.default] : fmt(p.default, p.type));
      body.append(tr);
      if (refusals.has(p.name)) {
        const rr = document.createElement("tr");
        const td = document.createElement("td");
        td.colSpan = 6;
        td.className = "refusal";
        td.textContent = refusals.get(p.name);
        rr.append(td);
        body.append(rr);
      }
    }
  }
  function say(text, ok) {
    const el = $("message");
    el.textContent = text;
    el.className = `message ${ok ? "good" : "bad"}`;
  }
  async function apply() {
    if (edits.size === 0) { say("nothing edited", true); return; }
    refusals.clear();
    const all = [...edits.entries()];
    // Up to four values a request, all or none (K1..K4 together: table order keeps them in one group).
    for (let i = 0; i < all.length; i += 4) {
      const group = all.slice(i, i + 4);
      const r = await request("param_set", { values: group.map(([name, value]) => ({ name, value })) });
      say(r.text, r.ok);
      if (!r.ok) {
        const who = r.param || group[0][0];
        refusals.set(who, `board refused: ${r.text}${r.bound !== undefined ? ` (${r.bound_kind} ${r.bound})` : ""}`);
        renderParams();
        return;
      }
      for (const [name] of group) edits.delete(name);
    }
    renderParams();
  }

  // ------------------------------------------------------------------ record and replay
  function onRecording(m) {
    $("rec-status").textContent = `recording ${m.name}: ${m.done} of ${m.ticks} ticks`;
    $("rec-status").className = "message";
  }
  function onRecorded(m) {
    const el = $("rec-status");
    el.innerHTML = "";
    if (!m.ok) { el.textContent = `recording ${m.name} failed: ${m.text}`; el.className = "message bad"; return; }
    el.className = "message good";
    el.append(`recorded ${m.name}: ${m.samples} samples, ${m.missing_ticks} missing ticks \u2014 `);
    for (const f of m.files) {
      const a = document.createElement("a");
      a.href = tq(`/files/${encodeURIComponent(m.name)}/${f}`);
      a.textContent = f;
      a.target = "_blank";
      el.append(a, " ");
    }
    if (m.plot_failed) { el.append(`(${m.plot_failed})`); el.className = "message bad"; }
    listResults();
  }
  async function listResults() {
    const res = await fetch(tq("/api/results"));
    const list = await res.json();
    for (const id of ["replay-a", "replay-b"]) {
      const sel = $(id), keep = sel.value;
      sel.innerHTML = "";
      sel.append(new Option(id === "replay-a" ? "(choose a result)" : "(none)", ""));
      for (const r of list.sort((x, y) => x.age_s - y.age_s)) sel.append(new Option(`${r.name} (${r.kind})`, r.name));
      sel.value = keep;
    }
    dash.results = list;
  }
  async function loadTrack(name) {
    if (!name) return null;
    const res = await fetch(tq(`/files/${encodeURIComponent(name)}/trajectory.csv`));
    if (!res.ok) return null;
    const lines = (await res.text()).trim().split("\n");
    const head = lines[0].split(",");
    const col = (n) => head.indexOf(n);
    const idx = { t: col("t_s"), th1: col("meas_theta1_rad"), th2: col("meas_theta2_rad"), w1: col("est_theta1dot_rad_s"),
                  w2: col("est_theta2dot_rad_s"), u: col("cmd_V"), N: col("est_N_N") };
    const tr = { name, t: [], th1: [], th2: [], w1: [], w2: [], u: [], N: [] };
    for (let i = 1; i < lines.length; ++i) {
      const c = lines[i].split(",");
      for (const k in idx) tr[k].push(idx[k] >= 0 ? Number(c[idx[k]]) : 0);
    }
    return tr;
  }
  function at(track, t) {
    // The last sample at or before t (binary search).
    let lo = 0, hi = track.t.length - 1;
    if (hi < 0) return null;
    while (lo < hi) { const mid = (lo + hi + 1) >> 1; if (track.t[mid] <= t) lo = mid; else hi = mid - 1; }
    return { th1: track.th1[lo], th2: track.th2[lo], u: track.u[lo], N: track.N[lo] };
  }
  async function startReplay() {
    const a = await loadTrack($("replay-a").value);
    if (!a) { say("choose a result directory to replay (A)", false); return; }
    const b = await loadTrack($("replay-b").value);
    replay = { a, b, t: 0, playing: true, lastFrame: performance.now(), end: Math.max(a.t[a.t.length - 1], b ? b.t[b.t.length - 1] : 0) };
    $("source").textContent = `replay ${a.name}${b ? " with " + b.name + " overlaid" : ""}`;
    $("replay-play").textContent = "Pause";
  }

  // ------------------------------------------------------------------ scope
  const colors = { th1: "#2f6fd6", th2: "#c9302c", w1: "#2f6fd6", w2: "#c9302c", u: "#2e9b57", N: "#8a4fd0" };
  function makePlot(el, title, series, width, withB) {
    const s = [{}];
    for (const [key, label, scale] of series) s.push({ label, stroke: colors[key], width: 1.5, scale: scale || "y", points: { show: false } });
    if (withB) {
      for (const [key, label, scale] of series) {
        s.push({ label: `B ${label}`, stroke: colors[key], width: 1, dash: [5, 4], scale: scale || "y", points: { show: false } });
      }
    }
    const axes = [{ size: 28 }, { label: title, size: 56 }];
    const scales = { x: { time: false } };
    // N from 0 (the ball leaves) to above its weight, whatever the noise.
    if (series.some((x) => x[2] === "y2")) scales.y2 = { range: (u, lo, hi) => [Math.min(0, lo), Math.max(1.5 * geom.weight, hi)] };
    if (series.some((x) => x[2] === "y2")) { axes.push({ scale: "y2", side: 1, label: "N", size: 50, grid: { show: false } }); }
    return new uPlot({ width, height: 150, series: s, axes, scales, legend: { live: false }, cursor: { show: false } },
      [[], ...s.slice(1).map(() => [])], el);
  }
  const plotDefs = [
    ["angles [rad]", [["th1", "\u03b81"], ["th2", "\u03b82"]], ["th1", "th2"]],
    ["rates [rad/s]", [["w1", "\u03b81'"], ["w2", "\u03b82'"]], ["w1", "w2"]],
    ["u [V]", [["u", "u V"], ["N", "N", "y2"]], ["u", "N"]],
  ];
  let plots = [];
  let plotsWithB = false;
  function buildPlots(withB = plotsWithB) {
    const el = $("scope");
    el.innerHTML = "";
    plotsWithB = withB;
    const width = Math.max(300, el.clientWidth - 4);
    plots = plotDefs.map(([title, series]) => makePlot(el, title, series, width, withB));
  }

  // A source of samples in time order: n, t(i), v(key, i).
  const ringSource = () => {
    const c = live.cols, n = live.n, base = live.head + CAP - n;
    return { n, t: (i) => c.t[(base + i) % CAP], v: (k, i) => c[k][(base + i) % CAP] };
  };
  const trackSource = (tr) => ({ n: tr.t.length, t: (i) => tr.t[i], v: (k, i) => tr[k][i] });
  function firstAtOrAfter(src, t) {
    let lo = 0, hi = src.n;
    while (lo < hi) { const mid = (lo + hi) >> 1; if (src.t(mid) < t) lo = mid + 1; else hi = mid; }
    return lo;
  }
  /// Every sample of [t0, t1] kept as each pixel column's minimum and maximum
  /// (an oscilloscope's envelope: no peak is lost), on shared bin instants.
  function envelope(src, t0, t1, bins, keys) {
    const x = new Array(2 * bins), ys = keys.map(() => new Array(2 * bins).fill(null));
    const dt = (t1 - t0) / bins;
    for (let b = 0; b < bins; ++b) { x[2 * b] = t0 + b * dt; x[2 * b + 1] = t0 + (b + 0.5) * dt; }
    if (!src || src.n === 0) return { x, ys };
    let i = firstAtOrAfter(src, t0);
    for (; i < src.n; ++i) {
      const t = src.t(i);
      if (t > t1) break;
      const b = Math.min(bins - 1, Math.floor((t - t0) / dt));
      keys.forEach((k, j) => {
        const v = src.v(k, i), y = ys[j];
        if (y[2 * b] === null || v < y[2 * b]) y[2 * b] = v;
        if (y[2 * b + 1] === null || v > y[2 * b + 1]) y[2 * b + 1] = v;
      });
    }
    return { x, ys };
  }
  function redrawScope() {
    const W = Number($("window").value);
    let a, b = null, t1;
    if (replay) {
      t1 = Math.max(W, replay.t);
      a = trackSource(replay.a);
      if (replay.b) b = trackSource(replay.b);
    } else {
      const last = live.last();
      if (!last) return;
      t1 = last.t;
      a = ringSource();
    }
    if (Boolean(b) !== plotsWithB) buildPlots(Boolean(b));
    const bins = Math.max(100, Math.floor(plots[0].bbox.width / (window.devicePixelRatio || 1)));
    plots.forEach((p, i) => {
      const keys = plotDefs[i][2];
      const ea = envelope(a, t1 - W, replay ? replay.t : t1, bins, keys);
      const data = [ea.x, ...ea.ys];
      if (b) data.push(...envelope(b, t1 - W, replay.t, bins, keys).ys);
      p.batch(() => {
        p.setData(data, false);
        p.setScale("x", { min: t1 - W, max: t1 });
      });
    });
  }
  // ------------------------------------------------------------------ animation
  const canvas = $("wheel");
  const ctx = canvas.getContext("2d");
  let lastScope = 0, lastText = 0, fpsCount = 0, fpsSince = performance.now();
  function frame(ts) {
    let s = latest, ghost = null;
    if (replay) {
      if (replay.playing) {
        replay.t = Math.min(replay.end, replay.t + (ts - replay.lastFrame) / 1000);
        if (replay.t >= replay.end) { replay.playing = false; $("replay-play").textContent = "Play"; }
      }
      replay.lastFrame = ts;
      s = at(replay.a, replay.t) || s;
      ghost = replay.b ? at(replay.b, replay.t) : null;
      $("replay-pos").value = String(Math.round(1000 * replay.t / (replay.end || 1)));
      $("replay-time").textContent = `${replay.t.toFixed(2)} / ${replay.end.toFixed(2)} s`;
    }
    Wheel.draw(ctx, canvas.width, canvas.height, s, geom, ghost);
    dash.stats.frames++;
    fpsCount++;
    if (ts - fpsSince >= 1000) { dash.stats.fps = Math.round(fpsCount * 1000 / (ts - fpsSince)); fpsCount = 0; fpsSince = ts; }
    if (!paused && ts - lastScope >= 50) { redrawScope(); lastScope = ts; }
    if (ts - lastText >= 100) { $("tick").textContent = replay ? "replay" : `tick ${latest.k}`; lastText = ts; }
    requestAnimationFrame(frame);
  }

  // ------------------------------------------------------------------ controls
  for (const b of document.querySelectorAll("[data-command]")) {
    b.addEventListener("click", async () => {
      const r = await request("command", { name: b.dataset.command });
      say(r.text, r.ok);
    });
  }
  $("apply").addEventListener("click", apply);
  $("revert").addEventListener("click", () => { edits.clear(); refusals.clear(); renderParams(); });
  $("save").addEventListener("click", async () => { const r = await request("param_save"); say(r.text, r.ok); });
  $("defaults").addEventListener("click", async () => { const r = await request("param_defaults"); say(r.text, r.ok); });
  $("filter").addEventListener("input", renderParams);
  $("pause").addEventListener("click", () => { paused = !paused; $("pause").textContent = paused ? "Resume" : "Pause"; });
  $("place").addEventListener("click", async () => {
    const r = await request("rig", { action: "place", value: Number($("place-theta1").value) });
    say(r.text, r.ok);
  });
  $("tap").addEventListener("click", async () => {
    const r = await request("rig", { action: "tap", value: Number($("tap-value").value) });
    say(r.text, r.ok);
  });
  $("inject").addEventListener("click", async () => {
    const r = await request("rig", { action: "fault", fault: $("fault-kind").value });
    say(r.text, r.ok);
  });
  $("clear-faults").addEventListener("click", async () => { const r = await request("rig", { action: "clear" }); say(r.text, r.ok); });
  $("record").addEventListener("click", async () => {
    const r = await request("record", { name: $("rec-name").value, duration_s: Number($("rec-duration").value), start: $("rec-start").checked });
    if (r && r.ok === false) { $("rec-status").textContent = r.text; $("rec-status").className = "message bad"; }
  });
  $("replay-play").addEventListener("click", () => {
    if (!replay) { startReplay(); return; }
    if (replay.t >= replay.end) replay.t = 0;
    replay.playing = !replay.playing;
    replay.lastFrame = performance.now();
    $("replay-play").textContent = replay.playing ? "Pause" : "Play";
  });
  $("replay-a").addEventListener("change", () => { replay = null; startReplay(); });
  $("replay-b").addEventListener("change", () => { if ($("replay-a").value) { replay = null; startReplay(); } });
  $("replay-live").addEventListener("click", () => {
    replay = null;
    $("source").textContent = "live";
    $("replay-play").textContent = "Play";
    $("replay-time").textContent = "-";
  });
  $("replay-pos").addEventListener("input", () => {
    if (!replay) return;
    replay.t = replay.end * Number($("replay-pos").value) / 1000;
    replay.playing = false;
    $("replay-play").textContent = "Play";
  });
  window.addEventListener("resize", () => buildPlots());

  buildPlots();
  connect();
  listResults();
  requestAnimationFrame(frame);
})();
