#version 450 core
// The deferred VPL gather (slide "VPL contribution"), one invocation per pixel: the sum over VPLs of
// Phi EDF(p->x) BRDF(p->x->w0) G(p<->x) V(p<->x) with V from the VPL's shadow map, exactly the
// terms of cpu/vpl_gather.cpp's pair_terms. Interleaved sampling (Keller & Heidrich 2001): pixel
// (x, y) of an n x n tile sees only the VPLs j = k (mod n^2), k = (y mod n) n + (x mod n), weighted
// n^2; the first `shared_count` VPLs (the lights' own, merged) are seen by every pixel.
#include "vpl_common.glsl"
#include "shadow_lookup.glsl"
#include "receiver_texels.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

// The VPLs (seven texels each) and their maps (four) as buffer textures, like the receivers: read as
// storage buffers, a load here is lane by lane whenever the code is in any branch or after any
// return, even with the same VPL in every lane (this gather ran 1.4x slower so on llvmpipe).
layout(binding = 2) uniform samplerBuffer vpl_texels;
layout(binding = 3) uniform samplerBuffer map_texels;
// Per pixel: [0] the lights' shared VPLs, [1] interleaved bounce-0 VPLs, [2] clamped, [3] unclamped.
layout(std430, binding = 4) writeonly buffer Sums { vec4 sums[]; };

uniform ivec2 size;
uniform int vpl_count, shared_count;
uniform int glossy_first;  // the VPLs: the lights' merged ones, the diffuse ones, then from here the glossy ones
uniform int interleave;
uniform int max_depth;
uniform float clamp_c, contribution_scale;
uniform float shadow_bias;  // relative to the distance

// Compiled in (gl/program.h: compute_program says why): VPL_PROJECTION, the projection of every map
// but the lights' own (which are the shared VPLs': spots, point and directional lights), one of the
// VPLs' hemisphere projections (gl/deferred_gather.h); CLAMP_MODE (vpl_common.glsl's
// clamped_contribution); GLOSSY_RECEIVERS, whether any receiver has a glossy lobe.

ShadowMap shadow_map(int k) {
    ShadowMap m;
    m.origin = texelFetch(map_texels, 4 * k);
    m.t = texelFetch(map_texels, 4 * k + 1);
    m.b = texelFetch(map_texels, 4 * k + 2);
    m.n = texelFetch(map_texels, 4 * k + 3);
    return m;
}

// Whether x sees VPL `map`'s origin by its shadow map (map < 0: no map, always).
bool visible(int map, vec3 x, vec3 ng, bool orthographic, bool shared_vpl) {
    const ShadowMap m = shadow_map(max(map, 0));
    const int projection = shared_vpl ? int(m.origin.w) : VPL_PROJECTION;
    const vec3 offset = x - m.origin.xyz;
    const float distance = orthographic ? dot(offset, m.n.xyz) : length(offset);
    // Slope bias: across one texel a surface seen at angle theta changes its distance by about
    // distance * texel * tan(theta). A texel spans about 2 / resolution radians on a cube face, and up
    // to twice that at the centre of a paraboloid map (whose mapping stretches the pole twofold).
    const vec3 dir = orthographic ? m.n.xyz : offset / max(distance, 1e-30);
    const float cos_theta = max(abs(dot(ng, dir)), 0.05);
    const float tan_theta = sqrt(1.0 - cos_theta * cos_theta) / cos_theta;
    const float texel = (projection == 0 ? 4.0 : 2.0) / float(map_resolution);
    return map < 0 || distance <= stored_distance(m, offset, projection) + distance * (shadow_bias + texel * tan_theta);
}

// The kinds of VPL, one loop of main() each, and compiled into that loop's code: on a CPU driver
// every lane runs every branch, so code for a kind the loop never meets (a spot's profile, a glossy
// VPL's lobe) would cost as much as the code it needs (1.4x on cathedral so).
const int kLightVpl = 0;    // the lights' merged VPLs: any emitter, the map projection each names
const int kDiffuseVpl = 1;  // diffuse surface VPLs and area-light VPLs, maps of VPL_PROJECTION
const int kGlossyVpl = 2;   // glossy surface VPLs, maps of VPL_PROJECTION

// Adds VPL j's contribution at receiver r, weighted w; `kind` is a constant at every call. Written
// without early returns: every test folds into `ok`, and a pair that fails adds zero (on a SIMD
// driver all lanes run every instruction anyway, and the masks of early returns cost more than the
// arithmetic they skip).
void add(int j, Receiver r, float w, inout vec3 shared_direct, inout vec3 direct, inout vec3 clamped,
         inout vec3 unclamped, const int kind) {
    const vec4 v_position = texelFetch(vpl_texels, 7 * j), v_normal = texelFetch(vpl_texels, 7 * j + 1);
    const vec4 v_intensity = texelFetch(vpl_texels, 7 * j + 2), v_lobe = texelFetch(vpl_texels, 7 * j + 3);
    const vec4 v_lobe_wi = texelFetch(vpl_texels, 7 * j + 4), v_lobe_n = texelFetch(vpl_texels, 7 * j + 5);
    const vec4 v_lobe_weight = texelFetch(vpl_texels, 7 * j + 6);
    const bool light = kind == kLightVpl;
    const int emitter = light ? int(v_position.w) : 0;  // surface and area-light VPLs weigh alike
    const int bounce = int(v_normal.w);
    const bool directional = emitter == 3;
    const vec3 d = directional ? -v_normal.xyz : v_position.xyz - r.position.xyz;
    const float d2 = directional ? 1.0 / 0.0 : dot(d, d);
    const float ns_d = dot(d, r.ns.xyz);
    const float np_d = -dot(d, v_normal.xyz);
    const float g = directional ? ns_d : emitter == 2 ? ns_d / (d2 * sqrt(d2)) : ns_d * np_d / (d2 * d2);
    bool ok = int(r.position.w) + 1 + bounce <= max_depth && (emitter >= 2 || np_d > 0.0) &&
              dot(d, r.ng.xyz) > 0.0 && ns_d > 0.0 && !isinf(g) && !isnan(g);
    const vec3 to_vpl = d * inversesqrt(max(d2, 1e-37));
    vec3 brdf = r.diffuse.rgb;
#if GLOSSY_RECEIVERS
    if (r.ng.w >= 0.0) brdf = phong_brdf(r.ns.xyz, r.diffuse.rgb, r.specular.rgb, r.ng.w, r.wo.xyz, to_vpl);
#endif
    vec3 edf = v_intensity.rgb;
    if (kind == kGlossyVpl)  // its lobe for the incident direction
        edf += v_lobe_weight.rgb * phong_brdf(v_lobe_n.xyz, vec3(0.0), v_lobe.rgb, v_lobe.w, v_lobe_wi.xyz, -to_vpl);
    if (light && emitter == 2) edf *= spot_profile(v_lobe_n, -dot(to_vpl, v_lobe_wi.xyz));
    ok = ok && !is_black(brdf) && !is_black(edf) &&
         visible(int(v_intensity.w), r.position.xyz, r.ng.xyz, directional, light);
    const float weighted_g = ok ? g * w : 0.0;  // not g * (ok ? w : 0): g may be NaN where !ok
    if (light) {  // bounce 0
        shared_direct += edf * brdf * weighted_g;
    } else if (bounce == 0) {
        direct += edf * brdf * weighted_g;
    } else {
        unclamped += edf * brdf * weighted_g;
        clamped += ok ? clamped_contribution(CLAMP_MODE, clamp_c, contribution_scale, edf, brdf, g, d2) * w : vec3(0.0);
    }
}

// A workgroup holds 8 x 8 pixels of one VPL subset (gl_WorkGroupID.z), so the VPL index is the same
// in every invocation of it: each VPL is loaded once per workgroup, not once per pixel.
void main() {
    // No early return: code after one, or inside a branch its lanes disagree on, loads even a
    // workgroup-uniform VPL lane by lane on a CPU driver (llvmpipe), which loads it once otherwise.
    const int n2 = interleave * interleave;
    const int subset = int(gl_WorkGroupID.z);
    const ivec2 px = ivec2(gl_GlobalInvocationID.xy) * interleave + ivec2(subset % interleave, subset / interleave);
    const bool inside = px.x < size.x && px.y < size.y;
    const int i = inside ? px.y * size.x + px.x : 0;
    const Receiver r = receiver(i);
    const float valid = inside && r.position.w > 0.0 ? 1.0 : 0.0;  // a pixel without a receiver adds zeros
    vec3 shared_direct = vec3(0.0), direct = vec3(0.0), clamped = vec3(0.0), unclamped = vec3(0.0);
    for (int j = 0; j < shared_count; ++j) add(j, r, valid, shared_direct, direct, clamped, unclamped, kLightVpl);
    // each subset takes every n2-th VPL of the diffuse ones and of the glossy ones
    for (int j = shared_count + subset; j < glossy_first; j += n2)
        add(j, r, valid * float(n2), shared_direct, direct, clamped, unclamped, kDiffuseVpl);
    for (int j = glossy_first + subset; j < vpl_count; j += n2)
        add(j, r, valid * float(n2), shared_direct, direct, clamped, unclamped, kGlossyVpl);
    if (inside) {
        sums[4 * i + 0] = vec4(shared_direct, 0.0);
        sums[4 * i + 1] = vec4(direct, 0.0);
        sums[4 * i + 2] = vec4(clamped, 0.0);
        sums[4 * i + 3] = vec4(unclamped, 0.0);
    }
}
