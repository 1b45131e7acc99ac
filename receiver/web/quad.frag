#version 300 es
// receiver/shaders/quad.frag for WebGL2: copy a premultiplied texture (blending makes it
// go "over"); with `clip`, drop the pixels whose centre maps outside the source.
precision highp float;

uniform sampler2D image;
uniform vec2 source_size;
uniform bool clip;

in vec2 source;

out vec4 colour;

void main() {
    if (clip && (any(lessThan(source, vec2(0.0))) || any(greaterThanEqual(source, source_size)))) {
        discard;
    }
    colour = texture(image, source / source_size);
}
