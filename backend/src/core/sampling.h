#pragma once
// Warping of uniform random numbers to the distributions the renderer samples, each with its pdf.
// Every routine here has a chi-square test in tests/cpp/test_sampling.cpp.
#include <cstdint>
#include <vector>

#include "core/lanes.h"
#include "core/math.h"

namespace ml {

// The concentric map of [0,1)^2 onto the unit disc (Shirley & Chiu 1997), lane by lane, in Cline's
// single-branch form (as in pbrt): each concentric square ring maps to a ring of the disc, so
// strata stay compact and the map is area-preserving. The ring of radius r (the larger of |2u - 1|
// in x or y) sweeps the angle (pi/4) q, |q| <= 1, about the x axis or about the y axis, where cos
// and sin of pi/2 - phi are sin and cos of phi: one quarter-range sine and cosine serve both
// halves, without a branch.
template <int W>
void sample_disk_concentric(typename Lanes<W>::F ux, typename Lanes<W>::F uy, typename Lanes<W>::F& x,
                            typename Lanes<W>::F& y) {
    using L = Lanes<W>;
    const typename L::F ox = 2.0f * ux - 1.0f;
    const typename L::F oy = 2.0f * uy - 1.0f;
    const typename L::I about_x = L::abs(ox) > L::abs(oy);
    const typename L::F r = about_x ? ox : oy;
    const typename L::I centre = (ox == 0.0f) & (oy == 0.0f);
    // q = oy/ox or ox/oy; the centre's 0/0 is replaced by the centre itself below.
    const typename L::F q = (about_x ? oy : ox) / (centre ? L::splat(1.0f) : r);
    typename L::F s, c;
    L::sin_cos_quarter((kPi / 4.0f) * q, s, c);
    x = centre ? typename L::F{} : r * (about_x ? c : s);
    y = centre ? typename L::F{} : r * (about_x ? s : c);
}

vec2 sample_disk_concentric(vec2 u);

// Cosine-weighted hemisphere around +z, lane by lane; pdf = cos(theta) / pi. Malley's method: a
// uniform point on the disc lifted to the hemisphere has density cos/pi. The concentric map's
// radius is max(|2u - 1|), so z = sqrt((1 - r)(1 + r)) is exact to rounding at grazing angles,
// where 1 - |d|^2 would round to 0 and give a useless direction in the plane.
template <int W>
Vec3Lanes<W> sample_cosine_hemisphere(typename Lanes<W>::F ux, typename Lanes<W>::F uy) {
    using L = Lanes<W>;
    Vec3Lanes<W> w;
    sample_disk_concentric<W>(ux, uy, w.x, w.y);
    const typename L::F r = L::max(L::abs(2.0f * ux - 1.0f), L::abs(2.0f * uy - 1.0f));
    const typename L::F z2 = (1.0f - r) * (1.0f + r);
    w.z = L::sqrt(z2 > 0.0f ? z2 : typename L::F{});
    return w;
}

vec3 sample_cosine_hemisphere(vec2 u);
inline float pdf_cosine_hemisphere(float cos_theta) { return cos_theta > 0.0f ? cos_theta * kInvPi : 0.0f; }

vec3 sample_uniform_sphere(vec2 u);
inline float pdf_uniform_sphere() { return kInvFourPi; }

vec3 sample_uniform_hemisphere(vec2 u);
inline float pdf_uniform_hemisphere() { return kInvTwoPi; }

// Uniform over the cone of directions around +z with cos(theta) >= cos_max.
vec3 sample_uniform_cone(vec2 u, float cos_max);
inline float pdf_uniform_cone(float cos_max) { return 1.0f / (kTwoPi * (1.0f - cos_max)); }

// Barycentric coordinates (b1, b2) uniform over a triangle, lane by lane: Heitz 2019, "A
// Low-Distortion Map Between Triangle and Square", which unlike the sqrt(u) map keeps neighbouring
// strata neighbours and needs no square root.
template <int W>
void sample_triangle_barycentric(typename Lanes<W>::F ux, typename Lanes<W>::F uy, typename Lanes<W>::F& b1,
                                 typename Lanes<W>::F& b2) {
    const typename Lanes<W>::I below = ux < uy;
    const typename Lanes<W>::F half_x = 0.5f * ux, half_y = 0.5f * uy;
    b1 = below ? half_x : ux - half_y;
    b2 = below ? uy - half_x : half_y;
}
vec2 sample_triangle_barycentric(vec2 u);

// Phong lobe around +z: pdf = (n + 1) / (2 pi) * cos^n(alpha) (Lafortune & Willems 1994).
// A float cos_alpha resolves 1 - cos_alpha only to 6e-8, which skews the pdf of lobes with n above
// ~1e5; the Bsdf therefore evaluates its lobe from |wi - r|^2 instead of calling pdf_phong_lobe.
vec3 sample_phong_lobe(vec2 u, float exponent);
float pdf_phong_lobe(float cos_alpha, float exponent);

// Discrete distribution with O(1) sampling (Walker / Vose alias method). Weights must be finite and
// >= 0 with a positive sum, else the constructor throws std::invalid_argument; a zero weight is
// never drawn.
class AliasTable {
public:
    AliasTable() = default;
    explicit AliasTable(const std::vector<float>& weights);

    struct Sample {
        uint32_t index;
        float pmf;
    };
    // Draws an index with probability weight[i] / sum(weights) from one uniform number in [0, 1)
    // (values outside are clamped). Throws std::logic_error on a default-constructed table.
    Sample sample(float u) const;
    // The same, lane by lane. Double precision so that u * n never rounds up to n; u >= 1 (out of
    // contract) is clamped. One float carries 24 bits: the remainder that picks between a cell and
    // its alias keeps 24 - log2(n) of them, ample for the tables a scene has (a 2^14-entry table
    // keeps 10 bits).
    template <int W>
    void sample(typename Lanes<W>::F u, typename Lanes<W>::I& index, typename Lanes<W>::F& pmf) const {
        using L = Lanes<W>;
        using D = typename VectorOf<double, W>::type;
        const double n = static_cast<double>(pmf_.size());
        const D ud = __builtin_convertvector(u, D);
        const D clamped = ud < 0.0 ? D{} : (1.0 < ud ? D{} + 1.0 : ud);
        const D x = clamped * n;
        const D cell_d = n - 1.0 < x ? D{} + (n - 1.0) : x;
        const typename L::I cell = __builtin_convertvector(cell_d, typename L::I);
        const D rest = x - __builtin_convertvector(cell, D);
        const D threshold = __builtin_convertvector(L::gather(threshold_.data(), cell), D);
        index = __builtin_convertvector(rest < threshold, typename L::I) ? cell : L::gather_int(alias_.data(), cell);
        pmf = L::gather(pmf_.data(), index);
    }
    float pmf(uint32_t index) const { return pmf_[index]; }
    size_t size() const { return pmf_.size(); }
    bool empty() const { return pmf_.empty(); }
    double total_weight() const { return total_; }

private:
    std::vector<float> pmf_;
    std::vector<float> threshold_;
    std::vector<uint32_t> alias_;
    double total_ = 0.0;
};

}  // namespace ml
