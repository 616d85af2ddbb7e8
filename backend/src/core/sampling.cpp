#include "core/sampling.h"

#include <cstdint>
#include <limits>
#include <stdexcept>
#include <string>

namespace ml {

vec2 sample_disk_concentric(vec2 u) {
    Lanes<1>::F x, y;
    sample_disk_concentric<1>(Lanes<1>::F{u.x}, Lanes<1>::F{u.y}, x, y);
    return {x[0], y[0]};
}

vec3 sample_cosine_hemisphere(vec2 u) { return sample_cosine_hemisphere<1>(Lanes<1>::F{u.x}, Lanes<1>::F{u.y}).lane(0); }

vec3 sample_uniform_sphere(vec2 u) {
    // Archimedes: z is uniform on [-1, 1]; 1 - z^2 is formed as (1 - z)(1 + z) to keep the poles exact.
    const float z = 1.0f - 2.0f * u.x;
    const float r = safe_sqrt((2.0f * u.x) * (2.0f - 2.0f * u.x));
    const float phi = kTwoPi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

vec3 sample_uniform_hemisphere(vec2 u) {
    // z = 1 - u in (0, 1]: u = 0 gives the pole, never a direction in the tangent plane.
    const float z = 1.0f - u.x;
    const float r = safe_sqrt(u.x * (2.0f - u.x));
    const float phi = kTwoPi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

vec3 sample_uniform_cone(vec2 u, float cos_max) {
    // 1 - z = u (1 - cos_max) is kept as its own number so that narrow cones keep their precision.
    const float one_minus_z = u.x * (1.0f - cos_max);
    const float z = 1.0f - one_minus_z;
    const float r = safe_sqrt(one_minus_z * (2.0f - one_minus_z));
    const float phi = kTwoPi * u.y;
    return {r * std::cos(phi), r * std::sin(phi), z};
}

vec2 sample_triangle_barycentric(vec2 u) {
    Lanes<1>::F b1, b2;
    sample_triangle_barycentric<1>(Lanes<1>::F{u.x}, Lanes<1>::F{u.y}, b1, b2);
    return {b1[0], b2[0]};
}

// cos(alpha) = u^(1 / (n + 1)) inverts the lobe's CDF in cos(alpha) (Lafortune & Willems 1994).
// sin(alpha) is formed with expm1 so that lobes with huge exponents keep their angular precision.
vec3 sample_phong_lobe(vec2 u, float exponent) {
    float cos_a = 0.0f, sin_a = 1.0f;
    if (u.x > 0.0f) {
        const float t = std::log(u.x) / (exponent + 1.0f);
        cos_a = std::exp(t);
        sin_a = safe_sqrt(-std::expm1(2.0f * t));
    }
    const float phi = kTwoPi * u.y;
    return {sin_a * std::cos(phi), sin_a * std::sin(phi), cos_a};
}

float pdf_phong_lobe(float cos_alpha, float exponent) {
    if (!(cos_alpha > 0.0f)) return 0.0f;
    return (exponent + 1.0f) * kInvTwoPi * std::pow(std::min(cos_alpha, 1.0f), exponent);
}

// Vose 1991, "A linear algorithm for generating random numbers with a given distribution".
AliasTable::AliasTable(const std::vector<float>& weights) {
    if (weights.empty()) throw std::invalid_argument("AliasTable: the weight list is empty");
    if (weights.size() > std::numeric_limits<uint32_t>::max())
        throw std::invalid_argument("AliasTable: more than 2^32 - 1 weights");
    double total = 0.0;
    for (size_t i = 0; i < weights.size(); ++i) {
        const float w = weights[i];
        if (!std::isfinite(w) || w < 0.0f)
            throw std::invalid_argument("AliasTable: weight " + std::to_string(i) + " is " +
                                        std::to_string(w) + "; weights must be finite and >= 0");
        total += w;
    }
    if (!(total > 0.0)) throw std::invalid_argument("AliasTable: all weights are zero");

    const size_t n = weights.size();
    total_ = total;
    pmf_.resize(n);
    threshold_.assign(n, 0.0f);
    alias_.resize(n);
    std::vector<double> scaled(n);
    std::vector<uint32_t> small, large;
    uint32_t some_positive = 0;
    for (size_t i = 0; i < n; ++i) {
        pmf_[i] = static_cast<float>(weights[i] / total);
        scaled[i] = weights[i] / total * static_cast<double>(n);
        alias_[i] = static_cast<uint32_t>(i);
        if (weights[i] > 0.0f) some_positive = static_cast<uint32_t>(i);
        (scaled[i] < 1.0 ? small : large).push_back(static_cast<uint32_t>(i));
    }
    while (!small.empty() && !large.empty()) {
        const uint32_t s = small.back();
        small.pop_back();
        const uint32_t l = large.back();
        threshold_[s] = static_cast<float>(scaled[s]);
        alias_[s] = l;
        scaled[l] = (scaled[l] + scaled[s]) - 1.0;  // Vose's order of operations limits round-off
        if (scaled[l] < 1.0) {
            large.pop_back();
            small.push_back(l);
        }
    }
    // What is left holds probability ~1 up to round-off. A zero weight can only be left here by
    // extreme round-off; it must still never be drawn, so it forwards everything to a positive one.
    for (const auto* rest : {&small, &large})
        for (uint32_t i : *rest) {
            const bool positive = weights[i] > 0.0f;
            threshold_[i] = positive ? 1.0f : 0.0f;
            alias_[i] = positive ? i : some_positive;
        }
}

AliasTable::Sample AliasTable::sample(float u) const {
    if (pmf_.empty()) throw std::logic_error("AliasTable::sample on an empty table");
    Lanes<1>::I index;
    Lanes<1>::F pmf;
    sample<1>(Lanes<1>::F{u}, index, pmf);
    return {uint32_t(index[0]), pmf[0]};
}

}  // namespace ml
