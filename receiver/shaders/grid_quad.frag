#version 330
// Sample one face's canvas out of the shared atlas (premultiplied; blending
// (ONE, ONE_MINUS_SRC_ALPHA) makes it go "over"), dropping pixels outside it.
uniform sampler2D image;
uniform vec2 source_size;
uniform vec2 source_origin;
uniform vec2 atlas_size;

in vec2 source;

out vec4 colour;

void main() {
    if (any(lessThan(source, vec2(0.0))) || any(greaterThanEqual(source, source_size))) {
        discard;
    }
    colour = texture(image, (source_origin + source) / atlas_size);
}
