"""The live view's page: one self-contained HTML document (CSS and JS inline, no asset from the
internet).  It opens ``/ws``, shows the room and every camera (pictures pushed as JPEG, each
acknowledged so the server sends the next), the services' status, the latest events and what is
missing, the scene selector's state with a bar filling as a switch comes, reconnects by itself when
the live view restarts, and reports its receive latency.
``window.kagami`` exposes what it shows (counts, names, a hash of the room picture) for tests.
"""

PAGE = r"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>kagami live view</title>
<style>
 body{margin:0;font:13px/1.35 system-ui,sans-serif;background:#1d2127;color:#e6e6e6}
 header{padding:6px 12px;background:#2a3039;display:flex;gap:16px;align-items:baseline}
 header h1{font-size:16px;margin:0} #conn{font-weight:bold} .ok{color:#7fd67f} .bad{color:#ff7b6b}
 main{display:grid;grid-template-columns:minmax(420px,1.25fr) 1fr;gap:10px;padding:10px}
 .panel{background:#262b33;border-radius:6px;padding:8px}
 .panel h2{font-size:13px;margin:0 0 6px;color:#9fb3c8;text-transform:uppercase;letter-spacing:.05em}
 #room{width:100%;background:#111;display:block;min-height:200px}
 #cams{display:grid;grid-template-columns:1fr 1fr;gap:8px} #cams figure{margin:0}
 #cams img{width:100%;background:#111;display:block} figcaption{color:#aab;font-size:12px}
 #missing{color:#ffb86b;margin:0;padding-left:18px} #missing:empty::after{content:"nothing missing";color:#7fd67f}
 table{border-collapse:collapse;width:100%;font-size:12px} td,th{padding:2px 5px;text-align:right}
 td:first-child,th:first-child{text-align:left} tr:nth-child(even){background:#2c323b}
 .state-running{color:#7fd67f} .state-down,.state-failed,.state-stalled{color:#ff7b6b}
 #events{max-height:180px;overflow:auto;margin:0;padding-left:18px;font-size:12px}
 #selector{margin-top:4px;font-size:13px} #selector .bar{height:6px;background:#3a414c;border-radius:3px;margin-top:3px}
 #selector .bar div{height:100%;width:0;background:#ffe85a;border-radius:3px}
 .err{color:#ff9b8b;font-size:11px;text-align:left;max-width:160px;overflow:hidden;text-overflow:ellipsis;white-space:nowrap}
</style></head>
<body>
<header><h1>kagami live view</h1><span id="conn" class="bad">connecting…</span>
 <span id="lat"></span><span id="fps"></span></header>
<main>
 <section class="panel"><h2>Room</h2><img id="room" alt="the rendered room (waiting for the renderer)">
  <div id="roomcap"></div><div id="selector"><span></span><div class="bar"><div></div></div></div></section>
 <section class="panel"><h2>Cameras</h2><div id="cams"></div></section>
 <section class="panel"><h2>Services</h2><table id="services"><thead><tr><th>service</th><th>state</th>
  <th>in Hz</th><th>out Hz</th><th>proc ms</th><th>lat ms</th><th>drops</th><th>bad</th><th>restarts</th>
  <th>last error</th></tr></thead><tbody></tbody></table></section>
 <section class="panel"><h2>Missing</h2><ul id="missing"></ul><h2 style="margin-top:10px">Events</h2>
  <ul id="events"></ul></section>
</main>
<script>
"use strict";
const K = window.kagami = {connected:false, room:{frames:0, seq:-1}, cameras:{}, services:[], missing:[],
  events:[], latency:{}, selector:null};
let ws = null, pending = null, lat = {}, lastFps = performance.now(), roomCount = 0;
const $ = id => document.getElementById(id);
function nowMs(){ return performance.timeOrigin + performance.now(); }
function cameraFigure(name){
  let f = document.getElementById("cam-" + name);
  if (!f){
    f = document.createElement("figure"); f.id = "cam-" + name;
    f.innerHTML = '<img alt="camera ' + name + '"><figcaption></figcaption>';
    $("cams").appendChild(f);
    [...$("cams").children].sort((a, b) => a.id.localeCompare(b.id, undefined, {numeric: true}))
      .forEach(c => $("cams").appendChild(c));   // cameras in name order, whichever came first
  }
  return f;
}
function showImage(meta, blob){
  const url = URL.createObjectURL(blob);
  const recv = nowMs();
  const l = recv - meta.stamp_ns / 1e6;
  (lat[meta.stream] = lat[meta.stream] || []).push(l);
  let img, cap;
  if (meta.stream === "room"){
    img = $("room"); cap = $("roomcap");
    K.room.frames++; K.room.seq = meta.seq; roomCount++;
    cap.textContent = "seq " + meta.seq + " · render " + (meta.render_ms || 0).toFixed(1) + " ms" +
      (meta.note ? " · " + meta.note : "");
  } else {
    const name = meta.stream.slice(7), f = cameraFigure(name);
    img = f.querySelector("img"); cap = f.querySelector("figcaption");
    const c = K.cameras[name] = K.cameras[name] || {frames:0};
    c.frames++; c.blobs = meta.blobs; c.markers = meta.markers; c.seq = meta.seq;
    cap.textContent = name + " · seq " + meta.seq + " · " + meta.blobs + " blob(s), " + meta.markers +
      " marker(s)" + (meta.note ? " · " + meta.note : "");
  }
  img.onload = () => { URL.revokeObjectURL(url); if (ws && ws.readyState === 1)
    ws.send(JSON.stringify({type:"ack", stream:meta.stream})); };
  img.onerror = img.onload;
  img.src = url;
}
function esc(s){ return String(s == null ? "" : s).replace(/[&<>]/g, c => ({"&":"&amp;","<":"&lt;",">":"&gt;"})[c]); }
function num(v, d){ return v == null ? "–" : (+v).toFixed(d); }
function showStatus(s){
  K.services = s.services.map(r => r.service); K.missing = s.missing; K.events = s.events; K.latency = s.latency;
  $("services").tBodies[0].innerHTML = s.services.map(r =>
    "<tr><td>" + esc(r.service) + '</td><td class="state-' + esc(r.state) + '">' + esc(r.state) + "</td><td>" +
    num(r.rate_in_hz, 1) + "</td><td>" + num(r.rate_out_hz, 1) + "</td><td>" + num(r.proc_ms_p50, 1) +
    "</td><td>" + num(r.latency_ms_p50, 1) + "</td><td>" + num(r.dropped, 0) + "</td><td>" +
    num(r.malformed, 0) + "</td><td>" + num(r.restarts, 0) + '</td><td class="err" title="' +
    esc(r.last_error) + '">' + esc(r.last_error) + "</td></tr>").join("");
  $("missing").innerHTML = s.missing.map(m => "<li>" + esc(m) + "</li>").join("");
  $("events").innerHTML = s.events.slice().reverse().map(e => "<li>" + esc(e) + "</li>").join("");
  K.selector = s.selector || null;   // the scene selector: state, progress 0..1 (selector_view.py)
  const sel = K.selector, fill = sel ? (sel.state === "summoning" ? sel.summon_progress :
    (sel.state === "pressing" ? sel.progress : 0)) : 0;
  $("selector").querySelector("span").textContent = sel ? sel.text : "";
  $("selector").querySelector(".bar div").style.width = (100 * fill).toFixed(0) + "%";
  const r = (s.latency || {}).room;
  $("lat").textContent = r ? "capture → browser p50 " + r.p50_ms.toFixed(0) + " ms" +
    (r.at_ready_p50_ms != null ? " (rendered " + r.at_ready_p50_ms.toFixed(0) + ", sent " +
     (r.at_send_p50_ms != null ? r.at_send_p50_ms.toFixed(0) : "–") + ")" : "") : "";
}
function connect(){
  ws = new WebSocket((location.protocol === "https:" ? "wss://" : "ws://") + location.host + "/ws");
  ws.binaryType = "blob";
  ws.onopen = () => { K.connected = true; $("conn").textContent = "live"; $("conn").className = "ok"; };
  ws.onclose = () => { K.connected = false; pending = null;
    $("conn").textContent = "disconnected: the live view is down or restarting; retrying…";
    $("conn").className = "bad"; setTimeout(connect, 1000); };
  ws.onmessage = ev => {
    if (typeof ev.data === "string"){
      const m = JSON.parse(ev.data);
      if (m.type === "image") pending = m; else if (m.type === "status") showStatus(m);
    } else if (pending){ showImage(pending, ev.data); pending = null; }
  };
}
setInterval(() => {
  for (const [stream, samples] of Object.entries(lat)){
    if (samples.length && ws && ws.readyState === 1)
      ws.send(JSON.stringify({type:"latency", stream, samples_ms:samples}));
  }
  lat = {};
  const t = performance.now();
  $("fps").textContent = "room " + (roomCount * 1000 / (t - lastFps)).toFixed(1) + " fps";
  roomCount = 0; lastFps = t;
}, 1000);
K.hash = function(id){   // a number summarising a picture's pixels (changes when the picture does)
  const img = typeof id === "string" ? document.querySelector(id) : id;
  if (!img || !img.naturalWidth) return null;
  const c = document.createElement("canvas"); c.width = 64; c.height = 48;
  const g = c.getContext("2d"); g.drawImage(img, 0, 0, 64, 48);
  const d = g.getImageData(0, 0, 64, 48).data; let h = 0;
  for (let i = 0; i < d.length; i += 4) h = (h * 31 + d[i] + 7 * d[i + 1] + 13 * d[i + 2]) % 1000000007;
  return h;
};
K.countColour = function(id, rgb, tol){   // pixels of a picture near a colour (overlays drawn on it)
  const img = document.querySelector(id);
  if (!img || !img.naturalWidth) return 0;
  const c = document.createElement("canvas"); c.width = img.naturalWidth; c.height = img.naturalHeight;
  const g = c.getContext("2d"); g.drawImage(img, 0, 0);
  const d = g.getImageData(0, 0, c.width, c.height).data; let n = 0;
  for (let i = 0; i < d.length; i += 4)
    if (Math.abs(d[i] - rgb[0]) < tol && Math.abs(d[i + 1] - rgb[1]) < tol && Math.abs(d[i + 2] - rgb[2]) < tol) n++;
  return n;
};
connect();
</script></body></html>
"""
