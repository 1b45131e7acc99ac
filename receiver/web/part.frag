#version 300 es
// receiver/shaders/part.frag for WebGL2 (the same maths; keep the two in step): the 3-way
// "ink" blend of receiver.reference.blend_samples, each drawing sampled crisply
// (sample_crisp). Each drawing's candidate c = D + f (s - D), D the weighted sum,
// f = min(1, w / INK_FULL_WEIGHT); per pixel the darker candidate wins (softmax of
// darkness = alpha - luminance, INK_CONTRAST per unit, gated by f).
//
// Specialised by DRAWINGS (renderer.js compiles 1, 2 and 3): how many of the three
// drawings have a weight > 0, those first. A drawing of weight 0 adds nothing (no
// share of D, f = 0: no vote), so leaving it out is the same blend; SwiftShader runs
// both sides of a branch, so a uniform test would not save its samples and maths. The
// per-part factors (f, the texture's size) are uniforms, worked out once per draw.
//
// HEAD 1 (a part no other part overlaps): the head goes over the part in this pass, as
// its own pass would ("over", premultiplied), from the head's texel at this canvas pixel;
// the part's region needs no clear, no blending and no pass of the head's.
precision highp float;
precision highp sampler2DArray;
#ifndef DRAWINGS
#define DRAWINGS 3
#endif
#ifndef HEAD
#define HEAD 0
#endif
uniform sampler2DArray drawings;  // every drawing of the part, premultiplied RGBA8
uniform vec3 layers;               // the drawings' layers (those of weight > 0 first)
uniform vec3 weights;              // their weights (>= 0, sum 1)
uniform vec3 full;                 // f = min(1, weights / INK_FULL_WEIGHT)
uniform vec2 inverse_size;         // 1 / the drawings' size in texels
uniform bool dissolve;             // false (default): the ink blend
#if HEAD
uniform sampler2D head;            // the head, canvas-sized (the framebuffer's pixels)
#endif

in vec2 texel0;  // the sample points in texels (centres at integers: part.vert)
in vec2 texel1;
in vec2 texel2;

out vec4 colour;

const float CRISP = 2.5;
const float INK_CONTRAST = 60.0;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);

// GL_LINEAR (CLAMP_TO_EDGE) at a point moved so the fraction between texels is CRISP
// times steeper: t = clamp((fraction - 0.5) CRISP + 0.5, 0, 1).
vec4 crisp(vec2 texel, float layer) {
    vec2 cell = floor(texel);
    vec2 t = clamp((texel - cell) * CRISP + (0.5 - 0.5 * CRISP), 0.0, 1.0);
    return texture(drawings, vec3((cell + t + 0.5) * inverse_size, layer));
}

float darkness(vec4 c) {
    return c.a - dot(c.rgb, LUMA);
}

vec4 part() {
#if DRAWINGS == 1
    return crisp(texel0, layers.x);  // D = s, f = 1: the drawing itself
#elif DRAWINGS == 2
    vec4 s0 = crisp(texel0, layers.x);
    vec4 s1 = crisp(texel1, layers.y);
    vec4 mixed = weights.x * s0 + weights.y * s1;
    if (dissolve) {
        return mixed;
    }
    vec4 c0 = mixed + full.x * (s0 - mixed);
    vec4 c1 = mixed + full.y * (s1 - mixed);
    vec2 dark = vec2(darkness(c0), darkness(c1));
    vec2 votes = full.xy * exp(INK_CONTRAST * (dark - max(dark.x, dark.y)));
    return (votes.x * c0 + votes.y * c1) / (votes.x + votes.y);
#else
    vec4 s0 = crisp(texel0, layers.x);
    vec4 s1 = crisp(texel1, layers.y);
    vec4 s2 = crisp(texel2, layers.z);
    vec4 mixed = weights.x * s0 + weights.y * s1 + weights.z * s2;
    if (dissolve) {
        return mixed;
    }
    vec4 c0 = mixed + full.x * (s0 - mixed);
    vec4 c1 = mixed + full.y * (s1 - mixed);
    vec4 c2 = mixed + full.z * (s2 - mixed);
    vec3 dark = vec3(darkness(c0), darkness(c1), darkness(c2));
    vec3 votes = full * exp(INK_CONTRAST * (dark - max(max(dark.x, dark.y), dark.z)));
    return (votes.x * c0 + votes.y * c1 + votes.z * c2) / (votes.x + votes.y + votes.z);
#endif
}

void main() {
#if HEAD
    vec4 over = texelFetch(head, ivec2(gl_FragCoord.xy), 0);
    colour = over + (1.0 - over.a) * part();
#else
    colour = part();
#endif
}
