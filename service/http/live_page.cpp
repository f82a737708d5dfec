// The maintenance live page served at "/": one self-contained HTML document
// (inline CSS + vanilla JS, no external assets). It polls /status every 500 ms
// and reloads /snapshot.jpg one image at a time (the next only after the previous
// loaded or failed). Without fresh data (fetch failing, or nothing good for 2 s)
// it says "NO DATA" and greys the numbers out rather than showing stale values.
//
// For tests: <body data-status="init|ok|stale|nodata">, <img id="snapshot"
// data-loaded="1"> after the first image loaded; ids on the key numbers:
// groove-offset, calibration-offset, groove-confidence, calibration-confidence,
// spacing, mode, valid, age, camera-state, camera-fps, engine-fps, job, spacing-check, latency,
// plc-clients, uptime, version, banner, history.
#include "service/http/http_server.hpp"

namespace seamtrack::service::http {

namespace {
// Kept below 64 KiB (-Woverlength-strings).
const char kLivePage[] = R"HTML(<!doctype html>
<html lang="en">
<head>
<meta charset="utf-8">
<meta name="viewport" content="width=device-width, initial-scale=1">
<title>seamtrack live</title>
<style>
:root{--bg:#0f1419;--panel:#1a2129;--line:#2c3742;--text:#eef2f5;--dim:#8a98a6;
--green:#22c55e;--amber:#f59e0b;--red:#ef4444;--blue:#38bdf8;--violet:#c084fc}
*{box-sizing:border-box}
html,body{margin:0;background:var(--bg);color:var(--text);
font-family:"DejaVu Sans",system-ui,-apple-system,"Segoe UI",Roboto,Arial,sans-serif}
body{padding:10px;min-height:100vh}
.num,.val{font-variant-numeric:tabular-nums}
header{display:flex;align-items:center;gap:14px;flex-wrap:wrap;margin-bottom:10px}
header h1{font-size:22px;margin:0;letter-spacing:.04em}
header .meta{color:var(--dim);font-size:15px}
#banner{flex:1 1 auto;text-align:right;font-size:15px;color:var(--dim)}
body.nodata #banner,body.stale #banner{display:block;text-align:center;flex-basis:100%;order:9;
font-size:26px;font-weight:700;color:#fff;background:var(--red);padding:10px;border-radius:8px}
body.stale #banner{background:#b45309}
.grid{display:grid;grid-template-columns:minmax(0,1.15fr) minmax(0,1fr);gap:10px}
.panel{background:var(--panel);border:1px solid var(--line);border-radius:10px;padding:10px 14px}
.label{color:var(--dim);font-size:14px;text-transform:uppercase;letter-spacing:.08em}
#snapwrap{position:relative;background:#000;border-radius:10px;overflow:hidden;
border:1px solid var(--line);min-height:200px;display:flex;align-items:center;justify-content:center}
#snapshot{display:block;width:100%;height:auto;image-rendering:auto}
#snapmsg{position:absolute;left:0;right:0;top:0;padding:6px 10px;font-size:15px;
background:rgba(239,68,68,.85);color:#fff;display:none}
#snapwrap.err #snapmsg{display:block}
.cards{display:grid;grid-template-columns:repeat(2,minmax(0,1fr));gap:10px;align-content:start}
.cards .panel{min-width:0;overflow:hidden}
.big{font-size:clamp(30px,3.7vw,56px);font-weight:700;line-height:1.05;margin-top:2px;white-space:nowrap}
.big.mid{font-size:clamp(24px,2.8vw,40px)}
.big small{font-size:.42em;color:var(--dim);font-weight:400;margin-left:4px}
.sub{font-size:18px;color:var(--dim);margin-top:4px}
.sub b{color:var(--text);font-weight:600}
#validbox{grid-column:1/-1;display:flex;align-items:center;justify-content:space-between;gap:10px}
#valid{font-size:clamp(28px,3.6vw,50px);font-weight:800;padding:6px 18px;border-radius:10px;
background:#374151;color:#fff;letter-spacing:.04em;white-space:nowrap}
#valid.yes{background:var(--green);color:#04200e}
#valid.no{background:var(--red)}
#mode{font-size:clamp(20px,2.4vw,34px);font-weight:700;padding:4px 14px;border-radius:10px;
border:3px solid var(--dim);color:var(--dim);text-transform:uppercase}
#mode.tracking{border-color:var(--green);color:var(--green)}
#mode.detecting{border-color:var(--amber);color:var(--amber)}
#mode.lost{border-color:var(--red);color:var(--red)}
.stats{display:grid;grid-template-columns:repeat(auto-fit,minmax(150px,1fr));gap:10px;margin-top:10px}
.stats .panel{min-width:0}
.stats .val{font-size:24px;font-weight:600;margin-top:2px;white-space:nowrap;overflow:hidden;text-overflow:ellipsis}
.ok{color:var(--green)}.warn{color:var(--amber)}.bad{color:var(--red)}
#plotpanel{margin-top:10px}
#recordpanel{margin-top:10px;display:flex;gap:12px;align-items:center}
#recordpanel a{color:var(--blue)}
#plothead{display:flex;justify-content:space-between;flex-wrap:wrap;gap:8px;font-size:15px}
.key{display:inline-block;width:14px;height:4px;vertical-align:middle;margin:0 6px 0 12px}
#history{display:block;width:100%;height:190px;margin-top:6px}
#warnings{color:var(--amber);font-size:17px;min-height:0;margin-top:6px}
body.nodata .data,body.stale .data{color:#5b6570 !important;border-color:#5b6570 !important;
background:transparent !important}
body.nodata #snapwrap,body.stale #snapwrap{opacity:.45}
body.nodata #history,body.stale #history{opacity:.35}
@media (max-width:820px){.grid{grid-template-columns:1fr}body{padding:6px}
.big{font-size:clamp(34px,7.5vw,52px)}.big.mid{font-size:clamp(28px,5.5vw,40px)}
#valid{font-size:clamp(30px,6vw,46px)}#mode{font-size:clamp(22px,4.2vw,32px)}}
@media (max-width:560px){.cards{grid-template-columns:1fr}
.big{font-size:clamp(36px,11vw,56px)}.big.mid{font-size:clamp(30px,8vw,42px)}
#valid{font-size:clamp(30px,9vw,46px)}#mode{font-size:clamp(20px,6vw,30px)}}
</style>
</head>
<body class="nodata" data-status="init">
<header>
<h1>seamtrack</h1>
<span class="meta">version <span id="version">—</span> · up <span id="uptime" class="num">—</span></span>
<span id="banner">connecting…</span>
</header>
<div class="grid">
<div>
<div id="snapwrap"><img id="snapshot" alt="camera snapshot"><div id="snapmsg">no camera image</div></div>
</div>
<div class="cards">
<div class="panel" id="validbox">
<span id="valid" class="data">NO DATA</span>
<span id="mode" class="data">—</span>
</div>
<div class="panel">
<div class="label">Groove offset</div>
<div class="big data"><span id="groove-offset" class="num">—</span><small>mm</small></div>
<div class="sub">confidence <b id="groove-confidence" class="num data">—</b></div>
</div>
<div class="panel">
<div class="label">Calibration offset</div>
<div class="big data"><span id="calibration-offset" class="num">—</span><small>mm</small></div>
<div class="sub">confidence <b id="calibration-confidence" class="num data">—</b></div>
</div>
<div class="panel">
<div class="label">Spacing</div>
<div class="big mid data"><span id="spacing" class="num">—</span><small>mm</small></div>
</div>
<div class="panel">
<div class="label">Measurement age</div>
<div class="big mid data"><span id="age" class="num">—</span><small>ms</small></div>
</div>
</div>
</div>
<div class="stats">
<div class="panel"><div class="label">Camera <span id="camera-kind"></span></div><div class="val data" id="camera-state">—</div></div>
<div class="panel"><div class="label">Camera fps</div><div class="val data" id="camera-fps">—</div></div>
<div class="panel"><div class="label">Engine fps</div><div class="val data" id="engine-fps">—</div></div>
<div class="panel"><div class="label">Job</div><div class="val data" id="job">—</div></div>
<div class="panel"><div class="label">Spacing check</div><div class="val data" id="spacing-check">—</div></div>
<div class="panel"><div class="label">Latency p50 / p99</div><div class="val data" id="latency">—</div></div>
<div class="panel"><div class="label">PLC clients</div><div class="val data" id="plc-clients">—</div></div>
<div class="panel"><div class="label">Frames / dropped</div><div class="val data" id="frames">—</div></div>
</div>
<div id="warnings"></div>
<div class="panel" id="recordpanel"><span class="label">Recording</span>
<button id="record" type="button">Record 10 s</button>
<span id="record-state" class="sub">—</span>
<a href="/recordings">recordings</a></div>
<div class="panel" id="plotpanel">
<div id="plothead"><span class="label">Last 30 s</span>
<span><span class="key" style="background:var(--blue)"></span>groove offset (mm)
<span class="key" style="background:var(--violet)"></span>confidence (0–100 %)</span></div>
<canvas id="history"></canvas>
</div>
<script>
"use strict";
(function () {
  var STATUS_PERIOD = 500, STATUS_TIMEOUT = 1500, STALE_MS = 2000;
  var SNAP_PERIOD = 333, SNAP_RETRY = 1000, SNAP_WATCHDOG = 10000;
  var $ = function (id) { return document.getElementById(id); };
  var body = document.body;
  var lastOk = 0;          // client time of the last good /status
  var lastStatus = null;   // for the plot
  var localHist = [];      // used only when /status has no "history"

  function num(v) { return typeof v === "number" && isFinite(v); }
  function fix(v, d) { return num(v) ? v.toFixed(d) : "\u2014"; }
  function signed(v, d) { return num(v) ? (v > 0 ? "+" : "") + v.toFixed(d) : "\u2014"; }
  function pct(v) { return num(v) ? Math.round(v * 100) + " %" : "\u2014"; }
  function get(o, path) {
    for (var i = 0; i < path.length; i++) { if (o == null || typeof o !== "object") return undefined; o = o[path[i]]; }
    return o;
  }
  function set(id, text, cls) {
    var e = $(id); if (!e) return;
    if (e.textContent !== text) e.textContent = text;
    if (cls !== undefined) e.className = cls;
  }
  function uptime(s) {
    if (!num(s)) return "\u2014";
    s = Math.floor(s);
    var d = Math.floor(s / 86400), h = Math.floor(s % 86400 / 3600), m = Math.floor(s % 3600 / 60), x = s % 60;
    var p = function (n) { return (n < 10 ? "0" : "") + n; };
    return (d ? d + "d " : "") + p(h) + ":" + p(m) + ":" + p(x);
  }

  function setState(state, text) {   // ok | stale | nodata
    body.dataset.status = state;
    body.className = state === "ok" ? "" : state;
    set("banner", text);
  }

  function render(s) {
    var valid = s.valid === true;
    var g = get(s, ["groove", "offset_mm"]), c = get(s, ["calibration", "offset_mm"]);
    set("groove-offset", valid ? signed(g, 3) : "\u2014");
    set("calibration-offset", valid ? signed(c, 3) : "\u2014");
    set("groove-confidence", pct(get(s, ["groove", "confidence"])), "num data");
    set("calibration-confidence", pct(get(s, ["calibration", "confidence"])), "num data");
    set("spacing", valid ? fix(s.spacing_mm, 3) : "\u2014");
    var mode = typeof s.mode === "string" ? s.mode : "";
    set("mode", mode || "\u2014", "data " + (/^(detecting|tracking|lost)$/.test(mode) ? mode : ""));
    set("valid", valid ? "VALID" : "NOT VALID", "data " + (valid ? "yes" : "no"));
    var age = s.age_ms;
    set("age", num(age) ? age.toFixed(0) : "\u2014");
    var cam = get(s, ["camera", "state"]), conn = get(s, ["camera", "connected"]);
    var camText = (typeof cam === "string" ? cam : "\u2014");
    var kind = get(s, ["camera", "kind"]);
    set("camera-kind", typeof kind === "string" ? "(" + kind + ")" : "");
    set("camera-state", camText, "val data " + (cam === "streaming" ? "ok" : conn === false ? "bad" : "warn"));
    set("camera-fps", fix(get(s, ["fps", "camera"]), 1));
    set("engine-fps", fix(get(s, ["fps", "engine"]), 1));
    var jn = get(s, ["job", "number"]), jname = get(s, ["job", "name"]);
    set("job", num(jn) ? jn + " " + (typeof jname === "string" ? jname : "") +
        (get(s, ["job", "mirrored"]) === true ? " (mirrored)" : "") : "\u2014");
    var ratio = get(s, ["spacing_check", "ratio"]);
    set("spacing-check", get(s, ["spacing_check", "mismatch"]) === true
        ? "CALIBRATION? x" + fix(ratio, 3) : (num(ratio) ? "ok x" + fix(ratio, 3) : "\u2014"));
    set("latency", fix(get(s, ["latency_ms", "p50"]), 1) + " / " + fix(get(s, ["latency_ms", "p99"]), 1) + " ms");
    var plc = get(s, ["plc", "clients"]);
    set("plc-clients", get(s, ["plc", "enabled"]) === false ? "disabled" : (num(plc) ? String(plc) : "\u2014"));
    var fr = get(s, ["camera", "frames"]), dr = get(s, ["camera", "dropped"]);
    set("frames", (num(fr) ? String(fr) : "\u2014") + " / " + (num(dr) ? String(dr) : "\u2014"),
        "val data " + (num(dr) && dr > 0 ? "warn" : ""));
    set("uptime", uptime(s.uptime_s));
    set("version", typeof s.version === "string" ? s.version : "\u2014");
    var w = [];
    if (get(s, ["engine", "stalled"]) === true) w.push("engine stalled");
    if (conn === false) w.push("camera not connected");
    var rc = get(s, ["camera", "reconnects"]);
    if (num(rc) && rc > 0) w.push("camera reconnects: " + rc);
    set("warnings", w.length ? "\u26a0 " + w.join(" \u00b7 ") : "");
    var rec = s.recordings;
    if (Date.now() > recordMsgUntil) {
      set("record-state", !rec ? "\u2014" : !rec.enabled ? "off (recording.sequences_dir)" :
          rec.active ? "recording " + rec.active_name :
          (rec.ok ? "" : "last failed: " + rec.last_error + " \u00b7 ") + rec.written + " written" +
          (rec.last_recording ? ", newest " + rec.last_recording : ""));
    }
  }

  // ---- Record button: POST /record (the service decides who may: 403 / 429).
  var recordMsgUntil = 0;
  $("record").addEventListener("click", function () {
    fetch("/record?seconds=10", { method: "POST", cache: "no-store" })
      .then(function (r) { return r.text().then(function (t) { return { status: r.status, text: t }; }); })
      .then(function (r) {
        var msg = r.status === 202 ? "started" : "refused (" + r.status + "): " + r.text.trim();
        if (r.status === 202) { try { msg = "recording " + JSON.parse(r.text).name; } catch (e) {} }
        set("record-state", msg);
        recordMsgUntil = Date.now() + 3000;
      })
      .catch(function () { set("record-state", "no answer"); recordMsgUntil = Date.now() + 3000; });
  });

  // ---- /status polling: one request at a time, aborted after STATUS_TIMEOUT.
  function poll() {
    var t0 = Date.now();
    var ctl = typeof AbortController === "function" ? new AbortController() : null;
    var timer = setTimeout(function () { if (ctl) ctl.abort(); }, STATUS_TIMEOUT);
    fetch("/status?t=" + t0, { cache: "no-store", signal: ctl ? ctl.signal : undefined })
      .then(function (r) { if (!r.ok) throw new Error("HTTP " + r.status); return r.json(); })
      .then(function (s) {
        if (!s || typeof s !== "object") throw new Error("bad status");
        lastOk = Date.now();
        lastStatus = s;
        if (!Array.isArray(s.history)) {
          localHist.push({ at: lastOk, groove_mm: s.valid ? get(s, ["groove", "offset_mm"]) : null,
                           confidence: get(s, ["groove", "confidence"]), valid: s.valid === true });
          while (localHist.length && lastOk - localHist[0].at > 30000) localHist.shift();
        }
        render(s);
        checkFresh();
        draw();
      })
      .catch(function () { checkFresh(); })
      .then(function () {
        clearTimeout(timer);
        setTimeout(poll, Math.max(0, STATUS_PERIOD - (Date.now() - t0)));
      });
  }

  function checkFresh() {
    var now = Date.now();
    if (!lastOk || now - lastOk > STALE_MS) {
      setState("nodata", "NO DATA \u2014 service not answering");
      set("valid", "NO DATA", "data no");
      return;
    }
    var age = lastStatus && lastStatus.age_ms;
    if (num(age) && age > STALE_MS) {
      setState("stale", "NO DATA \u2014 last measurement " + (age / 1000).toFixed(1) + " s old");
      set("valid", "NO DATA", "data no");
      return;
    }
    setState("ok", "live \u00b7 frame " + (num(lastStatus.frame_id) ? lastStatus.frame_id : "\u2014"));
  }
  setInterval(checkFresh, 250);

  // ---- snapshot: the next image only after the previous one loaded or failed.
  var img = $("snapshot"), wrap = $("snapwrap"), snapT0 = 0, watchdog = 0;
  function nextSnap() {
    snapT0 = Date.now();
    clearTimeout(watchdog);
    watchdog = setTimeout(nextSnap, SNAP_WATCHDOG);   // a load that never ends
    img.src = "/snapshot.jpg?t=" + snapT0;
  }
  img.onload = function () {
    clearTimeout(watchdog);
    img.dataset.loaded = "1";
    wrap.className = "";
    setTimeout(nextSnap, Math.max(0, SNAP_PERIOD - (Date.now() - snapT0)));
  };
  img.onerror = function () {
    clearTimeout(watchdog);
    img.dataset.error = String((+img.dataset.error || 0) + 1);
    wrap.className = "err";
    setTimeout(nextSnap, SNAP_RETRY);
  };

  // ---- history plot (canvas): groove offset (left axis), confidence 0..1 (right).
  var cv = $("history");
  function points() {
    if (lastStatus && Array.isArray(lastStatus.history)) return lastStatus.history;
    var now = Date.now();
    return localHist.map(function (p) {
      return { t: (p.at - now) / 1000, groove_mm: p.groove_mm, confidence: p.confidence, valid: p.valid };
    });
  }
  function draw() {
    var dpr = window.devicePixelRatio || 1;
    var W = cv.clientWidth || 600, H = cv.clientHeight || 190;
    if (cv.width !== Math.round(W * dpr) || cv.height !== Math.round(H * dpr)) {
      cv.width = Math.round(W * dpr); cv.height = Math.round(H * dpr);
    }
    var x = cv.getContext("2d");
    x.setTransform(dpr, 0, 0, dpr, 0, 0);
    x.clearRect(0, 0, W, H);
    var L = 64, R = 52, T = 8, B = 24, pw = W - L - R, ph = H - T - B;
    var pts = points().filter(function (p) { return p && num(p.t) && p.t >= -30 && p.t <= 0.5; });
    var gs = pts.filter(function (p) { return p.valid !== false && num(p.groove_mm); })
                .map(function (p) { return p.groove_mm; });
    var lo = gs.length ? Math.min.apply(null, gs) : 0, hi = gs.length ? Math.max.apply(null, gs) : 1;
    var mid = (lo + hi) / 2, span = Math.max(hi - lo, 0.2) * 1.2;
    lo = mid - span / 2; hi = mid + span / 2;
    var X = function (t) { return L + (t + 30) / 30 * pw; };
    var Yg = function (v) { return T + (hi - v) / (hi - lo) * ph; };
    var Yc = function (v) { return T + (1 - v) * ph; };
    x.font = "13px DejaVu Sans, Arial, sans-serif";
    x.lineWidth = 1; x.strokeStyle = "#2c3742"; x.fillStyle = "#8a98a6";
    x.textAlign = "center"; x.textBaseline = "top";
    for (var s = -30; s <= 0; s += 5) {
      x.beginPath(); x.moveTo(X(s) + .5, T); x.lineTo(X(s) + .5, T + ph); x.stroke();
      x.fillText(s === 0 ? "now" : s + " s", X(s), T + ph + 5);
    }
    x.textBaseline = "middle";
    for (var i = 0; i <= 4; i++) {
      var yv = lo + (hi - lo) * i / 4, yy = Math.round(Yg(yv)) + .5;
      x.beginPath(); x.moveTo(L, yy); x.lineTo(L + pw, yy); x.stroke();
      if (gs.length) { x.textAlign = "right"; x.fillStyle = "#38bdf8"; x.fillText(yv.toFixed(span < 1 ? 3 : 2), L - 6, yy); }
      x.textAlign = "left"; x.fillStyle = "#c084fc"; x.fillText(Math.round(i * 25) + "%", L + pw + 6, Yc(i / 4));
    }
    function line(yf, key, color, w) {
      x.strokeStyle = color; x.lineWidth = w; x.beginPath();
      var pen = false, prevT = null;
      for (var k = 0; k < pts.length; k++) {
        var p = pts[k], v = p[key];
        var ok = num(v) && (key === "confidence" || p.valid !== false);
        if (!ok || (prevT !== null && p.t - prevT > 1.0)) pen = false;   // gap: invalid or missing
        if (ok) { var px = X(p.t), py = yf(v); if (pen) x.lineTo(px, py); else x.moveTo(px, py); pen = true; }
        prevT = p.t;
      }
      x.stroke();
    }
    x.save(); x.beginPath(); x.rect(L, T, pw, ph); x.clip();
    line(function (v) { return Yc(Math.max(0, Math.min(1, v))); }, "confidence", "#c084fc", 1.5);
    line(Yg, "groove_mm", "#38bdf8", 2.5);
    x.restore();
    if (!pts.length) {
      x.fillStyle = "#8a98a6"; x.textAlign = "center"; x.fillText("no history yet", L + pw / 2, T + ph / 2);
    }
  }
  window.addEventListener("resize", draw);

  checkFresh();
  draw();
  poll();
  nextSnap();
})();
</script>
</body>
</html>
)HTML";
}  // namespace

const std::string& live_page_html() {
    static const std::string page(kLivePage, sizeof(kLivePage) - 1);
    return page;
}

}  // namespace seamtrack::service::http
