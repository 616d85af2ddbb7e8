#version 450 core
// The deferred VPL gather (slide "VPL contribution"), one invocation per pixel: the sum over VPLs of
// Phi EDF(p->x) BRDF(p->x->w0) G(p<->x) V(p<->x) with V from the VPL's shadow map, exactly the
// terms of cpu/vpl_gather.cpp's pair_terms. Interleaved sampling (Keller & Heidrich 2001): pixel
// (x, y) of an n x n tile sees only the VPLs j = k (mod n^2), k = (y mod n) n + (x mod n), weighted
// n^2; the first `shared_count` VPLs (the lights' own, merged) are seen by every pixel.
#include "vpl_common.glsl"
#include "shadow_lookup.glsl"

layout(local_size_x = 8, local_size_y = 8) in;

layout(std430, binding = 1) readonly buffer Receivers { Receiver receivers[]; };
layout(std430, binding = 2) readonly buffer Vpls { Vpl vpls[]; };
layout(std430, binding = 3) readonly buffer Maps { ShadowMap maps[]; };
// Per pixel: [0] the lights' shared VPLs, [1] interleaved bounce-0 VPLs, [2] clamped, [3] unclamped.
layout(std430, binding = 4) writeonly buffer Sums { vec4 sums[]; };

uniform ivec2 size;
uniform int vpl_count, shared_count;
uniform int interleave;
uniform int max_depth;
uniform int clamp_mode;
uniform float clamp_c, contribution_scale;
uniform float shadow_bias;  // relative to the distance

bool visible(int map, vec3 x, vec3 ng, bool orthographic) {
    if (map < 0) return true;
    const ShadowMap m = maps[map];
    const vec3 offset = x - m.origin.xyz;
    const float distance = orthographic ? dot(offset, m.n.xyz) : length(offset);
    // Slope bias: across one texel a surface seen at angle theta changes its distance by about
    // distance * texel * tan(theta). A texel spans about 2 / resolution radians on a cube face, and up
    // to twice that at the centre of a paraboloid map (whose mapping stretches the pole twofold).
    const vec3 dir = orthographic ? m.n.xyz : offset / max(distance, 1e-30);
    const float cos_theta = max(abs(dot(ng, dir)), 0.05);
    const float tan_theta = sqrt(1.0 - cos_theta * cos_theta) / cos_theta;
    const float texel = (int(m.origin.w) == 0 ? 4.0 : 2.0) / float(map_resolution);
    return distance <= stored_distance(m, offset) + distance * (shadow_bias + texel * tan_theta);
}

// Adds VPL j's contribution at receiver r, weighted w.
void add(int j, Receiver r, float w, inout vec3 shared_direct, inout vec3 direct, inout vec3 clamped,
         inout vec3 unclamped, bool shared_vpl) {
    const Vpl v = vpls[j];
    const int emitter = int(v.position.w);
    const int bounce = int(v.normal.w);
    if (int(r.position.w) + 1 + bounce > max_depth) return;
    vec3 d;
    float d2, g, ns_d;
    if (emitter == 3) {  // directional
        d = -v.normal.xyz;
        d2 = 1.0 / 0.0;
        ns_d = dot(d, r.ns.xyz);
        g = ns_d;
    } else {
        d = v.position.xyz - r.position.xyz;
        d2 = dot(d, d);
        ns_d = dot(d, r.ns.xyz);
        if (emitter == 2) {
            g = ns_d / (d2 * sqrt(d2));
        } else {
            const float np_d = -dot(d, v.normal.xyz);
            if (!(np_d > 0.0)) return;
            g = ns_d * np_d / (d2 * d2);
        }
    }
    if (!(dot(d, r.ng.xyz) > 0.0) || !(ns_d > 0.0) || isinf(g) || isnan(g)) return;
    const vec3 to_vpl = normalize(d);
    vec3 brdf = r.diffuse.rgb;
    if (r.ng.w >= 0.0) {  // a glossy receiver
        brdf = phong_brdf(r.ns.xyz, r.diffuse.rgb, r.specular.rgb, r.ng.w, r.wo.xyz, to_vpl);
        if (is_black(brdf)) return;
    }
    vec3 edf = v.intensity.rgb;
    if (emitter == 0 && v.lobe.w >= 0.0) {  // a glossy VPL: its lobe for the incident direction
        edf += v.lobe_weight.rgb * phong_brdf(v.lobe_n.xyz, vec3(0.0), v.lobe.rgb, v.lobe.w, v.lobe_wi.xyz, -to_vpl);
        if (is_black(edf)) return;
    } else if (emitter == 2) {
        const float profile = spot_profile(v.lobe_n, -dot(to_vpl, v.lobe_wi.xyz));
        if (!(profile > 0.0)) return;
        edf *= profile;
    }
    if (!visible(int(v.intensity.w), r.position.xyz, r.ng.xyz, emitter == 3)) return;
    if (bounce == 0) {
        const vec3 c = edf * brdf * g * w;
        if (shared_vpl) shared_direct += c; else direct += c;
    } else {
        unclamped += edf * brdf * g * w;
        clamped += clamped_contribution(clamp_mode, clamp_c, contribution_scale, edf, brdf, g, d2) * w;
    }
}

// A workgroup holds 8 x 8 pixels of one VPL subset (gl_WorkGroupID.z), so the VPL index is the same
// in every invocation of it: each VPL is loaded once per workgroup, not once per pixel.
void main() {
    const int n2 = interleave * interleave;
    const int subset = int(gl_WorkGroupID.z);
    const ivec2 px = ivec2(gl_GlobalInvocationID.xy) * interleave + ivec2(subset % interleave, subset / interleave);
    if (px.x >= size.x || px.y >= size.y) return;
    const int i = px.y * size.x + px.x;
    const Receiver r = receivers[i];
    vec3 shared_direct = vec3(0.0), direct = vec3(0.0), clamped = vec3(0.0), unclamped = vec3(0.0);
    if (r.position.w > 0.0) {
        for (int j = 0; j < shared_count; ++j) add(j, r, 1.0, shared_direct, direct, clamped, unclamped, true);
        for (int j = shared_count + subset; j < vpl_count; j += n2)
            add(j, r, float(n2), shared_direct, direct, clamped, unclamped, false);
    }
    sums[4 * i + 0] = vec4(shared_direct, 0.0);
    sums[4 * i + 1] = vec4(direct, 0.0);
    sums[4 * i + 2] = vec4(clamped, 0.0);
    sums[4 * i + 3] = vec4(unclamped, 0.0);
}
