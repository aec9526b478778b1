/// \file status_page.cpp
/// The status page at `/`: one HTML document with its CSS and JS inline (no CDN, no library),
/// served by StatusServer. The script polls /status and /history.json every second, reloads
/// /frame.png (cache-busting query) when a new frame or pick is there, and draws the plots as
/// inline SVG. Data attributes (data-loaded, data-points, data-polls) let a headless browser
/// test check what the page really showed.

#include "service/service.hpp"

namespace binpick {

const char* statusPageHtml() {
  return R"HTML(<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>binpick cell</title>
<style>
body { font-family: sans-serif; margin: 1em; background: #f4f4f4; color: #222; }
h1 { font-size: 1.3em; margin: 0 0 .5em 0; }
.row { display: flex; flex-wrap: wrap; gap: 1em; align-items: flex-start; }
.box { background: #fff; border: 1px solid #ccc; border-radius: 6px; padding: .6em .8em; }
#state { display: inline-block; padding: .2em .7em; border-radius: 4px; color: #fff;
         font-weight: bold; font-size: 1.2em; background: #777; }
.running { background: #2e7d32 !important; }
.bin_empty { background: #1565c0 !important; }
.bin_not_empty_but_nothing_pickable { background: #ef6c00 !important; }
.camera_error, .robot_error { background: #c62828 !important; }
.starting, .stopping, .stopped { background: #616161 !important; }
.unreachable { background: #000 !important; }
table { border-collapse: collapse; }
td { padding: .1em .6em .1em 0; }
td.n { text-align: right; font-family: monospace; }
#frame { max-width: 640px; width: 100%; background: #333; min-height: 60px; }
svg { background: #fff; }
.legend span { display: inline-block; margin-right: .8em; font-size: .85em; }
.legend i { display: inline-block; width: .8em; height: .8em; margin-right: .3em; }
small { color: #666; }
</style>
</head>
<body data-polls="0">
<h1>binpick cell <small id="version"></small></h1>
<div class="row">
  <div class="box">
    <div>state: <span id="state" class="starting">starting</span></div>
    <div id="reason"></div>
    <div><small>robot: <span id="robot">?</span> &middot; uptime <span id="uptime">0</span> s
      &middot; frames in flight <span id="inflight">0</span></small></div>
    <table id="counters"></table>
    <div id="lastpick"></div>
  </div>
  <div class="box">
    <div>last frame <span id="frameinfo"></span></div>
    <img id="frame" alt="the last frame with its detections" data-loaded="0" data-key="">
    <div id="framemsg"><small>no frame yet</small></div>
  </div>
</div>
<div class="row" style="margin-top:1em">
  <div class="box">
    <div>cycle time per pick (ms), last <span id="ncycles">0</span></div>
    <svg id="cycleplot" width="480" height="180" data-points="0"></svg>
  </div>
  <div class="box">
    <div>stage latencies per frame (ms), last <span id="nframes">0</span></div>
    <svg id="stageplot" width="480" height="180" data-points="0"></svg>
    <div class="legend" id="legend"></div>
  </div>
</div>
<script>
"use strict";
const STAGES = [["capture", "#6a1b9a"], ["prepare", "#1565c0"], ["search", "#2e7d32"],
                ["gather", "#ef6c00"], ["choose", "#c62828"]];
const COUNTERS = ["frames", "picks", "failures", "rejections", "dispatched", "empty_bin_events",
                  "stuck_events", "shakes", "camera_errors"];
const SVGNS = "http://www.w3.org/2000/svg";
const $ = (id) => document.getElementById(id);

function el(name, attrs, text) {
  const e = document.createElementNS(SVGNS, name);
  for (const k in attrs) e.setAttribute(k, attrs[k]);
  if (text !== undefined) e.textContent = text;
  return e;
}

// One or more series on shared axes; returns the number of points drawn.
function plot(svg, series) {
  while (svg.firstChild) svg.removeChild(svg.firstChild);
  const W = +svg.getAttribute("width"), H = +svg.getAttribute("height"), L = 48, B = 18;
  let n = 0, ymax = 0;
  for (const s of series) { n = Math.max(n, s.values.length); for (const v of s.values) ymax = Math.max(ymax, v); }
  ymax = ymax > 0 ? ymax * 1.1 : 1;
  svg.appendChild(el("line", {x1: L, y1: H - B, x2: W - 4, y2: H - B, stroke: "#999"}));
  svg.appendChild(el("line", {x1: L, y1: 4, x2: L, y2: H - B, stroke: "#999"}));
  svg.appendChild(el("text", {x: 2, y: 14, "font-size": 11}, ymax.toFixed(0)));
  svg.appendChild(el("text", {x: 2, y: H - B, "font-size": 11}, "0"));
  let points = 0;
  for (const s of series) {
    const pts = s.values.map((v, i) => {
      const x = L + (n > 1 ? i * (W - L - 8) / (n - 1) : (W - L) / 2);
      const y = H - B - v / ymax * (H - B - 8);
      return x.toFixed(1) + "," + y.toFixed(1);
    });
    points += pts.length;
    if (pts.length === 0) continue;
    svg.appendChild(el("polyline", {points: pts.join(" "), fill: "none", stroke: s.colour,
                                    "stroke-width": 2, "class": "series"}));
    for (const p of pts) {
      const [x, y] = p.split(",");
      svg.appendChild(el("circle", {cx: x, cy: y, r: 2.5, fill: s.colour, "class": "point"}));
    }
  }
  if (points === 0) svg.appendChild(el("text", {x: W / 2 - 30, y: H / 2, "font-size": 12}, "no data yet"));
  svg.setAttribute("data-points", String(points));
  return points;
}

function showStatus(s) {
  const st = $("state");
  st.textContent = s.state;
  st.className = s.state;
  $("version").textContent = s.version ? "v" + s.version : "";
  $("reason").textContent = s.reason || "";
  $("robot").textContent = s.robot || "";
  $("uptime").textContent = (s.uptime_s || 0).toFixed(0);
  $("inflight").textContent = s.frames_in_flight;
  const c = s.counters || {};
  const t = $("counters");
  t.textContent = "";
  for (const k of COUNTERS) {
    const r = t.insertRow();
    r.insertCell().textContent = k.replace(/_/g, " ");
    const v = r.insertCell();
    v.className = "n";
    v.id = "counter-" + k;
    v.textContent = c[k] === undefined ? "-" : c[k];
  }
  const p = s.last_pick;
  // ranks as the picture labels them: #1 is the best
  $("lastpick").textContent = p ? "last pick: #" + (p.rank + 1) + " of frame " + p.frame_seq +
      ", score " + p.score.toFixed(3) + ", " + p.outcome + (p.reason ? " (" + p.reason + ")" : "") : "";
  const f = s.last_frame;
  $("frameinfo").textContent = f ? "#" + f.seq + ": " + f.detections + " detections, " +
      f.candidates + " pickable" : "";
  // New frame or new pick: reload the picture (the chosen pick is highlighted in it).
  const key = (f ? f.seq : "none") + "-" + (p ? p.request : "none");
  const img = $("frame");
  if (f && img.getAttribute("data-key") !== key) {
    img.setAttribute("data-key", key);
    img.src = "/frame.png?k=" + encodeURIComponent(key) + "&t=" + Date.now();
  }
}

function showHistory(h) {
  const cycles = h.cycle_ms || [];
  $("ncycles").textContent = cycles.length;
  plot($("cycleplot"), [{values: cycles, colour: "#333"}]);
  const frames = h.frames || [];
  $("nframes").textContent = frames.length;
  plot($("stageplot"), STAGES.map(([k, colour]) => ({values: frames.map((f) => f[k] || 0), colour})));
}

async function poll() {
  try {
    const [s, h] = await Promise.all([fetch("/status", {cache: "no-store"}).then((r) => r.json()),
                                      fetch("/history.json", {cache: "no-store"}).then((r) => r.json())]);
    showStatus(s);
    showHistory(h);
  } catch (e) {
    $("state").textContent = "unreachable";
    $("state").className = "unreachable";
  }
  document.body.setAttribute("data-polls", String(+document.body.getAttribute("data-polls") + 1));
}

$("frame").onload = function () {
  this.setAttribute("data-loaded", this.naturalWidth > 0 ? "1" : "0");
  this.setAttribute("data-width", String(this.naturalWidth));
  $("framemsg").textContent = "";
};
$("frame").onerror = function () {
  this.setAttribute("data-loaded", "0");
  $("framemsg").textContent = "picture not available";
};
$("legend").innerHTML = STAGES.map(([k, c]) => '<span><i style="background:' + c + '"></i>' + k + "</span>").join("");
poll();
setInterval(poll, 1000);
</script>
</body>
</html>
)HTML";
}

}  // namespace binpick
