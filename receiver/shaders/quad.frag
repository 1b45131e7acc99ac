#version 330
// Copy a premultiplied texture; blending (ONE, ONE_MINUS_SRC_ALPHA) makes it go "over".
// The texture's filter decides the sampling: NEAREST for the 1:1 head copy, LINEAR
// (CLAMP_TO_EDGE) for the canvas -> output transform.
uniform sampler2D image;
uniform vec2 source_size;
uniform bool clip;  // drop pixels whose centre maps outside the source rectangle
uniform vec2 red;   // expressive rendering (receiver.expressive): red gain, green/blue loss

in vec2 source;

out vec4 colour;

void main() {
    if (clip && (any(lessThan(source, vec2(0.0))) || any(greaterThanEqual(source, source_size)))) {
        discard;
    }
    colour = texture(image, source / source_size);
    colour.r += red.x * (colour.a - colour.r);
    colour.gb *= 1.0 - red.y;
}
