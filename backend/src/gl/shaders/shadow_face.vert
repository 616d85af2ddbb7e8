#version 450 core
// One face of a hemicube or cube map, or an orthographic map (gl/shadow_maps.h): perspective along
// axis_a with film axes axis_b, axis_c (film t maps [t_lo, 1] to the viewport by t_map), reversed z.
layout(location = 0) in vec3 position;

uniform vec3 origin, axis_a, axis_b, axis_c;
uniform vec2 t_map;  // y_ndc = t * t_map.x + t_map.y
uniform float near_plane;
uniform bool orthographic;
uniform float extent;  // orthographic: half the side covered; the depth range is 2 extent

out vec3 offset;  // position - origin: interpolated exactly (perspective-correct)

void main() {
    offset = position - origin;
    const float w = dot(offset, axis_a), s = dot(offset, axis_b), t = dot(offset, axis_c);
    if (orthographic)
        gl_Position = vec4(s / extent, t / extent, 1.0 - w / (2.0 * extent), 1.0);
    else
        gl_Position = vec4(s, t * t_map.x + t_map.y * w, near_plane, w);
}
