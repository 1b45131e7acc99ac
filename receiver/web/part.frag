#version 300 es
// receiver/shaders/part.frag for WebGL2: the 3-way blend, a weighted sum of three
// premultiplied, bilinearly sampled (LINEAR, CLAMP_TO_EDGE) drawings of the part.
precision highp float;
precision highp sampler2DArray;

uniform sampler2DArray drawings;
uniform vec3 layers;
uniform vec3 weights;

in vec2 uv0;
in vec2 uv1;
in vec2 uv2;

out vec4 colour;

void main() {
    colour = weights.x * texture(drawings, vec3(uv0, layers.x))
           + weights.y * texture(drawings, vec3(uv1, layers.y))
           + weights.z * texture(drawings, vec3(uv2, layers.z));
}
