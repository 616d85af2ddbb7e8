#version 450 core
// Paraboloid map (Brabec, Annen & Seidel 2002): the direction d to a vertex, in the frame (axis_b,
// axis_c, axis_a = the pole), lands at d.xy / (1 + d.z); the hemisphere d.z < 0 is clipped. The
// rasteriser interpolates linearly in this warped space: that is the method's distortion.
layout(location = 0) in vec3 position;

uniform vec3 origin, axis_a, axis_b, axis_c;
uniform float near_plane;

out vec3 offset;
out float gl_ClipDistance[1];

void main() {
    offset = position - origin;
    const float distance = length(offset);
    const vec3 d = vec3(dot(offset, axis_b), dot(offset, axis_c), dot(offset, axis_a)) / max(distance, 1e-30);
    gl_ClipDistance[0] = d.z;
    gl_Position = vec4(d.xy / (1.0 + max(d.z, 0.0)), near_plane / max(distance, near_plane), 1.0);
}
