#version 450 core
// Imperfect shadow maps (Ritschel et al. 2008): instance i is a VPL, vertex k its k-th point, taken
// from the pool at (i * points_per_vpl + k) mod pool_size, so that every VPL has a different subset.
// The point lands in the VPL's paraboloid map (as shaders/shadow_paraboloid.vert maps directions),
// in its tile of the atlas, one texel; reversed z keeps the nearest point of each texel.
layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };
struct Caster {
    vec4 origin, t, b, n;
};
layout(std430, binding = 2) readonly buffer Casters { Caster casters[]; };

uniform int points_per_vpl, pool_size, columns, resolution;
uniform vec2 atlas_size;
uniform float near_plane;

out float distance;

void main() {
    const int vpl = gl_InstanceID;
    const int index = int((uint(vpl) * uint(points_per_vpl) + uint(gl_VertexID)) % uint(pool_size));
    const Caster c = casters[vpl];
    const vec3 offset = points[index].xyz - c.origin.xyz;
    distance = length(offset);
    const vec3 d = vec3(dot(offset, c.t.xyz), dot(offset, c.b.xyz), dot(offset, c.n.xyz)) / max(distance, 1e-30);
    if (!(d.z > 0.0) || distance < near_plane) {
        gl_Position = vec4(2.0, 2.0, 0.0, 1.0);  // behind the VPL: outside the view volume
        return;
    }
    const vec2 film = d.xy / (1.0 + d.z);  // the paraboloid, in [-1, 1]^2
    const vec2 tile = vec2(vpl % columns, vpl / columns) * float(resolution);
    // the texel centre, kept inside the tile (a point never lands in a neighbour's map)
    const vec2 texel = tile + clamp(floor((film * 0.5 + 0.5) * float(resolution)), vec2(0.0),
                                    vec2(float(resolution - 1))) + 0.5;
    gl_Position = vec4(texel / atlas_size * 2.0 - 1.0, near_plane / distance, 1.0);
}
