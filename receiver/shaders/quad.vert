#version 330
// A textured rectangle: a source image of `source_size` pixels, placed by `transform`
// (2x3, source pixels -> target pixels) into a target of `target_size` pixels. Used for
// the head (identity onto the canvas), the canvas (the face's scale, rotation and
// translation onto the output) and a background image.
// `margin` grows the rectangle by that many source pixels on every side; with `clip`
// the fragment shader then keeps exactly the pixels whose centre maps into the source
// (0 <= x < w, 0 <= y < h: receiver.reference's rule) instead of leaving the choice to
// the rasteriser's sub-pixel snapping of the rectangle's edges.
in vec2 corner;  // (0..1, 0..1)

uniform vec2 source_size;
uniform vec2 target_size;
uniform mat3x2 transform;  // column-major: (a, b), (c, d), (tx, ty)
uniform float margin;

out vec2 source;  // position in source pixels (x right, y down, origin top-left corner)

void main() {
    source = corner * (source_size + 2.0 * margin) - margin;
    vec2 target = transform * vec3(source, 1.0);
    gl_Position = vec4(target / target_size * 2.0 - 1.0, 0.0, 1.0);
}
