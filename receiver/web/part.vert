#version 300 es
// receiver/shaders/part.vert for WebGL2: one part as the quad mesh of the warp tables.
// position: the mesh vertex in the part's pixels (x right, y down, origin top-left);
// source0..2: where it samples the blend's three drawings (grid + texcoord offsets).
// No y flip: image row 0 is framebuffer row 0 of the (offscreen) canvas. The drawings
// are the part's size, so a source in part pixels is a texel position: texel0..2 are
// the sources - 0.5 (texel centres at integers), what part.frag's crisp sampling needs.
// Fixed locations: the programs of 1, 2 and 3 drawings (part.frag) share one vertex array.
layout(location = 0) in vec2 position;
layout(location = 1) in vec2 source0;
layout(location = 2) in vec2 source1;
layout(location = 3) in vec2 source2;

uniform vec2 part_size;

out vec2 texel0;
out vec2 texel1;
out vec2 texel2;

void main() {
    texel0 = source0 - 0.5;
    texel1 = source1 - 0.5;
    texel2 = source2 - 0.5;
    gl_Position = vec4(position / part_size * 2.0 - 1.0, 0.0, 1.0);
}
