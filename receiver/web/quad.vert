#version 300 es
// receiver/shaders/quad.vert for WebGL2: a source image of `source_size` pixels placed by
// `transform` (2x3, source px -> target px) into a target of `target_size` pixels, grown
// by `margin` source pixels on every side. `flip` is -1 for the page's own canvas (its
// row 0 is shown at the bottom), 1 for the offscreen canvas (row 0 = image row 0).
in vec2 corner;

uniform vec2 source_size;
uniform vec2 target_size;
uniform mat3x2 transform;
uniform float margin;
uniform float flip;

out vec2 source;

void main() {
    source = corner * (source_size + 2.0 * margin) - margin;
    vec2 target = transform * vec3(source, 1.0);
    vec2 clip = target / target_size * 2.0 - 1.0;
    gl_Position = vec4(clip.x, clip.y * flip, 0.0, 1.0);
}
