#version 300 es
// receiver/shaders/part.vert for WebGL2: one part as the quad mesh of the warp tables.
// position: the mesh vertex in the part's pixels (x right, y down, origin top-left);
// source0..2: where it samples the blend's three drawings (grid + texcoord offsets).
// No y flip: image row 0 is framebuffer row 0 of the (offscreen) canvas.
in vec2 position;
in vec2 source0;
in vec2 source1;
in vec2 source2;

uniform vec2 part_size;

out vec2 uv0;
out vec2 uv1;
out vec2 uv2;

void main() {
    uv0 = source0 / part_size;
    uv1 = source1 / part_size;
    uv2 = source2 / part_size;
    gl_Position = vec4(position / part_size * 2.0 - 1.0, 0.0, 1.0);
}
