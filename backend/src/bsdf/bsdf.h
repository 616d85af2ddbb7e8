#pragma once
// The surface model: Lambertian diffuse plus the modified Phong glossy lobe of Lafortune & Willems
// (1994), f = kd / pi + ks (n + 2) / (2 pi) cos^n(alpha), alpha the angle between wi and the mirror
// direction of wo. It is reciprocal and energy conserving whenever kd + ks <= 1 per channel, and its
// lobe is sampled exactly. Perfect mirrors are a delta lobe. All directions are in the local
// shading frame (normal = +z) and point away from the surface.
#include <optional>
#include <vector>

#include "core/lanes.h"
#include "core/math.h"
#include "core/sampling.h"

namespace ml {

// The BSDF's parameters at one surface point, after textures are applied.
struct BsdfParams {
    vec3 diffuse{0.0f};   // kd
    vec3 specular{0.0f};  // ks, the glossy lobe's albedo at normal incidence
    float exponent = 0.0f;  // Phong exponent n
    bool mirror = false;    // a perfect mirror reflecting `specular`; diffuse and exponent unused

    // glTF metallic-roughness (+ KHR_materials_specular) to the Phong model:
    //   F0 = min(0.04 specular_color, 1) specular;  ks = mix(F0, base, metallic);
    //   kd = (1 - metallic) base (1 - F0);  alpha = roughness^2, n = 2 / alpha^2 - 2 (Walter 2007),
    //   at most 1e6 (a lobe ~1 mrad wide; smooth dielectrics keep this finite lobe).
    // metallic >= 0.999 and roughness <= 0.01 is a perfect mirror; roughness >= 0.99 folds the lobe
    // into the diffuse term (n -> 0 is a constant lobe, i.e. Lambertian at normal incidence).
    static BsdfParams from_gltf(vec3 base_color, float metallic, float roughness, float specular,
                                vec3 specular_color);

    bool has_glossy() const { return !mirror && max_component(specular) > 0.0f; }
    bool has_diffuse() const { return !mirror && max_component(diffuse) > 0.0f; }
};

struct BsdfSample {
    vec3 wi;
    vec3 weight;  // f * |cos theta_i| / pdf  (for a delta lobe: the reflectance)
    float pdf;    // solid-angle pdf; for a delta lobe, the discrete probability of choosing it
    bool delta;
};

// cos^n(alpha) between wi and the mirror direction of wo (bsdf.cpp: how it keeps its precision).
float phong_cos_pow(vec3 wo, vec3 wi, float exponent);

// The BSDFs of W surface points, one per lane: the model's one implementation, which Bsdf below
// calls with W = 1 and the path tracer with a packet's lanes. The glossy lobe's transcendentals
// are computed lane by lane, only in the lanes that have one.
template <int W>
struct BsdfLanes {
    using L = Lanes<W>;
    using F = typename L::F;
    using I = typename L::I;
    using V = Vec3Lanes<W>;

    V diffuse, specular;   // sanitised as Bsdf's constructor does
    F exponent{};
    F diffuse_probability{};
    I mirror{};

    I has_glossy() const { return ~mirror & (max_component(specular) > 0.0f); }
    I has_diffuse() const { return ~mirror & (max_component(diffuse) > 0.0f); }

    struct Values {
        V f;    // f_r(wo -> wi), without the cosine
        F pdf;  // the mixture's solid-angle density
    };
    // f and the mixture pdf together: they share the one expensive term, cos^n(alpha).
    Values evaluate(V wo, V wi) const {
        const I on = ~mirror & (wo.z > 0.0f) & (wi.z > 0.0f);
        Values v{diffuse * L::splat(kInvPi), diffuse_probability * (wi.z > 0.0f ? wi.z * kInvPi : F{})};
        if (const I glossy = on & has_glossy(); L::any(glossy))
            L::for_each(glossy, [&](int k) {
                const float lobe = phong_cos_pow(wo.lane(k), wi.lane(k), exponent[k]) * kInvTwoPi;
                v.f.set_lane(k, v.f.lane(k) + specular.lane(k) * ((exponent[k] + 2.0f) * lobe));
                v.pdf[k] += (1.0f - diffuse_probability[k]) * (exponent[k] + 1.0f) * lobe;
            });
        return {select(on, v.f, V{}), on ? v.pdf : F{}};
    }

    struct Sample {
        V wi, weight;  // as in BsdfSample
        F pdf;
        I delta;
        I valid;  // a sample exists (Bsdf::sample's empty optional where not)
    };
    // Bsdf::sample, lane by lane.
    Sample sample(V wo, F u0, F u1, F u_lobe) const;
};

class Bsdf {
public:
    explicit Bsdf(const BsdfParams& params);

    // f_r(wo -> wi), without the cosine; zero when wo or wi is below the surface, and for mirrors.
    vec3 eval(vec3 wo, vec3 wi) const;
    // Solid-angle density with which sample() returns wi; zero for mirrors.
    float pdf(vec3 wo, vec3 wi) const;
    // Chooses the diffuse or the glossy lobe with u_lobe (in proportion to the largest channel of
    // kd and of ks; pdf() is the same mixture), then a direction with u. Empty when the sample
    // falls below the surface, wo is below it, or kd = ks = 0.
    std::optional<BsdfSample> sample(vec3 wo, vec2 u, float u_lobe) const;

    bool is_delta() const { return params_.mirror; }
    const BsdfParams& params() const { return params_; }
    // Lane k of `lanes` becomes this BSDF.
    template <int W>
    void put_lane(BsdfLanes<W>& lanes, int k) const {
        lanes.diffuse.set_lane(k, params_.diffuse);
        lanes.specular.set_lane(k, params_.specular);
        lanes.exponent[k] = params_.exponent;
        lanes.diffuse_probability[k] = diffuse_probability_;
        lanes.mirror[k] = params_.mirror ? -1 : 0;
    }

private:
    BsdfParams params_;
    float diffuse_probability_;
};

// Fixed BSDFs (the untextured materials'), by index, laid out for lanes to gather.
class BsdfTable {
public:
    void push_back(const Bsdf& bsdf) {
        BsdfLanes<1> one;
        bsdf.put_lane(one, 0);
        diffuse_.push_back(one.diffuse.lane(0));
        specular_.push_back(one.specular.lane(0));
        exponent_.push_back(one.exponent[0]);
        diffuse_probability_.push_back(one.diffuse_probability[0]);
        mirror_.push_back(one.mirror[0]);
    }
    // BSDF index[k] in lane k.
    template <int W>
    BsdfLanes<W> gather(typename Lanes<W>::I index) const {
        using L = Lanes<W>;
        return {Vec3Lanes<W>::gather(diffuse_.data(), index), Vec3Lanes<W>::gather(specular_.data(), index),
                L::gather(exponent_.data(), index), L::gather(diffuse_probability_.data(), index),
                L::gather_int(mirror_.data(), index)};
    }

private:
    std::vector<vec3> diffuse_, specular_;
    std::vector<float> exponent_, diffuse_probability_;
    std::vector<int32_t> mirror_;
};

template <int W>
typename BsdfLanes<W>::Sample BsdfLanes<W>::sample(V wo, F u0, F u1, F u_lobe) const {
    const V reflected{-wo.x, -wo.y, wo.z};  // the mirror direction
    const I above = wo.z > 0.0f;
    Sample s{reflected, specular, L::splat(1.0f), mirror, above & mirror & ~is_black(specular)};
    const I lobed = above & ~mirror & (has_diffuse() | has_glossy());
    if (!L::any(lobed)) return s;
    const I diffuse_lobe = lobed & (u_lobe < diffuse_probability);
    V wi{};
    if (L::any(diffuse_lobe)) wi = sample_cosine_hemisphere<W>(u0, u1);
    if (const I glossy_lobe = lobed & ~diffuse_lobe; L::any(glossy_lobe))
        L::for_each(glossy_lobe, [&](int k) {
            wi.set_lane(k, Basis::from_normal(reflected.lane(k)).to_world(sample_phong_lobe({u0[k], u1[k]}, exponent[k])));
        });
    const Values v = evaluate(wo, wi);
    const V weight = v.f * (wi.z / v.pdf);
    // Empty where the glossy lobe reaches below the horizon, or where nothing can be sampled.
    const I valid = lobed & (wi.z > 0.0f) & (v.pdf > 0.0f) & is_finite(weight);
    s.wi = select(lobed, wi, s.wi);
    s.weight = select(lobed, weight, s.weight);
    s.pdf = lobed ? v.pdf : s.pdf;
    s.valid = lobed ? valid : s.valid;
    return s;
}

}  // namespace ml
