#pragma once
// A pixel's progressive low-discrepancy 2D points: the R2 sequence (Roberts 2018, "The unreasonable
// effectiveness of quasirandom sequences"), the additive recurrence on the plastic number g,
//   x_s = frac(shift + s (1/g, 1/g^2)),
// whose every prefix covers the square evenly, so that however many samples a progressive render
// has taken, they are stratified. The shift is random per pixel (a Cranley-Patterson rotation):
// each point alone is uniform, so an estimator fed by it stays unbiased, and neighbouring pixels'
// errors do not line up.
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

}  // namespace ml
