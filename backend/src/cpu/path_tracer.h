#pragma once
// The reference path tracer: next-event estimation and BSDF sampling combined by multiple
// importance sampling (power heuristic, Veach 1997 ch. 9), Russian roulette, Mitsuba's max_depth
// convention. With `direct_only` it stops after the direct light of the first non-specular vertex
// (camera paths pass through mirrors): the `direct` method, and the direct part of every VPL method;
// there a Lambertian vertex takes its light sample alone, and only a glossy one adds MIS.
#include <atomic>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

#include "core/rng.h"
#include "lights/light_sampler.h"
#include "rt/bvh.h"
#include "scene/pinhole_camera.h"
#include "scene/surface_point.h"

namespace ml {

struct PathTracerSettings {
    int max_depth = 8;
    int rr_depth = 5;  // Russian roulette from this many segments on (Mitsuba's default)
    bool direct_only = false;
};

// The segments of one traced path, for the path-integral lesson's `paths` buffer.
struct PathTrace {
    enum Kind { kCameraOrBsdf = 0, kLightConnection = 1, kBlockedConnection = 2 };
    struct Segment {
        vec3 from, to;
        Kind kind;
        vec3 contribution;  // f/p (with its MIS weight) of the complete path this segment ends
    };
    std::vector<Segment> segments;
};

// Sums of a pass's samples per pixel, with the AOVs of the first hit.
struct Accumulation {
    int width = 0, height = 0;
    uint32_t samples = 0;
    std::vector<double> color, albedo, normal;  // W*H*3
    std::vector<double> depth;                  // W*H
    uint64_t rays = 0;

    Accumulation(int w, int h);
    std::vector<float> mean(const std::vector<double>& sum) const;  // per sample
};

class PathTracer {
public:
    PathTracer(const Scene& scene, const Bvh& bvh, const LightSampler& lights, const MaterialTable& materials,
               PathTracerSettings settings);

    // One sample of the radiance arriving along `ray`. `first_hit` (optional) receives the AOVs.
    struct FirstHit {
        bool hit = false;
        vec3 position{0.0f}, albedo{0.0f}, normal{0.0f};
    };
    // `first_light` (optional): the uniforms of the first light sample, which render_pass stratifies
    // over a pixel's samples (core/low_discrepancy.h); later ones come from `rng`.
    vec3 radiance(Ray ray, Rng& rng, uint64_t& rays, FirstHit* first_hit, PathTrace* trace,
                  const vec2* first_light = nullptr) const;

    // One path to trace: its camera ray and random numbers in, its radiance out.
    struct PathSample {
        Ray ray;
        Rng rng;
        const vec2* first_light = nullptr;
        FirstHit* first_hit = nullptr;
        PathTrace* trace = nullptr;
        vec3 radiance{0.0f};
    };
    // Any number of paths, kPacketLanes at a time in lock step, segment by segment: each path in a
    // SIMD lane of the shading (core/lanes.h), and their rays reach Embree as packets. The paths'
    // first vertices go kPacketLanes consecutive paths at a time (a pixel's samples: their camera
    // rays and light connections coherent); after that a lane whose path ends takes the next one
    // still going, so the lanes stay full. Each path draws from its own rng as it would alone, and
    // gets the radiance, to the bit, that the single-path call above returns (the same code, one
    // lane wide).
    void radiance(std::span<PathSample> paths, uint64_t& rays) const;

    // Adds samples [first_sample, first_sample + count) of every pixel into `acc`, over tiles on
    // `threads` threads. Pixel (x, y), sample s draws from Rng(hash(seed, pixel), s); its position in
    // the pixel is point s of the pixel's Sobol' (0,2)-sequence and its first light sample point s of
    // the pixel's R2 sequence: bit-identical for any thread count and any split into passes.
    void render_pass(const PinholeCamera& camera, uint64_t seed, uint32_t first_sample, uint32_t count, int threads,
                     Accumulation& acc, std::optional<ivec2> trace_pixel, int trace_paths,
                     std::vector<PathTrace>* traces, const std::atomic<bool>* cancel) const;

private:
    struct PathState;
    template <int W>
    struct Packet;
    // paths[0, n) in W lanes, segment by segment: one path at a time with W = 1.
    template <int W>
    void trace_paths(PathSample* paths, size_t n, uint64_t& rays) const;
    template <int W>
    uint32_t step(Packet<W>& packet, uint32_t live, bool coherent, uint64_t& rays) const;
    template <int W>
    typename Lanes<W>::I shade(Packet<W>& packet, const typename Bvh::HitLanes<W>& hit, typename Lanes<W>::I on,
                               uint32_t& connecting) const;

    const Scene& scene_;
    const Bvh& bvh_;
    const LightSampler& lights_;
    const MaterialTable& materials_;
    PathTracerSettings settings_;
    // By material: the BSDF of an untextured one, and what sends a hit down the lane-by-lane path.
    BsdfTable bsdfs_;
    std::vector<int32_t> textured_, emissive_;
};

// The shadow ray of next-event estimation from `origin` (x offset off its surface) towards light
// sample `ls` drawn at x: to a surface light's point offset off that surface, ending just short of
// it; unbounded towards a directional light.
Ray light_shadow_ray(const RayOffset& offset, vec3 x, vec3 origin, const LightSampler::DirectSample& ls);

// The same, lane by lane: the rays' directions and ends (their origins are `origin`).
template <int W>
struct ShadowRayLanes {
    Vec3Lanes<W> direction;
    typename Lanes<W>::F tmax;
};
template <int W>
ShadowRayLanes<W> light_shadow_rays(const RayOffset& offset, const Vec3Lanes<W>& x, const Vec3Lanes<W>& origin,
                                    const Vec3Lanes<W>& wi, typename Lanes<W>::F distance,
                                    const Vec3Lanes<W>& light_normal, typename Lanes<W>::I delta) {
    using L = Lanes<W>;
    // A light point on a surface is offset off it too, towards the shading point.
    const Vec3Lanes<W> light_point = x + wi * distance;
    const Vec3Lanes<W> target =
        select(delta, light_point, offset(light_point, select(dot(light_normal, wi) < 0.0f, light_normal, -light_normal)));
    const typename L::I bounded = L::is_finite(distance);  // not a directional light
    return {select(bounded, target - origin, wi), bounded ? L::splat(1.0f - 1e-4f) : L::splat(kInfinity)};
}

// Veach's power heuristic (beta = 2), for a float or for lanes of them.
template <class F>
inline F power_heuristic(F a, F b) {
    const F a2 = a * a, b2 = b * b;
    return a2 + b2 > 0.0f ? a2 / (a2 + b2) : F{};
}

}  // namespace ml
