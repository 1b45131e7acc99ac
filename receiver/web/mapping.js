// The expression mapping of one part, as receiver.mapping.PartMapping.blend computes it:
// the query (k physical values) projected onto the training points' two principal axes,
// then barycentric weights in the Delaunay triangle that holds it (or on the nearest
// hull edge), a position on a line (linear mode), or the one drawing (nearest mode).
// The data comes precomputed from receiver/web_export.py (manifest "mapping").

export class Mapping {
  constructor(data) {
    this.data = data;
    this.mode = data.mode;
  }

  /** values: k physical values -> {indices: [3], weights: [3]} (weights >= 0, sum 1). */
  blend(values) {
    const d = this.data;
    if (this.mode === "delaunay") return this._delaunay(values);
    if (this.mode === "linear") return this._linear(values);
    return { indices: [d.only, d.only, d.only], weights: [1, 0, 0] };
  }

  _project(values) {
    const d = this.data;
    let y0 = 0, y1 = 0;
    for (let i = 0; i < d.mean.length; i++) {
      const value = values[i];
      if (Number.isNaN(value)) continue;
      const offset = Math.min(Math.max(value - d.mean[i], -d.reach[i]), d.reach[i]);
      y0 += offset * d.coeff[0][i];
      y1 += offset * d.coeff[1][i];
    }
    return [y0, y1];
  }

  _delaunay(values) {
    const d = this.data;
    const [y0, y1] = this._project(values);
    let best = -1, bestWorst = -Infinity, bestBary = [0, 0, 0];
    for (let t = 0; t < d.tris.length; t++) {
      const [ox, oy, a, b, c, e] = d.tris[t];
      const l1 = a * (y0 - ox) + b * (y1 - oy);
      const l2 = c * (y0 - ox) + e * (y1 - oy);
      const l0 = 1.0 - l1 - l2;
      const worst = Math.min(l0, l1, l2);
      if (worst > bestWorst) { best = t; bestWorst = worst; bestBary = [l0, l1, l2]; }
    }
    if (bestWorst < -d.inside_eps) return this._hull(y0, y1);
    const clipped = bestBary.map((w) => Math.max(w, 0.0));
    const total = clipped[0] + clipped[1] + clipped[2];
    return { indices: d.triangles[best].slice(), weights: clipped.map((w) => w / total) };
  }

  _hull(y0, y1) {
    const d = this.data;
    let best = 0, bestGap = Infinity, bestT = 0;
    for (let e = 0; e < d.hull.length; e++) {
      const [ax, ay, dx, dy, len2] = d.hull[e];
      const rx = y0 - ax, ry = y1 - ay;
      const t = Math.min(Math.max((rx * dx + ry * dy) / len2, 0.0), 1.0);
      const gap = (rx - t * dx) ** 2 + (ry - t * dy) ** 2;
      if (gap < bestGap) { best = e; bestGap = gap; bestT = t; }
    }
    const weights = [0, 0, 0];
    const [slotA, slotB] = d.hull_slots[best];
    weights[slotA] = 1.0 - bestT;
    weights[slotB] = bestT;
    return { indices: d.triangles[d.hull_tri[best]].slice(), weights };
  }

  _linear(values) {
    const d = this.data;
    const [y0, y1] = this._project(values);
    const s = (y0 - d.origin[0]) * d.direction[0] + (y1 - d.origin[1]) * d.direction[1];
    const pos = d.positions;
    let seg = 0;
    while (seg + 1 < pos.length && pos[seg + 1] <= s) seg++; // searchsorted(right) - 1
    seg = Math.min(Math.max(seg, 0), pos.length - 2);
    const t = Math.min(Math.max((s - pos[seg]) / (pos[seg + 1] - pos[seg]), 0.0), 1.0);
    const a = d.indices[seg], b = d.indices[seg + 1];
    return { indices: [a, b, b], weights: [1.0 - t, t, 0.0] };
  }
}

/** receiver.mapping.Blend.others: the other entries (j, w) of a blend for position k. */
export function others(blend, k) {
  const i = blend.indices[k];
  const out = [];
  for (let p = 0; p < 3; p++) {
    if (p !== k && blend.indices[p] !== i) out.push([blend.indices[p], blend.weights[p]]);
  }
  return out;
}
