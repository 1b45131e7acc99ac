#version 330
// Every face's head (one art set, one head drawing) in one draw: per face a few bands
// of two triangles covering the head drawings' pixels (receiver.gl.head_bands).
// position: output pixels (the face's pose applied on the CPU); source: canvas pixels;
// cell: the face's clip rectangle (x0, y0, x1, y1 output pixels); band: the canvas rows
// [y0, y1) this band draws.
in vec2 position;
in vec2 source;
in vec4 cell;
in vec2 band;

uniform vec2 target_size;

out vec2 v_source;
flat out vec4 v_cell;
flat out vec2 v_band;

void main() {
    v_source = source;
    v_cell = cell;
    v_band = band;
    gl_Position = vec4(position / target_size * 2.0 - 1.0, 0.0, 1.0);
}
