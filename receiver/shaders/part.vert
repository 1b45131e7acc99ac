#version 330
// One part (eyes or mouths) as the quad mesh of receiver.warp.WarpTables.
// position: the mesh vertex in the part's own pixels (x right, y down, origin at the
// top-left corner; destination space). source0..2: where that vertex samples drawings
// 0..2 of the blend (grid + texcoord_offsets), same units.
// No y flip anywhere: image row 0 is framebuffer row 0, so a readback is top-first.
in vec2 position;
in vec2 source0;
in vec2 source1;
in vec2 source2;

uniform vec2 part_size;  // (w, h) of the part's drawings = the viewport

out vec2 uv0;
out vec2 uv1;
out vec2 uv2;

void main() {
    uv0 = source0 / part_size;
    uv1 = source1 / part_size;
    uv2 = source2 / part_size;
    gl_Position = vec4(position / part_size * 2.0 - 1.0, 0.0, 1.0);
}
