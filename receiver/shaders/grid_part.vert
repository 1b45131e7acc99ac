#version 330
// Every face's warped mesh of one part, in one draw (receiver.gl.GridRenderer).
// position: the vertex in output pixels (the face's pose applied on the CPU);
// uv0..2: where it samples the blend's three drawings (0..1 of the part's drawings);
// layers, weights: the blend (the same on every vertex of a face); cell: the face's
// clip rectangle (x0, y0, x1, y1 output pixels). No y flip: row 0 is framebuffer row 0.
in vec2 position;
in vec2 uv0;
in vec2 uv1;
in vec2 uv2;
in vec3 layers;
in vec3 weights;
in vec4 cell;

uniform vec2 target_size;

out vec2 v_uv0;
out vec2 v_uv1;
out vec2 v_uv2;
flat out vec3 v_layers;
flat out vec3 v_weights;
flat out vec4 v_cell;

void main() {
    v_uv0 = uv0;
    v_uv1 = uv1;
    v_uv2 = uv2;
    v_layers = layers;
    v_weights = weights;
    v_cell = cell;
    gl_Position = vec4(position / target_size * 2.0 - 1.0, 0.0, 1.0);
}
