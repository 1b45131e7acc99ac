// The browser receiver: the art set from /artset/, frames from /stream, drawn in WebGL2
// on a transparent canvas at the stream's rate. URL options (docs/web.md):
//   ?token=T  (required by the server)   &size=640x480   &background=#rrggbb[aa]
//   &fps=N (the drawing rate; default the stream's)
// window.inkface is a small surface for tests and the benchmark: ready, error,
// stats(), report(), capture(codes, head), captureLast().
import { decodePNG } from "./png.js";
import { Playout, defaultConfig } from "./playout.js";
import { Renderer } from "./renderer.js";
import { Stream } from "./stream.js";

const query = new URLSearchParams(location.search);
const token = query.get("token") ?? "";
const withToken = (path) => `${path}?token=${encodeURIComponent(token)}`;
const api = (window.inkface = { ready: false, error: null });

function parseSize(text) {
  const match = /^(\d+)x(\d+)$/.exec(text ?? "640x480");
  if (!match) throw new Error(`size ${text}: expected WxH`);
  return [Number(match[1]), Number(match[2])];
}

function parseColour(text) {
  if (!text) return [0, 0, 0, 0];
  const hex = text.replace(/^#/, "");
  if (!/^([0-9a-f]{6}|[0-9a-f]{8})$/i.test(hex)) throw new Error(`background ${text}: expected #rrggbb[aa]`);
  const bytes = hex.match(/../g).map((h) => parseInt(h, 16) / 255);
  return bytes.length === 4 ? bytes : [...bytes, 1];
}

async function fetchOk(path, what) {
  const response = await fetch(path);
  if (!response.ok) throw new Error(`${what}: HTTP ${response.status} ${await response.text()}`);
  return response;
}

async function loadArtset() {
  const manifest = await (await fetchOk(withToken("artset/manifest.json"), "art set")).json();
  const names = [...manifest.heads, ...manifest.parts.flatMap((p) => p.textures)];
  const images = {};
  await Promise.all(names.map(async (name) => {
    images[name] = await decodePNG(await (await fetchOk(withToken(`artset/${name}`), name)).arrayBuffer());
  }));
  const tables = await (await fetchOk(withToken("artset/tables.bin"), "warp tables")).arrayBuffer();
  const shaders = {};
  await Promise.all(["part.vert", "part.frag", "quad.vert", "quad.frag"].map(async (name) => {
    shaders[name] = await (await fetchOk(`web/${name}`, name)).text();
  }));
  return { artset: { manifest, images, tables }, shaders };
}

function dequantise(manifest, codes) {
  const { low, high } = manifest.params;
  return Float64Array.from(codes, (c, i) => low[i] + (c / 255) * (high[i] - low[i]));
}

/** The display's refresh interval (ms): the median of `frames` animation frames' spacing. */
async function refreshInterval(frames = 12) {
  const times = [];
  await new Promise((done) => {
    const mark = (time) => {
      times.push(time);
      if (times.length > frames) done();
      else requestAnimationFrame(mark);
    };
    requestAnimationFrame(mark);
  });
  const spacing = times.slice(1).map((time, i) => time - times[i]).sort((a, b) => a - b);
  return spacing[spacing.length >> 1];
}

class Counters {
  constructor() {
    this.received = 0; this.drawn = 0; this.dropped = 0; this.lastSeq = null;
    this.drawTimes = []; this.latencies = []; this.pending = [];
  }
  frame(frame) {
    this.received++;
    if (this.lastSeq !== null && frame.seq > this.lastSeq + 1) this.dropped += frame.seq - this.lastSeq - 1;
    this.lastSeq = frame.seq;
    this.pending.push([frame.mediaS, frame.senderMs]);
    if (this.pending.length > 512) this.pending.shift();
  }
  drew(nowS, position, serverNowMs) {
    this.drawn++;
    this.drawTimes.push(nowS);
    while (this.drawTimes.length && nowS - this.drawTimes[0] > 5) this.drawTimes.shift();
    while (this.pending.length && this.pending[0][0] <= position + 1e-6) {
      this.latencies.push(serverNowMs - this.pending.shift()[1]);
      if (this.latencies.length > 10000) this.latencies.shift();
    }
  }
  fps() {
    const t = this.drawTimes;
    return t.length < 2 ? 0 : (t.length - 1) / Math.max(t[t.length - 1] - t[0], 1e-9);
  }
  p95() {
    if (!this.latencies.length) return null;
    const sorted = [...this.latencies].sort((a, b) => a - b);
    return sorted[Math.min(sorted.length - 1, Math.floor(0.95 * (sorted.length - 1) + 0.5))];
  }
}

async function start() {
  const canvas = document.getElementById("face");
  [canvas.width, canvas.height] = parseSize(query.get("size"));
  const background = parseColour(query.get("background"));
  const gl = canvas.getContext("webgl2", {
    alpha: true, premultipliedAlpha: true, antialias: false, depth: false, stencil: false,
    preserveDrawingBuffer: false,
  });
  if (!gl) throw new Error("this browser has no WebGL2 (needed: texture arrays, GLSL ES 3.00)");
  const { artset, shaders } = await loadArtset();
  const manifest = artset.manifest;
  const renderer = new Renderer(gl, artset, shaders, background);
  const neutral = manifest.params.neutral;
  let playout = new Playout(neutral, defaultConfig(30));
  let period = 1 / Number(query.get("fps") || 30);
  const counters = new Counters();
  let last = null, viewerId = null, lastDraw = -Infinity, started = false, drewUpTo = null;
  const stream = new Stream(`${location.protocol === "https:" ? "wss" : "ws"}://${location.host}${withToken(location.pathname.replace(/[^/]*$/, "") + "stream")}`, {
    onHello(hello) {
      viewerId = hello.id;
      playout = new Playout(neutral, defaultConfig(hello.fps || 30));
      if (!query.get("fps")) period = 1 / (hello.fps || 30);
    },
    onFps(fps) { playout.setFps(fps); if (!query.get("fps")) period = 1 / fps; },
    onFrame(frame, now) {
      if (frame.restart) playout.reset();
      counters.frame(frame);
      last = frame;
      started = true;
      playout.push(frame.mediaS, dequantise(manifest, frame.codes), frame.tracked, now);
    },
  });
  const report = () => stream.send({
    type: "report", frames_received: counters.received, frames_drawn: counters.drawn,
    fps: Math.round(counters.fps() * 100) / 100, latency_ms_p95: counters.p95(),
    frames_dropped: counters.dropped,
  });
  setInterval(report, 1000);

  // Frames are drawn at `period` in animation frames (the display's refresh). A page
  // that asked for every animation frame would wake Blink and the compositor at each
  // refresh, twice per frame drawn at 30 fps on a 60 Hz display; so after a draw the next
  // animation frame is asked for half a refresh before the one it is due in (a timer),
  // unless this frame came late (a busy machine: a late timer would lose one more).
  const refreshS = (await refreshInterval()) / 1000;
  const nextTick = (frameS, late) => {
    const refreshes = Math.ceil((period - 0.008) / refreshS - 1e-6); // to the one due
    if (refreshes <= 1 || late) return void requestAnimationFrame(tick);
    const wakeS = frameS + (refreshes - 0.5) * refreshS;
    setTimeout(() => requestAnimationFrame(tick), Math.max(0, wakeS - performance.now() / 1000) * 1000);
  };
  const tick = (frameMs) => {
    const frameS = frameMs / 1000; // this animation frame's time (refresh-aligned)
    const sinceDraw = frameS - lastDraw;
    if (sinceDraw < period - 0.008) return void requestAnimationFrame(tick); // half a 60 Hz refresh of slack
    lastDraw = frameS;
    const now = performance.now() / 1000;
    const expression = playout.expressionAt(now);
    renderer.render(expression.params, counters.drawn);
    if (started) counters.drew(now, expression.mediaTime, stream.serverNowMs());
    drewUpTo = counters.lastSeq; // the newest frame received when this one was drawn
    nextTick(frameS, sinceDraw > period + refreshS / 2);
  };
  requestAnimationFrame(tick);

  const pixels = (codes, head) => {
    renderer.render(dequantise(manifest, codes), head);
    const data = renderer.readPixels();
    let text = "";
    for (let i = 0; i < data.length; i += 0x8000) text += String.fromCharCode(...data.subarray(i, i + 0x8000));
    return btoa(text);
  };
  Object.assign(api, {
    manifest,
    renderer,
    stats: () => ({ id: viewerId, frames_received: counters.received, frames_drawn: counters.drawn,
      fps: counters.fps(), latency_ms_p95: counters.p95(), frames_dropped: counters.dropped,
      last_received_seq: counters.lastSeq, drawn_after_seq: drewUpTo,
      playout: playout.counters }),
    report,
    capture: (codes, head = 0) => pixels(codes, head),
    captureLast: (head = 0) => last && { seq: last.seq, codes: Array.from(last.codes), pixels: pixels(last.codes, head) },
    ready: true,
  });
}

start().catch((error) => {
  api.error = String(error?.stack || error);
  const status = document.getElementById("status");
  status.textContent = `inkface: ${error.message || error}`;
  status.hidden = false;
  console.error(error);
});
