#version 330
// One face's canvas in the grid: a rectangle of `source_size` pixels that lies at
// `source_origin` in the shared canvas atlas (`atlas_size` pixels), placed by
// `transform` (2x3, canvas-atlas pixels of this face -> output pixels) into the output
// of `target_size` pixels. `margin` grows it by that many pixels on every side; the
// fragment shader keeps exactly the pixels whose centre maps into the face's canvas.
in vec2 corner;  // (0..1, 0..1)

uniform vec2 source_size;
uniform vec2 target_size;
uniform mat3x2 transform;  // column-major: (a, b), (c, d), (tx, ty)
uniform float margin;

out vec2 source;  // position in this face's canvas pixels (origin top-left corner)

void main() {
    source = corner * (source_size + 2.0 * margin) - margin;
    vec2 target = transform * vec3(source, 1.0);
    gl_Position = vec4(target / target_size * 2.0 - 1.0, 0.0, 1.0);
}
