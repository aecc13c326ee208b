// trajbench explorer: a hand-written SVG renderer of the JSON in #explorer-data (no library,
// nothing fetched). trajbench/report/explorer.py writes the data; docs/report.md describes it.
"use strict";
(function () {
  const DATA = JSON.parse(document.getElementById("explorer-data").textContent);
  const SVG = "http://www.w3.org/2000/svg";
  const DEG = 180 / Math.PI;
  const KINDS = [
    { key: "q", name: "angle", unit: "", pow: 0 },
    { key: "qd", name: "velocity", unit: "/s", pow: 1 },
    { key: "qdd", name: "acceleration", unit: "/s²", pow: 2 },
    { key: "jerk", name: "jerk", unit: "/s³", pow: 3 },
  ];
  const PANEL = { w: 720, h: 170, left: 64, right: 12, top: 22, bottom: 28 };
  const $ = (id) => document.getElementById(id);
  const state = { time: 0, playing: false, last: null };

  function el(name, attrs, parent) {
    const node = document.createElementNS(SVG, name);
    for (const [k, v] of Object.entries(attrs || {})) node.setAttribute(k, v);
    if (parent) parent.appendChild(node);
    return node;
  }

  function option(select, value, text) {
    const o = document.createElement("option");
    o.value = value;
    o.textContent = text;
    select.appendChild(o);
  }

  // -- data -----------------------------------------------------------------------------------

  const decoded = new WeakMap();
  function series(motion, kind) {
    // {t: Float64Array [s], v: Float32Array (M x 4, row-major) [rad, rad/s, ...]}
    let cache = decoded.get(motion);
    if (!cache) decoded.set(motion, (cache = {}));
    if (!cache[kind]) {
      const bin = atob(motion.series[kind]);
      const bytes = new Uint8Array(bin.length);
      for (let i = 0; i < bin.length; i++) bytes[i] = bin.charCodeAt(i);
      const v = new Float32Array(bytes.buffer);
      const n = kind === "jerk" ? motion.n - 1 : motion.n;
      const offset = kind === "jerk" ? 0.5 * motion.dt : 0;
      const idx = [];
      for (let i = 0; i < n; i += motion.stride) idx.push(i);
      if (idx[idx.length - 1] !== n - 1) idx.push(n - 1);
      const t = Float64Array.from(idx, (i) => i * motion.dt + offset);
      cache[kind] = { t: t, v: v };
    }
    return cache[kind];
  }

  function duration(motion) {
    return (motion.n - 1) * motion.dt;
  }

  function valueAt(motion, joint, time) {
    // the angle [rad] of one joint at a time [s] (linear between kept samples, held at the ends)
    const s = series(motion, "q");
    const t = s.t;
    if (time <= t[0]) return s.v[joint];
    const last = t.length - 1;
    if (time >= t[last]) return s.v[4 * last + joint];
    let lo = 0;
    let hi = last;
    while (hi - lo > 1) {
      const mid = (lo + hi) >> 1;
      if (t[mid] <= time) lo = mid;
      else hi = mid;
    }
    const w = (time - t[lo]) / (t[hi] - t[lo]);
    return (1 - w) * s.v[4 * lo + joint] + w * s.v[4 * hi + joint];
  }

  // -- selection ------------------------------------------------------------------------------

  const uniq = (xs) => Array.from(new Set(xs));

  function fill(select, values, keep) {
    const old = select.value;
    select.innerHTML = "";
    for (const v of values) option(select, v, v);
    if (keep && values.includes(old)) select.value = old;
  }

  function setupControls() {
    fill($("task"), uniq(DATA.trials.map((t) => t.task)));
    DATA.joints.forEach((name, j) => option($("joint"), String(j), `J${j + 1} ${name}`));
    const planners = $("planners");
    DATA.labels.forEach((label, i) => {
      const lab = document.createElement("label");
      const box = document.createElement("input");
      box.type = "checkbox";
      box.name = "planner";
      box.value = label;
      box.id = `planner-${label}`;
      box.checked = i < 3;
      const swatch = document.createElement("span");
      swatch.className = "swatch";
      swatch.style.background = DATA.colors[label];
      lab.append(box, swatch, document.createTextNode(label));
      planners.appendChild(lab);
    });
    $("task").addEventListener("change", () => { cascade(); draw(); });
    $("subject").addEventListener("change", () => { cascade(); draw(); });
    for (const id of ["trial", "seed", "joint", "units", "timebase", "show-recorded", "show-keypoints"]) {
      $(id).addEventListener("change", draw);
    }
    planners.addEventListener("change", draw);
    $("time").addEventListener("input", () => { state.time = Number($("time").value); drawTime(); });
    $("play").addEventListener("click", togglePlay);
    cascade();
  }

  function cascade() {
    const task = $("task").value;
    const ofTask = DATA.trials.filter((t) => t.task === task);
    fill($("subject"), uniq(ofTask.map((t) => t.subject)), true);
    const subject = $("subject").value;
    fill($("trial"), ofTask.filter((t) => t.subject === subject).map((t) => t.trial), true);
    const trials = new Set(ofTask.map((t) => t.trial));
    const seeds = uniq(DATA.runs.filter((r) => trials.has(r.trial)).map((r) => r.seed));
    fill($("seed"), seeds.sort((a, b) => a - b).map(String), true);
  }

  function selection() {
    const trial = DATA.trials.find((t) => t.trial === $("trial").value);
    const seed = Number($("seed").value);
    const chosen = Array.from(document.querySelectorAll("#planners input:checked")).map((b) => b.value);
    const runs = [];
    for (const label of chosen) {
      const mine = DATA.runs.filter((r) => r.trial === trial.trial && r.label === label);
      if (!mine.length) continue;
      // the run of the chosen seed, else (a deterministic planner runs one seed) its first
      runs.push(mine.find((r) => r.seed === seed) || mine.slice().sort((a, b) => a.seed - b.seed)[0]);
    }
    return {
      trial: trial,
      runs: runs,
      joint: Number($("joint").value),
      scale: $("units").value === "deg" ? DEG : 1,
      unit: $("units").value,
      recorded: $("show-recorded").checked && trial.recorded ? trial.recorded : null,
      keypoints: $("show-keypoints").checked,
      normalised: $("timebase").value === "fraction",
    };
  }

  // -- plots ----------------------------------------------------------------------------------

  function niceTicks(lo, hi, count) {
    const span = hi - lo || Math.abs(hi) || 1;
    const raw = span / count;
    const mag = Math.pow(10, Math.floor(Math.log10(raw)));
    const step = [1, 2, 5, 10].map((m) => m * mag).find((s) => span / s <= count) || 10 * mag;
    const ticks = [];
    for (let v = Math.ceil(lo / step) * step; v <= hi + 1e-9 * span; v += step) {
      ticks.push(Math.abs(v) < 1e-12 * span ? 0 : v);
    }
    return ticks;
  }

  function fmt(v) {
    const a = Math.abs(v);
    if (a === 0) return "0";
    if (a >= 1e4 || a < 1e-3) return v.toExponential(1);
    return String(Number(v.toPrecision(4)));
  }

  function drawPanel(kind, sel, tmax) {
    const svg = el("svg", {
      id: `panel-${kind.key}`, viewBox: `0 0 ${PANEL.w} ${PANEL.h}`, role: "img",
      "data-kind": kind.key, "aria-label": kind.name,
    });
    const curves = [];
    const j = sel.joint;
    const factor = sel.scale;
    if (sel.recorded) curves.push({ label: "recorded", motion: sel.recorded, color: DATA.recorded_color });
    for (const run of sel.runs) {
      if (run.motion) curves.push({ label: run.label, motion: run.motion, color: DATA.colors[run.label] });
    }
    let lo = Infinity;
    let hi = -Infinity;
    const prepared = curves.map((c) => {
      const s = series(c.motion, kind.key);
      const ys = new Float64Array(s.t.length);
      for (let i = 0; i < s.t.length; i++) {
        ys[i] = s.v[4 * i + j] * factor;
        if (ys[i] < lo) lo = ys[i];
        if (ys[i] > hi) hi = ys[i];
      }
      const T = sel.normalised ? duration(c.motion) : 1;
      return { c: c, t: s.t.map((t) => t / T), y: ys };
    });
    const kp = sel.trial.keypoints;
    if (kind.key === "q" && sel.keypoints) {
      for (const row of kp.q) {
        lo = Math.min(lo, row[j] * factor);
        hi = Math.max(hi, row[j] * factor);
      }
    }
    if (!isFinite(lo)) { lo = -1; hi = 1; }
    const pad = 0.05 * (hi - lo || 1);
    lo -= pad;
    hi += pad;
    const x0 = PANEL.left;
    const x1 = PANEL.w - PANEL.right;
    const y0 = PANEL.h - PANEL.bottom;
    const y1 = PANEL.top;
    const X = (t) => x0 + (t / tmax) * (x1 - x0); // t [s], or t / T with tmax = 1
    const Y = (v) => y0 - ((v - lo) / (hi - lo)) * (y0 - y1);
    const grid = el("g", { class: "grid" }, svg);
    const ticks = el("g", { class: "tick" }, svg);
    for (const v of niceTicks(lo, hi, 4)) {
      el("line", { x1: x0, x2: x1, y1: Y(v), y2: Y(v) }, grid);
      el("text", { x: x0 - 6, y: Y(v) + 4, "text-anchor": "end" }, ticks).textContent = fmt(v);
    }
    for (const v of niceTicks(0, tmax, 8)) {
      if (X(v) > x1 - 36) continue; // room for the axis label
      el("line", { x1: X(v), x2: X(v), y1: y0, y2: y1 }, grid);
      el("text", { x: X(v), y: y0 + 16, "text-anchor": "middle" }, ticks).textContent = fmt(v);
    }
    el("rect", { class: "frame", x: x0, y: y1, width: x1 - x0, height: y0 - y1 }, svg);
    const unit = sel.unit + kind.unit;
    const title = `J${j + 1} ${DATA.joints[j]}: ${kind.name} [${unit}]` + (kind.key === "q" ? "" : "");
    el("text", { class: "axis", x: x0, y: 14 }, svg).textContent = title;
    el("text", { class: "axis", x: x1, y: y0 + 16, "text-anchor": "end" }, svg).textContent = sel.normalised ? "t / T" : "t [s]";
    for (const p of prepared) {
      let d = "";
      for (let i = 0; i < p.t.length; i++) {
        d += (i ? "L" : "M") + X(p.t[i]).toFixed(2) + "," + Y(p.y[i]).toFixed(2);
      }
      el("path", {
        id: `curve-${kind.key}-${p.c.label}`, class: p.c.label === "recorded" ? "curve recorded" : "curve",
        d: d, stroke: p.c.color, "data-label": p.c.label, "data-kind": kind.key,
        "data-joint": String(j), "data-points": String(p.t.length),
        "data-min": String(Math.min(...p.y)), "data-max": String(Math.max(...p.y)),
      }, svg);
    }
    if (kind.key === "q" && sel.keypoints) {
      const g = el("g", { id: "keypoints", "data-count": String(kp.t.length) }, svg);
      const T = sel.normalised ? sel.trial.duration : 1;
      kp.t.forEach((t, k) => el("circle", { class: "keypoint", cx: X(t / T), cy: Y(kp.q[k][j] * factor), r: 2.8 }, g));
    }
    el("line", { class: "cursor", x1: X(0), x2: X(0), y1: y0, y2: y1, "data-x0": x0, "data-x1": x1 }, svg);
    svg.dataset.tmax = String(tmax);
    return svg;
  }

  // -- the stick arm --------------------------------------------------------------------------
  // World frame: x forward, y to the subject's left, z up (the MuJoCo model's). J1 turns the arm's
  // plane about z, J2 raises the upper arm in it (about -y, from the hanging posture at
  // DATA.zero_deg[1]), J3 bends the elbow (about -y), J4 turns the thumb about the forearm.

  const VIEW = { az: (35 * Math.PI) / 180, el: (18 * Math.PI) / 180, scale: 300, cx: 170, cy: 120 };

  function project(p) {
    const { az, el: e } = VIEW;
    const r = [Math.sin(az), Math.cos(az), 0];
    const u = [-Math.sin(e) * Math.cos(az), Math.sin(e) * Math.sin(az), Math.cos(e)];
    const sx = p[0] * r[0] + p[1] * r[1] + p[2] * r[2];
    const sy = p[0] * u[0] + p[1] * u[1] + p[2] * u[2];
    return [VIEW.cx + VIEW.scale * sx, VIEW.cy - VIEW.scale * sy];
  }

  function armPoints(q, side) {
    const a = q[1] - (DATA.zero_deg[1] / DEG); // elevation from hanging
    const b = a + q[2]; // forearm's angle from hanging
    const c1 = Math.cos(q[0]);
    const s1 = Math.sin(q[0]);
    const turn = (v) => [v[0] * c1 - v[1] * s1, v[0] * s1 + v[1] * c1, v[2]];
    const L = DATA.arm;
    const upper = turn([Math.sin(a), 0, -Math.cos(a)]);
    const fore = turn([Math.sin(b), 0, -Math.cos(b)]);
    // the thumb at neutral points forward; supination (J4 > 0) turns it about -forearm
    const t0 = [Math.cos(q[3]), -Math.sin(q[3]), 0];
    const thumb = turn([t0[0] * Math.cos(b), t0[1], t0[0] * Math.sin(b)]);
    const mirror = side === "L" ? -1 : 1; // a left arm mirrors y
    const shoulder = [0, -0.18 * mirror, 0];
    const add = (p, v, k) => [p[0] + k * v[0], p[1] + k * v[1] * mirror, p[2] + k * v[2]];
    const elbow = add(shoulder, upper, L.upper);
    const wrist = add(elbow, fore, L.fore);
    const hand = add(wrist, fore, L.hand);
    const thumbTip = add(wrist, thumb, 0.06);
    return { shoulder: shoulder, elbow: elbow, wrist: wrist, hand: hand, thumb: thumbTip };
  }

  function drawBody(svg, side) {
    const g = el("g", { id: "body-ref" }, svg);
    const mirror = side === "L" ? -1 : 1;
    const line = (a, b, cls) => {
      const [x1, y1] = project(a);
      const [x2, y2] = project(b);
      el("line", { class: cls, x1: x1, y1: y1, x2: x2, y2: y2 }, g);
    };
    line([0, -0.18 * mirror, 0], [0, 0.18 * mirror, 0], "body-ref");
    line([0, 0, 0], [0, 0, -0.5], "body-ref");
    const [hx, hy] = project([0, 0, 0.17]);
    el("circle", { class: "body-ref", cx: hx, cy: hy, r: 0.09 * VIEW.scale }, g);
    const origin = [0, 0, -0.62];
    for (const [v, name] of [[[0.2, 0, 0], "forward"], [[0, 0.2, 0], "left"], [[0, 0, 0.2], "up"]]) {
      const tip = [origin[0] + v[0], origin[1] + v[1], origin[2] + v[2]];
      line(origin, tip, "axis-ref");
      const [tx, ty] = project(tip);
      el("text", { x: tx + 2, y: ty, class: "tick" }, g).textContent = name;
    }
  }

  let current = null;

  function drawArm(sel) {
    const svg = $("arm");
    svg.innerHTML = "";
    drawBody(svg, sel.trial.side);
    const arms = el("g", { id: "arms" }, svg);
    const motions = [];
    if (sel.recorded) motions.push({ label: "recorded", motion: sel.recorded, color: DATA.recorded_color });
    for (const run of sel.runs) {
      if (run.motion) motions.push({ label: run.label, motion: run.motion, color: DATA.colors[run.label] });
    }
    for (const m of motions) {
      const g = el("g", { class: "arm", "data-label": m.label, id: `arm-${m.label}` }, arms);
      for (const part of ["upper", "fore", "hand"]) {
        el("line", { class: "bone", "data-part": part, stroke: m.color, "stroke-opacity": m.label === "recorded" ? 0.45 : 0.85 }, g);
      }
      el("line", { class: "thumb", "data-part": "thumb", stroke: m.color }, g);
      m.g = g;
    }
    return motions;
  }

  function poseArm(m, time, side) {
    const q = [0, 1, 2, 3].map((j) => valueAt(m.motion, j, time));
    const p = armPoints(q, side);
    const segs = { upper: [p.shoulder, p.elbow], fore: [p.elbow, p.wrist], hand: [p.wrist, p.hand], thumb: [p.wrist, p.thumb] };
    for (const line of m.g.querySelectorAll("line")) {
      const [a, b] = segs[line.dataset.part];
      const [x1, y1] = project(a);
      const [x2, y2] = project(b);
      line.setAttribute("x1", x1.toFixed(1));
      line.setAttribute("y1", y1.toFixed(1));
      line.setAttribute("x2", x2.toFixed(1));
      line.setAttribute("y2", y2.toFixed(1));
    }
    m.g.dataset.q = q.map((v) => v.toFixed(4)).join(",");
  }

  // -- drawing and playing --------------------------------------------------------------------

  function draw() {
    const sel = selection();
    const motions = [sel.recorded, ...sel.runs.map((r) => r.motion)].filter(Boolean);
    const tmax = sel.normalised ? 1 : Math.max(sel.trial.duration, ...motions.map(duration));
    const plots = $("plots");
    plots.innerHTML = "";
    for (const kind of KINDS) plots.appendChild(drawPanel(kind, sel, tmax));
    const time = $("time");
    time.max = String(tmax);
    time.step = sel.normalised ? "0.001" : "0.01";
    state.time = Math.min(state.time, tmax);
    time.value = String(state.time);
    current = { sel: sel, tmax: tmax, arms: drawArm(sel) };
    const body = $("runs").tBodies[0];
    body.innerHTML = "";
    for (const run of sel.runs) {
      const tr = body.insertRow();
      const d = run.motion ? duration(run.motion).toFixed(2) + " s" : "no trajectory";
      for (const text of [run.label, run.planner_id, String(run.seed), run.status + (run.message ? ": " + run.message : ""), d]) {
        tr.insertCell().textContent = text;
      }
      tr.dataset.label = run.label;
    }
    document.body.dataset.trial = sel.trial.trial;
    document.body.dataset.joint = String(sel.joint);
    document.body.dataset.planners = sel.runs.map((r) => r.label).join(",");
    drawTime();
    document.body.dataset.ready = "1";
  }

  function drawTime() {
    if (!current) return;
    const t = state.time;
    for (const line of document.querySelectorAll("#plots .cursor")) {
      const x0 = Number(line.dataset.x0);
      const x1 = Number(line.dataset.x1);
      const x = x0 + (t / current.tmax) * (x1 - x0);
      line.setAttribute("x1", x);
      line.setAttribute("x2", x);
    }
    const norm = current.sel.normalised;
    for (const m of current.arms) poseArm(m, norm ? t * duration(m.motion) : t, current.sel.trial.side);
    $("time-label").textContent = norm ? "t / T = " + t.toFixed(3) : t.toFixed(2) + " s";
    document.body.dataset.time = t.toFixed(3);
  }

  function frame(now) {
    if (!state.playing) return;
    // real time in seconds; on the t / T axis, the trial's duration takes as long as in life
    const rate = current.sel.normalised ? 1 / current.sel.trial.duration : 1;
    if (state.last !== null) state.time += ((now - state.last) / 1000) * rate;
    state.last = now;
    if (state.time >= current.tmax) {
      state.time = current.tmax;
      togglePlay();
    }
    $("time").value = String(state.time);
    drawTime();
    if (state.playing) requestAnimationFrame(frame);
  }

  function togglePlay() {
    state.playing = !state.playing;
    state.last = null;
    $("play").textContent = state.playing ? "Pause" : "Play";
    if (state.playing) {
      if (state.time >= current.tmax) state.time = 0;
      requestAnimationFrame(frame);
    }
  }

  function describe() {
    const e = DATA.experiment;
    const th = DATA.thinning;
    $("about").textContent =
      `Experiment ${e.id} (${e.name}, ${e.created}): ${e.tasks}. Pick a trial, planners and a joint; ` +
      "each panel overlays the plans (solid), the recorded motion (dashed) and, on the angle panel, " +
      "the keypoints (dots, at the recorded times). Play runs the plans in real time. Time t / T " +
      "puts every motion on its own duration T, so that motions of different durations share one " +
      "axis (a retimed plan, such as toppra's, still passes the keypoints at its own times).";
    $("arm-note").textContent =
      "The drawing: a stick figure of the arm, seen from the front-right and above (orthographic), " +
      `from the profile's segment lengths (upper arm ${DATA.arm.upper} m, forearm ${DATA.arm.fore} m, ` +
      `hand ${DATA.arm.hand} m). J1 swings the arm's plane about the vertical, J2 raises the upper ` +
      `arm in it from hanging (J2 = ${DATA.zero_deg[1]} deg), J3 bends the elbow, and J4 turns the ` +
      "short thumb tick about the forearm. It shows the joint angles, not the exoskeleton's " +
      "geometry or the MuJoCo model; a left arm is drawn mirrored. Grey: trunk, shoulders and head.";
    $("notes").textContent =
      "Data: the results database's stored trajectories and recorded motions. Velocity and " +
      "acceleration (at the samples) and jerk (on the sample intervals, drawn at their midpoints) " +
      "are computed by trajbench.derivatives at each trajectory's stored rate, then every curve is " +
      `thinned to at most ${th.cap} points (every k-th sample and the last; ${th.motions} motions, ` +
      `at most ${th.budget} numbers in this file) and stored as float32. Peaks between kept ` +
      "samples may not be drawn; the report's tables use every sample.";
  }

  describe();
  setupControls();
  draw();
})();
