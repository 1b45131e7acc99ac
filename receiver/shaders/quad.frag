#version 330
// Copy a premultiplied texture; blending (ONE, ONE_MINUS_SRC_ALPHA) makes it go "over".
// The texture's filter decides the sampling: NEAREST for the 1:1 head copy, LINEAR
// (CLAMP_TO_EDGE) for the canvas -> output transform.
uniform sampler2D image;

in vec2 uv;

out vec4 colour;

void main() {
    colour = texture(image, uv);
}
