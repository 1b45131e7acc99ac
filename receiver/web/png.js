// PNG decoding without the browser's image pipeline: the art set's textures hold
// premultiplied RGBA8 bytes that must reach WebGL exactly as written (no colour
// management, no premultiplication by the browser). Inflate is the browser's own
// DecompressionStream; this file undoes the PNG row filters.
// Supports what receiver.images.encode_png writes and a little more: 8-bit RGBA (6) or
// RGB (2), not interlaced, every filter type.

const SIGNATURE = [137, 80, 78, 71, 13, 10, 26, 10];

async function inflate(bytes) {
  const stream = new Blob([bytes]).stream().pipeThrough(new DecompressionStream("deflate"));
  return new Uint8Array(await new Response(stream).arrayBuffer());
}

function chunks(bytes) {
  const view = new DataView(bytes.buffer, bytes.byteOffset, bytes.byteLength);
  const found = { idat: [] };
  let at = 8;
  while (at + 8 <= bytes.length) {
    const length = view.getUint32(at);
    const type = String.fromCharCode(...bytes.subarray(at + 4, at + 8));
    const body = bytes.subarray(at + 8, at + 8 + length);
    if (type === "IHDR") found.ihdr = body;
    else if (type === "IDAT") found.idat.push(body);
    else if (type === "IEND") break;
    at += 12 + length;
  }
  return found;
}

function paeth(a, b, c) {
  const p = a + b - c;
  const pa = Math.abs(p - a), pb = Math.abs(p - b), pc = Math.abs(p - c);
  if (pa <= pb && pa <= pc) return a;
  return pb <= pc ? b : c;
}

function unfilter(raw, width, height, channels) {
  const stride = width * channels;
  const out = new Uint8Array(stride * height);
  for (let r = 0; r < height; r++) {
    const filter = raw[r * (stride + 1)];
    const src = r * (stride + 1) + 1, dst = r * stride, up = dst - stride;
    for (let i = 0; i < stride; i++) {
      const x = raw[src + i];
      const a = i >= channels ? out[dst + i - channels] : 0;
      const b = r > 0 ? out[up + i] : 0;
      const c = r > 0 && i >= channels ? out[up + i - channels] : 0;
      let v;
      switch (filter) {
        case 0: v = x; break;
        case 1: v = x + a; break;
        case 2: v = x + b; break;
        case 3: v = x + ((a + b) >> 1); break;
        case 4: v = x + paeth(a, b, c); break;
        default: throw new Error(`PNG row ${r}: unknown filter ${filter}`);
      }
      out[dst + i] = v & 255;
    }
  }
  return out;
}

/** PNG bytes -> {width, height, data: Uint8Array RGBA, rows top first}. */
export async function decodePNG(buffer) {
  const bytes = new Uint8Array(buffer);
  if (!SIGNATURE.every((v, i) => bytes[i] === v)) throw new Error("not a PNG file");
  const { ihdr, idat } = chunks(bytes);
  if (!ihdr) throw new Error("PNG without IHDR");
  const head = new DataView(ihdr.buffer, ihdr.byteOffset, ihdr.byteLength);
  const width = head.getUint32(0), height = head.getUint32(4);
  const depth = ihdr[8], colour = ihdr[9], interlace = ihdr[12];
  if (depth !== 8 || (colour !== 6 && colour !== 2) || interlace !== 0) {
    throw new Error(`PNG depth ${depth} colour type ${colour} interlace ${interlace}: unsupported`);
  }
  const joined = new Uint8Array(idat.reduce((n, c) => n + c.length, 0));
  let at = 0;
  for (const c of idat) { joined.set(c, at); at += c.length; }
  const channels = colour === 6 ? 4 : 3;
  const pixels = unfilter(await inflate(joined), width, height, channels);
  if (channels === 4) return { width, height, data: pixels };
  const rgba = new Uint8Array(width * height * 4);
  for (let p = 0; p < width * height; p++) {
    rgba.set(pixels.subarray(p * 3, p * 3 + 3), p * 4);
    rgba[p * 4 + 3] = 255;
  }
  return { width, height, data: rgba };
}
