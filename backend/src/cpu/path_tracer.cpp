#include "cpu/path_tracer.h"

#include "core/low_discrepancy.h"
#include "core/parallel.h"
#include "pipeline/method.h"

namespace ml {
namespace {

constexpr uint64_t kLightShiftStream = 0x52325f7368696674ull;  // "R2_shift": the pixel's R2 rotation
constexpr uint64_t kJitterShiftStream = 0x536f626f6c787221ull;  // "Sobolxr!": its (0,2)-sequence's scramble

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

vec3 PathTracer::radiance(Ray ray, Rng& rng, uint64_t& rays, FirstHit* first_hit, PathTrace* trace,
                          const vec2* first_light) const {
    const RayOffset& offset = bvh_.offset();
    vec3 result(0.0f), beta(1.0f);
    float prev_pdf = 0.0f;      // solid-angle pdf of the BSDF sample that made `ray`
    bool prev_delta = true;     // the camera ray, or a mirror bounce: no light sample competes
    bool direct_done = false;   // direct_only: the non-specular vertex has been lit
    vec3 prev_position = ray.origin;

    for (int depth = 1;; ++depth) {  // `ray` is the path's segment number `depth`
        const Hit hit = bvh_.intersect(ray);
        ++rays;
        if (!hit) {
            if (trace) trace->segments.push_back({ray.origin, ray.origin + ray.direction * 1e3f, PathTrace::kCameraOrBsdf, vec3(0.0f)});
            break;
        }
        const SurfacePoint sp = surface_point(scene_.mesh, hit);
        const vec3 wo = -ray.direction;
        const vec3 emitted = materials_.emitted(sp, wo);
        vec3 hit_contribution(0.0f);
        if (!is_black(emitted)) {
            const float weight =
                prev_delta ? 1.0f : power_heuristic(prev_pdf, lights_.pdf_direct(prev_position, sp.triangle, sp.position,
                                                                                 sp.geometric_normal));
            hit_contribution = beta * emitted * weight;
            result += hit_contribution;
        }
        if (trace) trace->segments.push_back({ray.origin, sp.position, PathTrace::kCameraOrBsdf, hit_contribution});
        if (depth >= settings_.max_depth || direct_done) break;

        // Shade on the side the path arrives from; a shading normal that disagrees with the
        // geometric one is replaced rather than allowed to leak light through the surface.
        const vec3 ng = glm::dot(sp.geometric_normal, wo) >= 0.0f ? sp.geometric_normal : -sp.geometric_normal;
        vec3 ns = glm::dot(sp.shading_normal, ng) >= 0.0f ? sp.shading_normal : -sp.shading_normal;
        if (glm::dot(ns, wo) <= 0.0f) ns = ng;
        const Basis frame = Basis::from_normal(ns);
        const vec3 wo_local = frame.to_local(wo);
        const Bsdf bsdf(materials_.bsdf_params(sp));
        if (first_hit && depth == 1) {
            first_hit->hit = true;
            first_hit->position = sp.position;
            first_hit->normal = ns;
            first_hit->albedo = bsdf.params().diffuse + bsdf.params().specular;
        }
        const vec3 origin = offset(sp.position, ng);

        // Next-event estimation: a light point, its MIS weight against BSDF sampling. A direct_only
        // path at a Lambertian vertex takes the light sample alone: BSDF sampling would trace one more
        // ray only to find the light again, a technique that wins only for glossy lobes.
        const bool light_only = settings_.direct_only && !bsdf.params().has_glossy() && !bsdf.is_delta();
        if (!bsdf.is_delta()) {
            const float u_select = rng.uniform();
            vec2 u_light = rng.uniform2();  // drawn either way: later dimensions stay where they were
            if (first_light) u_light = *first_light;
            first_light = nullptr;
            if (auto ls = lights_.sample_direct(sp.position, u_select, u_light); ls && glm::dot(ls->wi, ng) > 0.0f) {
                const vec3 wi_local = frame.to_local(ls->wi);
                const vec3 f = bsdf.eval(wo_local, wi_local);
                if (!is_black(f)) {
                    const Ray shadow = light_shadow_ray(offset, sp.position, origin, *ls);
                    ++rays;
                    const bool blocked = bvh_.occluded(shadow);
                    vec3 contribution(0.0f);
                    if (!blocked) {
                        const float weight =
                            ls->delta || light_only ? 1.0f : power_heuristic(ls->pdf, bsdf.pdf(wo_local, wi_local));
                        contribution = beta * f * (std::abs(wi_local.z) * weight / ls->pdf) * ls->radiance;
                        result += contribution;
                    }
                    if (trace) {
                        const vec3 end = std::isfinite(ls->distance) ? sp.position + ls->wi * ls->distance : sp.position + ls->wi * 1e3f;
                        trace->segments.push_back({sp.position, end, blocked ? PathTrace::kBlockedConnection : PathTrace::kLightConnection, contribution});
                    }
                }
            }
        }

        if (light_only) break;

        // Continue by BSDF sampling.
        const float u_lobe = rng.uniform();
        const vec2 u_bsdf = rng.uniform2();
        const auto bs = bsdf.sample(wo_local, u_bsdf, u_lobe);
        if (!bs) break;
        const vec3 wi = frame.to_world(bs->wi);
        if (glm::dot(wi, ng) <= 0.0f) break;  // reflection only: below the geometric surface
        beta *= bs->weight;
        prev_pdf = bs->pdf;
        prev_delta = bs->delta;
        prev_position = sp.position;
        if (settings_.direct_only && !bs->delta) direct_done = true;
        // Russian roulette on the throughput (pbrt-v4): a path that keeps its energy is never cut,
        // so a furnace of albedo 0.99 keeps low variance; a dark path ends early.
        if (depth + 1 >= settings_.rr_depth && !direct_done) {
            const float survive = max_component(beta);
            if (survive < 1.0f) {
                if (!(rng.uniform() < survive)) break;
                beta /= survive;
            }
        }
        ray = {origin, wi, kInfinity};
    }
    return result;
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
                for (uint32_t s = first_sample; s < first_sample + count; ++s) {
                    Rng rng(pixel_seed, s);
                    rng.uniform2();  // where the jitter was drawn: the path's numbers stay as they were
                    const vec2 jitter = sobol02_point(s, scramble);
                    FirstHit first;
                    PathTrace* trace = nullptr;
                    if (traced && traces && s < uint32_t(trace_paths)) trace = &traces->emplace_back();
                    const vec2 first_light = r2_point(s, shift);
                    const vec3 L =
                        radiance(camera.ray(x + jitter.x, y + jitter.y), rng, rays, &first, trace, &first_light);
                    for (int c = 0; c < 3; ++c) {
                        acc.color[3 * pixel + c] += L[c];
                        acc.albedo[3 * pixel + c] += first.albedo[c];
                        acc.normal[3 * pixel + c] += first.normal[c];
                    }
                    acc.depth[pixel] += first.hit ? camera.view_depth(first.position) : 0.0f;
                }
            }
        rays_total += rays;
    });
    acc.samples += count;
    acc.rays += rays_total;
}

}  // namespace ml
