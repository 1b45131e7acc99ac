// The receiver's playout rules (receiver/playout.py, line for line): a jitter buffer
// that turns frames arriving at odd times into one expression per drawn frame.
// Times in seconds; `now` is passed in (performance.now() / 1000 on the page).
//   - frames on both sides of the position, at most maxGap apart: interpolate;
//   - a frame after the position but too far: jump to it;
//   - nothing after the position: hold the last one for holdS, then ease to neutral
//     over easeS (smoothstep); frames "not tracked" count as missing for hold/ease.

const RESTART_S = 1.0;

export function defaultConfig(fps = 30) {
  return {
    frameInterval: 1 / fps,
    minDelay: Math.max(1 / 30, 1 / fps),
    maxDelay: 0.2,
    maxGap: 0.25,
    holdS: 0.4,
    easeS: 0.6,
    window: 90,
    maxFrames: 256,
  };
}

function smoothstep(u) {
  u = Math.min(Math.max(u, 0), 1);
  return u * u * (3 - 2 * u);
}

function quantile(sorted, q) { // numpy's default (linear) method
  const pos = q * (sorted.length - 1);
  const lo = Math.floor(pos), hi = Math.ceil(pos);
  return sorted[lo] + (sorted[hi] - sorted[lo]) * (pos - lo);
}

function bisectRight(a, x) {
  let lo = 0, hi = a.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (x < a[mid]) hi = mid; else lo = mid + 1; }
  return lo;
}

function bisectLeft(a, x) {
  let lo = 0, hi = a.length;
  while (lo < hi) { const mid = (lo + hi) >> 1; if (a[mid] < x) lo = mid + 1; else hi = mid; }
  return lo;
}

const mix = (a, b, u) => a.map((v, i) => v + (b[i] - v) * u);

export class Playout {
  constructor(neutral, config = defaultConfig()) {
    this.neutral = Float64Array.from(neutral);
    this.config = config;
    this.counters = { pushed: 0, late: 0, duplicates: 0, overflow: 0, jumps: 0, resets: 0 };
    this._clear();
    this._behind = 0;
    this._behindLast = -Infinity;
  }

  _clear() {
    this.times = [];
    this.frames = [];
    this.offsets = [];
    this.base = null;
    this.delay = this.config.minDelay;
    this.shown = -Infinity;
    this.lastTracked = -Infinity;
    this.lastShown = null;
  }

  reset() { this._clear(); this.counters.resets += 1; }

  setFps(fps) {
    this.config = { ...this.config, frameInterval: 1 / fps,
      minDelay: Math.max(this.config.minDelay, 1 / fps) };
  }

  push(mediaTime, params, tracked, now) {
    this.counters.pushed += 1;
    if (mediaTime < this.shown - RESTART_S) {
      const step = mediaTime - this._behindLast;
      const consecutive = step > 0 && step <= 2.5 * this.config.frameInterval;
      this._behind = consecutive || !this._behind ? this._behind + 1 : 1;
      this._behindLast = mediaTime;
      if (this._behind >= 3) this.reset();
    } else {
      this._behind = 0;
    }
    this._observe(mediaTime, now);
    if (mediaTime <= this.shown) { this.counters.late += 1; return false; }
    const i = bisectLeft(this.times, mediaTime);
    if (i < this.times.length && this.times[i] === mediaTime) {
      this.counters.duplicates += 1;
      return false;
    }
    this.times.splice(i, 0, mediaTime);
    this.frames.splice(i, 0, { mediaTime, params: Float64Array.from(params), tracked });
    if (this.frames.length > this.config.maxFrames) {
      this.times.shift(); this.frames.shift(); this.counters.overflow += 1;
    }
    return true;
  }

  _observe(mediaTime, now) {
    const c = this.config;
    this.offsets.push(now - mediaTime);
    while (this.offsets.length > c.window) this.offsets.shift();
    this.base = Math.min(...this.offsets);
    const sorted = this.offsets.map((o) => o - this.base).sort((a, b) => a - b);
    const lateness = quantile(sorted, 0.95) + 0.25 * c.frameInterval;
    const target = Math.min(Math.max(lateness, c.minDelay), c.maxDelay);
    this.delay = target > this.delay ? target : 0.95 * this.delay + 0.05 * target;
  }

  /** {params, state, mediaTime}: what to draw at `now`. */
  expressionAt(now) {
    if (this.base === null || !this.frames.length) return this._idle();
    const position = Math.max(now - this.base - this.delay, this.shown);
    const i = bisectRight(this.times, position);
    const prev = i > 0 ? this.frames[i - 1] : null;
    const next = i < this.frames.length ? this.frames[i] : null;
    if (prev === null) {
      if (Number.isFinite(this.shown) && next.mediaTime - this.shown <= this.config.maxGap) {
        return { params: this._lastParams(), state: "held", mediaTime: position };
      }
      return this._jump(next);
    }
    this._prune(i - 1);
    if (next !== null) {
      const gap = next.mediaTime - prev.mediaTime;
      if (gap <= this.config.maxGap + 1e-9) return this._between(prev, next, position);
      if (position - prev.mediaTime >= this.config.frameInterval) return this._jump(next);
    }
    return this._after(prev, position);
  }

  _between(prev, next, position) {
    const u = (position - prev.mediaTime) / (next.mediaTime - prev.mediaTime);
    const gapFrames = (next.mediaTime - prev.mediaTime) / this.config.frameInterval;
    const state = gapFrames < 1.5 ? "live" : "interpolated";
    return this._finish({ params: mix(prev.params, next.params, u), state, mediaTime: position }, prev);
  }

  _after(prev, position) {
    const age = position - prev.mediaTime;
    const state = age <= this.config.frameInterval ? "live" : "held";
    return this._finish(this._aged(prev.params, age, position, state), prev);
  }

  _jump(frame) {
    this.counters.jumps += 1;
    const expression = { params: Float64Array.from(frame.params), state: "live", mediaTime: frame.mediaTime };
    return this._finish(expression, frame);
  }

  _finish(expression, frame) {
    this.shown = Math.max(this.shown, expression.mediaTime);
    this.lastShown = expression.params;
    if (frame.tracked) {
      this.lastTracked = Math.max(this.lastTracked, frame.mediaTime);
      return expression;
    }
    const age = expression.mediaTime - this.lastTracked;
    const aged = this._aged(expression.params, age, expression.mediaTime, expression.state);
    return aged.state === "easing" || aged.state === "neutral" ? aged : expression;
  }

  _aged(params, age, position, state) {
    const c = this.config;
    if (age <= c.holdS) return { params, state, mediaTime: position };
    const w = c.easeS > 0 ? smoothstep((age - c.holdS) / c.easeS) : 1.0;
    if (w >= 1.0) return { params: Float64Array.from(this.neutral), state: "neutral", mediaTime: position };
    return { params: params.map((v, i) => v * (1 - w) + this.neutral[i] * w), state: "easing", mediaTime: position };
  }

  _lastParams() {
    return this.lastShown === null ? Float64Array.from(this.neutral) : this.lastShown;
  }

  _prune(keepFrom) {
    if (keepFrom > 0) { this.times.splice(0, keepFrom); this.frames.splice(0, keepFrom); }
  }

  _idle() {
    return { params: Float64Array.from(this.neutral), state: "neutral", mediaTime: this.shown };
  }
}
