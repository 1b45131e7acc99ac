// The WebGL2 renderer: ten parameters + an exported art set -> one frame on the page's
// canvas, drawn as receiver/gl.py draws it (receiver/gl.py's docstring, stage by stage):
//   1. premultiplied textures (uploaded as they come: the PNGs hold premultiplied bytes);
//   2. each part: the warp tables' quad mesh, one triangle strip per row, the blend's
//      three source positions per vertex, blended (ONE, ONE_MINUS_SRC_ALPHA) over a
//      transparent offscreen canvas in the part's region;
//   3. the head heads[frame % n] over the canvas (NEAREST, a 1:1 copy);
//   4. the page's canvas cleared to the background (transparent by default) and the
//      offscreen canvas drawn over it by the face's scale, roll and translation
//      (receiver.reference.canvas_to_output), LINEAR, one pixel of margin, clipped.
import { Mapping, others } from "./mapping.js";

const RESTART = 0xffffffff;

function compile(gl, vertexText, fragmentText) {
  const program = gl.createProgram();
  for (const [type, text] of [[gl.VERTEX_SHADER, vertexText], [gl.FRAGMENT_SHADER, fragmentText]]) {
    const shader = gl.createShader(type);
    gl.shaderSource(shader, text);
    gl.compileShader(shader);
    if (!gl.getShaderParameter(shader, gl.COMPILE_STATUS)) {
      throw new Error(`shader: ${gl.getShaderInfoLog(shader)}`);
    }
    gl.attachShader(program, shader);
  }
  gl.linkProgram(program);
  if (!gl.getProgramParameter(program, gl.LINK_STATUS)) {
    throw new Error(`program: ${gl.getProgramInfoLog(program)}`);
  }
  const uniforms = {};
  const count = gl.getProgramParameter(program, gl.ACTIVE_UNIFORMS);
  for (let i = 0; i < count; i++) {
    const name = gl.getActiveUniform(program, i).name;
    uniforms[name] = gl.getUniformLocation(program, name);
  }
  return { program, uniforms, attribute: (name) => gl.getAttribLocation(program, name) };
}

function setFilter(gl, target, filter) {
  gl.texParameteri(target, gl.TEXTURE_MIN_FILTER, filter);
  gl.texParameteri(target, gl.TEXTURE_MAG_FILTER, filter);
  gl.texParameteri(target, gl.TEXTURE_WRAP_S, gl.CLAMP_TO_EDGE);
  gl.texParameteri(target, gl.TEXTURE_WRAP_T, gl.CLAMP_TO_EDGE);
}

function texture2D(gl, width, height, data, filter) {
  const texture = gl.createTexture();
  gl.bindTexture(gl.TEXTURE_2D, texture);
  gl.texImage2D(gl.TEXTURE_2D, 0, gl.RGBA8, width, height, 0, gl.RGBA, gl.UNSIGNED_BYTE, data);
  setFilter(gl, gl.TEXTURE_2D, filter);
  return texture;
}

/** receiver.warp.mesh_grid: (R+1) x (C+1) vertices (c w / C, r h / R), float32. */
export function meshGrid(width, height, rows, cols) {
  const grid = new Float32Array((rows + 1) * (cols + 1) * 2);
  for (let r = 0; r <= rows; r++) {
    for (let c = 0; c <= cols; c++) {
      grid[(r * (cols + 1) + c) * 2] = (c * width) / cols;
      grid[(r * (cols + 1) + c) * 2 + 1] = (r * height) / rows;
    }
  }
  return grid;
}

/** receiver.gl.strip_indices: one strip per mesh row, primitive restart between rows. */
export function stripIndices(rows, cols) {
  const out = [];
  for (let r = 0; r < rows; r++) {
    for (let c = 0; c <= cols; c++) out.push((r + 1) * (cols + 1) + c, r * (cols + 1) + c);
    if (r !== rows - 1) out.push(RESTART);
  }
  return Uint32Array.from(out);
}

/** receiver.reference.canvas_to_output: the (2, 3) affine canvas -> output matrix. */
export function canvasToOutput(manifest, values, width, height) {
  const [x0, y0, x1, y1] = manifest.head_box; // the head centred, FIT of the output
  const scale = manifest.fit * Math.min(width / (x1 - x0), height / (y1 - y0));
  const cos = Math.cos(values[2]), sin = Math.sin(values[2]);
  const r = [[scale * cos, scale * sin], [-scale * sin, scale * cos]];
  const [nx, ny] = manifest.neutral_pupil;
  const [mx, my] = manifest.pupil_midpoint;
  const cx = width / 2 + scale * (mx - (x0 + x1) / 2) + (values[0] - nx) * width;
  const cy = height / 2 + scale * (my - (y0 + y1) / 2) + (values[1] - ny) * height;
  return [
    [r[0][0], r[0][1], cx - (r[0][0] * mx + r[0][1] * my)],
    [r[1][0], r[1][1], cy - (r[1][0] * mx + r[1][1] * my)],
  ];
}

const mat3x2 = (m) => [m[0][0], m[1][0], m[0][1], m[1][1], m[0][2], m[1][2]];

class PartGL {
  constructor(gl, program, entry, images, tables) {
    this.entry = entry;
    this.mapping = new Mapping(entry.mapping);
    const [x, y, w, h] = entry.region;
    this.viewport = [x, y, w, h];
    this.size = [w, h];
    const [rows, cols] = entry.grid;
    const count = entry.textures.length;
    this.count = count;
    this.alphas = entry.alphas;
    this.vertices = (rows + 1) * (cols + 1);
    const layers = new Uint8Array(w * h * 4 * count);
    images.forEach((image, d) => layers.set(image.data, d * w * h * 4));
    this.texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.texture);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA8, w, h, count, 0, gl.RGBA, gl.UNSIGNED_BYTE, layers);
    setFilter(gl, gl.TEXTURE_2D_ARRAY, gl.LINEAR);
    this.offsets = new Float32Array(tables, entry.offsets.byte_offset,
      count * count * this.alphas * this.vertices * 2);
    this.grid = meshGrid(w, h, rows, cols);
    this.sources = new Float32Array(this.vertices * 6);
    this.scratch = new Float32Array(this.vertices * 2);
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    this.positions = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.positions);
    gl.bufferData(gl.ARRAY_BUFFER, this.grid, gl.STATIC_DRAW);
    const position = program.attribute("position");
    gl.enableVertexAttribArray(position);
    gl.vertexAttribPointer(position, 2, gl.FLOAT, false, 0, 0);
    this.sourceBuffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.sourceBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, this.sources.byteLength, gl.DYNAMIC_DRAW);
    for (let k = 0; k < 3; k++) {
      const location = program.attribute(`source${k}`);
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, 2, gl.FLOAT, false, 24, 8 * k);
    }
    const indices = stripIndices(rows, cols);
    this.indexCount = indices.length;
    this.indexBuffer = gl.createBuffer();
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, this.indexBuffer);
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
    this.layers = [0, 0, 0];
    this.weights = [1, 0, 0];
  }

  /** WarpTables.offset(i, j, alpha), added into `out` (V x 2). */
  _addOffset(i, j, alpha, out) {
    const steps = this.alphas - 1;
    const x = Math.min(Math.max(alpha, 0), 1) * steps;
    const m = Math.min(Math.floor(x), steps - 1);
    const f = Math.fround(x - m);
    const n = this.vertices * 2;
    const at = ((i * this.count + j) * this.alphas + m) * n;
    const table = this.offsets;
    for (let v = 0; v < n; v++) out[v] += (1 - f) * table[at + v] + f * table[at + n + v];
  }

  /** The CPU side of a frame (receiver.gl._PartGL.prepare). */
  prepare(values) {
    const [start, stop] = this.entry.slice;
    const blend = this.mapping.blend(Array.prototype.slice.call(values, start, stop));
    const n = this.vertices;
    for (let k = 0; k < 3; k++) {
      const acc = this.scratch;
      acc.fill(0);
      if (blend.weights[k] > 0) {
        for (const [j, w] of others(blend, k)) {
          if (j !== blend.indices[k] && w > 0) this._addOffset(blend.indices[k], j, w, acc);
        }
      }
      for (let v = 0; v < n; v++) {
        this.sources[v * 6 + k * 2] = this.grid[v * 2] + acc[v * 2];
        this.sources[v * 6 + k * 2 + 1] = this.grid[v * 2 + 1] + acc[v * 2 + 1];
      }
    }
    this.layers = blend.indices.slice();
    this.weights = blend.weights.slice();
  }
}

export class Renderer {
  /**
   * gl: a WebGL2 context of the page's canvas (alpha, premultiplied, no antialiasing).
   * artset: {manifest, images: {name: {width, height, data}}, tables: ArrayBuffer}.
   * shaders: {"part.vert", "part.frag", "quad.vert", "quad.frag"} texts.
   * background: straight RGBA 0..1 (default transparent).
   */
  constructor(gl, artset, shaders, background = [0, 0, 0, 0]) {
    this.gl = gl;
    this.manifest = artset.manifest;
    this.background = background;
    gl.pixelStorei(gl.UNPACK_ALIGNMENT, 1);
    gl.pixelStorei(gl.UNPACK_FLIP_Y_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_PREMULTIPLY_ALPHA_WEBGL, false);
    gl.pixelStorei(gl.UNPACK_COLORSPACE_CONVERSION_WEBGL, gl.NONE);
    this.partProgram = compile(gl, shaders["part.vert"], shaders["part.frag"]);
    this.quadProgram = compile(gl, shaders["quad.vert"], shaders["quad.frag"]);
    this.parts = this.manifest.parts.map((entry) => new PartGL(gl, this.partProgram, entry,
      entry.textures.map((name) => artset.images[name]), artset.tables));
    const [cw, ch] = this.manifest.canvas;
    this.heads = this.manifest.heads.map((name) =>
      texture2D(gl, cw, ch, artset.images[name].data, gl.NEAREST));
    // One canvas per head. Outside the parts' bounding box a canvas is the head alone and
    // never changes, so each frame redraws only that box: cleared, the parts, the head
    // over them (scissored). The pixels are those of clearing and drawing it all.
    this.canvases = this.heads.map(() => {
      const texture = texture2D(gl, cw, ch, null, gl.LINEAR);
      const fbo = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
      return { texture, fbo, primed: false };
    });
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    const regions = this.manifest.parts.map((p) => p.region);
    const x0 = Math.min(...regions.map((r) => r[0])), y0 = Math.min(...regions.map((r) => r[1]));
    const x1 = Math.max(...regions.map((r) => r[0] + r[2])), y1 = Math.max(...regions.map((r) => r[1] + r[3]));
    this.partsBox = [x0, y0, x1 - x0, y1 - y0];
    this.quadVao = gl.createVertexArray();
    gl.bindVertexArray(this.quadVao);
    const corners = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, corners);
    gl.bufferData(gl.ARRAY_BUFFER, Float32Array.from([0, 0, 1, 0, 0, 1, 1, 1]), gl.STATIC_DRAW);
    const corner = this.quadProgram.attribute("corner");
    gl.enableVertexAttribArray(corner);
    gl.vertexAttribPointer(corner, 2, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
  }

  /** Draw the frame for ten physical values (NaN -> neutral); head heads[frame % n]. */
  render(params, frameIndex) {
    const neutral = this.manifest.params.neutral;
    const values = Array.from(params, (v, i) => (Number.isFinite(v) ? v : neutral[i]));
    for (const part of this.parts) part.prepare(values);
    const gl = this.gl;
    const width = gl.drawingBufferWidth, height = gl.drawingBufferHeight;
    const matrix = canvasToOutput(this.manifest, values, width, height);
    gl.disable(gl.DEPTH_TEST);
    gl.disable(gl.CULL_FACE);
    gl.disable(gl.SCISSOR_TEST);
    gl.enable(gl.BLEND);
    gl.blendFunc(gl.ONE, gl.ONE_MINUS_SRC_ALPHA);
    gl.blendEquation(gl.FUNC_ADD);
    const canvas = this._drawCanvas(frameIndex);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.viewport(0, 0, width, height);
    const [r, g, b, a] = this.background;
    gl.clearColor(r * a, g * a, b * a, a);
    gl.clear(gl.COLOR_BUFFER_BIT);
    const quad = this.quadProgram;
    gl.useProgram(quad.program);
    gl.uniform2f(quad.uniforms.source_size, ...this.manifest.canvas);
    gl.uniform2f(quad.uniforms.target_size, width, height);
    gl.uniformMatrix3x2fv(quad.uniforms.transform, false, mat3x2(matrix));
    gl.uniform1f(quad.uniforms.margin, 1.0);
    gl.uniform1i(quad.uniforms.clip, 1);
    gl.uniform1f(quad.uniforms.flip, -1.0);
    gl.activeTexture(gl.TEXTURE0);
    gl.bindTexture(gl.TEXTURE_2D, canvas.texture);
    gl.bindVertexArray(this.quadVao);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.bindVertexArray(null);
  }

  _drawCanvas(frameIndex) {
    const gl = this.gl;
    const [cw, ch] = this.manifest.canvas;
    const count = this.heads.length;
    const head = ((frameIndex % count) + count) % count;
    const canvas = this.canvases[head];
    gl.bindFramebuffer(gl.FRAMEBUFFER, canvas.fbo);
    gl.viewport(0, 0, cw, ch);
    gl.clearColor(0, 0, 0, 0);
    if (!canvas.primed) {
      gl.clear(gl.COLOR_BUFFER_BIT);
      this._drawHead(head);
      canvas.primed = true;
    }
    gl.enable(gl.SCISSOR_TEST);
    gl.scissor(...this.partsBox);
    gl.clear(gl.COLOR_BUFFER_BIT);
    const program = this.partProgram;
    gl.useProgram(program.program);
    gl.uniform1i(program.uniforms.drawings, 0);
    gl.activeTexture(gl.TEXTURE0);
    for (const part of this.parts) {
      gl.viewport(...part.viewport);
      gl.uniform2f(program.uniforms.part_size, ...part.size);
      gl.uniform3f(program.uniforms.layers, ...part.layers);
      gl.uniform3f(program.uniforms.weights, ...part.weights);
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, part.texture);
      gl.bindBuffer(gl.ARRAY_BUFFER, part.sourceBuffer);
      gl.bufferSubData(gl.ARRAY_BUFFER, 0, part.sources);
      gl.bindVertexArray(part.vao);
      gl.drawElements(gl.TRIANGLE_STRIP, part.indexCount, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
    gl.viewport(0, 0, cw, ch);
    this._drawHead(head);
    gl.disable(gl.SCISSOR_TEST);
    return canvas;
  }

  /** The head over the bound canvas (NEAREST: a 1:1 copy), within the scissor if set. */
  _drawHead(head) {
    const gl = this.gl;
    const [cw, ch] = this.manifest.canvas;
    const quad = this.quadProgram;
    gl.useProgram(quad.program);
    gl.uniform1i(quad.uniforms.image, 0);
    gl.uniform2f(quad.uniforms.source_size, cw, ch);
    gl.uniform2f(quad.uniforms.target_size, cw, ch);
    gl.uniformMatrix3x2fv(quad.uniforms.transform, false, [1, 0, 0, 1, 0, 0]);
    gl.uniform1f(quad.uniforms.margin, 0.0);
    gl.uniform1i(quad.uniforms.clip, 0);
    gl.uniform1f(quad.uniforms.flip, 1.0);
    gl.bindTexture(gl.TEXTURE_2D, this.heads[head]);
    gl.bindVertexArray(this.quadVao);
    gl.drawArrays(gl.TRIANGLE_STRIP, 0, 4);
    gl.bindVertexArray(null);
  }

  /** The page canvas as drawn, RGBA premultiplied, rows top first (call right after render). */
  readPixels() {
    const gl = this.gl;
    const width = gl.drawingBufferWidth, height = gl.drawingBufferHeight;
    const bottomUp = new Uint8Array(width * height * 4);
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    gl.readPixels(0, 0, width, height, gl.RGBA, gl.UNSIGNED_BYTE, bottomUp);
    const out = new Uint8Array(bottomUp.length);
    const stride = width * 4;
    for (let r = 0; r < height; r++) {
      out.set(bottomUp.subarray((height - 1 - r) * stride, (height - r) * stride), r * stride);
    }
    return out;
  }
}
