#version 300 es
// receiver/shaders/part.frag for WebGL2 (keep the two the same): the 3-way "ink" blend
// of receiver.reference.blend_samples, each drawing sampled crisply (sample_crisp).
precision highp float;
precision highp sampler2DArray;
uniform sampler2DArray drawings;  // every drawing of the part, premultiplied RGBA8
uniform vec3 layers;               // the three drawings' layers
uniform vec3 weights;              // their weights (>= 0, sum 1)
uniform bool dissolve;             // false (default): the ink blend

in vec2 uv0;
in vec2 uv1;
in vec2 uv2;

out vec4 colour;

const float CRISP = 2.5;
const float INK_FULL_WEIGHT = 0.3;
const float INK_CONTRAST = 60.0;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);

vec4 crisp(vec2 uv, float layer, vec2 size) {
    vec2 texel = uv * size - 0.5;
    vec2 cell = floor(texel);
    vec2 t = clamp((texel - cell - 0.5) * CRISP + 0.5, 0.0, 1.0);
    return texture(drawings, vec3((cell + t + 0.5) / size, layer));
}

float darkness(vec4 c) {
    return c.a - dot(c.rgb, LUMA);
}

void main() {
    // A drawing of weight 0 adds nothing (f = 0, no vote): it is not sampled (the
    // weights are uniforms, so the branch is the same for every pixel).
    vec2 size = vec2(textureSize(drawings, 0).xy);
    vec4 s0 = weights.x > 0.0 ? crisp(uv0, layers.x, size) : vec4(0.0);
    vec4 s1 = weights.y > 0.0 ? crisp(uv1, layers.y, size) : vec4(0.0);
    vec4 s2 = weights.z > 0.0 ? crisp(uv2, layers.z, size) : vec4(0.0);
    vec4 mixed = weights.x * s0 + weights.y * s1 + weights.z * s2;
    if (dissolve) {
        colour = mixed;
        return;
    }
    vec3 f = min(vec3(1.0), weights / INK_FULL_WEIGHT);
    vec4 c0 = mixed + f.x * (s0 - mixed);
    vec4 c1 = mixed + f.y * (s1 - mixed);
    vec4 c2 = mixed + f.z * (s2 - mixed);
    vec3 dark = vec3(darkness(c0), darkness(c1), darkness(c2));
    vec3 votes = f * exp(INK_CONTRAST * (dark - max(max(dark.x, dark.y), dark.z)));
    colour = (votes.x * c0 + votes.y * c1 + votes.z * c2) / (votes.x + votes.y + votes.z);
}
