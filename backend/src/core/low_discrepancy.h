#pragma once
// A pixel's progressive low-discrepancy 2D points, two unrelated constructions for two uses in one
// sample (a pixel's sub-pixel position and its light point), so that the two are not correlated:
//
// - the R2 sequence (Roberts 2018, "The unreasonable effectiveness of quasirandom sequences"), the
//   additive recurrence on the plastic number g,  x_s = frac(shift + s (1/g, 1/g^2)),  whose every
//   prefix covers the square evenly. The shift is random per pixel (a Cranley-Patterson rotation).
// - the Sobol' (0,2)-sequence in base 2 (van der Corput, Sobol's second dimension; Kollig & Keller
//   2002, "Efficient multidimensional sampling"), under a random XOR of each coordinate's bits per
//   pixel (a random digital shift). Every prefix of 2^m points is a (0,m,2)-net: one point in each
//   of the 2^m boxes of every shape 2^-a x 2^-b with a + b = m.
//
// However many samples a progressive render has taken, they are stratified. Each point alone is
// uniform, so an estimator fed by it stays unbiased, and neighbouring pixels' errors do not line up.
#include <cmath>
#include <cstdint>

#include "core/math.h"

namespace ml {

inline vec2 r2_point(uint64_t s, vec2 shift) {
    constexpr double a1 = 0.75487766624669276005;  // 1 / g
    constexpr double a2 = 0.56984029099805326591;  // 1 / g^2
    const auto wrap = [](double v) {
        const float f = static_cast<float>(v - std::floor(v));
        return f < 1.0f ? f : 0x1.fffffep-1f;  // [0, 1), as Rng::uniform
    };
    const double k = static_cast<double>(s % (uint64_t(1) << 40));  // exact in a double, and far past any spp
    return {wrap(shift.x + k * a1), wrap(shift.y + k * a2)};
}

// Point s of the Sobol' (0,2)-sequence under the digital shift `scramble` (two random words).
inline vec2 sobol02_point(uint32_t s, uvec2 scramble) {
    uint32_t x = s;  // the van der Corput radical inverse: s's bits reversed
    x = (x << 16) | (x >> 16);
    x = ((x & 0x00ff00ffu) << 8) | ((x & 0xff00ff00u) >> 8);
    x = ((x & 0x0f0f0f0fu) << 4) | ((x & 0xf0f0f0f0u) >> 4);
    x = ((x & 0x33333333u) << 2) | ((x & 0xccccccccu) >> 2);
    x = ((x & 0x55555555u) << 1) | ((x & 0xaaaaaaaau) >> 1);
    uint32_t y = 0;  // Sobol's second dimension: its generator matrix column by column
    for (uint32_t v = 1u << 31, n = s; n != 0; n >>= 1, v ^= v >> 1)
        if (n & 1u) y ^= v;
    // The top 24 bits, as Rng::uniform: exactly representable, in [0, 1).
    return {float((x ^ scramble.x) >> 8) * 0x1p-24f, float((y ^ scramble.y) >> 8) * 0x1p-24f};
}

}  // namespace ml
