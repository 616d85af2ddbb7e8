#version 450 core
// The gather of reflective shadow maps (Dachsbacher & Stamminger 2005): the indirect irradiance at x
// from RSM texels p around x's projection s into the map, sampled by a fixed polar pattern,
//   E(x) = sum_p  Phi_p max(0, n_p.(x - x_p)) max(0, n.(x_p - x)) / |x - x_p|^4 / pi
// (the paper folds the 1/pi of a diffuse emitter into Phi_p), with no visibility between p and x.
// Modes: 0 every pixel's direct and indirect light (no subsampling); 1 the indirect light at every
// k-th pixel (the low-resolution grid); 2 every pixel's direct light, and its indirect light from the
// four grid pixels around it where their normals and depths agree, else the pixel goes on the list
// of pixels to compute anew; 3 those, one invocation each (gl/rsm.h); 4 the traced pixel's samples.
// The list keeps the few recomputed pixels from holding up whole SIMD groups of interpolated ones,
// which a CPU driver would otherwise run through the 400 samples with them.
// Everything read per pixel or per sample is a buffer texture (receiver_texels.glsl says why; the
// sample loop ran 1.6x faster so); storage buffers are only written.
#include "vpl_common.glsl"
#include "receiver_texels.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(binding = 0) uniform samplerBuffer rsm_texels;       // per RSM texel: position (w: 1 where a surface
                                                            // is), normal (w: distance from the light), flux
layout(binding = 2) uniform samplerBuffer pattern;          // dx, dy (map widths), weight
layout(binding = 3) uniform samplerBuffer low;              // the grid (mode 1's output); w: 1 where valid

layout(std430, binding = 4) writeonly buffer Direct { vec4 direct_out[]; };
layout(std430, binding = 5) writeonly buffer Indirect { vec4 indirect_out[]; };  // w: 1 where recomputed
layout(std430, binding = 6) writeonly buffer Low { vec4 low_out[]; };
layout(std430, binding = 7) writeonly buffer Trace { vec4 trace[]; };  // the traced pixel's samples
layout(std430, binding = 8) buffer Recompute { uint recompute_count; uint recompute[]; };

// Compiled in (gl/program.h: compute_program says why): MODE, and GLOSSY_RECEIVERS, whether any
// receiver has a glossy lobe (else the sample loop leaves the lobe out).
const int mode = MODE;
uniform ivec2 size;
uniform int subsample;
uniform int resolution;
uniform int pattern_count;
uniform float pattern_scale;
uniform int trace_pixel;
// the light's view (gl/raster_hits.h RasterView), its axes divided by their squared lengths
uniform vec3 light_eye, light_right, light_up, light_forward;
uniform bool light_orthographic;
uniform vec3 light_intensity;  // spot: I (W/sr); directional: E (W/m^2)
uniform vec4 light_profile;    // spot_profile's (type, cos outer, cos inner, falloff)
uniform float shadow_bias;
uniform float texel_angle;     // perspective: the angle one texel spans at the centre
uniform vec3 eye;
uniform float normal_tolerance, depth_tolerance;


// x's position in the map in texels (row 0 at the top), and whether it is in front of the light.
bool project(vec3 x, out vec2 uv) {
    const vec3 d = x - light_eye;
    const float w = light_orthographic ? 1.0 : dot(d, light_forward);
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
    const vec3 wi = light_orthographic ? -light_forward : -normalize(d);  // towards the light
    const float cos_x = dot(wi, r.ns.xyz);
    if (!(cos_x > 0.0) || !(dot(wi, r.ng.xyz) > 0.0)) return vec3(0.0);
    const int texel = int(uv.y) * resolution + int(uv.x);
    const bool surface = texelFetch(rsm_texels, 3 * texel).w > 0.0;
    const float stored = texelFetch(rsm_texels, 3 * texel + 1).w;
    const float distance = light_orthographic ? dot(d, light_forward) : length(d);
    const float cos_n = max(abs(dot(wi, r.ng.xyz)), 0.05);
    const float slope = texel_angle * sqrt(1.0 - cos_n * cos_n) / cos_n;
    if (surface && distance > stored + distance * (shadow_bias + slope)) return vec3(0.0);
    vec3 radiance = brdf_towards(r, wi) * light_intensity * cos_x;
    if (!light_orthographic) radiance *= spot_profile(light_profile, dot(normalize(d), light_forward)) / dot(d, d);
    return radiance;
}

// The pattern's centre for x: its projection. The paper leaves points outside the light's view
// undefined; they take the nearest point of the map (behind the light: its centre), so that a pattern
// of radius sqrt(2) map widths covers the whole map from any pixel and the sum converges to all
// texels' sum.
vec2 pattern_centre(vec3 x) {
    vec2 s;
    if (!project(x, s)) s = vec2(0.5 * float(resolution));
    return clamp(s, vec2(0.0), vec2(float(resolution)));
}

// Sample i of the pattern around s for receiver r: the texel's flux times the geometry term and the
// sample's weight, Phi_p cos_p cos_x / d^4 w_i (zero off the map, behind either surface, or where the
// term overflows: x on the texel itself), at texel uv towards wi. Without branches: a CPU driver runs
// both sides of a branch that is not the same for all its lanes. Empty texels have zero flux.
vec3 sample_irradiance(Receiver r, vec2 s, int i, out vec2 uv, out vec3 wi) {
    const vec4 p = texelFetch(pattern, i);
    uv = s + p.xy * float(resolution);
    const bool inside = all(greaterThanEqual(uv, vec2(0.0))) && all(lessThan(uv, vec2(resolution)));
    const int texel = inside ? int(uv.y) * resolution + int(uv.x) : 0;
    const vec3 to_p = texelFetch(rsm_texels, 3 * texel).xyz - r.position.xyz;
    const float d2 = dot(to_p, to_p);
    const float cos_p = -dot(texelFetch(rsm_texels, 3 * texel + 1).xyz, to_p);  // n_p.(x - x_p)
    const float cos_x = dot(r.ns.xyz, to_p);
    float g = cos_p * cos_x / (d2 * d2) * p.z;
    g = inside && cos_p > 0.0 && cos_x > 0.0 && dot(r.ng.xyz, to_p) > 0.0 && !isinf(g) && !isnan(g) ? g : 0.0;
    wi = to_p * inversesqrt(d2);
    return texelFetch(rsm_texels, 3 * texel + 2).rgb * (g * kInvPi * pattern_scale);
}

// The glossy lobe of a receiver's BRDF towards wi, ks (n + 2) / (2 pi) cos^n(alpha) (vpl_common's
// phong_brdf without its diffuse term); none for a diffuse receiver.
vec3 glossy_lobe(Receiver r, vec3 wi) {
    if (r.ng.w < 0.0) return vec3(0.0);
    return r.specular.rgb * ((r.ng.w + 2.0) * phong_cos_pow(r.ns.xyz, r.wo.xyz, wi, r.ng.w) * kInvTwoPi);
}

// The reflected indirect light: the diffuse term times the summed irradiance, plus the glossy lobe
// per sample where any receiver has one. A glossy receiver seen from below its shading normal
// reflects nothing (vpl_common's phong_brdf).
vec3 indirect_light(Receiver r) {
    if (r.ng.w >= 0.0 && !(dot(r.ns.xyz, r.wo.xyz) > 0.0)) return vec3(0.0);
    const vec2 s = pattern_centre(r.position.xyz);
    vec3 irradiance = vec3(0.0), lobe = vec3(0.0);
    for (int i = 0; i < pattern_count; ++i) {
        vec2 uv;
        vec3 wi;
        const vec3 e = sample_irradiance(r, s, i, uv, wi);
        irradiance += e;
#if GLOSSY_RECEIVERS
        lobe += e * glossy_lobe(r, wi);
#endif
    }
    const vec3 sum = r.diffuse.rgb * irradiance + lobe;
    return any(isnan(sum)) || any(isinf(sum)) ? vec3(0.0) : sum;
}

// The traced pixel's samples: where each fell, its weight, and the luminance it adds.
void trace_samples(Receiver r) {
    if (!(r.position.w > 0.0)) {  // no surface: no samples
        for (int i = 0; i < pattern_count; ++i) trace[i] = vec4(0.0);
        return;
    }
    const bool reflects = r.ng.w < 0.0 || dot(r.ns.xyz, r.wo.xyz) > 0.0;
    const vec2 s = pattern_centre(r.position.xyz);
    for (int i = 0; i < pattern_count; ++i) {
        vec2 uv;
        vec3 wi;
        const vec3 e = sample_irradiance(r, s, i, uv, wi);
        const float c = reflects ? luminance(e * (r.diffuse.rgb + glossy_lobe(r, wi))) : 0.0;
        trace[i] = vec4(uv, texelFetch(pattern, i).z, isnan(c) || isinf(c) ? 0.0 : c);
    }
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
    if (mode == 4) {  // one invocation
        if (gl_GlobalInvocationID.x == 0u && gl_GlobalInvocationID.y == 0u) trace_samples(receiver(trace_pixel));
        return;
    }
    if (mode == 3) {  // the list of mode 2, 64 per workgroup
        const uint slot = gl_WorkGroupID.x * 64u + gl_LocalInvocationIndex;
        if (slot >= recompute_count) return;
        const int i = int(recompute[slot]);
        indirect_out[i] = vec4(indirect_light(receiver(i)), 1.0);
        return;
    }
    const ivec2 q = ivec2(gl_GlobalInvocationID.xy);
    if (mode == 1) {  // the grid
        const ivec2 px = q * subsample;
        const ivec2 grid = (size + subsample - 1) / subsample;
        if (q.x >= grid.x || q.y >= grid.y) return;
        const Receiver r = receiver(px.y * size.x + px.x);
        low_out[q.y * grid.x + q.x] = r.position.w > 0.0 ? vec4(indirect_light(r), 1.0) : vec4(0.0);
        return;
    }
    if (q.x >= size.x || q.y >= size.y) return;
    const int i = q.y * size.x + q.x;
    const Receiver r = receiver(i);
    if (!(r.position.w > 0.0)) {
        direct_out[i] = vec4(0.0);
        indirect_out[i] = vec4(0.0);
        return;
    }
    direct_out[i] = vec4(direct_light(r), 0.0);
    if (mode == 0) {
        indirect_out[i] = vec4(indirect_light(r), 1.0);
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
        const vec4 sample_g = texelFetch(low, g.y * grid.x + g.x);
        if (sample_g.w <= 0.0 || !agrees(r, receiver(px.y * size.x + px.x))) continue;
        ++suitable;
        if (w <= 0.0) continue;
        sum += w * sample_g.rgb;
        weight += w;
    }
    if (suitable >= 3 && weight > 0.0 && i != trace_pixel) {
        indirect_out[i] = vec4(sum / weight, 0.0);
    } else {
        recompute[atomicAdd(recompute_count, 1u)] = uint(i);
        indirect_out[i] = vec4(0.0, 0.0, 0.0, 1.0);
    }
}
