#version 450 core
// The filter after interleaved sampling (Keller & Heidrich 2001; the lecture's "Simple blur /
// Edge-aware" slides): each pixel averages the n x n window around it, which holds every VPL subset
// once, so a flat region gets the whole VPL set back. mode 1 (box): every valid neighbour;
// mode 2 (geometry-aware): only neighbours whose distance from the eye and normal agree with the
// pixel's, so that light does not bleed across depth and normal discontinuities.
layout(local_size_x = 8, local_size_y = 8) in;

// Per pixel: the shading normal and the distance from the eye (< 0: no receiver), and the three
// interleaved sums (direct, clamped, unclamped): all the filter reads.
layout(std430, binding = 1) readonly buffer Keys { vec4 keys[]; };
layout(std430, binding = 4) readonly buffer Sums { vec4 sums[]; };
layout(std430, binding = 5) writeonly buffer Filtered { vec4 filtered[]; };

uniform ivec2 size;
uniform int interleave;
uniform int mode;
uniform float depth_tolerance;   // relative difference of the distance from the eye
uniform float normal_tolerance;  // least cosine between the normals

void main() {
    const ivec2 px = ivec2(gl_GlobalInvocationID.xy);
    if (px.x >= size.x || px.y >= size.y) return;
    const int i = px.y * size.x + px.x;
    const vec4 key = keys[i];
    vec3 acc[3] = vec3[](vec3(0.0), vec3(0.0), vec3(0.0));
    float weight = 0.0;
    if (key.w >= 0.0) {
        const int lo = -(interleave / 2), hi = lo + interleave;  // n x n, every subset once
        for (int dy = lo; dy < hi; ++dy)
            for (int dx = lo; dx < hi; ++dx) {
                const ivec2 q = px + ivec2(dx, dy);
                if (q.x < 0 || q.y < 0 || q.x >= size.x || q.y >= size.y) continue;
                const int k = q.y * size.x + q.x;
                const vec4 other = keys[k];
                if (!(other.w >= 0.0)) continue;
                if (mode == 2 && (abs(other.w - key.w) > depth_tolerance * key.w ||
                                  dot(other.xyz, key.xyz) < normal_tolerance))
                    continue;
                for (int c = 0; c < 3; ++c) acc[c] += sums[3 * k + c].rgb;
                weight += 1.0;
            }
    }
    const float inv = weight > 0.0 ? 1.0 / weight : 0.0;
    for (int c = 0; c < 3; ++c) filtered[3 * i + c] = vec4(acc[c] * inv, 0.0);
}
