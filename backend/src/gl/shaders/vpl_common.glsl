// What the deferred gathers share: the packed receivers and VPLs (gl/deferred_gather.cpp packs
// them), the modified Phong BRDF of bsdf/bsdf.h, the contribution and its clamp modes of
// cpu/vpl_gather.h, and the shadow-map lookup of gl/shadow_maps.h. std430, vec4s only.

const float kPi = 3.14159265358979;
const float kInvPi = 0.318309886183791;
const float kInvTwoPi = 0.159154943091895;

struct Receiver {
    vec4 position;  // xyz; w: camera-path segments up to here (0: no receiver)
    vec4 ng;        // geometric normal on the viewer's side; w: the glossy exponent (< 0: no glossy lobe)
    vec4 ns;        // shading normal
    vec4 diffuse;   // kd / pi
    vec4 specular;  // ks of the glossy lobe
    vec4 wo;        // towards the viewer (glossy receivers); the weight (mirrors on the way) stays on the CPU
};

struct Vpl {
    vec4 position;   // xyz; w: emitter (0 surface, 1 area light, 2 punctual, 3 directional)
    vec4 normal;     // xyz (directional: the travel direction); w: bounce
    vec4 intensity;  // Phi with the direction-free part of the EDF folded in; w: its shadow map (< 0: none)
    vec4 lobe;       // glossy VPL: ks; w: exponent (< 0: diffuse VPL)
    vec4 lobe_wi;    // glossy VPL: where the particle came from, unit; punctual: the spot's direction
    vec4 lobe_n;     // glossy VPL: the shading normal; punctual: (type, cos outer, cos inner, falloff)
    vec4 lobe_weight;// glossy VPL: Phi * s, the lobe's weight
};

struct ShadowMap {
    vec4 origin;  // xyz; w: projection (0 paraboloid, 1 hemicube, 2 cube, 3 orthographic)
    vec4 t;       // frame; w: first tile
    vec4 b;       // w: extent (orthographic)
    vec4 n;       // the pole / the travel direction
};

float luminance(vec3 c) { return dot(c, vec3(0.2126, 0.7152, 0.0722)); }
bool is_black(vec3 c) { return c.x == 0.0 && c.y == 0.0 && c.z == 0.0; }

float log1p_accurate(float x) {  // GLSL has no log1p (Goldberg's trick)
    const float u = 1.0 + x;
    return u == 1.0 ? x : log(u) * (x / (u - 1.0));
}

// cos^n(alpha) between wi and the mirror of wo about n, as bsdf.cpp computes it (world space).
float phong_cos_pow(vec3 n, vec3 wo, vec3 wi, float exponent) {
    const vec3 d = wi - (2.0 * dot(n, wo) * n - wo);
    const float one_minus_cos = 0.5 * dot(d, d);
    if (!(one_minus_cos < 1.0)) return 0.0;
    if (exponent == 0.0) return 1.0;
    return exp(exponent * log1p_accurate(-one_minus_cos));
}

// f_r(wo -> wi) of kd/pi + ks (n+2)/(2 pi) cos^n(alpha); zero below the surface.
vec3 phong_brdf(vec3 n, vec3 kd_over_pi, vec3 ks, float exponent, vec3 wo, vec3 wi) {
    if (!(dot(n, wo) > 0.0) || !(dot(n, wi) > 0.0)) return vec3(0.0);
    return kd_over_pi + ks * ((exponent + 2.0) * phong_cos_pow(n, wo, wi, exponent) * kInvTwoPi);
}

// KHR_lights_punctual spot profile (scene.cpp: PunctualLight::spot_profile).
float spot_profile(vec4 spot, float cos_theta) {
    if (spot.x != 1.0) return 1.0;           // type: 0 point, 1 spot, 2 directional
    if (spot.w != 0.0) return max(0.0, cos_theta);  // falloff: cosine
    const float scale = 1.0 / max(0.001, spot.z - spot.y);
    const float t = clamp((cos_theta - spot.y) * scale, 0.0, 1.0);
    return t * t;
}

// The clamp modes (cpu/vpl_gather.h), 0 none, 1 brdf, 2 geometry, 3 distance, 4 contribution.
vec3 clamped_contribution(int mode, float c, float scale, vec3 edf, vec3 brdf, float g, float d2) {
    const vec3 full = edf * brdf * g;
    if (mode == 1) return edf * min(brdf, vec3(c)) * g;
    if (mode == 2) return edf * brdf * min(g, c);
    if (mode == 3) return d2 >= c * c ? full : edf * brdf * (g * (d2 / (c * c)));
    if (mode == 4) {
        const float added = luminance(full) * scale;
        return added > c ? full * (c / added) : full;
    }
    return full;
}
