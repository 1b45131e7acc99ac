// The WebGL2 renderer: ten parameters + an exported art set -> one frame on the page's
// canvas, drawn as receiver/gl.py draws it (receiver/gl.py's docstring, stage by stage):
//   1. premultiplied textures (uploaded as they come: the PNGs hold premultiplied bytes);
//   2. each part: the warp tables' quad mesh (the coarsest of MESH_LEVELS that keeps its
//      cells within MESH_CELL_PX output pixels, as the room grid does), one triangle
//      strip per row, the blend's three source positions per vertex, blended (ONE,
//      ONE_MINUS_SRC_ALPHA) over a transparent offscreen canvas in the part's region,
//      by the program of part.frag for as many drawings as have a weight > 0;
//   3. the head heads[frame % n] over the canvas (NEAREST, a 1:1 copy): for a part no
//      other part overlaps, in the part's own pass (part.frag's HEAD: the head's texel
//      over the blend, written without blending, the region not cleared first);
//   4. the page's canvas cleared to the background (transparent by default) and the
//      offscreen canvas drawn over it by the face's scale, roll and translation
//      (receiver.reference.canvas_to_output), LINEAR, one pixel of margin, clipped.
// Per frame only what changed is redrawn: a part whose parameters are those of the last
// frame is neither prepared nor drawn again (each head's canvas keeps it), and step 4
// covers only the bands of the canvas that hold something (contentBands).
import { Mapping, others } from "./mapping.js";

const RESTART = 0xffffffff;
const INK_FULL_WEIGHT = 0.3; // receiver.reference's: a drawing's full say (part.frag's f)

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

/** The offscreen canvas → output quad as bands of BAND_ROWS canvas rows, each only as
 *  wide as what can be drawn there (any head's alpha > 0, or a part's region), grown by
 *  the bilinear filter's reach (a pixel and a row each side): every output pixel left out
 *  would have sampled only transparent texels, so the frame is the same (up to the
 *  filter's rounding: +-1 level at ~3% of the bytes, the triangles being other ones),
 *  for about 60% of the whole canvas's fill on the bundled sets (receiver.gl's bands).
 *  Corners as quad.vert takes them (0..1 over the canvas grown by MARGIN), TRIANGLES. */
export const BAND_ROWS = 32;
const MARGIN = 1;

export function contentBands(manifest, heads) {
  const [cw, ch] = manifest.canvas;
  const used = new Uint8Array(cw * ch);
  for (const image of heads) {
    for (let i = 0; i < cw * ch; i++) if (image.data[i * 4 + 3]) used[i] = 1;
  }
  for (const [x, y, w, h] of manifest.parts.map((p) => p.region)) {
    for (let r = Math.max(y, 0); r < Math.min(y + h, ch); r++) used.fill(1, r * cw + Math.max(x, 0), r * cw + Math.min(x + w, cw));
  }
  const bands = []; // [top, bottom, left, right] in canvas px, top to bottom
  for (let y0 = 0; y0 < ch; y0 += BAND_ROWS) {
    const y1 = Math.min(y0 + BAND_ROWS, ch);
    let first = cw, last = -1;
    for (let r = Math.max(y0 - 1, 0); r < Math.min(y1 + 1, ch); r++) {
      for (let c = 0; c < cw; c++) {
        if (used[r * cw + c]) { first = Math.min(first, c); last = Math.max(last, c); }
      }
    }
    const top = y0 === 0 ? -MARGIN : y0, bottom = y1 === ch ? ch + MARGIN : y1;
    if (last >= 0) bands.push([top, bottom, Math.max(first - 1, -MARGIN), Math.min(last + 2, cw + MARGIN)]);
  }
  // Each band a trapezoid whose top and bottom edges are the union of its span and its
  // neighbour's there: bands meeting at a row share both vertices (no T-junction, so
  // no pixel of the seam is missed or drawn twice), and each still covers its span.
  const out = [];
  const corner = (sx, sy) => out.push((sx + MARGIN) / (cw + 2 * MARGIN), (sy + MARGIN) / (ch + 2 * MARGIN));
  const edge = (i, y) => {
    const touching = bands.filter((band, j) => Math.abs(j - i) <= 1 && (band[0] === y || band[1] === y));
    return [Math.min(...touching.map((band) => band[2])), Math.max(...touching.map((band) => band[3]))];
  };
  bands.forEach(([top, bottom], i) => {
    const [tl, tr] = edge(i, top), [bl, br] = edge(i, bottom);
    for (const [sx, sy] of [[tl, top], [tr, top], [bl, bottom], [bl, bottom], [tr, top], [br, bottom]]) corner(sx, sy);
  });
  return Float32Array.from(out);
}

/** Whether two [x, y, w, h] rectangles share a pixel. */
const overlaps = (a, b) => a[0] < b[0] + b[2] && b[0] < a[0] + a[2] && a[1] < b[1] + b[3] && b[1] < a[1] + a[3];

const mat3x2 = (m) => [m[0][0], m[1][0], m[0][1], m[1][1], m[0][2], m[1][2]];

/** receiver.gl.GRID_MESH_LEVELS / GRID_MESH_CELL_PX, the room grid's rule: a part is
 *  drawn with the coarsest of these warp meshes (cells per side) whose cells come out at
 *  most MESH_CELL_PX output pixels wide. SwiftShader, like llvmpipe, pays per small
 *  triangle (and per 2 x 2 pixel block a triangle edge crosses): at 640x480 a bundled
 *  set's parts are 100-150 px wide, so 8 x 8 instead of 32 x 32, about half the GPU
 *  time of a frame. A coarser mesh is the dense one's every (32 / n)-th vertex: its
 *  offsets are exactly those of WarpTables.build(grid=(n, n)). The cost: a strongly
 *  warped eye (lids, pupil) comes out a little differently at a few hundred pixels. */
export const MESH_LEVELS = [8, 16, 32];
export const MESH_CELL_PX = 20;

/** The mesh level (cells per side) for a part of `size` [w, h] shown at `scale`. */
export function meshLevel(levels, size, scale) {
  const shown = Math.max(...size) * scale;
  const fitting = levels.filter((n) => shown / n <= MESH_CELL_PX);
  return fitting.length ? Math.min(...fitting) : Math.max(...levels);
}

/** offsets (D, D, A, R+1, C+1, 2) -> the same at every `step`-th vertex of each axis. */
function subsampleOffsets(full, blocks, rows, cols, step) {
  const r = rows / step, c = cols / step;
  const out = new Float32Array(blocks * (r + 1) * (c + 1) * 2);
  const fullBlock = (rows + 1) * (cols + 1) * 2;
  let at = 0;
  for (let b = 0; b < blocks; b++) {
    for (let i = 0; i <= r; i++) {
      for (let j = 0; j <= c; j++) {
        const from = b * fullBlock + ((i * step) * (cols + 1) + j * step) * 2;
        out[at++] = full[from];
        out[at++] = full[from + 1];
      }
    }
  }
  return out;
}

/** part.vert's attribute locations (fixed: every part program shares the vertex arrays). */
const POSITION = 0, SOURCES = [1, 2, 3];

/** part.frag compiled for 1, 2 and 3 drawings of weight > 0 (its DRAWINGS), without and
 *  with the head drawn over in the same pass (its HEAD), by `${drawings}/${head}`. */
function partPrograms(gl, vertexText, fragmentText) {
  const programs = new Map();
  for (const head of [0, 1]) {
    for (const n of [1, 2, 3]) {
      const defines = `#define DRAWINGS ${n}\n#define HEAD ${head}\n`;
      const text = fragmentText.replace(/^(#version[^\n]*\n)/, `$1${defines}`);
      programs.set(`${n}/${head}`, compile(gl, vertexText, text));
    }
  }
  return programs;
}

/** One density of a part's warp mesh: its vertices, offsets, buffers and vertex array. */
class PartMesh {
  constructor(gl, size, rows, cols, offsets) {
    const [w, h] = size;
    this.rows = rows;
    this.vertices = (rows + 1) * (cols + 1);
    this.offsets = offsets;
    this.grid = meshGrid(w, h, rows, cols);
    this.sources = new Float32Array(this.vertices * 6);
    this.scratch = new Float32Array(this.vertices * 2);
    this.vao = gl.createVertexArray();
    gl.bindVertexArray(this.vao);
    const positions = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, positions);
    gl.bufferData(gl.ARRAY_BUFFER, this.grid, gl.STATIC_DRAW);
    gl.enableVertexAttribArray(POSITION);
    gl.vertexAttribPointer(POSITION, 2, gl.FLOAT, false, 0, 0);
    this.sourceBuffer = gl.createBuffer();
    gl.bindBuffer(gl.ARRAY_BUFFER, this.sourceBuffer);
    gl.bufferData(gl.ARRAY_BUFFER, this.sources.byteLength, gl.DYNAMIC_DRAW);
    SOURCES.forEach((location, k) => {
      gl.enableVertexAttribArray(location);
      gl.vertexAttribPointer(location, 2, gl.FLOAT, false, 24, 8 * k);
    });
    const indices = stripIndices(rows, cols);
    this.indexCount = indices.length;
    gl.bindBuffer(gl.ELEMENT_ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ELEMENT_ARRAY_BUFFER, indices, gl.STATIC_DRAW);
    gl.bindVertexArray(null);
  }
}

class PartGL {
  constructor(gl, entry, images, tables) {
    this.entry = entry;
    this.mapping = new Mapping(entry.mapping);
    const [x, y, w, h] = entry.region;
    this.viewport = [x, y, w, h];
    this.size = [w, h];
    const [rows, cols] = entry.grid;
    const count = entry.textures.length;
    this.count = count;
    this.alphas = entry.alphas;
    const layers = new Uint8Array(w * h * 4 * count);
    images.forEach((image, d) => layers.set(image.data, d * w * h * 4));
    this.texture = gl.createTexture();
    gl.bindTexture(gl.TEXTURE_2D_ARRAY, this.texture);
    gl.texImage3D(gl.TEXTURE_2D_ARRAY, 0, gl.RGBA8, w, h, count, 0, gl.RGBA, gl.UNSIGNED_BYTE, layers);
    setFilter(gl, gl.TEXTURE_2D_ARRAY, gl.LINEAR);
    const blocks = count * count * this.alphas;
    const full = new Float32Array(tables, entry.offsets.byte_offset, blocks * (rows + 1) * (cols + 1) * 2);
    // the dense mesh, and each coarser level that divides it evenly
    this.meshes = new Map();
    for (const n of [...MESH_LEVELS.filter((n) => n < rows), rows]) {
      if (rows % n || cols % n || (n !== rows && rows / n !== cols / n)) continue;
      const step = rows / n;
      const offsets = step === 1 ? full : subsampleOffsets(full, blocks, rows, cols, step);
      this.meshes.set(n, new PartMesh(gl, this.size, n, cols / step, offsets));
    }
    this.mesh = this.meshes.get(rows);
    this.layers = [0, 0, 0];
    this.weights = [1, 0, 0];
    this.drawings = 1; // how many of the three have a weight > 0 (first in layers, weights)
    this.inputs = null; // the values the last prepare() saw (same values: same frame)
    this.version = 0; // changes whenever what prepare() made does
  }

  /** Use the mesh of `level` cells per side (one of this.meshes) from the next prepare. */
  useLevel(level) {
    const mesh = this.meshes.get(level) ?? this.meshes.get(this.entry.grid[0]);
    if (mesh !== this.mesh) {
      this.mesh = mesh;
      this.inputs = null;
    }
  }

  /** WarpTables.offset(i, j, alpha), added into `out` (V x 2). */
  _addOffset(i, j, alpha, out) {
    const steps = this.alphas - 1;
    const x = Math.min(Math.max(alpha, 0), 1) * steps;
    const m = Math.min(Math.floor(x), steps - 1);
    const f = Math.fround(x - m);
    const n = this.mesh.vertices * 2;
    const at = ((i * this.count + j) * this.alphas + m) * n;
    const table = this.mesh.offsets;
    for (let v = 0; v < n; v++) out[v] += (1 - f) * table[at + v] + f * table[at + n + v];
  }

  /** The CPU side of a frame (receiver.gl._PartGL.prepare); nothing when the part's
   *  parameters are those of the last call. The drawings of weight > 0 come first (their
   *  sources in source0.., their layers and weights); the rest are left out. */
  prepare(values) {
    const inputs = this.entry.indices.map((i) => values[i]);
    if (this.inputs !== null && inputs.every((v, i) => v === this.inputs[i])) return;
    this.inputs = inputs;
    this.version++;
    const blend = this.mapping.blend(inputs);
    const mesh = this.mesh;
    const n = mesh.vertices, grid = mesh.grid, sources = mesh.sources, acc = mesh.scratch;
    const used = [0, 1, 2].filter((k) => blend.weights[k] > 0);
    if (used.length === 0) used.push(0);
    used.forEach((k, slot) => {
      acc.fill(0);
      for (const [j, w] of others(blend, k)) {
        if (j !== blend.indices[k] && w > 0) this._addOffset(blend.indices[k], j, w, acc);
      }
      for (let v = 0; v < n; v++) {
        sources[v * 6 + slot * 2] = grid[v * 2] + acc[v * 2];
        sources[v * 6 + slot * 2 + 1] = grid[v * 2 + 1] + acc[v * 2 + 1];
      }
    });
    const pad = (values) => [...values, 0, 0].slice(0, 3);
    this.drawings = used.length;
    this.layers = pad(used.map((k) => blend.indices[k]));
    this.weights = pad(used.map((k) => blend.weights[k]));
    this.uploaded = false;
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
    this.partPrograms = partPrograms(gl, shaders["part.vert"], shaders["part.frag"]);
    this.quadProgram = compile(gl, shaders["quad.vert"], shaders["quad.frag"]);
    this.parts = this.manifest.parts.map((entry) => new PartGL(gl, entry,
      entry.textures.map((name) => artset.images[name]), artset.tables));
    const [cw, ch] = this.manifest.canvas;
    this.heads = this.manifest.heads.map((name) =>
      texture2D(gl, cw, ch, artset.images[name].data, gl.NEAREST));
    // One canvas per head. Outside the parts' regions a canvas is the head alone and never
    // changes, so a frame redraws only the regions of the parts that changed (_drawCanvas).
    this.canvases = this.heads.map(() => {
      const texture = texture2D(gl, cw, ch, null, gl.LINEAR);
      const fbo = gl.createFramebuffer();
      gl.bindFramebuffer(gl.FRAMEBUFFER, fbo);
      gl.framebufferTexture2D(gl.FRAMEBUFFER, gl.COLOR_ATTACHMENT0, gl.TEXTURE_2D, texture, 0);
      return { texture, fbo, primed: false, versions: this.manifest.parts.map(() => -1) };
    });
    gl.bindFramebuffer(gl.FRAMEBUFFER, null);
    this.quadVao = this._cornerArray(Float32Array.from([0, 0, 1, 0, 0, 1, 1, 1]));
    const bands = contentBands(this.manifest, this.manifest.heads.map((name) => artset.images[name]));
    this.bandVertices = bands.length / 2;
    this.bandVao = this._cornerArray(bands);
  }

  _cornerArray(corners) {
    const gl = this.gl;
    const vao = gl.createVertexArray();
    gl.bindVertexArray(vao);
    gl.bindBuffer(gl.ARRAY_BUFFER, gl.createBuffer());
    gl.bufferData(gl.ARRAY_BUFFER, corners, gl.STATIC_DRAW);
    const corner = this.quadProgram.attribute("corner");
    gl.enableVertexAttribArray(corner);
    gl.vertexAttribPointer(corner, 2, gl.FLOAT, false, 0, 0);
    gl.bindVertexArray(null);
    return vao;
  }

  /** Draw the frame for ten physical values (NaN -> neutral); head heads[frame % n]. */
  render(params, frameIndex) {
    const neutral = this.manifest.params.neutral;
    const values = Array.from(params, (v, i) => (Number.isFinite(v) ? v : neutral[i]));
    const gl = this.gl;
    const width = gl.drawingBufferWidth, height = gl.drawingBufferHeight;
    const matrix = canvasToOutput(this.manifest, values, width, height);
    const scale = Math.hypot(matrix[0][0], matrix[0][1]);
    for (const part of this.parts) {
      part.useLevel(meshLevel([...part.meshes.keys()], part.size, scale));
      part.prepare(values);
    }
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
    gl.bindVertexArray(this.bandVao);
    gl.drawArrays(gl.TRIANGLES, 0, this.bandVertices);
    gl.bindVertexArray(null);
  }

  /** Bring the offscreen canvas of head heads[frame % n] up to date; it. Each canvas
   *  remembers which version of each part it holds: only a part that changed since is
   *  redrawn (its region cleared, every part reaching into it drawn, the head over them,
   *  all scissored to the region), the same pixels as clearing and drawing it all. */
  _drawCanvas(frameIndex) {
    const gl = this.gl;
    const count = this.heads.length;
    const head = ((frameIndex % count) + count) % count;
    const canvas = this.canvases[head];
    gl.bindFramebuffer(gl.FRAMEBUFFER, canvas.fbo);
    gl.clearColor(0, 0, 0, 0);
    if (!canvas.primed) {
      gl.viewport(0, 0, ...this.manifest.canvas);
      gl.clear(gl.COLOR_BUFFER_BIT);
      this._drawHead(head);
      canvas.primed = true;
    }
    const stale = this.parts.filter((part, p) => canvas.versions[p] !== part.version);
    if (stale.length === 0) return canvas;
    gl.enable(gl.SCISSOR_TEST);
    for (const part of stale) {
      gl.scissor(...part.viewport);
      const overlapping = this.parts.filter((other) => overlaps(other.viewport, part.viewport));
      if (overlapping.length === 1) {
        this._drawParts([part], head); // its mesh covers its region: every pixel written
        continue;
      }
      gl.clear(gl.COLOR_BUFFER_BIT);
      this._drawParts(overlapping);
      this._drawHead(head);
    }
    gl.disable(gl.SCISSOR_TEST);
    this.parts.forEach((part, p) => { canvas.versions[p] = part.version; });
    return canvas;
  }

  /** `parts` (prepared) onto the bound canvas, within the scissor if set; with `head`
   *  (an index of this.heads), each part written with that head over it, not blended. */
  _drawParts(parts, head = null) {
    const gl = this.gl;
    if (head !== null) {
      gl.disable(gl.BLEND);
      gl.activeTexture(gl.TEXTURE1);
      gl.bindTexture(gl.TEXTURE_2D, this.heads[head]);
    }
    gl.activeTexture(gl.TEXTURE0);
    for (const part of parts) {
      const mesh = part.mesh;
      const program = this.partPrograms.get(`${part.drawings}/${head === null ? 0 : 1}`);
      const u = program.uniforms;
      gl.useProgram(program.program);
      gl.viewport(...part.viewport);
      gl.uniform1i(u.drawings, 0);
      if (head !== null) gl.uniform1i(u.head, 1);
      gl.uniform2f(u.part_size, ...part.size);
      gl.uniform2f(u.inverse_size, 1 / part.size[0], 1 / part.size[1]);
      gl.uniform3f(u.layers, ...part.layers);
      gl.uniform3f(u.weights, ...part.weights);
      gl.uniform3f(u.full, ...part.weights.map((w) => Math.min(1, w / INK_FULL_WEIGHT)));
      gl.bindTexture(gl.TEXTURE_2D_ARRAY, part.texture);
      if (!part.uploaded) {
        gl.bindBuffer(gl.ARRAY_BUFFER, mesh.sourceBuffer);
        gl.bufferSubData(gl.ARRAY_BUFFER, 0, mesh.sources);
        part.uploaded = true;
      }
      gl.bindVertexArray(mesh.vao);
      gl.drawElements(gl.TRIANGLE_STRIP, mesh.indexCount, gl.UNSIGNED_INT, 0);
    }
    gl.bindVertexArray(null);
    gl.enable(gl.BLEND);
  }

  /** The head over the bound canvas (NEAREST: a 1:1 copy), within the scissor if set. */
  _drawHead(head) {
    const gl = this.gl;
    const [cw, ch] = this.manifest.canvas;
    const quad = this.quadProgram;
    gl.viewport(0, 0, cw, ch);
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
