#version 450 core
// The filter after interleaved sampling (Keller & Heidrich 2001; the lecture's "Simple blur /
// Edge-aware" slides): each pixel averages the n x n window around it, which holds every VPL subset
// once, so a flat region gets the whole VPL set back. mode 1 (box): every valid neighbour;
// mode 2 (geometry-aware): only neighbours whose distance from the eye and normal agree with the
// pixel's, so that light does not bleed across depth and normal discontinuities.
#include "vpl_common.glsl"
#include "receiver_texels.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

// The gather's output as it left it (vpl_gather.comp's Sums, four texels per pixel: shared direct,
// direct, clamped, unclamped; the last three are filtered), read in place.
layout(binding = 0) uniform samplerBuffer sums;
layout(std430, binding = 5) writeonly buffer Filtered { vec4 filtered[]; };

uniform ivec2 size;
uniform int interleave;
uniform int mode;
uniform float depth_tolerance;   // relative difference of the distance from the eye
uniform float normal_tolerance;  // least cosine between the normals
uniform vec3 eye;

// What the geometry test compares: the shading normal, and the distance from the eye (< 0: no receiver).
vec4 key(int i) {
    const Receiver r = receiver(i);
    return vec4(r.ns.xyz, r.position.w > 0.0 ? length(r.position.xyz - eye) : -1.0);
}

void main() {
    const ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (px.x >= size.x || px.y >= size.y) return;
    const int i = px.y * size.x + px.x;
    const vec4 own = key(i);
    vec3 acc[3] = vec3[](vec3(0.0), vec3(0.0), vec3(0.0));
    float weight = 0.0;
    if (own.w >= 0.0) {
        const int lo = -(interleave / 2), hi = lo + interleave;  // n x n, every subset once
        for (int dy = lo; dy < hi; ++dy)
            for (int dx = lo; dx < hi; ++dx) {
                // without branches (a CPU driver runs both sides of one its lanes disagree on): a
                // neighbour off the image or that the geometry rules out counts zero
                const ivec2 q = px + ivec2(dx, dy);
                const bool inside = q.x >= 0 && q.y >= 0 && q.x < size.x && q.y < size.y;
                const int k = inside ? q.y * size.x + q.x : i;
                const vec4 other = key(k);
                const bool similar = mode != 2 || (abs(other.w - own.w) <= depth_tolerance * own.w &&
                                                   dot(other.xyz, own.xyz) >= normal_tolerance);
                const float w = inside && other.w >= 0.0 && similar ? 1.0 : 0.0;
                for (int c = 0; c < 3; ++c) acc[c] += w * texelFetch(sums, 4 * k + 1 + c).rgb;
                weight += w;
            }
    }
    const float inv = weight > 0.0 ? 1.0 / weight : 0.0;
    for (int c = 0; c < 3; ++c) filtered[3 * i + c] = vec4(acc[c] * inv, 0.0);
}
