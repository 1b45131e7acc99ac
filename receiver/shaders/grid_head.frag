#version 330
// The head over the face's parts: a premultiplied, mipmapped texture (LOD bias -1 with
// LINEAR_MIPMAP_NEAREST: the full-size drawing, bilinear, down to 0.35 of its size). A pixel is dropped when its centre maps outside
// the canvas (the reference's rule) or outside its band's rows, or lies outside the cell.
uniform sampler2D image;
uniform vec2 source_size;

in vec2 v_source;
flat in vec4 v_cell;
flat in vec2 v_band;

out vec4 colour;

void main() {
    if (any(lessThan(gl_FragCoord.xy, v_cell.xy)) || any(greaterThanEqual(gl_FragCoord.xy, v_cell.zw))
        || any(lessThan(v_source, vec2(0.0))) || any(greaterThanEqual(v_source, source_size))
        || v_source.y < v_band.x || v_source.y >= v_band.y) {
        discard;
    }
    colour = texture(image, v_source / source_size, -1.0);
}
