#pragma once
// Bias compensation for clamped VPLs (Kollig & Keller 2004, "Illumination in the presence of weak
// singularities"; pbrt-v2 `igi`): what clamping removes is the integral over directions at x of
//     f_x cos_x (1 - G_clamped / G) L_r(y -> x),   y the surface seen from x in that direction,
// non-zero only where the clamp acts (for geometry and distance clamping: only for y close to x, so
// the gather rays are short). Sampling the direction by the BSDF and path-tracing the reflected
// radiance L_r at y (everything the VPLs stand for: not y's own emission) recovers it without bias,
// so clamped + compensated IR converges to the path tracer.
#include <atomic>
#include <cstdint>
#include <vector>

#include "cpu/vpl_gather.h"
#include "lights/light_sampler.h"

namespace ml {

// The clamp modes whose loss is a function of (x, y) alone and so can be path-traced: brdf,
// geometry, distance. `contribution` depends on each VPL's power; `none` loses nothing.
bool bias_compensable(ClampMode mode);

struct BiasCompensationSettings {
    ClampSettings clamp;
    uint64_t seed = 0;
    int max_depth = 8;
    int rr_depth = 5;
    int threads = 0;
};

// Sums per receiver of the compensation's samples: the pixel gets weight * sum / samples.
struct BiasSums {
    std::vector<double> sum;  // receivers * 3
    uint32_t samples = 0;     // per receiver, so far
    uint64_t rays = 0;        // gather rays (short ones for geometry/distance)
    uint64_t paths = 0;       // residual paths traced (gather rays that found the clamp active)

    explicit BiasSums(size_t receivers = 0) : sum(3 * receivers) {}
    size_t bytes() const { return sum.size() * sizeof(double); }
};

// Adds samples [sums.samples, sums.samples + count) of every receiver. Receiver i, sample s draws
// from Rng(hash(seed, i), s), its direction from its pixel's R2 sequence: bit-identical at any
// thread count and split into passes.
void compensate_bias(const Scene& scene, const Bvh& bvh, const LightSampler& lights, const MaterialTable& materials,
                     const GBuffer& gbuffer, const BiasCompensationSettings& settings, uint32_t count, BiasSums& sums,
                     const std::atomic<bool>* cancel = nullptr);

}  // namespace ml
