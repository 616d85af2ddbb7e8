#include "cpu/path_tracer.h"

#include <bit>
#include <stdexcept>

#include "core/low_discrepancy.h"
#include "core/parallel.h"
#include "pipeline/method.h"

namespace ml {
namespace {

constexpr uint64_t kLightShiftStream = 0x52325f7368696674ull;  // "R2_shift": the pixel's R2 rotation
constexpr uint64_t kJitterShiftStream = 0x536f626f6c787221ull;  // "Sobolxr!": its (0,2)-sequence's scramble
// A pixel's samples go in lock step from this many on; fewer are traced one by one, which the
// bookkeeping of the lock step would slow down (measured at 4 spp: 5-10%).
constexpr int kMinPacketPaths = 8;

}  // namespace

Accumulation::Accumulation(int w, int h)
    : width(w), height(h), color(size_t(w) * h * 3), albedo(size_t(w) * h * 3), normal(size_t(w) * h * 3),
      depth(size_t(w) * h) {}

std::vector<float> Accumulation::mean(const std::vector<double>& sum) const {
    std::vector<float> out(sum.size());
    const double scale = samples ? 1.0 / samples : 0.0;
    for (size_t i = 0; i < sum.size(); ++i) out[i] = static_cast<float>(sum[i] * scale);
    return out;
}

Ray light_shadow_ray(const RayOffset& offset, vec3 x, vec3 origin, const LightSampler::DirectSample& ls) {
    if (!std::isfinite(ls.distance)) return {origin, ls.wi, kInfinity};  // a directional light
    // A light point on a surface is offset off it too, towards the shading point.
    const vec3 light_point = x + ls.wi * ls.distance;
    const vec3 target = ls.delta ? light_point
                                 : offset(light_point, glm::dot(ls.light_normal, ls.wi) < 0.0f ? ls.light_normal
                                                                                               : -ls.light_normal);
    return {origin, target - origin, 1.0f - 1e-4f};
}

PathTracer::PathTracer(const Scene& scene, const Bvh& bvh, const LightSampler& lights, const MaterialTable& materials,
                       PathTracerSettings settings)
    : scene_(scene), bvh_(bvh), lights_(lights), materials_(materials), settings_(settings) {}

// A path's state between two of its segments.
struct PathTracer::PathState {
    vec3 beta{1.0f};
    float prev_pdf = 0.0f;     // solid-angle pdf of the BSDF sample that made the current ray
    bool prev_delta = true;    // the camera ray, or a mirror bounce: no light sample competes
    bool direct_done = false;  // direct_only: the non-specular vertex has been lit
    vec3 prev_position{0.0f};
    // The light connection of the vertex just shaded, traced with the packet's others.
    Ray shadow;
    vec3 shadow_contribution{0.0f};  // added when the shadow ray is free
    vec3 shadow_end{0.0f};           // the light point, for the path's trace
};

vec3 PathTracer::radiance(Ray ray, Rng& rng, uint64_t& rays, FirstHit* first_hit, PathTrace* trace,
                          const vec2* first_light) const {
    PathSample path{ray, rng, first_light, first_hit, trace};
    PathState state;
    state.prev_position = ray.origin;
    for (int depth = 1;; ++depth) {
        const Hit hit = bvh_.intersect(ray);
        ++rays;
        const Vertex v = shade(path, state, ray, hit, depth);
        if (v.connects) {
            ++rays;
            connect(path, state, !bvh_.occluded(state.shadow));
        }
        if (!v.continues) break;
    }
    rng = path.rng;
    return path.radiance;
}

void PathTracer::connect(PathSample& path, const PathState& state, bool free) const {
    if (free) path.radiance += state.shadow_contribution;
    if (path.trace)
        path.trace->segments.push_back({state.prev_position, state.shadow_end,
                                        free ? PathTrace::kLightConnection : PathTrace::kBlockedConnection,
                                        free ? state.shadow_contribution : vec3(0.0f)});
}

void PathTracer::radiance(std::span<PathSample> paths, uint64_t& rays) const {
    constexpr int kLanes = Bvh::kPacketSize;
    if (paths.size() > size_t(kLanes)) throw std::invalid_argument("PathTracer::radiance: more than 16 paths");
    const int n = int(paths.size());
    PathState state[kLanes];
    Ray segment[kLanes], shadow[kLanes];
    Hit hit[kLanes];
    for (int k = 0; k < n; ++k) {
        paths[k].radiance = vec3(0.0f);
        state[k].prev_position = paths[k].ray.origin;
        segment[k] = paths[k].ray;
    }
    uint32_t live = (1u << n) - 1u;
    for (int depth = 1; live; ++depth) {  // segment[k] is path k's segment number `depth`
        // Camera rays go as a packet (a pixel's samples: coherent). Bounces scatter, and single rays
        // trace them as fast as a packet's traversal does (cornell-box, measured).
        if (depth == 1)
            bvh_.intersect_packet(std::span<const Ray>(segment, n), live, std::span<Hit>(hit, n), true);
        else
            for (uint32_t m = live; m; m &= m - 1) hit[std::countr_zero(m)] = bvh_.intersect(segment[std::countr_zero(m)]);
        rays += std::popcount(live);
        uint32_t connecting = 0;  // the paths with a light connection to test
        for (uint32_t m = live; m; m &= m - 1) {
            const int k = std::countr_zero(m);
            const Vertex v = shade(paths[k], state[k], segment[k], hit[k], depth);
            if (v.connects) {
                connecting |= m & -m;
                shadow[k] = state[k].shadow;
            }
            if (!v.continues) live &= ~(m & -m);
        }
        if (!connecting) continue;
        // Light connections share their end (a small light) and go as packets at every depth.
        const uint32_t blocked = bvh_.occluded_packet(std::span<const Ray>(shadow, n), connecting);
        rays += std::popcount(connecting);
        for (uint32_t m = connecting; m; m &= m - 1)
            connect(paths[std::countr_zero(m)], state[std::countr_zero(m)], !(blocked & (m & -m)));
    }
}

PathTracer::Vertex PathTracer::shade(PathSample& path, PathState& st, Ray& ray, const Hit& hit, int depth) const {
    const RayOffset& offset = bvh_.offset();
    if (!hit) {
        if (path.trace)
            path.trace->segments.push_back({ray.origin, ray.origin + ray.direction * 1e3f, PathTrace::kCameraOrBsdf, vec3(0.0f)});
        return {false, false};
    }
    const SurfacePoint sp = surface_point(scene_.mesh, hit);
    const vec3 wo = -ray.direction;
    const vec3 emitted = materials_.emitted(sp, wo);
    vec3 hit_contribution(0.0f);
    if (!is_black(emitted)) {
        const float weight = st.prev_delta ? 1.0f
                                           : power_heuristic(st.prev_pdf, lights_.pdf_direct(st.prev_position, sp.triangle,
                                                                                             sp.position, sp.geometric_normal));
        hit_contribution = st.beta * emitted * weight;
        path.radiance += hit_contribution;
    }
    if (path.trace) path.trace->segments.push_back({ray.origin, sp.position, PathTrace::kCameraOrBsdf, hit_contribution});
    if (depth >= settings_.max_depth || st.direct_done) return {false, false};

    // Shade on the side the path arrives from; a shading normal that disagrees with the
    // geometric one is replaced rather than allowed to leak light through the surface.
    const vec3 ng = glm::dot(sp.geometric_normal, wo) >= 0.0f ? sp.geometric_normal : -sp.geometric_normal;
    vec3 ns = glm::dot(sp.shading_normal, ng) >= 0.0f ? sp.shading_normal : -sp.shading_normal;
    if (glm::dot(ns, wo) <= 0.0f) ns = ng;
    const Basis frame = Basis::from_normal(ns);
    const vec3 wo_local = frame.to_local(wo);
    const Bsdf bsdf(materials_.bsdf_params(sp));
    if (path.first_hit && depth == 1) {
        path.first_hit->hit = true;
        path.first_hit->position = sp.position;
        path.first_hit->normal = ns;
        path.first_hit->albedo = bsdf.params().diffuse + bsdf.params().specular;
    }
    const vec3 origin = offset(sp.position, ng);
    st.prev_position = sp.position;  // the shadow ray's start for the trace; the next segment's MIS point
    Vertex vertex{false, true};

    // Next-event estimation: a light point, its MIS weight against BSDF sampling. A direct_only
    // path at a Lambertian vertex takes the light sample alone: BSDF sampling would trace one more
    // ray only to find the light again, a technique that wins only for glossy lobes. The shadow ray
    // is traced after this, with the other paths' (radiance above): it decides only whether the
    // contribution counts, and draws no random numbers.
    const bool light_only = settings_.direct_only && !bsdf.params().has_glossy() && !bsdf.is_delta();
    if (!bsdf.is_delta()) {
        const float u_select = path.rng.uniform();
        vec2 u_light = path.rng.uniform2();  // drawn either way: later dimensions stay where they were
        if (path.first_light) u_light = *path.first_light;
        path.first_light = nullptr;
        if (auto ls = lights_.sample_direct(sp.position, u_select, u_light); ls && glm::dot(ls->wi, ng) > 0.0f) {
            const vec3 wi_local = frame.to_local(ls->wi);
            const vec3 f = bsdf.eval(wo_local, wi_local);
            if (!is_black(f)) {
                const float weight =
                    ls->delta || light_only ? 1.0f : power_heuristic(ls->pdf, bsdf.pdf(wo_local, wi_local));
                st.shadow = light_shadow_ray(offset, sp.position, origin, *ls);
                st.shadow_contribution = st.beta * f * (std::abs(wi_local.z) * weight / ls->pdf) * ls->radiance;
                st.shadow_end = std::isfinite(ls->distance) ? sp.position + ls->wi * ls->distance : sp.position + ls->wi * 1e3f;
                vertex.connects = true;
            }
        }
    }
    if (light_only) return {vertex.connects, false};

    // Continue by BSDF sampling.
    const float u_lobe = path.rng.uniform();
    const vec2 u_bsdf = path.rng.uniform2();
    const auto bs = bsdf.sample(wo_local, u_bsdf, u_lobe);
    if (!bs) return {vertex.connects, false};
    const vec3 wi = frame.to_world(bs->wi);
    if (glm::dot(wi, ng) <= 0.0f) return {vertex.connects, false};  // reflection only: below the geometric surface
    st.beta *= bs->weight;
    st.prev_pdf = bs->pdf;
    st.prev_delta = bs->delta;
    if (settings_.direct_only && !bs->delta) st.direct_done = true;
    // Russian roulette on the throughput (pbrt-v4): a path that keeps its energy is never cut,
    // so a furnace of albedo 0.99 keeps low variance; a dark path ends early.
    if (depth + 1 >= settings_.rr_depth && !st.direct_done) {
        const float survive = max_component(st.beta);
        if (survive < 1.0f) {
            if (!(path.rng.uniform() < survive)) return {vertex.connects, false};
            st.beta /= survive;
        }
    }
    ray = {origin, wi, kInfinity};
    return vertex;
}

void PathTracer::render_pass(const PinholeCamera& camera, uint64_t seed, uint32_t first_sample, uint32_t count,
                             int threads, Accumulation& acc, std::optional<ivec2> trace_pixel, int trace_paths,
                             std::vector<PathTrace>* traces, const std::atomic<bool>* cancel) const {
    constexpr int kTile = 16;
    const int tiles_x = (acc.width + kTile - 1) / kTile, tiles_y = (acc.height + kTile - 1) / kTile;
    std::atomic<uint64_t> rays_total{0};
    parallel_for(size_t(tiles_x) * tiles_y, threads, [&](size_t tile, int) {
        if (cancel && cancel->load(std::memory_order_relaxed)) throw Cancelled();
        uint64_t rays = 0;
        const int x0 = int(tile % tiles_x) * kTile, y0 = int(tile / tiles_x) * kTile;
        for (int y = y0; y < std::min(y0 + kTile, acc.height); ++y)
            for (int x = x0; x < std::min(x0 + kTile, acc.width); ++x) {
                const size_t pixel = size_t(y) * acc.width + x;
                const uint64_t pixel_seed = hash_combine(seed, pixel);
                const vec2 shift = Rng(pixel_seed, kLightShiftStream).uniform2();
                Rng scrambles(pixel_seed, kJitterShiftStream);
                const uvec2 scramble(scrambles.next_u32(), scrambles.next_u32());
                const bool traced = trace_pixel && trace_pixel->x == x && trace_pixel->y == y;
                // The pixel's samples in packets, their sums in sample order: the same at any split.
                const uint32_t end = first_sample + count;
                for (uint32_t s0 = first_sample; s0 < end; s0 += Bvh::kPacketSize) {
                    const int n = int(std::min<uint32_t>(Bvh::kPacketSize, end - s0));
                    PathSample paths[Bvh::kPacketSize];
                    FirstHit first[Bvh::kPacketSize];
                    vec2 first_light[Bvh::kPacketSize];
                    if (traced && traces) traces->reserve(traces->size() + n);  // the paths keep pointers
                    for (int k = 0; k < n; ++k) {
                        const uint32_t s = s0 + k;
                        Rng rng(pixel_seed, s);
                        rng.uniform2();  // where the jitter was drawn: the path's numbers stay as they were
                        const vec2 jitter = sobol02_point(s, scramble);
                        first_light[k] = r2_point(s, shift);
                        PathTrace* trace = nullptr;
                        if (traced && traces && s < uint32_t(trace_paths)) trace = &traces->emplace_back();
                        paths[k] = {camera.ray(x + jitter.x, y + jitter.y), rng, &first_light[k], &first[k], trace};
                    }
                    if (n >= kMinPacketPaths)
                        radiance(std::span<PathSample>(paths, n), rays);
                    else  // too few to pay for the lock step
                        for (int k = 0; k < n; ++k)
                            paths[k].radiance = radiance(paths[k].ray, paths[k].rng, rays, paths[k].first_hit,
                                                         paths[k].trace, paths[k].first_light);
                    for (int k = 0; k < n; ++k) {
                        for (int c = 0; c < 3; ++c) {
                            acc.color[3 * pixel + c] += paths[k].radiance[c];
                            acc.albedo[3 * pixel + c] += first[k].albedo[c];
                            acc.normal[3 * pixel + c] += first[k].normal[c];
                        }
                        acc.depth[pixel] += first[k].hit ? camera.view_depth(first[k].position) : 0.0f;
                    }
                }
            }
        rays_total += rays;
    });
    acc.samples += count;
    acc.rays += rays_total;
}

}  // namespace ml
