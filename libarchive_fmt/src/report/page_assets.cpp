// page_assets.cpp: style, layout and script of the report page. Plain CSS and vanilla JS, no library and nothing
// fetched: the page must draw offline, from a file, years from now.
#include "report/page_assets.hpp"

namespace mocarc::report {

const char* const kReportCss = R"CSS(
:root { --orig: #1f6fb4; --rebuilt: #e8590c; --ink: #1d2433; --muted: #6b7385; --line: #dde1e8; --bg: #f5f6f8; }
* { box-sizing: border-box; }
body { margin: 0; font: 14px/1.4 system-ui, -apple-system, "Segoe UI", Roboto, "DejaVu Sans", sans-serif;
       color: var(--ink); background: var(--bg); }
header { background: #1d2433; color: #fff; padding: 14px 24px; }
header h1 { margin: 0; font-size: 22px; font-weight: 600; }
header .sub { margin: 4px 0 0; color: #c9cfdb; font-size: 13px; }
main { padding: 12px 24px 24px; max-width: 1400px; }
section { background: #fff; border: 1px solid var(--line); border-radius: 6px; padding: 10px 16px 14px; margin: 12px 0; }
h2 { font-size: 16px; margin: 4px 0 10px; }
#info { display: flex; gap: 32px; flex-wrap: wrap; }
#info > div { flex: 1 1 380px; min-width: 0; }
table.kv { border-collapse: collapse; width: 100%; }
table.kv th { text-align: left; font-weight: 500; color: var(--muted); padding: 2px 12px 2px 0; white-space: nowrap;
              vertical-align: top; width: 1%; }
table.kv td { padding: 2px 0; word-break: break-all; }
td.none { color: var(--muted); font-style: italic; }
.controls { display: flex; gap: 14px; align-items: center; flex-wrap: wrap; margin-bottom: 8px; }
.controls label { color: var(--muted); }
button { font: inherit; padding: 3px 14px; border: 1px solid #aab; border-radius: 4px; background: #f2f4f8; cursor: pointer; }
button:hover { background: #e6e9f0; }
#slider { flex: 1 1 300px; }
#frame-info { font-variant-numeric: tabular-nums; min-width: 210px; }
.planes { display: flex; gap: 10px; flex-wrap: wrap; }
.plane { flex: 1 1 300px; min-width: 0; }
.plane canvas { width: 100%; height: 360px; border: 1px solid var(--line); border-radius: 4px; background: #fcfcfd; display: block; }
.legend { display: flex; gap: 16px; margin-top: 6px; color: var(--muted); font-size: 13px; }
.sw { display: inline-block; width: 18px; height: 3px; vertical-align: middle; margin-right: 5px; }
canvas.wide { width: 100%; height: 240px; display: block; border: 1px solid var(--line); border-radius: 4px; background: #fcfcfd; }
.note { color: var(--muted); font-style: italic; }
table.errors { border-collapse: collapse; font-variant-numeric: tabular-nums; }
table.errors th, table.errors td { padding: 3px 10px; border-bottom: 1px solid var(--line); text-align: right; }
table.errors th { cursor: pointer; user-select: none; background: #f2f4f8; position: sticky; top: 0; }
table.errors th.sorted-asc::after { content: " ▲"; font-size: 10px; }
table.errors th.sorted-desc::after { content: " ▼"; font-size: 10px; }
table.errors td:nth-child(2), table.errors th:nth-child(2) { text-align: left; }
table.errors tr:hover td { background: #f7f3ec; }
.tablewrap { max-height: 520px; overflow: auto; }
#js-errors { color: #b00020; white-space: pre-wrap; }
footer { color: var(--muted); font-size: 12px; padding: 0 24px 20px; }
)CSS";

const char* const kReportBody = R"HTML(
<section id="figure"><h2>Wire-frame figure</h2>
<div class="controls">
  <button id="play" type="button">Pause</button>
  <input id="slider" type="range" min="0" max="0" value="0" step="1" aria-label="frame">
  <span id="frame-info">frame <b id="frame-no">0</b> · <span id="frame-time">0.000</span> s</span>
  <label>speed <select id="speed"><option value="0.25">¼×</option><option value="0.5">½×</option>
    <option value="1" selected>1×</option><option value="2">2×</option><option value="4">4×</option></select></label>
  <label id="layout-box">view <select id="layout"><option value="overlay">overlaid</option>
    <option value="side">side by side</option></select></label>
  <label><input id="follow" type="checkbox"> follow the figure</label>
</div>
<div class="planes">
  <div class="plane"><canvas id="plane-xy"></canvas></div>
  <div class="plane"><canvas id="plane-yz"></canvas></div>
  <div class="plane"><canvas id="plane-xz"></canvas></div>
</div>
<div class="legend" id="legend"></div>
</section>
<section id="trajectory"><h2>Trajectory and power spectrum</h2>
<div class="controls">
  <label>marker <select id="marker"></select></label>
  <label>axis <select id="axis"><option value="0">X</option><option value="1">Y</option><option value="2">Z</option></select></label>
</div>
<canvas id="traj" class="wide"></canvas>
<canvas id="spec" class="wide" style="margin-top:8px"></canvas>
</section>
<section id="frame-errors"><h2>Error per frame</h2><div id="ferr-note" class="note"></div>
<canvas id="ferr" class="wide"></canvas></section>
<section id="marker-errors"><h2>Error per marker</h2><div id="table-note" class="note"></div>
<div class="tablewrap"><table class="errors" id="error-table"></table></div></section>
<section id="problems" hidden><h2>Script errors</h2><pre id="js-errors"></pre></section>
</main>
<footer>Made by mocarc. Everything on this page is in this one file; it loads nothing.</footer>
)HTML";

const char* const kReportJs = R"JS(
"use strict";
(function () {
  /* Errors go into the page itself, so a headless check (or a reader) sees them without a console. */
  var errors = [];
  function report(msg) {
    errors.push(String(msg));
    document.body.setAttribute("data-errors", String(errors.length));
    var box = document.getElementById("js-errors");
    if (box) { box.textContent = errors.join("\n"); box.parentNode.hidden = false; }
  }
  window.addEventListener("error", function (e) { report("error: " + e.message + " (line " + e.lineno + ")"); });
  window.addEventListener("unhandledrejection", function (e) { report("unhandled rejection: " + e.reason); });
  var origConsoleError = console.error;
  console.error = function () { report(Array.prototype.join.call(arguments, " ")); origConsoleError.apply(console, arguments); };

  var D = JSON.parse(document.getElementById("report-data").textContent);
  var NM = D.markers.length, Q = D.q, AX = ["X", "Y", "Z"];
  var hasOrig = !!D.anim.original;
  var COL = { orig: "#1f6fb4", rebuilt: "#e8590c", grid: "#e4e7ee", axis: "#8a92a3", text: "#4a5263" };
  var state = { idx: 0, pos: 0, playing: true, speed: 1, layout: "overlay", follow: false, marker: 0, axis: 0 };
  var NF = D.anim_frames.length;

  function $(id) { return document.getElementById(id); }
  function fmt(v, d) {
    if (v === null || !isFinite(v)) return "–";
    var t = Number(v).toPrecision(d || 4);
    /* Trim zeros after a decimal point only: "200" stays "200". */
    return t.indexOf(".") < 0 ? t : t.replace(/\.?0+(e|$)/, "$1");
  }

  /* Canvas at device resolution, drawn in CSS pixels. */
  function setup(cv) {
    var r = cv.getBoundingClientRect(), dpr = window.devicePixelRatio || 1;
    var w = Math.max(50, Math.round(r.width)), h = Math.max(50, Math.round(r.height));
    if (cv.width !== Math.round(w * dpr) || cv.height !== Math.round(h * dpr)) { cv.width = Math.round(w * dpr); cv.height = Math.round(h * dpr); }
    var g = cv.getContext("2d");
    g.setTransform(dpr, 0, 0, dpr, 0, 0);
    g.clearRect(0, 0, w, h);
    g.font = "12px system-ui, sans-serif";
    g.lineJoin = "round"; g.lineCap = "round"; /* min/max envelopes zigzag: mitred joins would spike */
    return { g: g, w: w, h: h };
  }

  /* Round tick steps (1, 2, 5 x 10^k) for an axis from lo to hi. */
  function ticks(lo, hi, n) {
    var span = hi - lo; if (!(span > 0)) return [lo];
    var raw = span / (n || 5), p = Math.pow(10, Math.floor(Math.log10(raw))), m = raw / p;
    var step = (m < 1.5 ? 1 : m < 3.5 ? 2 : m < 7.5 ? 5 : 10) * p, out = [];
    for (var t = Math.ceil(lo / step) * step; t <= hi + step * 1e-9; t += step) out.push(Math.abs(t) < step * 1e-9 ? 0 : t);
    return out;
  }

  /* ---------- wire-frame figure ---------- */
  var planes = [{ id: "plane-xy", h: 0, v: 1, name: "X-Y" }, { id: "plane-yz", h: 1, v: 2, name: "Y-Z" }, { id: "plane-xz", h: 0, v: 2, name: "X-Z" }];
  var bounds = [[Infinity, -Infinity], [Infinity, -Infinity], [Infinity, -Infinity]], extent = [0, 0, 0];
  (function () {
    var sets = hasOrig ? [D.anim.rebuilt, D.anim.original] : [D.anim.rebuilt];
    sets.forEach(function (A) {
      for (var f = 0; f < NF; f++) {
        var fl = [Infinity, Infinity, Infinity], fh = [-Infinity, -Infinity, -Infinity];
        for (var m = 0; m < NM; m++) for (var a = 0; a < 3; a++) {
          var v = A[(f * NM + m) * 3 + a]; if (v === null) continue;
          if (v < bounds[a][0]) bounds[a][0] = v; if (v > bounds[a][1]) bounds[a][1] = v;
          if (v < fl[a]) fl[a] = v; if (v > fh[a]) fh[a] = v;
        }
        for (var b = 0; b < 3; b++) if (fh[b] >= fl[b]) extent[b] = Math.max(extent[b], fh[b] - fl[b]);
      }
    });
    for (var a = 0; a < 3; a++) if (!(bounds[a][1] >= bounds[a][0])) bounds[a] = [0, 1];
  })();

  function centroid(A, f, a) {
    var s = 0, n = 0;
    for (var m = 0; m < NM; m++) { var v = A[(f * NM + m) * 3 + a]; if (v !== null) { s += v; n++; } }
    return n ? s / n : (bounds[a][0] + bounds[a][1]) / 2;
  }

  function niceLength(x) { var p = Math.pow(10, Math.floor(Math.log10(x))), m = x / p; return (m < 2 ? 1 : m < 5 ? 2 : 5) * p; }

  function drawFigure(g, A, f, P, view, color, width) {
    function X(v) { return view.x0 + (v - view.ch) * view.s; }
    function Y(v) { return view.y0 - (v - view.cv) * view.s; }
    var base = f * NM * 3;
    g.strokeStyle = color; g.lineWidth = width || 1.6; g.beginPath();
    for (var i = 0; i < D.links.length; i++) {
      var a = D.links[i][0], b = D.links[i][1];
      var ah = A[base + a * 3 + P.h], av = A[base + a * 3 + P.v], bh = A[base + b * 3 + P.h], bv = A[base + b * 3 + P.v];
      if (ah === null || bh === null) continue; /* a gap at either end: no segment */
      g.moveTo(X(ah / Q), Y(av / Q)); g.lineTo(X(bh / Q), Y(bv / Q));
    }
    g.stroke();
    g.fillStyle = color;
    for (var m = 0; m < NM; m++) {
      var h = A[base + m * 3 + P.h], v = A[base + m * 3 + P.v];
      if (h === null) continue;
      g.beginPath(); g.arc(X(h / Q), Y(v / Q), (D.links.length ? 2.2 : 3) + (width ? 1.5 : 0), 0, 2 * Math.PI); g.fill();
    }
  }

  function drawPlane(P) {
    var c = setup($(P.id)), g = c.g, f = state.idx;
    var panels = (hasOrig && state.layout === "side") ? 2 : 1;
    var pw = c.w / panels, pad = 26;
    /* Equal aspect: one scale for both axes of the plane. */
    var rh, rv, ch, cv;
    if (state.follow) {
      rh = extent[P.h] / Q * 1.15 || 1; rv = extent[P.v] / Q * 1.15 || 1;
      ch = centroid(D.anim.rebuilt, f, P.h) / Q; cv = centroid(D.anim.rebuilt, f, P.v) / Q;
    } else {
      rh = (bounds[P.h][1] - bounds[P.h][0]) / Q || 1; rv = (bounds[P.v][1] - bounds[P.v][0]) / Q || 1;
      ch = (bounds[P.h][0] + bounds[P.h][1]) / 2 / Q; cv = (bounds[P.v][0] + bounds[P.v][1]) / 2 / Q;
    }
    /* Room above for the title and below for the scale bar and labels, so they never cross the figure. */
    var s = Math.min((pw - 2 * pad) / rh, (c.h - 2 * pad - 44) / rv);
    for (var p = 0; p < panels; p++) {
      var view = { x0: p * pw + pw / 2, y0: c.h / 2 - 4, s: s, ch: ch, cv: cv };
      if (p === 1) { g.strokeStyle = COL.grid; g.beginPath(); g.moveTo(pw, 8); g.lineTo(pw, c.h - 8); g.stroke(); }
      if (panels === 2) {
        drawFigure(g, p === 0 ? D.anim.original : D.anim.rebuilt, f, P, view, p === 0 ? COL.orig : COL.rebuilt);
        g.fillStyle = COL.text; g.fillText(p === 0 ? "original" : "rebuilt", p * pw + 8, c.h - 8);
      } else {
        /* The original is drawn wider underneath, so it shows around the rebuilt figure where the two agree. */
        if (hasOrig) { g.globalAlpha = 0.55; drawFigure(g, D.anim.original, f, P, view, COL.orig, 4); }
        g.globalAlpha = hasOrig ? 0.85 : 1; drawFigure(g, D.anim.rebuilt, f, P, view, COL.rebuilt); g.globalAlpha = 1;
      }
    }
    /* Plane name, axis directions and a scale bar in the recording's units. */
    g.fillStyle = COL.ink || "#1d2433"; g.font = "600 13px system-ui, sans-serif"; g.fillText(P.name + " plane", 8, 16);
    g.font = "12px system-ui, sans-serif"; g.fillStyle = COL.text;
    g.strokeStyle = COL.axis; g.lineWidth = 1; g.beginPath();
    var ox = c.w - 40, oy = 40; /* axis directions in the top corner, away from the feet */
    g.moveTo(ox, oy); g.lineTo(ox + 22, oy); g.moveTo(ox, oy); g.lineTo(ox, oy - 22); g.stroke();
    g.fillText(AX[P.h], ox + 26, oy + 4); g.fillText(AX[P.v], ox - 4, oy - 26);
    var L = niceLength(60 / s), bx = 10, by = c.h - 12;
    if (panels === 2) by = c.h - 26;
    g.strokeStyle = COL.text; g.lineWidth = 2; g.beginPath(); g.moveTo(bx, by); g.lineTo(bx + L * s, by); g.stroke();
    g.fillText(fmt(L, 3) + " " + D.units, bx + L * s + 6, by + 4);
  }

  function drawPlanes() { planes.forEach(drawPlane); }

  /* ---------- trajectory, spectrum, error bars ---------- */
  function frame(c, l, r, t, b) { return { l: l, r: c.w - r, t: t, b: c.h - b }; }
  function axes(g, box, xlo, xhi, ylo, yhi, xlab, ylab, ylog) {
    g.strokeStyle = COL.grid; g.fillStyle = COL.text; g.lineWidth = 1;
    var xt = ticks(xlo, xhi, 8), yt = ticks(ylo, yhi, 5);
    if (ylog) { /* whole decades only */
      yt = []; var st = Math.max(1, Math.ceil((yhi - ylo) / 8));
      for (var d = Math.ceil(ylo); d <= yhi + 1e-9; d += st) yt.push(d);
    }
    function X(v) { return box.l + (v - xlo) / (xhi - xlo || 1) * (box.r - box.l); }
    function Y(v) { return box.b - (v - ylo) / (yhi - ylo || 1) * (box.b - box.t); }
    g.beginPath();
    xt.forEach(function (t) { g.moveTo(X(t), box.t); g.lineTo(X(t), box.b); });
    yt.forEach(function (t) { g.moveTo(box.l, Y(t)); g.lineTo(box.r, Y(t)); });
    g.stroke();
    g.textAlign = "center"; xt.forEach(function (t) { g.fillText(fmt(t, 4), X(t), box.b + 14); });
    g.textAlign = "right"; yt.forEach(function (t) { g.fillText(ylog ? "1e" + fmt(t, 3) : fmt(t, 4), box.l - 5, Y(t) + 4); });
    g.textAlign = "center"; g.fillText(xlab, (box.l + box.r) / 2, box.b + 30);
    g.save(); g.translate(14, (box.t + box.b) / 2); g.rotate(-Math.PI / 2); g.fillText(ylab, 0, 0); g.restore();
    g.textAlign = "left"; g.strokeStyle = COL.axis; g.strokeRect(box.l, box.t, box.r - box.l, box.b - box.t);
    return { X: X, Y: Y };
  }

  function drawTrajectory() {
    var c = setup($("traj")), g = c.g, ch = state.marker * 3 + state.axis, cols = D.traj.columns;
    var series = hasOrig ? [[D.traj.original[ch], COL.orig], [D.traj.rebuilt[ch], COL.rebuilt]] : [[D.traj.rebuilt[ch], COL.rebuilt]];
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (s) { s[0].forEach(function (v) { if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
    if (!(hi >= lo)) { lo = 0; hi = 1; }
    if (hi - lo < 1) { lo -= 0.5; hi += 0.5; }
    var dur = D.n_frames / D.rate, box = frame(c, 64, 14, 22, 38);
    var t = axes(g, box, 0, dur, lo / Q, hi / Q, "time (s)", AX[state.axis] + " (" + D.units + ")");
    g.save(); g.beginPath(); g.rect(box.l, box.t, box.r - box.l, box.b - box.t); g.clip();
    series.forEach(function (s) {
      /* The original goes underneath, wider and lighter, so both show where they agree. */
      var E = s[0], under = hasOrig && s[1] === COL.orig;
      g.strokeStyle = s[1]; g.lineWidth = under ? 3.5 : 1.3; g.globalAlpha = under ? 0.5 : 1; g.beginPath();
      var open = false;
      for (var i = 0; i < cols; i++) {
        var a = E[2 * i], b = E[2 * i + 1];
        if (a === null) { open = false; continue; } /* a gap stays a gap */
        var x = t.X((i + 0.5) / cols * dur);
        if (!open) { g.moveTo(x, t.Y(a / Q)); open = true; } else g.lineTo(x, t.Y(a / Q));
        if (b !== a) g.lineTo(x, t.Y(b / Q));
      }
      g.stroke(); g.globalAlpha = 1;
    });
    var xc = t.X((D.anim_frames[state.idx] + 0.5) / D.rate);
    g.strokeStyle = "rgba(0,0,0,0.35)"; g.setLineDash([4, 3]); g.beginPath(); g.moveTo(xc, box.t); g.lineTo(xc, box.b); g.stroke(); g.setLineDash([]);
    g.restore();
    g.fillStyle = "#1d2433"; g.font = "600 13px system-ui, sans-serif";
    g.fillText(D.markers[state.marker] + " " + AX[state.axis] + " over time", box.l, 15);
  }

  function drawSpectrum() {
    var c = setup($("spec")), g = c.g, ch = state.marker * 3 + state.axis, F = D.spec.freq;
    var series = hasOrig ? [[D.spec.original[ch], COL.orig], [D.spec.rebuilt[ch], COL.rebuilt]] : [[D.spec.rebuilt[ch], COL.rebuilt]];
    var lo = Infinity, hi = -Infinity;
    series.forEach(function (s) { s[0].forEach(function (v) { if (v !== null) { lo = Math.min(lo, v); hi = Math.max(hi, v); } }); });
    if (!(hi >= lo)) { lo = 0; hi = 1; }
    lo = Math.max(lo, hi - 12); /* twelve decades are more than any capture resolves */
    var box = frame(c, 64, 14, 22, 38);
    var t = axes(g, box, 0, D.rate / 2, Math.floor(lo), Math.ceil(hi), "frequency (Hz)", "power (" + D.units + "²)", true);
    g.save(); g.beginPath(); g.rect(box.l, box.t, box.r - box.l, box.b - box.t); g.clip();
    series.forEach(function (s) {
      g.strokeStyle = s[1]; g.lineWidth = 1.3; g.beginPath(); var open = false;
      for (var i = 0; i < F.length; i++) {
        var v = s[0][i]; if (v === null) { open = false; continue; }
        var y = t.Y(Math.max(v, lo));
        if (!open) { g.moveTo(t.X(F[i]), y); open = true; } else g.lineTo(t.X(F[i]), y);
      }
      g.stroke();
    });
    g.restore();
    g.fillStyle = "#1d2433"; g.font = "600 13px system-ui, sans-serif";
    g.fillText("Power spectrum of " + D.markers[state.marker] + " " + AX[state.axis] + " (mean removed, log scale)", box.l, 15);
  }

  function drawErrors() {
    var cv = $("ferr");
    if (!D.errors) { cv.style.display = "none"; $("ferr-note").textContent = "Needs the original recording (mocarc report ARCHIVE --against ORIGINAL)."; return; }
    var c = setup(cv), g = c.g, E = D.errors, n = E.mean.length, hi = 0;
    E.max.forEach(function (v) { if (v !== null) hi = Math.max(hi, v); });
    if (!(hi > 0)) hi = 1;
    var lim = E.limit || 0; /* sqrt(3) x the per-axis bound: the largest 3-D error it allows */
    var dur = D.n_frames / D.rate, box = frame(c, 64, 14, 22, 38);
    var t = axes(g, box, 0, dur, 0, Math.max(hi, lim) * 1.08, "time (s)", "3-D error (" + D.units + ")");
    var bw = Math.max(1, (box.r - box.l) / n - (n < 300 ? 1 : 0));
    for (var i = 0; i < n; i++) {
      if (E.mean[i] === null) continue; /* no marker valid in both: no bar */
      var x = box.l + i / n * (box.r - box.l);
      g.fillStyle = "rgba(232,89,12,0.25)"; g.fillRect(x, t.Y(E.max[i]), bw, box.b - t.Y(E.max[i]));
      g.fillStyle = COL.rebuilt; g.fillRect(x, t.Y(E.mean[i]), bw, box.b - t.Y(E.mean[i]));
    }
    if (lim > 0) {
      g.strokeStyle = "rgba(29,36,51,0.8)"; g.setLineDash([6, 4]); g.beginPath(); g.moveTo(box.l, t.Y(lim)); g.lineTo(box.r, t.Y(lim)); g.stroke(); g.setLineDash([]);
      /* The label under the line's left end, on a pale box so that the bars behind it do not hide it. */
      var label = "\u221a3 \u00d7 bound = " + fmt(lim, 4) + " " + D.units + ": the largest 3-D error the per-axis bound allows";
      g.font = "11px system-ui, sans-serif";
      g.fillStyle = "rgba(255,255,255,0.85)"; g.fillRect(box.l + 4, t.Y(lim) + 3, g.measureText(label).width + 8, 15);
      g.fillStyle = "#1d2433"; g.fillText(label, box.l + 8, t.Y(lim) + 14);
    }
    var xc = t.X((D.anim_frames[state.idx] + 0.5) / D.rate);
    g.strokeStyle = "rgba(0,0,0,0.45)"; g.setLineDash([4, 3]); g.beginPath(); g.moveTo(xc, box.t); g.lineTo(xc, box.b); g.stroke(); g.setLineDash([]);
    g.fillStyle = "#1d2433"; g.font = "600 13px system-ui, sans-serif";
    g.fillText("Mean over markers (solid) and largest marker (light) per frame" + (E.frames_per_bar > 1.01 ? ", largest in each group of " + fmt(E.frames_per_bar, 3) + " frames" : ""), box.l, 15);
  }

  /* ---------- table ---------- */
  function buildTable() {
    var T = D.table, tab = $("error-table");
    if (!T.head.length) { $("table-note").textContent = "No errors to show: give the original with --against."; return; }
    $("table-note").textContent = "Errors " + T.source + ". Click a heading to sort.";
    var thead = document.createElement("thead"), tr = document.createElement("tr");
    T.head.forEach(function (h, k) { var th = document.createElement("th"); th.textContent = h; th.onclick = function () { sortBy(k); }; tr.appendChild(th); });
    thead.appendChild(tr); tab.appendChild(thead);
    var tbody = document.createElement("tbody"); tab.appendChild(tbody);
    var order = { k: 0, dir: 1 };
    function render() {
      var rows = T.rows.slice();
      rows.sort(function (a, b) {
        var x = parseFloat(a[order.k]), y = parseFloat(b[order.k]);
        var r = (isNaN(x) || isNaN(y)) ? String(a[order.k]).localeCompare(String(b[order.k])) : x - y;
        return r * order.dir;
      });
      tbody.textContent = "";
      rows.forEach(function (r) {
        var tr2 = document.createElement("tr");
        r.forEach(function (v) { var td = document.createElement("td"); td.textContent = v; tr2.appendChild(td); });
        tr2.onclick = function () { selectMarker(parseInt(r[0], 10) - 1); };
        tbody.appendChild(tr2);
      });
      Array.prototype.forEach.call(thead.querySelectorAll("th"), function (th, k) {
        th.className = k === order.k ? (order.dir > 0 ? "sorted-asc" : "sorted-desc") : "";
      });
    }
    function sortBy(k) { order = { k: k, dir: order.k === k ? -order.dir : (k >= 2 ? -1 : 1) }; render(); }
    render();
  }

  /* ---------- controls and animation ---------- */
  function showFrame() {
    var f = D.anim_frames[state.idx] || 0;
    $("frame-no").textContent = String(D.first_frame + f);
    $("frame-time").textContent = (f / D.rate).toFixed(3);
    $("slider").value = String(state.idx);
    drawPlanes(); drawTrajectory(); drawErrors();
  }
  function selectMarker(m) { state.marker = m; $("marker").value = String(m); drawTrajectory(); drawSpectrum(); }

  $("slider").max = String(Math.max(0, NF - 1));
  $("slider").addEventListener("input", function () { state.idx = parseInt(this.value, 10); state.pos = D.anim_frames[state.idx]; showFrame(); });
  $("play").addEventListener("click", function () { state.playing = !state.playing; this.textContent = state.playing ? "Pause" : "Play"; });
  $("speed").addEventListener("change", function () { state.speed = parseFloat(this.value); });
  $("layout").addEventListener("change", function () { state.layout = this.value; drawPlanes(); });
  $("follow").addEventListener("change", function () { state.follow = this.checked; drawPlanes(); });
  if (!hasOrig) $("layout-box").style.display = "none";
  var sel = $("marker");
  D.markers.forEach(function (name, m) { var o = document.createElement("option"); o.value = String(m); o.textContent = (m + 1) + ". " + name; sel.appendChild(o); });
  sel.addEventListener("change", function () { selectMarker(parseInt(this.value, 10)); });
  $("axis").addEventListener("change", function () { state.axis = parseInt(this.value, 10); drawTrajectory(); drawSpectrum(); });
  var lg = $("legend");
  lg.innerHTML = (hasOrig ? '<span><i class="sw" style="background:' + COL.orig + '"></i>original</span>' : "") +
    '<span><i class="sw" style="background:' + COL.rebuilt + '"></i>rebuilt from the archive</span>' +
    "<span>" + (D.marker_set ? "segments from the " + D.marker_set + " set" : "marker set not recognised: points only") + "</span>" +
    (NF < D.n_frames ? "<span>animation shows one frame in " + fmt(D.n_frames / NF, 3) + "</span>" : "");

  /* Playback in recording time: each tick moves the position by the time elapsed, so the speed does not depend on
     how many frames the page holds. A fixed tick (not the wall clock) keeps it deterministic under virtual time. */
  var TICK_MS = 40;
  function tick() {
    if (state.playing && NF > 1) {
      state.pos += TICK_MS / 1000 * D.rate * state.speed;
      if (state.pos > D.anim_frames[NF - 1]) state.pos = 0;
      var step = D.n_frames > 1 ? (D.anim_frames[NF - 1]) / (NF - 1) : 1;
      state.idx = Math.min(NF - 1, Math.max(0, Math.round(state.pos / step)));
      showFrame();
    }
    setTimeout(tick, TICK_MS);
  }

  /* A dancer who travels far across the floor would be a speck at the full extent: follow the figure then. */
  var size = Math.max(extent[0], extent[1], extent[2]);
  for (var a = 0; a < 3; a++) if (size > 0 && bounds[a][1] - bounds[a][0] > 3 * size) state.follow = true;
  /* "#side" or "#follow" in the address pick the view, for links and for tests of each view. */
  if (/side/.test(location.hash) && hasOrig) state.layout = "side";
  if (/follow/.test(location.hash)) state.follow = true;
  $("layout").value = state.layout;
  $("follow").checked = state.follow;
  window.addEventListener("resize", function () { showFrame(); drawSpectrum(); });
  buildTable();
  selectMarker(0);
  showFrame();
  document.body.setAttribute("data-ready", "1");
  setTimeout(tick, TICK_MS);
})();
)JS";

}  // namespace mocarc::report
