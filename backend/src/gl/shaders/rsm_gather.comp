#version 450 core
// The gather of reflective shadow maps (Dachsbacher & Stamminger 2005): the indirect irradiance at x
// from RSM texels p around x's projection s into the map, sampled by a fixed polar pattern,
//   E(x) = sum_p  Phi_p max(0, n_p.(x - x_p)) max(0, n.(x_p - x)) / |x - x_p|^4 / pi
// (the paper folds the 1/pi of a diffuse emitter into Phi_p), with no visibility between p and x.
// Modes: 0 direct light (the RSM's depths as the light's shadow map), and the indirect light at every
// pixel when not subsampling; 1 the indirect light at every k-th pixel (the low-resolution grid);
// 2 every pixel from the four grid pixels around it where their normals and depths agree, else put on
// the list of pixels to compute anew; 3 those, one invocation each (gl/rsm.h). The list keeps the
// few recomputed pixels from holding up whole SIMD groups of interpolated ones, which a CPU driver
// would otherwise run through the 400 samples with them.
#include "vpl_common.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

struct RsmTexel {
    vec4 position;  // w: 1 where a surface is
    vec4 normal;    // w: distance from the light (orthographic: along its direction)
    vec4 flux;
};

layout(std430, binding = 1) readonly buffer Receivers { Receiver receivers[]; };
layout(std430, binding = 2) readonly buffer Texels { RsmTexel texels[]; };
layout(std430, binding = 3) readonly buffer Pattern { vec4 pattern[]; };  // dx, dy (map widths), weight
layout(std430, binding = 4) buffer Direct { vec4 direct_out[]; };
layout(std430, binding = 5) buffer Indirect { vec4 indirect_out[]; };  // w: 1 where recomputed
layout(std430, binding = 6) buffer Low { vec4 low[]; };               // the grid; w: 1 where valid
layout(std430, binding = 7) buffer Trace { vec4 trace[]; };           // the traced pixel's samples
layout(std430, binding = 8) buffer Recompute { uint recompute_count; uint recompute[]; };

uniform int mode;
uniform ivec2 size;
uniform int subsample;
uniform int resolution;
uniform int pattern_count;
uniform float pattern_scale;
uniform int trace_pixel;
// the light's view (gl/raster_hits.h RasterView), its axes divided by their squared lengths
uniform vec3 light_eye, light_right, light_up, light_forward;
uniform bool orthographic;
uniform float depth_range;
uniform vec3 light_intensity;  // spot: I (W/sr); directional: E (W/m^2)
uniform vec4 light_profile;    // spot_profile's (type, cos outer, cos inner, falloff)
uniform float shadow_bias;
uniform float texel_angle;     // perspective: the angle one texel spans at the centre
uniform vec3 eye;
uniform float normal_tolerance, depth_tolerance;

// x's position in the map in texels (row 0 at the top), and whether it is in front of the light.
bool project(vec3 x, out vec2 uv) {
    const vec3 d = x - light_eye;
    const float w = orthographic ? 1.0 : dot(d, light_forward);
    const vec2 film = vec2(dot(d, light_right), dot(d, light_up)) / w;
    uv = vec2(film.x + 1.0, 1.0 - film.y) * (0.5 * float(resolution));
    return w > 0.0;
}

vec3 brdf_towards(Receiver r, vec3 wi) {
    if (r.ng.w < 0.0) return r.diffuse.rgb;
    return phong_brdf(r.ns.xyz, r.diffuse.rgb, r.specular.rgb, r.ng.w, r.wo.xyz, wi);
}

vec3 direct_light(Receiver r) {
    vec2 uv;
    if (!project(r.position.xyz, uv)) return vec3(0.0);
    if (any(lessThan(uv, vec2(0.0))) || any(greaterThanEqual(uv, vec2(resolution)))) return vec3(0.0);
    const vec3 d = r.position.xyz - light_eye;
    const vec3 wi = orthographic ? -light_forward : -normalize(d);  // towards the light
    const float cos_x = dot(wi, r.ns.xyz);
    if (!(cos_x > 0.0) || !(dot(wi, r.ng.xyz) > 0.0)) return vec3(0.0);
    const RsmTexel t = texels[int(uv.y) * resolution + int(uv.x)];
    const float distance = orthographic ? dot(d, light_forward) : length(d);
    const float cos_n = max(abs(dot(wi, r.ng.xyz)), 0.05);
    const float slope = texel_angle * sqrt(1.0 - cos_n * cos_n) / cos_n;
    if (t.position.w > 0.0 && distance > t.normal.w + distance * (shadow_bias + slope)) return vec3(0.0);
    vec3 radiance = brdf_towards(r, wi) * light_intensity * cos_x;
    if (!orthographic) radiance *= spot_profile(light_profile, dot(normalize(d), light_forward)) / dot(d, d);
    return radiance;
}

vec3 indirect_light(Receiver r, bool traced) {
    // The pattern's centre: x's projection. The paper leaves points outside the light's view undefined;
    // they take the nearest point of the map (behind the light: its centre), so that a pattern of radius
    // sqrt(2) map widths covers the whole map from any pixel and the sum converges to all texels' sum.
    vec2 s;
    if (!project(r.position.xyz, s)) s = vec2(0.5 * float(resolution));
    s = clamp(s, vec2(0.0), vec2(float(resolution)));
    const vec3 x = r.position.xyz;
    vec3 sum = vec3(0.0);
    for (int i = 0; i < pattern_count; ++i) {
        const vec4 sample_i = pattern[i];
        const vec2 uv = s + sample_i.xy * float(resolution);
        float contribution = 0.0;
        if (all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(resolution)))) {
            const RsmTexel t = texels[int(uv.y) * resolution + int(uv.x)];
            const vec3 to_p = t.position.xyz - x;
            const float d2 = dot(to_p, to_p);
            const float cos_p = -dot(t.normal.xyz, to_p);  // n_p.(x - x_p)
            const float cos_x = dot(r.ns.xyz, to_p);
            if (t.position.w > 0.0 && cos_p > 0.0 && cos_x > 0.0 && dot(r.ng.xyz, to_p) > 0.0 && d2 > 0.0) {
                const vec3 e = t.flux.rgb * (cos_p * cos_x / (d2 * d2) * kInvPi * sample_i.z * pattern_scale);
                const vec3 c = brdf_towards(r, to_p / sqrt(d2)) * e;
                if (!any(isnan(c)) && !any(isinf(c))) {
                    sum += c;
                    contribution = luminance(c);
                }
            }
        }
        if (traced) trace[i] = vec4(uv, sample_i.z, contribution);
    }
    return sum;
}

// A grid pixel may stand for this one when it lies on the same surface: normals within the
// tolerance, and the grid pixel's position off this pixel's tangent plane by at most depth_tolerance
// of the distance from the eye (a plane test: depth alone changes fast on surfaces seen at grazing angles).
bool agrees(Receiver r, Receiver s) {
    if (!(s.position.w > 0.0)) return false;
    if (dot(r.ns.xyz, s.ns.xyz) < normal_tolerance) return false;
    const float depth = length(r.position.xyz - eye);
    return abs(dot(r.ns.xyz, s.position.xyz - r.position.xyz)) <= depth_tolerance * depth;
}

void main() {
    if (mode == 3) {  // the list of mode 2, 64 per workgroup
        const uint slot = gl_WorkGroupID.x * 64u + gl_LocalInvocationIndex;
        if (slot >= recompute_count) return;
        const int i = int(recompute[slot]);
        indirect_out[i] = vec4(indirect_light(receivers[i], i == trace_pixel), 1.0);
        return;
    }
    const ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    if (mode == 1) {  // the grid
        const ivec2 px = q * subsample;
        const ivec2 grid = (size + subsample - 1) / subsample;
        if (q.x >= grid.x || q.y >= grid.y) return;
        const Receiver r = receivers[px.y * size.x + px.x];
        low[q.y * grid.x + q.x] = r.position.w > 0.0 ? vec4(indirect_light(r, false), 1.0) : vec4(0.0);
        return;
    }
    if (q.x >= size.x || q.y >= size.y) return;
    const int i = q.y * size.x + q.x;
    const Receiver r = receivers[i];
    if (!(r.position.w > 0.0)) {
        if (mode == 0) direct_out[i] = vec4(0.0);
        indirect_out[i] = vec4(0.0);
        return;
    }
    if (mode == 0) {
        direct_out[i] = vec4(direct_light(r), 0.0);
        if (subsample <= 1) indirect_out[i] = vec4(indirect_light(r, i == trace_pixel), 1.0);
        return;
    }
    // mode 2: interpolate the grid where it agrees with this pixel, else recompute
    const ivec2 grid = (size + subsample - 1) / subsample;
    const ivec2 g0 = q / subsample;
    const vec2 f = vec2(q - g0 * subsample) / float(subsample);
    vec3 sum = vec3(0.0);
    float weight = 0.0;
    int suitable = 0;
    for (int k = 0; k < 4; ++k) {
        const ivec2 g = g0 + ivec2(k & 1, k >> 1);
        const ivec2 px = g * subsample;
        if (g.x >= grid.x || g.y >= grid.y || px.x >= size.x || px.y >= size.y) continue;
        const float w = ((k & 1) == 1 ? f.x : 1.0 - f.x) * ((k >> 1) == 1 ? f.y : 1.0 - f.y);
        const vec4 sample_g = low[g.y * grid.x + g.x];
        if (sample_g.w <= 0.0 || !agrees(r, receivers[px.y * size.x + px.x])) continue;
        ++suitable;
        if (w <= 0.0) continue;
        sum += w * sample_g.rgb;
        weight += w;
    }
    const bool traced = i == trace_pixel;
    if (suitable >= 3 && weight > 0.0 && !traced) {
        indirect_out[i] = vec4(sum / weight, 0.0);
    } else {
        recompute[atomicAdd(recompute_count, 1u)] = uint(i);
        indirect_out[i] = vec4(0.0, 0.0, 0.0, 1.0);
    }
}
