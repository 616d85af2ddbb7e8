#version 450 core
// Imperfect shadow maps (Ritschel et al. 2008): workgroup row y is VPL i = first_vpl + y, invocation
// k its k-th point, taken from the pool at (i * points_per_vpl + k) mod pool_size, so that every VPL
// has a different subset. The point lands in the VPL's paraboloid map (as shaders/shadow_paraboloid.vert
// maps directions), in its tile of the atlas, one texel, which keeps the nearest point's distance.
// The paper splats points with the rasteriser; a compute pass with atomicMin does the same (positive
// floats order as their bits) and spreads over every core of a CPU driver, whose vertex stage is
// single-threaded.
layout(local_size_x = 64) in;

layout(std430, binding = 1) readonly buffer Points { vec4 points[]; };
struct Caster {
    vec4 origin, t, b, n;
};
layout(std430, binding = 2) readonly buffer Casters { Caster casters[]; };
layout(binding = 0, r32ui) uniform coherent uimage2D atlas;  // float bits; row 0 at the bottom

uniform int points_per_vpl, pool_size, columns, resolution;
uniform int first_vpl;  // of this dispatch (a dispatch has at most 65535 rows)
uniform float near_plane;

void main() {
    const int vpl = first_vpl + int(gl_WorkGroupID.y);
    const int k = int(gl_GlobalInvocationID.x);
    if (k >= points_per_vpl) return;
    const int index = int((uint(vpl) * uint(points_per_vpl) + uint(k)) % uint(pool_size));
    const Caster c = casters[vpl];
    const vec3 offset = points[index].xyz - c.origin.xyz;
    const float distance = length(offset);
    const vec3 d = vec3(dot(offset, c.t.xyz), dot(offset, c.b.xyz), dot(offset, c.n.xyz)) / max(distance, 1e-30);
    if (!(d.z > 0.0) || distance < near_plane) return;  // behind the VPL's surface, or at it
    const vec2 film = d.xy / (1.0 + d.z);  // the paraboloid, in [-1, 1]^2
    // the texel, kept inside the tile (a point never lands in a neighbour's map)
    const ivec2 texel = ivec2(vpl % columns, vpl / columns) * resolution +
                        clamp(ivec2(floor((film * 0.5 + 0.5) * float(resolution))), ivec2(0), ivec2(resolution - 1));
    imageAtomicMin(atlas, texel, floatBitsToUint(distance));
}
