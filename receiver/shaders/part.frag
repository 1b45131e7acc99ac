#version 330
// The 3-way blend: a weighted sum of three premultiplied, bilinearly sampled
// (GL_LINEAR, CLAMP_TO_EDGE) drawings of the part (receiver.reference stage 3).
uniform sampler2DArray drawings;  // every drawing of the part, premultiplied RGBA8
uniform vec3 layers;               // the three drawings' layers
uniform vec3 weights;              // their weights (>= 0, sum 1)

in vec2 uv0;
in vec2 uv1;
in vec2 uv2;

out vec4 colour;

void main() {
    colour = weights.x * texture(drawings, vec3(uv0, layers.x))
           + weights.y * texture(drawings, vec3(uv1, layers.y))
           + weights.z * texture(drawings, vec3(uv2, layers.z));
}
