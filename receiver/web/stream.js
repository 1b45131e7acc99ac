// The page's side of /stream: frames in (23 bytes each, docs/web.md "The stream"),
// clock sync and per-second reports out (small JSON text messages, never per frame).
//
// Frame, little-endian: u8 flags (bits 7..6 version 1, bit 0 tracked, bit 1 a new
// timeline), u8[10] codes, u32 seq (the server's relay counter), u32 media time in
// 0.1 ms ticks (the sender's timeline), u32 stamp in ms since the server's epoch (the
// sender's capture time on the server's clock). Both times wrap; they are unwrapped here.

export const FRAME_BYTES = 23;
const VERSION = 1;

function unwrapper() {
  let last = null, base = 0;
  return (value) => {
    if (last !== null) {
      const delta = ((value - last) | 0); // signed 32-bit difference
      base += delta;
    } else {
      base = value;
    }
    last = value;
    return base;
  };
}

export function parseFrame(buffer) {
  const view = new DataView(buffer);
  if (view.byteLength !== FRAME_BYTES) throw new Error(`frame of ${view.byteLength} bytes`);
  const flags = view.getUint8(0);
  if (flags >> 6 !== VERSION) throw new Error(`frame version ${flags >> 6}`);
  return {
    tracked: (flags & 1) !== 0,
    restart: (flags & 2) !== 0,
    codes: new Uint8Array(buffer, 1, 10).slice(),
    seq: view.getUint32(11, true),
    media: view.getUint32(15, true),
    stamp: view.getUint32(19, true),
  };
}

/** The wall clock of this page, ms (sub-millisecond where the browser allows). */
export const wallMs = () => performance.timeOrigin + performance.now();

export class Stream {
  /** url: ws(s)://host/stream?token=...; handlers: onHello(hello), onFrame(frame, now),
   *  onFps(fps), onClose(). */
  constructor(url, handlers) {
    this.url = url;
    this.handlers = handlers;
    this.offsetMs = 0; // page wall clock minus the server's
    this.bestRtt = Infinity;
    this.epochMs = 0;
    this.unwrapMedia = unwrapper();
    this.unwrapStamp = unwrapper();
    this.connect();
  }

  connect() {
    const socket = new WebSocket(this.url);
    socket.binaryType = "arraybuffer";
    this.socket = socket;
    socket.onmessage = (event) => this._message(event);
    socket.onopen = () => this._startSync();
    socket.onclose = () => {
      clearInterval(this.syncTimer);
      this.handlers.onClose?.();
      setTimeout(() => this.connect(), 1000); // the server restarted, the Wi-Fi dropped
    };
  }

  _startSync() {
    let sent = 0;
    const sync = () => this.send({ type: "sync", t: wallMs() });
    sync();
    this.syncTimer = setInterval(() => { sent++; sync(); if (sent === 5) this._slowSync(); }, 200);
  }

  _slowSync() {
    clearInterval(this.syncTimer);
    this.syncTimer = setInterval(() => { this.bestRtt *= 1.5; this.send({ type: "sync", t: wallMs() }); }, 10000);
  }

  send(message) {
    if (this.socket.readyState === WebSocket.OPEN) this.socket.send(JSON.stringify(message));
  }

  _message(event) {
    const now = performance.now() / 1000;
    if (typeof event.data !== "string") {
      const frame = parseFrame(event.data);
      frame.mediaS = this.unwrapMedia(frame.media) / 10000;
      frame.senderMs = this.epochMs + this.unwrapStamp(frame.stamp);
      this.handlers.onFrame(frame, now);
      return;
    }
    const message = JSON.parse(event.data);
    if (message.type === "hello") {
      this.epochMs = message.epoch_ms;
      this.unwrapMedia = unwrapper();
      this.unwrapStamp = unwrapper();
      this.handlers.onHello?.(message);
    } else if (message.type === "sync") {
      const back = wallMs();
      const rtt = back - message.t;
      if (rtt <= this.bestRtt) {
        this.bestRtt = rtt;
        this.offsetMs = (message.t + back) / 2 - message.server_ms;
      }
    } else if (message.type === "fps") {
      this.handlers.onFps?.(message.fps);
    }
  }

  /** Now on the server's wall clock, ms. */
  serverNowMs() { return wallMs() - this.offsetMs; }
}
