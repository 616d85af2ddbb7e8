#version 450 core
// The camera of scene/pinhole_camera.h as a projection: a point p at d = p - eye lands at film
// position (d.right / d.forward, d.up / d.forward) (right and up prescaled by 1/tan(fov/2)), so GL's
// pixel centres sample the same rays as PinholeCamera::ray(x + 0.5, y + 0.5). Reversed z.
layout(location = 0) in vec3 position;

uniform vec3 eye, right, up, forward;
uniform float near_plane;

out vec2 barycentric;  // (u, v) of vertices 1 and 2, as an Embree hit

void main() {
    const int corner = gl_VertexID % 3;
    barycentric = corner == 1 ? vec2(1.0, 0.0) : corner == 2 ? vec2(0.0, 1.0) : vec2(0.0);
    const vec3 d = position - eye;
    gl_Position = vec4(dot(d, right), dot(d, up), near_plane, dot(d, forward));
}
