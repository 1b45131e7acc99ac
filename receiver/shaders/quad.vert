#version 330
// A textured rectangle: corner (0..1, 0..1) of a source image of `source_size` pixels,
// placed by `transform` (2x3, source pixels -> target pixels) into a target of
// `target_size` pixels. Used for the head (identity onto the canvas), the canvas (the
// face's translation, rotation and scale onto the output) and a background image.
in vec2 corner;

uniform vec2 source_size;
uniform vec2 target_size;
uniform mat3x2 transform;  // column-major: (a, b), (c, d), (tx, ty)

out vec2 uv;

void main() {
    uv = corner;
    vec2 target = transform * vec3(corner * source_size, 1.0);
    gl_Position = vec4(target / target_size * 2.0 - 1.0, 0.0, 1.0);
}
