#version 450 core
// A view of gl/raster_hits.h as a projection. Perspective (the camera of scene/pinhole_camera.h): a
// point at d = p - eye lands at film position (d.right / d.forward, d.up / d.forward), with right and
// up prescaled by 1/tan(half fov), so GL's pixel centres sample the same rays as
// PinholeCamera::ray(x + 0.5, y + 0.5). Orthographic: at (d.right, d.up), depth d.forward. Reversed z.
layout(location = 0) in vec3 position;

uniform vec3 eye, right, up, forward;
uniform float near_plane;
uniform bool orthographic;
uniform float depth_range;

out vec2 barycentric;  // (u, v) of vertices 1 and 2, as an Embree hit

void main() {
    const int corner = gl_VertexID % 3;
    barycentric = corner == 1 ? vec2(1.0, 0.0) : corner == 2 ? vec2(0.0, 1.0) : vec2(0.0);
    const vec3 d = position - eye;
    if (orthographic)
        gl_Position = vec4(dot(d, right), dot(d, up), 1.0 - dot(d, forward) / depth_range, 1.0);
    else
        gl_Position = vec4(dot(d, right), dot(d, up), near_plane, dot(d, forward));
}
