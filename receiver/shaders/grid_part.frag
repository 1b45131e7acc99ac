#version 330
// The 3-way "ink" blend of part.frag (receiver.reference.blend_samples; premultiplied,
// mipmapped drawings, each sampled crisply on its full-size texel grid with the level of
// detail of the plain coordinate, bias -1), clipped to the face's cell; blending (ONE,
// ONE_MINUS_SRC_ALPHA) puts it "over" the output. A drawing of weight 0 is not sampled
// (the same on every pixel of a face: llvmpipe skips it) and takes no part in the blend.
uniform sampler2DArray drawings;
uniform bool dissolve;  // false (default): the ink blend; true: the plain weighted sum

in vec2 v_uv0;
in vec2 v_uv1;
in vec2 v_uv2;
flat in vec3 v_layers;
flat in vec3 v_weights;
flat in vec4 v_cell;

out vec4 colour;

const float CRISP = 2.5;
const float INK_FULL_WEIGHT = 0.3;
const float INK_CONTRAST = 60.0;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);

// texture(drawings, vec3(uv, layer), -1.0) at the crisp coordinate of reference.sample_crisp
vec4 crisp(vec2 uv, float layer, vec2 dx, vec2 dy) {
    vec2 size = vec2(textureSize(drawings, 0).xy);
    vec2 texel = uv * size - 0.5;
    vec2 cell = floor(texel);
    vec2 t = clamp((texel - cell - 0.5) * CRISP + 0.5, 0.0, 1.0);
    return textureGrad(drawings, vec3((cell + t + 0.5) / size, layer), dx, dy);
}

float darkness(vec4 c) {
    return c.a - dot(c.rgb, LUMA);
}

void main() {
    // derivatives first: the same for every pixel of a 2x2 quad, before any branch
    vec2 dx0 = 0.5 * dFdx(v_uv0), dy0 = 0.5 * dFdy(v_uv0);
    vec2 dx1 = 0.5 * dFdx(v_uv1), dy1 = 0.5 * dFdy(v_uv1);
    vec2 dx2 = 0.5 * dFdx(v_uv2), dy2 = 0.5 * dFdy(v_uv2);
    if (any(lessThan(gl_FragCoord.xy, v_cell.xy)) || any(greaterThanEqual(gl_FragCoord.xy, v_cell.zw))) {
        discard;
    }
    vec4 s0 = vec4(0.0), s1 = vec4(0.0), s2 = vec4(0.0);
    if (v_weights.x > 0.0) {
        s0 = crisp(v_uv0, v_layers.x, dx0, dy0);
    }
    if (v_weights.y > 0.0) {
        s1 = crisp(v_uv1, v_layers.y, dx1, dy1);
    }
    if (v_weights.z > 0.0) {
        s2 = crisp(v_uv2, v_layers.z, dx2, dy2);
    }
    vec4 mixed = v_weights.x * s0 + v_weights.y * s1 + v_weights.z * s2;
    if (dissolve) {
        colour = mixed;
        return;
    }
    vec3 f = min(vec3(1.0), v_weights / INK_FULL_WEIGHT);
    vec4 c0 = mixed + f.x * (s0 - mixed);
    vec4 c1 = mixed + f.y * (s1 - mixed);
    vec4 c2 = mixed + f.z * (s2 - mixed);
    vec3 dark = vec3(darkness(c0), darkness(c1), darkness(c2));
    vec3 votes = f * exp(INK_CONTRAST * (dark - max(max(dark.x, dark.y), dark.z)));
    colour = (votes.x * c0 + votes.y * c1 + votes.z * c2) / (votes.x + votes.y + votes.z);
}
