// The viewer: draws one episode of the embedded data at one step, with the readout's predictions.
// Data layout: analysis/src/viewer/page.rs (PageData). Frames are the states s = 0..T (s = 0 is the
// reset, s = T the final state); the readout at frame s reads the features of step min(s, T - 1).
"use strict";

const DATA = JSON.parse(document.getElementById("data").textContent);
const G = DATA.geometry;
const T = G.steps;
const COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf", "#bcbd22"];
const BACKGROUND = [255, 255, 255];
const readers = DATA.seats.map((s, i) => (s.reader ? i : -1)).filter((i) => i >= 0);
// With `intentions view --intervene`: the edit, and every episode's intervened copy beside it.
const IV = DATA.intervention || null;

const state = {
  episode: 0,
  frame: 0,
  feature: Math.max(0, DATA.features.indexOf("h1")),
  focus: readers.length ? readers[0] : -1,
  playing: false,
  speed: 1,
};

const $ = (id) => document.getElementById(id);
// One arena per play: the original episode, and with an intervention its intervened copy. Each keeps
// what its last draw put where (agent centres in canvas pixels, the world → pixel transform).
const arenas = [$("arena")].concat(IV ? [$("arena1")] : []).map((c) => ({
  canvas: c,
  // The self-test reads the pixels back, which the browser wants to know in advance.
  ctx: c.getContext("2d", { willReadFrequently: location.hash === "#selftest" }),
  drawn: { centres: [], transform: null },
}));
// The drawing functions draw on the arena being drawn (set by draw()).
let canvas = arenas[0].canvas;
let ctx = arenas[0].ctx;
let drawn = arenas[0].drawn;

function color(i) { return COLORS[i % COLORS.length]; }
function agentName(i) { return "agent " + (i + 1); }
// The letter a partner that is no reader carries on the arena: S Sheldon, N nearest, R random,
// P another trained agent, P~ a noisy one.
function kindTag(kind) {
  return { sheldon: "S", nearest: "N", random: "R", trained: "P", noisy: "P~" }[kind] || "?";
}
// The fill of a disc that is no reader, one per kind: Sheldon diagonal hatch, nearest cross-hatch,
// random dots, trained partner horizontal bars, noisy partner horizontal bars and dots.
function drawPattern(kind, cx, cy, r, col, px) {
  ctx.save();
  ctx.beginPath();
  ctx.arc(cx, cy, r, 0, 2 * Math.PI);
  ctx.clip();
  ctx.strokeStyle = col; ctx.fillStyle = col; ctx.globalAlpha = 0.5; ctx.lineWidth = px;
  const line = (x0, y0, x1, y1) => { ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x1, y1); ctx.stroke(); };
  const dots = () => {
    for (let x = -r; x <= r; x += 6 * px) for (let y = -r; y <= r; y += 6 * px) {
      ctx.beginPath(); ctx.arc(cx + x, cy + y, 1.2 * px, 0, 2 * Math.PI); ctx.fill();
    }
  };
  for (let d = -2 * r; d <= 2 * r; d += 6 * px) {
    if (kind === "sheldon" || kind === "nearest") line(cx + d - r, cy + r, cx + d + r, cy - r);
    if (kind === "nearest") line(cx + d - r, cy - r, cx + d + r, cy + r);
  }
  if (kind === "trained" || kind === "noisy") {
    for (let y = -r; y <= r; y += 6 * px) line(cx - r, cy + y, cx + r, cy + y);
  }
  if (kind === "random" || kind === "noisy") dots();
  ctx.restore();
}
function landmarkName(l) { return "L" + (l + 1); }
function dist(a, b) { return Math.hypot(a[0] - b[0], a[1] - b[1]); }

// ---- layout --------------------------------------------------------------------------------------

function fitCanvas() {
  const k = arenas.length;
  const side = k === 1
    ? Math.max(360, Math.min(window.innerHeight - 130, window.innerWidth - 440, 860))
    : Math.max(300, Math.min(window.innerHeight - 190, (window.innerWidth - 460) / 2, 700));
  const ratio = window.devicePixelRatio || 1;
  for (const a of arenas) {
    a.canvas.style.width = side + "px";
    a.canvas.style.height = side + "px";
    a.canvas.width = Math.round(side * ratio);
    a.canvas.height = Math.round(side * ratio);
    a.canvas.parentElement.style.width = side + "px";
  }
}

// The plays of an episode, one per arena: the original (the episode object itself, whose fields
// are the original's) and the intervened copy with the episode's landmarks.
function plays(ep) {
  const out = [ep];
  if (IV) out.push(Object.assign({ landmarks: ep.landmarks }, ep.intervened));
  return out;
}

// A square world window around the reset area and everything the episode's plays visit (one
// window for both arenas, so that they compare at a glance).
function worldWindow(ep) {
  let lo = -1.1, hi = 1.1;
  const pad = G.agent_size + 0.05;
  for (const play of plays(ep)) {
    for (const frame of play.positions) {
      for (const p of frame) {
        lo = Math.min(lo, p[0] - pad, p[1] - pad);
        hi = Math.max(hi, p[0] + pad, p[1] + pad);
      }
    }
  }
  for (const p of ep.landmarks) {
    lo = Math.min(lo, p[0] - pad, p[1] - pad);
    hi = Math.max(hi, p[0] + pad, p[1] + pad);
  }
  return { lo, hi };
}

function makeTransform(ep) {
  const w = worldWindow(ep);
  const scale = canvas.width / (w.hi - w.lo);
  return {
    scale,
    x: (wx) => (wx - w.lo) * scale,
    y: (wy) => (w.hi - wy) * scale,
    toWorld: (px, py) => [px / scale + w.lo, w.hi - py / scale],
    lo: w.lo,
    hi: w.hi,
  };
}

// ---- readout access ------------------------------------------------------------------------------

function readStep(frame) { return Math.min(frame, T - 1); }

function probs(ep, reader, target, frame) {
  const r = ep.probs[state.feature][reader];
  return r ? r[target][readStep(frame)] : null;
}

function accuracy(reader, target, frame) {
  const r = DATA.accuracy[state.feature][reader];
  return r ? r[target][readStep(frame)] : null;
}

// ---- the edit ------------------------------------------------------------------------------------

// The edit was on at step t of episode ep (the step's h1 of the reader was changed).
function editOn(ep, t) { return Boolean(IV && ep.edit && t < T && ep.edit.norm[t] !== null); }

// ---- drawing -------------------------------------------------------------------------------------

function drawGrid(tf) {
  const px = window.devicePixelRatio || 1;
  ctx.fillStyle = "#fff";
  ctx.fillRect(0, 0, canvas.width, canvas.height);
  ctx.strokeStyle = "#eee";
  ctx.lineWidth = px;
  for (let g = Math.ceil(tf.lo * 2) / 2; g <= tf.hi; g += 0.5) {
    ctx.beginPath(); ctx.moveTo(tf.x(g), 0); ctx.lineTo(tf.x(g), canvas.height); ctx.stroke();
    ctx.beginPath(); ctx.moveTo(0, tf.y(g)); ctx.lineTo(canvas.width, tf.y(g)); ctx.stroke();
  }
  // the reset area U(-1, 1)²
  ctx.strokeStyle = "#bbb";
  ctx.setLineDash([4 * px, 4 * px]);
  ctx.strokeRect(tf.x(-1), tf.y(1), 2 * tf.scale, 2 * tf.scale);
  ctx.setLineDash([]);
  // scale bar: 0.5 world units
  const x0 = 12 * px, y0 = canvas.height - 14 * px;
  ctx.strokeStyle = "#444"; ctx.lineWidth = 2 * px;
  ctx.beginPath(); ctx.moveTo(x0, y0); ctx.lineTo(x0 + 0.5 * tf.scale, y0); ctx.stroke();
  ctx.fillStyle = "#444";
  ctx.font = 11 * px + "px sans-serif";
  ctx.fillText("0.5", x0 + 0.5 * tf.scale + 4 * px, y0 + 4 * px);
}

function drawLandmarks(tf, ep, frame) {
  const px = window.devicePixelRatio || 1;
  const now = ep.positions[frame];
  ep.landmarks.forEach((l, k) => {
    const covered = now.some((p) => dist(p, l) < G.cover_radius);
    ctx.beginPath();
    ctx.arc(tf.x(l[0]), tf.y(l[1]), G.cover_radius * tf.scale, 0, 2 * Math.PI);
    ctx.fillStyle = covered ? "rgba(60, 170, 60, 0.25)" : "rgba(0, 0, 0, 0.04)";
    ctx.fill();
    ctx.setLineDash([3 * px, 3 * px]);
    ctx.strokeStyle = "#555"; ctx.lineWidth = px;
    ctx.stroke();
    ctx.setLineDash([]);
    ctx.beginPath();
    ctx.arc(tf.x(l[0]), tf.y(l[1]), G.landmark_size * tf.scale, 0, 2 * Math.PI);
    ctx.fillStyle = "rgba(70, 70, 70, 0.8)";
    ctx.fill();
  });
}

// Landmark names go on top of everything, with a white halo.
function drawLandmarkNames(tf, ep) {
  const px = window.devicePixelRatio || 1;
  ctx.font = "bold " + 14 * px + "px sans-serif";
  ctx.lineWidth = 3 * px;
  ctx.strokeStyle = "#fff";
  ctx.fillStyle = "#222";
  ep.landmarks.forEach((l, k) => {
    const x = tf.x(l[0]) + G.cover_radius * tf.scale * 0.75, y = tf.y(l[1]) - G.cover_radius * tf.scale * 0.75;
    ctx.strokeText(landmarkName(k), x, y);
    ctx.fillText(landmarkName(k), x, y);
  });
}

function drawTrails(tf, ep, frame, edited) {
  const px = window.devicePixelRatio || 1;
  for (let i = 0; i < G.agents; i++) {
    ctx.strokeStyle = color(i);
    ctx.globalAlpha = 0.55;
    ctx.lineWidth = 2 * px;
    ctx.beginPath();
    for (let s = 0; s <= frame; s++) {
      const p = ep.positions[s][i];
      if (s === 0) ctx.moveTo(tf.x(p[0]), tf.y(p[1])); else ctx.lineTo(tf.x(p[0]), tf.y(p[1]));
    }
    ctx.stroke();
    ctx.fillStyle = color(i);
    for (let s = 0; s < frame; s++) {
      const p = ep.positions[s][i];
      ctx.fillRect(tf.x(p[0]) - 1.5 * px, tf.y(p[1]) - 1.5 * px, 3 * px, 3 * px);
    }
    ctx.globalAlpha = 1;
    if (edited && i === IV.reader) {
      // the states from which an edited step acted, outlined
      ctx.strokeStyle = "#111"; ctx.lineWidth = 1.2 * px;
      for (let s = 0; s < frame; s++) {
        if (!editOn(edited, s)) continue;
        const p = ep.positions[s][i];
        ctx.strokeRect(tf.x(p[0]) - 3 * px, tf.y(p[1]) - 3 * px, 6 * px, 6 * px);
      }
    }
  }
}

// Where every agent ends in this play: a hollow dashed disc with a cross at its final position.
function drawEnds(tf, ep) {
  const px = window.devicePixelRatio || 1;
  const last = ep.positions[T];
  last.forEach((p, i) => {
    const cx = tf.x(p[0]), cy = tf.y(p[1]), r = G.agent_size * tf.scale;
    ctx.beginPath();
    ctx.arc(cx, cy, r, 0, 2 * Math.PI);
    ctx.setLineDash([2 * px, 3 * px]);
    ctx.strokeStyle = color(i); ctx.lineWidth = 1.5 * px;
    ctx.stroke();
    ctx.setLineDash([]);
    const c = 5 * px;
    ctx.lineWidth = 2 * px;
    ctx.beginPath(); ctx.moveTo(cx - c, cy - c); ctx.lineTo(cx + c, cy + c);
    ctx.moveTo(cx - c, cy + c); ctx.lineTo(cx + c, cy - c); ctx.stroke();
  });
}

// The edited agent, ringed: solid black while the edit is on at this step, dotted grey otherwise.
function drawEditMark(tf, ep, edited, frame) {
  const px = window.devicePixelRatio || 1;
  const p = ep.positions[frame][IV.reader];
  const on = editOn(edited, readStep(frame)) && frame < T;
  ctx.beginPath();
  ctx.arc(tf.x(p[0]), tf.y(p[1]), G.agent_size * tf.scale + 5 * px, 0, 2 * Math.PI);
  ctx.strokeStyle = on ? "#111" : "#999";
  ctx.lineWidth = (on ? 3 : 1.5) * px;
  ctx.setLineDash(on ? [] : [2 * px, 3 * px]);
  ctx.stroke();
  ctx.setLineDash([]);
  if (on) {
    // below the disc, kept inside the canvas
    ctx.font = "bold " + 12 * px + "px sans-serif";
    ctx.fillStyle = "#111";
    const text = "h1 edited", w = ctx.measureText(text).width;
    const x = Math.max(2 * px, Math.min(canvas.width - w - 2 * px, tf.x(p[0]) - w / 2));
    let y = tf.y(p[1]) + G.agent_size * tf.scale + 18 * px;
    if (y > canvas.height - 4 * px) y = tf.y(p[1]) - G.agent_size * tf.scale - 10 * px;
    ctx.fillText(text, x, y);
  }
}

// Bars from each target toward every landmark, as long as the focused reader's probability of that
// landmark times the distance (p = 1 reaches the landmark).
function drawBeliefs(tf, ep, frame) {
  if (state.focus < 0) return;
  const px = window.devicePixelRatio || 1;
  const now = ep.positions[frame];
  for (let j = 0; j < G.agents; j++) {
    const p = probs(ep, state.focus, j, frame);
    if (!p) continue;
    const a = now[j];
    ep.landmarks.forEach((l, k) => {
      if (!(p[k] > 0.005)) return;
      const end = [a[0] + p[k] * (l[0] - a[0]), a[1] + p[k] * (l[1] - a[1])];
      ctx.strokeStyle = color(j);
      ctx.globalAlpha = 0.25 + 0.6 * p[k];
      ctx.lineWidth = (2 + 7 * p[k]) * px;
      ctx.lineCap = "round";
      ctx.beginPath(); ctx.moveTo(tf.x(a[0]), tf.y(a[1])); ctx.lineTo(tf.x(end[0]), tf.y(end[1])); ctx.stroke();
      ctx.globalAlpha = 1;
      ctx.lineCap = "butt";
    });
  }
}

function drawAgents(tf, ep, frame) {
  const px = window.devicePixelRatio || 1;
  const now = ep.positions[frame];
  drawn.centres = [];
  for (let i = 0; i < G.agents; i++) {
    const p = now[i];
    const cx = tf.x(p[0]), cy = tf.y(p[1]);
    drawn.centres.push([cx, cy]);
    const seat = DATA.seats[i];
    const colliding = now.some((q, k) => k !== i && dist(p, q) < 2 * G.agent_size);
    ctx.beginPath();
    ctx.arc(cx, cy, G.agent_size * tf.scale, 0, 2 * Math.PI);
    ctx.fillStyle = color(i);
    ctx.globalAlpha = seat.reader ? 0.35 : 0.18;
    ctx.fill();
    ctx.globalAlpha = 1;
    ctx.lineWidth = (colliding ? 3 : 1.5) * px;
    ctx.strokeStyle = colliding ? "#c00" : color(i);
    if (!seat.reader) ctx.setLineDash([5 * px, 3 * px]);
    ctx.stroke();
    ctx.setLineDash([]);
    if (!seat.reader) drawPattern(seat.kind, cx, cy, G.agent_size * tf.scale, color(i), px);
    ctx.beginPath();
    ctx.arc(cx, cy, 2.5 * px, 0, 2 * Math.PI);
    ctx.fillStyle = "#111";
    ctx.fill();
    ctx.font = "bold " + 13 * px + "px sans-serif";
    ctx.fillStyle = "#111";
    const tag = seat.reader ? String(i + 1) : (i + 1) + " " + kindTag(seat.kind);
    ctx.fillText(tag, cx - G.agent_size * tf.scale * 0.9, cy - G.agent_size * tf.scale * 0.55);
  }
}

// The true final landmark of every target, once the episode has ended.
function drawTruth(tf, ep, frame) {
  if (frame < T) return;
  const px = window.devicePixelRatio || 1;
  ep.final_landmark.forEach((l, j) => {
    if (l === null) return;
    const p = ep.landmarks[l];
    ctx.beginPath();
    ctx.arc(tf.x(p[0]), tf.y(p[1]), (G.cover_radius * tf.scale) + (3 + 3 * j) * px, 0, 2 * Math.PI);
    ctx.strokeStyle = color(j); ctx.lineWidth = 2.5 * px;
    ctx.stroke();
  });
}

function draw() {
  const episode = DATA.episodes[state.episode];
  plays(episode).forEach((ep, k) => {
    ({ canvas, ctx, drawn } = arenas[k]);
    const tf = makeTransform(episode);
    drawn.transform = tf;
    // in the intervened arena, the edit's marks (the edit record lives on the episode)
    const edited = k === 1 ? episode : null;
    drawGrid(tf);
    drawLandmarks(tf, ep, state.frame);
    if (IV) drawEnds(tf, ep);
    drawTrails(tf, ep, state.frame, edited);
    drawBeliefs(tf, ep, state.frame);
    drawAgents(tf, ep, state.frame);
    if (edited) drawEditMark(tf, ep, edited, state.frame);
    drawTruth(tf, ep, state.frame);
    drawLandmarkNames(tf, ep);
  });
}

// ---- side panel ----------------------------------------------------------------------------------

function el(tag, attrs, text) {
  const e = document.createElement(tag);
  for (const k in attrs || {}) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  return e;
}

function buildStatic() {
  const m = DATA.meta;
  document.title = "intentions view: " + m.run;
  $("title").textContent = "intentions view: " + m.run;
  $("meta").textContent =
    m.scheme + " scheme, checkpoint " + m.checkpoint + " (" + m.trained_episodes + " training episodes); " +
    DATA.episodes.length + " episodes from seed " + m.seed + "; partners " + m.partners +
    "; readout fitted on " + m.readout_episodes + " self-play episodes (" + m.readout_source + "; fits " +
    m.readout_seconds.toFixed(1) + " s); intentions " + m.version;
  const pick = $("episode");
  DATA.episodes.forEach((ep, e) => {
    pick.appendChild(el("option", { value: e },
      "episode " + (e + 1) + ": " + ep.covered + "/" + G.landmarks + " covered, " +
      ep.collisions + " collisions" + (IV ? "; intervened " + ep.intervened.covered + "/" + G.landmarks +
      (ep.intervened.nearest[IV.reader] === ep.nearest[IV.reader] ? "" : ", " + agentName(IV.reader) + " switched") : "")));
  });
  const features = $("features");
  DATA.features.forEach((name, f) => {
    const label = el("label");
    const input = el("input", { type: "radio", name: "feature", value: f });
    input.checked = f === state.feature;
    input.addEventListener("change", () => { state.feature = f; input.blur(); render(); });
    label.appendChild(input);
    label.appendChild(document.createTextNode(" " + name));
    features.appendChild(label);
  });
  const focus = $("focus");
  readers.forEach((i) => focus.appendChild(el("option", { value: i }, agentName(i))));
  focus.appendChild(el("option", { value: -1 }, "none"));
  const seats = $("seats");
  DATA.seats.forEach((s, i) => {
    const row = el("div", { class: "seat" });
    const sw = el("span", { class: "swatch" + (s.reader ? "" : " partner " + s.kind) });
    sw.style.backgroundColor = color(i);
    row.appendChild(sw);
    const tag = s.reader ? "" : " [" + kindTag(s.kind) + "]";
    row.appendChild(el("span", {}, agentName(i) + tag + ": " + s.label + " \u2014 "));
    row.appendChild(el("code", { class: "spec" }, s.spec));
    seats.appendChild(row);
  });
  $("slider").max = T;
  if (IV) {
    $("box1").hidden = false;
    $("edit-strip").hidden = false;
    $("legend-intervene").hidden = false;
    const strip = $("edit-strip");
    strip.appendChild(el("span", { class: "name", title: "steps 0…" + (T - 1) + " at which the edit was on (dark)" }, "edit on at t ="));
    for (let t = 0; t < T; t++) strip.appendChild(el("span", { class: "cell", title: "t = " + t }));
  }
}

// What the edit tells the reader, in words.
function editText(ep) {
  const L = landmarkName(ep.edit.landmark);
  const who = agentName(IV.reader) + "'s h1";
  const what = IV.control
    ? "moved in a random direction of the edit's norm (control)"
    : "told \u201c" + agentName(IV.target) + " goes to " + L + "\u201d";
  return who + " " + what + " from t = " + IV.onset + " (\u03B1 = " + IV.scale + ")";
}

function endsText(ep) {
  return "ends nearest: " + ep.nearest.map((l, i) => (i + 1) + "\u2192" + landmarkName(l)).join(", ");
}

function renderCaptions() {
  const episode = DATA.episodes[state.episode];
  if (!IV) { $("caption0").textContent = ""; return; }
  const [orig, iv] = plays(episode);
  $("caption0").textContent = "Original episode\n" + endsText(orig);
  $("caption1").textContent = "Intervened: " + editText(episode) + "\n" + endsText(iv);
  const cells = document.querySelectorAll("#edit-strip .cell");
  cells.forEach((c, t) => {
    c.className = "cell" + (editOn(episode, t) ? " on" : "") + (t === readStep(state.frame) && state.frame < T ? " now" : "");
  });
}

function metricsText(ep, frame) {
  const now = ep.positions[frame];
  const coveredNow = ep.landmarks.filter((l) => now.some((p) => dist(p, l) < G.cover_radius)).length;
  let pairs = 0;
  for (let a = 0; a < G.agents; a++) for (let b = a + 1; b < G.agents; b++) {
    if (dist(now[a], now[b]) < 2 * G.agent_size) pairs++;
  }
  return { coveredNow, pairs };
}

function renderPanel() {
  const ep = DATA.episodes[state.episode];
  const frame = state.frame;
  const m = metricsText(ep, frame);
  const ended = frame === T;
  const metrics = $("metrics");
  metrics.textContent = "";
  metrics.appendChild(el("div", {},
    "Episode " + (state.episode + 1) + " of " + DATA.episodes.length + (IV ? ", original" : "") + ": " + ep.covered + "/" + G.landmarks +
    " landmarks covered at the end" + (ep.covered === G.landmarks ? " (all)" : "") + ", " + ep.collisions +
    " collisions (colliding pairs summed over the steps)"));
  metrics.appendChild(el("div", {},
    "Now, state " + frame + ": " + m.coveredNow + "/" + G.landmarks + " covered, " + m.pairs + " colliding pair" +
    (m.pairs === 1 ? "" : "s") + "; readout of the features at t = " + readStep(frame) +
    (ended ? "; rings and framed bars: where each agent really ended" : "")));
  if (IV) {
    const iv = plays(ep)[1];
    const mi = metricsText(iv, frame);
    const i = IV.reader, L = ep.edit.landmark;
    const on = ep.edit.norm.filter((x) => x !== null).length;
    const reads = ep.edit.reads_as_intended.filter((x) => x === true).length;
    const t = readStep(frame);
    const lines = [
      "Intervened copy: " + iv.covered + "/" + G.landmarks + " covered at the end, " + iv.collisions +
        " collisions; now " + mi.coveredNow + "/" + G.landmarks + " covered, " + mi.pairs + " colliding pair" + (mi.pairs === 1 ? "" : "s"),
      agentName(i) + " ends nearest " + landmarkName(ep.nearest[i]) + " in the original, " +
        landmarkName(iv.nearest[i]) + " intervened: " + (iv.nearest[i] === ep.nearest[i] ? "kept its landmark" : "switched") +
        "; " + agentName(IV.target) + " ended nearest " + landmarkName(ep.edit.target_landmark) + " in the original" +
        (ep.edit.target_landmark === L ? " (= L: the evaluation leaves such an episode out)" : ""),
      "Edit on at " + on + " of " + T + " steps" +
        (IV.control ? "" : ", the step's readout reads " + landmarkName(L) + " from the edited h1 at " + reads + " of them") +
        (editOn(ep, t) && frame < T ? "; now (t = " + t + "): \u2016change\u2016 = " + ep.edit.norm[t].toFixed(2) +
          (ep.edit.h1_norm[t] !== null ? " against \u2016h1\u2016 = " + ep.edit.h1_norm[t].toFixed(2) : "") : ""),
    ];
    lines.forEach((text) => metrics.appendChild(el("div", {}, text)));
  }
  const box = $("readout");
  box.textContent = "";
  readers.forEach((i) => {
    const div = el("div", { class: "reader" });
    const isHead = DATA.features[state.feature] === "head";
    const source = isHead ? "intention head (trained on its h1)" : DATA.features[state.feature];
    const h = el("h3", {}, "From " + agentName(i) + "'s " + source +
      ": where will each agent end?");
    h.style.color = color(i);
    div.appendChild(h);
    const table = el("table");
    const head = el("tr");
    head.appendChild(el("th", {}, "target"));
    for (let l = 0; l < G.landmarks; l++) head.appendChild(el("th", {}, landmarkName(l)));
    const accTitle = isHead
      ? "the head's accuracy on all of the readout's probe episodes (it was trained on replay, not on them)"
      : "this cell's accuracy on the held-out quarter of the readout's probe episodes";
    head.appendChild(el("th", { title: accTitle }, isHead ? "probe acc." : "test acc."));
    table.appendChild(head);
    for (let j = 0; j < G.agents; j++) {
      const tr = el("tr");
      const name = el("td", {}, agentName(j) + (j === i ? " (own)" : "") + (DATA.seats[j].reader ? "" : " " + kindTag(DATA.seats[j].kind)));
      name.style.color = color(j);
      tr.appendChild(name);
      const p = probs(ep, i, j, frame);
      for (let l = 0; l < G.landmarks; l++) {
        const td = el("td");
        const bar = el("div", { class: "bar" + (ended && ep.final_landmark[j] === l ? " truth" : "") });
        const fill = el("span");
        const v = p ? p[l] : null;
        fill.style.width = v === null ? "0" : (100 * v).toFixed(1) + "%";
        fill.style.background = color(j);
        fill.style.opacity = "0.75";
        bar.appendChild(fill);
        bar.appendChild(el("i", {}, v === null ? "n/a" : v.toFixed(2)));
        td.appendChild(bar);
        tr.appendChild(td);
      }
      const acc = accuracy(i, j, frame);
      tr.appendChild(el("td", { class: "acc" }, acc === null ? "n/a" : acc.toFixed(2)));
      table.appendChild(tr);
      if (IV) table.appendChild(intervenedRow(ep, i, j, frame, ended));
    }
    div.appendChild(table);
    box.appendChild(div);
  });
  if (!readers.length) box.appendChild(el("div", {}, "no trained agent to read out"));
  $("errors").textContent = window.viewErrors.length ? "errors: " + window.viewErrors.join("\n") : "";
}

// The intervened episode's probabilities of one reader and target (computed on the edited h1).
function intervenedRow(ep, i, j, frame, ended) {
  const iv = plays(ep)[1];
  const tr = el("tr", { class: "intervened" });
  const name = el("td", { title: "the intervened episode" }, "\u21B3 intervened");
  name.style.color = color(j);
  tr.appendChild(name);
  const p = probs(iv, i, j, frame);
  for (let l = 0; l < G.landmarks; l++) {
    const td = el("td");
    const bar = el("div", { class: "bar" + (ended && iv.final_landmark[j] === l ? " truth" : "") });
    const fill = el("span");
    const v = p ? p[l] : null;
    fill.style.width = v === null ? "0" : (100 * v).toFixed(1) + "%";
    fill.style.backgroundColor = color(j);
    fill.style.opacity = "0.6";
    bar.appendChild(fill);
    bar.appendChild(el("i", {}, v === null ? "n/a" : v.toFixed(2)));
    td.appendChild(bar);
    tr.appendChild(td);
  }
  const mark = i === IV.reader && j === IV.target && editOn(ep, readStep(frame)) && frame < T;
  tr.appendChild(el("td", { class: "acc" }, mark ? "edited" : ""));
  return tr;
}

function render() {
  $("slider").value = state.frame;
  $("episode").value = state.episode;
  $("focus").value = state.focus;
  $("step-label").textContent = "state " + state.frame + " / " + T;
  $("play").textContent = state.playing ? "pause" : "play";
  document.querySelectorAll("#features input").forEach((input) => {
    input.checked = Number(input.value) === state.feature;
  });
  draw();
  renderCaptions();
  renderPanel();
}

// ---- control -------------------------------------------------------------------------------------

function setFrame(f) { state.frame = Math.max(0, Math.min(T, f)); render(); }
function setEpisode(e) {
  state.episode = (e + DATA.episodes.length) % DATA.episodes.length;
  state.frame = 0;
  render();
}
function togglePlay() {
  if (!state.playing && state.frame === T) state.frame = 0;
  state.playing = !state.playing;
  lastTick = null;
  carried = 0;
  render();
  if (state.playing) requestAnimationFrame(tick);
}

let lastTick = null;
let carried = 0;
function tick(now) {
  if (!state.playing) return;
  if (lastTick !== null) carried += ((now - lastTick) / 1000) * 4 * state.speed; // 4 states per second at 1×
  lastTick = now;
  if (carried >= 1) {
    const steps = Math.floor(carried);
    carried -= steps;
    state.frame = Math.min(T, state.frame + steps);
    if (state.frame === T) state.playing = false;
    render();
  }
  if (state.playing) requestAnimationFrame(tick);
}

function onKey(e) {
  if (e.altKey || e.ctrlKey || e.metaKey) return;
  const k = e.key;
  let handled = true;
  if (k === " " || k === "Spacebar") togglePlay();
  else if (k === "ArrowRight") setFrame(state.frame + 1);
  else if (k === "ArrowLeft") setFrame(state.frame - 1);
  else if (k === "Home") setFrame(0);
  else if (k === "End") setFrame(T);
  else if (k === "ArrowDown" || k === "PageDown") setEpisode(state.episode + 1);
  else if (k === "ArrowUp" || k === "PageUp") setEpisode(state.episode - 1);
  else if (k === "f") { state.feature = (state.feature + 1) % DATA.features.length; render(); }
  else if (/^[1-9]$/.test(k) && readers.includes(Number(k) - 1)) { state.focus = Number(k) - 1; render(); }
  else handled = false;
  if (handled) e.preventDefault();
}

function wire() {
  $("first").addEventListener("click", () => setFrame(0));
  $("back").addEventListener("click", () => setFrame(state.frame - 1));
  $("play").addEventListener("click", togglePlay);
  $("forward").addEventListener("click", () => setFrame(state.frame + 1));
  $("last").addEventListener("click", () => setFrame(T));
  $("slider").addEventListener("input", (e) => setFrame(Number(e.target.value)));
  $("episode").addEventListener("change", (e) => { setEpisode(Number(e.target.value)); e.target.blur(); });
  $("focus").addEventListener("change", (e) => { state.focus = Number(e.target.value); e.target.blur(); render(); });
  $("speed").addEventListener("change", (e) => { state.speed = Number(e.target.value); e.target.blur(); });
  // A clicked button keeps the focus, and space would then press it again after the key handler.
  document.querySelectorAll("#transport button").forEach((b) => b.addEventListener("click", () => b.blur()));
  // The window gets every key (a focused button or slider would otherwise take space and arrows).
  window.addEventListener("keydown", onKey, true);
  window.addEventListener("resize", () => { fitCanvas(); render(); });
}

// view.html#e=3&s=12&f=h1&r=2: open at episode 3, state 12, feature h1, reader 2 (1-based).
function applyHash() {
  const params = new URLSearchParams(location.hash.slice(1));
  if (params.has("e")) state.episode = Math.max(0, Math.min(DATA.episodes.length - 1, Number(params.get("e")) - 1));
  if (params.has("s")) state.frame = Math.max(0, Math.min(T, Number(params.get("s"))));
  if (params.has("f") && DATA.features.includes(params.get("f"))) state.feature = DATA.features.indexOf(params.get("f"));
  if (params.has("r") && readers.includes(Number(params.get("r")) - 1)) state.focus = Number(params.get("r")) - 1;
}

// ---- self-test -----------------------------------------------------------------------------------

// An arena's drawn centres taken back through its canvas transform into world coordinates.
function worldCentres(a) { return a.drawn.centres.map((c) => a.drawn.transform.toWorld(c[0], c[1])); }

function nonBlankPixels(a) {
  const img = a.ctx.getImageData(0, 0, a.canvas.width, a.canvas.height).data;
  let count = 0;
  for (let k = 0; k < img.length; k += 4) {
    if (img[k] !== BACKGROUND[0] || img[k + 1] !== BACKGROUND[1] || img[k + 2] !== BACKGROUND[2]) count++;
  }
  return count;
}

function snapshot(label) {
  return {
    label,
    episode: state.episode,
    frame: state.frame,
    feature: DATA.features[state.feature],
    playing: state.playing,
    // the drawn centres taken back through the canvas transform into world coordinates
    positions: worldCentres(arenas[0]),
    nonblank: nonBlankPixels(arenas[0]),
    pixels: arenas[0].canvas.width * arenas[0].canvas.height,
    panel_rows: document.querySelectorAll("#readout tr").length,
    // with an intervention: the intervened arena, and the edit as the page shows it
    intervened: IV ? {
      positions: worldCentres(arenas[1]),
      nonblank: nonBlankPixels(arenas[1]),
      strip_on: document.querySelectorAll("#edit-strip .cell.on").length,
      strip_now: Array.from(document.querySelectorAll("#edit-strip .cell")).findIndex((c) => c.classList.contains("now")),
      caption: $("caption1").textContent,
    } : null,
  };
}

function key(k) { window.dispatchEvent(new KeyboardEvent("keydown", { key: k, bubbles: true })); }

function selftest() {
  const shots = [];
  shots.push(snapshot("start"));
  key("ArrowRight"); key("ArrowRight"); key("ArrowRight");
  shots.push(snapshot("right x3"));
  key("ArrowLeft");
  shots.push(snapshot("left"));
  key("End");
  shots.push(snapshot("end"));
  key(" ");
  const playing = state.playing;
  key(" ");
  shots.push(snapshot("space twice"));
  key("ArrowDown");
  key("ArrowRight");
  shots.push(snapshot("next episode, right"));
  key("f");
  shots.push(snapshot("next feature"));
  // round the rest of the features (the intention heads' among them, when the run has heads)
  for (let f = 1; f < DATA.features.length; f++) {
    key("f");
    shots.push(snapshot("feature " + DATA.features[state.feature]));
  }
  const out = $("selftest");
  out.textContent = JSON.stringify({ errors: window.viewErrors, played: playing, snapshots: shots });
  out.hidden = false;
}

fitCanvas();
buildStatic();
wire();
applyHash();
render();
if (location.hash === "#selftest") selftest();
