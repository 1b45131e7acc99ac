#version 330
// The 3-way blend of part.frag (premultiplied, mipmapped drawings), clipped to the
// face's cell; blending (ONE, ONE_MINUS_SRC_ALPHA) puts it "over" the output. A drawing
// of weight 0 is not sampled (the same on every pixel of a face: llvmpipe skips it).
uniform sampler2DArray drawings;

in vec2 v_uv0;
in vec2 v_uv1;
in vec2 v_uv2;
flat in vec3 v_layers;
flat in vec3 v_weights;
flat in vec4 v_cell;

out vec4 colour;

void main() {
    if (any(lessThan(gl_FragCoord.xy, v_cell.xy)) || any(greaterThanEqual(gl_FragCoord.xy, v_cell.zw))) {
        discard;
    }
    colour = vec4(0.0);
    if (v_weights.x > 0.0) {
        colour += v_weights.x * texture(drawings, vec3(v_uv0, v_layers.x), -1.0);
    }
    if (v_weights.y > 0.0) {
        colour += v_weights.y * texture(drawings, vec3(v_uv1, v_layers.y), -1.0);
    }
    if (v_weights.z > 0.0) {
        colour += v_weights.z * texture(drawings, vec3(v_uv2, v_layers.z), -1.0);
    }
}
