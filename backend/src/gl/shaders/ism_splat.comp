#version 450 core
// Imperfect shadow maps (Ritschel et al. 2008): workgroup row y is VPL i = first_vpl + y, invocation
// k its k-th point, taken from the pool at (i * points_per_vpl + k) mod pool_size, so that every VPL
// has a different subset. The point lands in the VPL's paraboloid map (as shaders/shadow_paraboloid.vert
// maps directions), in its tile of the atlas, one texel, which keeps the nearest point's distance.
// The paper splats points with the rasteriser; a compute pass with atomicMin does the same (positive
// floats order as their bits) and spreads over every core of a CPU driver, whose vertex stage is
// single-threaded.
layout(local_size_x = 64) in;

// Buffer textures, read before any branch (receiver_texels.glsl says why): the caster, the same in
// every invocation of a workgroup, is then loaded once for all of them, where a storage-buffer load
// after the early returns this pass had went lane by lane (it splatted 1.7x slower so).
layout(binding = 1) uniform samplerBuffer points;   // xyz
layout(binding = 2) uniform samplerBuffer casters;  // per VPL: origin, t, b, n
layout(binding = 0, r32ui) uniform coherent uimage2D atlas;  // float bits; row 0 at the bottom

uniform int points_per_vpl, pool_size, columns, resolution;
uniform int first_vpl;  // of this dispatch (a dispatch has at most 65535 rows)
uniform float near_plane;

void main() {
    const int vpl = first_vpl + int(gl_WorkGroupID.y);
    const vec3 origin = texelFetch(casters, 4 * vpl).xyz, t = texelFetch(casters, 4 * vpl + 1).xyz;
    const vec3 b = texelFetch(casters, 4 * vpl + 2).xyz, n = texelFetch(casters, 4 * vpl + 3).xyz;
    const int k = int(gl_GlobalInvocationID.x);
    const int index = int((uint(vpl) * uint(points_per_vpl) + uint(k)) % uint(pool_size));
    const vec3 offset = texelFetch(points, index).xyz - origin;
    const float distance = length(offset);
    const vec3 d = vec3(dot(offset, t), dot(offset, b), dot(offset, n)) / max(distance, 1e-30);
    const vec2 film = d.xy / (1.0 + max(d.z, 0.0));  // the paraboloid, in [-1, 1]^2
    // the texel, kept inside the tile (a point never lands in a neighbour's map)
    const ivec2 texel = ivec2(vpl % columns, vpl / columns) * resolution +
                        clamp(ivec2(floor((film * 0.5 + 0.5) * float(resolution))), ivec2(0), ivec2(resolution - 1));
    // a point past the VPL's last, behind its surface, or at it splats nothing
    if (k < points_per_vpl && d.z > 0.0 && distance >= near_plane)
        imageAtomicMin(atlas, texel, floatBitsToUint(distance));
}
