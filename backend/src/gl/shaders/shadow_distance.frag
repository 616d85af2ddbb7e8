#version 450 core
// What a shadow map stores: the distance from its centre (along axis_a, for an orthographic map).
in vec3 offset;
uniform vec3 axis_a;
uniform bool orthographic;
layout(location = 0) out float distance;

void main() {
    distance = orthographic ? dot(offset, axis_a) : length(offset);
}
