#pragma once
// The direct light at a G-buffer's receivers: next-event estimation, one point on a light and one
// shadow ray per receiver and sample. The path tracer's direct stage traces, per sample, a camera
// ray, the light sample's shadow ray and a BSDF sample to weigh the two by MIS (3 rays); a raster
// G-buffer's receivers are there already, and light sampling alone is unbiased (MIS lowers the
// variance of glossy lobes sharper than the light, which light sampling alone keeps). The light
// point of sample s is point s of the receiver's R2 sequence (core/low_discrepancy.h): stratified.
// What the camera sees of the emitters is the G-buffer's (GBuffer::emitted).
#include <atomic>
#include <cstdint>
#include <vector>

#include "cpu/vpl_gather.h"
#include "lights/light_sampler.h"
#include "rt/bvh.h"

namespace ml {

struct ReceiverDirect {
    std::vector<double> sum;  // 3 per receiver: the sum over its samples of f cos Le / pdf (unweighted)
    uint32_t samples = 0;     // per receiver
    uint64_t rays = 0;

    explicit ReceiverDirect(size_t receivers = 0) : sum(3 * receivers, 0.0) {}
    size_t bytes() const { return sum.size() * sizeof(double); }
    // The direct light of every pixel (H x W x 3): the emission seen, plus each receiver's mean
    // times its weight.
    std::vector<float> image(const GBuffer& gbuffer) const;
};

struct ReceiverDirectSettings {
    uint64_t seed = 0;
    int max_depth = 8;  // a receiver after `segments` camera segments takes the light if segments + 1 <= it
    int threads = 0;
};

// Adds samples [out.samples, out.samples + count) of every receiver.
void receiver_direct(const GBuffer& gbuffer, const Bvh& bvh, const LightSampler& lights,
                     const ReceiverDirectSettings& settings, uint32_t count, ReceiverDirect& out,
                     const std::atomic<bool>* cancel = nullptr);

}  // namespace ml
