#include "bsdf/bsdf.h"

#include "core/sampling.h"

namespace ml {

namespace {

// Beyond this the lobe (about 1 mrad wide) is a mirror to the eye, while float32 directions lose
// the precision to sample and evaluate it consistently; roughness -> 0 would give n -> infinity.
constexpr float kMaxExponent = 1.0e6f;

float clamp01(float x) { return x > 0.0f ? std::min(x, 1.0f) : 0.0f; }  // NaN -> 0
vec3 clamp01(vec3 c) { return {clamp01(c.x), clamp01(c.y), clamp01(c.z)}; }
vec3 non_negative(vec3 c) {
    auto f = [](float x) { return x > 0.0f && std::isfinite(x) ? x : 0.0f; };
    return {f(c.x), f(c.y), f(c.z)};
}

vec3 mirror_direction(vec3 wo) { return {-wo.x, -wo.y, wo.z}; }

}  // namespace

// cos^n(alpha) between wi and r = mirror(wo). 1 - cos(alpha) is taken as |wi - r|^2 / 2, which
// keeps its relative precision for the tiny angles of sharp lobes where 1 - dot(wi, r) is all
// round-off; the formula is symmetric in (wo, wi) bit for bit, so eval stays exactly reciprocal.
float phong_cos_pow(vec3 wo, vec3 wi, float exponent) {
    const vec3 d = wi - mirror_direction(wo);
    const float one_minus_cos = 0.5f * glm::dot(d, d);
    if (!(one_minus_cos < 1.0f)) return 0.0f;  // alpha >= 90 degrees: outside the lobe
    if (exponent == 0.0f) return 1.0f;
    return std::exp(exponent * std::log1p(-one_minus_cos));
}

BsdfParams BsdfParams::from_gltf(vec3 base_color, float metallic, float roughness, float specular,
                                 vec3 specular_color) {
    const vec3 base = clamp01(base_color);
    const float m = clamp01(metallic);
    const float r = clamp01(roughness);
    // KHR_materials_specular: the dielectric F0 = 0.04 tinted and scaled, at most 1.
    const vec3 f0 = glm::min(0.04f * non_negative(specular_color), vec3(1.0f)) * clamp01(specular);

    BsdfParams p;
    p.specular = glm::mix(f0, base, m);
    // With base, F0 <= 1: kd + ks = (1 - m)(base (1 - F0) + F0) + m base <= 1 per channel.
    p.diffuse = (1.0f - m) * base * (vec3(1.0f) - f0);
    if (m >= 0.999f && r <= 0.01f) {
        p.mirror = true;
        p.diffuse = vec3(0.0f);
        return p;
    }
    if (r >= 0.99f) {
        // n -> 0 is a constant lobe: fold it into the Lambertian term, which it equals at normal
        // incidence, and is cheaper and lower-variance to sample.
        p.diffuse += p.specular;
        p.specular = vec3(0.0f);
        return p;
    }
    // Beckmann-to-Phong exponent of Walter et al. 2007 with the GGX/Disney alpha = roughness^2.
    const float alpha = r * r;
    const float alpha2 = alpha * alpha;
    p.exponent = alpha2 > 2.0f / (kMaxExponent + 2.0f) ? std::max(0.0f, 2.0f / alpha2 - 2.0f)
                                                       : kMaxExponent;
    return p;
}

Bsdf::Bsdf(const BsdfParams& params) : params_(params) {
    params_.diffuse = non_negative(params_.diffuse);
    params_.specular = non_negative(params_.specular);
    params_.exponent = params_.exponent > 0.0f ? std::min(params_.exponent, kMaxExponent) : 0.0f;
    // Lobe choice in proportion to the largest channel of each albedo: the sample weight's largest
    // channel then stays near 1 even for saturated colours, where luminance would skew it.
    const float d = params_.has_diffuse() ? max_component(params_.diffuse) : 0.0f;
    const float s = params_.has_glossy() ? max_component(params_.specular) : 0.0f;
    diffuse_probability_ = d + s > 0.0f ? d / (d + s) : 0.0f;
}

vec3 Bsdf::eval(vec3 wo, vec3 wi) const {
    BsdfLanes<1> lanes;
    put_lane(lanes, 0);
    return lanes.evaluate(Vec3Lanes<1>::splat(wo), Vec3Lanes<1>::splat(wi)).f.lane(0);
}

float Bsdf::pdf(vec3 wo, vec3 wi) const {
    BsdfLanes<1> lanes;
    put_lane(lanes, 0);
    return lanes.evaluate(Vec3Lanes<1>::splat(wo), Vec3Lanes<1>::splat(wi)).pdf[0];
}

std::optional<BsdfSample> Bsdf::sample(vec3 wo, vec2 u, float u_lobe) const {
    BsdfLanes<1> lanes;
    put_lane(lanes, 0);
    const BsdfLanes<1>::Sample s = lanes.sample(Vec3Lanes<1>::splat(wo), Lanes<1>::F{u.x}, Lanes<1>::F{u.y}, Lanes<1>::F{u_lobe});
    if (!s.valid[0]) return std::nullopt;
    return BsdfSample{s.wi.lane(0), s.weight.lane(0), s.pdf[0], s.delta[0] != 0};
}

}  // namespace ml
