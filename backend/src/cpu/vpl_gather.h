#pragma once
// The ray-traced VPL gather (slide "VPL contribution"): at every camera sample's first non-specular
// hit x, the sum over VPLs p of  Phi * EDF(p->x) * BRDF(p->x->w0) * G(p<->x) * V(p<->x),  with V
// from Embree occlusion rays: per 16x16-pixel tile and VPL, the pairs' factors in a vectorised pass
// over the tile's receivers (structure of arrays), then their shadow rays in one stream call
// (rtcOccluded1M), then the unoccluded contributions into the tile's sums. Clamping (slide "Getting
// rid of variance - Clamping") bounds one factor; the gather also sums what the clamp took off the
// pairs it acted on, the energy clamping removed (slide "Effect of clamping": missing energy).
// Every pixel's sums depend only on its own receivers and the VPLs in index order: results are
// bit-identical at any thread count and for any split of the VPLs into batches.
#include <atomic>
#include <cstdint>
#include <string>
#include <vector>

#include "bsdf/bsdf.h"
#include "cpu/vpl.h"
#include "rt/bvh.h"
#include "scene/pinhole_camera.h"
#include "scene/surface_point.h"

namespace ml {

// ---------------------------------------------------------------------------------------------
// Receivers: the camera's first non-specular hits (camera paths pass through mirrors).

struct Receiver {
    static constexpr uint32_t kNone = 0xFFFFFFFFu;
    vec3 position{0.0f};
    vec3 origin{0.0f};   // position offset off the surface towards the viewer: shadow rays start here
    vec3 ng{0.0f};       // geometric normal on the viewer's side
    vec3 ns{0.0f};       // shading normal, as the path tracer shades
    vec3 diffuse{0.0f};  // kd / pi
    vec3 weight{0.0f};   // mirror reflectances on the way here, over the samples per pixel
    uint32_t glossy = kNone;  // index into GBuffer::glossy, when the BSDF has a glossy lobe
    uint16_t segments = 0;    // camera-path segments up to here (1 without mirrors); 0: no receiver
};

struct ReceiverGlossy {
    Basis frame;
    vec3 wo_local;  // towards the viewer
    BsdfParams params;
};

struct GBuffer {
    int width = 0, height = 0, spp = 1;
    std::vector<Receiver> receivers;  // (y * width + x) * spp + sample
    std::vector<ReceiverGlossy> glossy;
    std::vector<float> emitted;       // W*H*3: emission the camera sees (through mirrors)
    std::vector<float> albedo, normal, depth;  // AOVs of sample 0

    size_t receiver_count() const { return receivers.size(); }
    size_t bytes() const;
};

// spp == 1: the pixel centre (as a rasterised G-buffer); otherwise stratified over the pixel (its
// scrambled Sobol' (0,2)-sequence, core/low_discrepancy.h).
// `first_hits` (spp 1 only): the camera rays' first hits per pixel, e.g. rasterised
// (gl/raster_hits.h), used in place of tracing them; the paths continue through mirrors by rays.
GBuffer make_gbuffer(const Scene& scene, const Bvh& bvh, const MaterialTable& materials, const PinholeCamera& camera,
                     int spp, uint64_t seed, int max_depth, int threads,
                     const std::vector<Hit>* first_hits = nullptr);

// ---------------------------------------------------------------------------------------------
// One VPL-receiver pair: the factors of the contribution, then one small function per clamp mode.

enum class ClampMode { none, brdf, geometry, distance, contribution };
ClampMode parse_clamp_mode(const std::string& name);  // throws std::invalid_argument
const char* to_string(ClampMode mode);
inline const std::vector<std::string>& clamp_mode_names() {
    static const std::vector<std::string> names = {"distance", "geometry", "brdf", "contribution", "none"};
    return names;
}

struct PairTerms {
    vec3 edf_power{0.0f};  // Phi * EDF(p->x): W/sr for the connection (zero: no contribution)
    vec3 brdf{0.0f};       // f_x(p->x->w0)
    float geometry = 0.0f; // G = cos_x cos_p / d^2 (punctual: cos_x / d^2; directional: cos_x)
    float distance2 = 0.0f;
    bool clampable = false;  // bounce >= 1: the indirect light (light VPLs carry direct light, unclamped)
};

struct ClampSettings {
    ClampMode mode = ClampMode::none;
    float c = 0.0f;
    float contribution_scale = 0.0f;  // contribution mode: what one unit of contribution adds to the pixel
};

// The unclamped contribution Phi EDF BRDF G.
inline vec3 unclamped_contribution(const PairTerms& t) { return t.edf_power * t.brdf * t.geometry; }

// brdf (the lecture, slide "Getting rid of variance - Clamping"): min{c, BRDF(p->x->w0)}, per channel.
inline vec3 clamp_brdf(const PairTerms& t, float c) { return t.edf_power * glm::min(t.brdf, vec3(c)) * t.geometry; }

// geometry (pbrt-v2 `igi`, its `glimit`): G = min(G, c).
inline vec3 clamp_geometry(const PairTerms& t, float c) { return t.edf_power * t.brdf * std::min(t.geometry, c); }

// distance (Mitsuba 0.6 `vpl`, its clamping of the shadow-map gather): 1 / max(d^2, d_min^2), d_min = c.
inline vec3 clamp_distance(const PairTerms& t, float c) {
    const float d2 = t.distance2;
    const float c2 = c * c;
    return d2 >= c2 ? unclamped_contribution(t) : t.edf_power * t.brdf * (t.geometry * (d2 / c2));
}

// contribution (the many-light survey of Dachsbacher et al. 2014, "clamping"): the radiance one VPL
// adds to a pixel, by luminance, at most c; `scale` turns the contribution into that radiance.
inline vec3 clamp_contribution(const PairTerms& t, float c, float scale) {
    const vec3 full = unclamped_contribution(t);
    const float added = luminance(full) * scale;
    return added > c ? full * (c / added) : full;
}

inline vec3 clamped_contribution(const PairTerms& t, const ClampSettings& s) {
    if (!t.clampable) return unclamped_contribution(t);
    switch (s.mode) {
        case ClampMode::none: return unclamped_contribution(t);
        case ClampMode::brdf: return clamp_brdf(t, s.c);
        case ClampMode::geometry: return clamp_geometry(t, s.c);
        case ClampMode::distance: return clamp_distance(t, s.c);
        case ClampMode::contribution: return clamp_contribution(t, s.c, s.contribution_scale);
    }
    return unclamped_contribution(t);
}

// The factors of VPL v's contribution at receiver r, and the shadow ray that decides V. False when
// the pair cannot contribute (behind either surface, d = 0, past max_depth): no ray is needed.
// `vpl_lobes` / `receiver_lobes`: the Bsdfs of glossy VPLs and receivers, by their `extra` / `glossy` index.
bool pair_terms(const Receiver& r, const Vpl& v, const VplSet& set, const Bsdf* vpl_lobes,
                const ReceiverGlossy* receiver_glossy, const Bsdf* receiver_lobes, int max_depth, PairTerms& terms,
                Ray& shadow);

// ---------------------------------------------------------------------------------------------
// The gather over tiles.

struct GatherSettings {
    ClampSettings clamp;
    int max_depth = 8;
    int threads = 0;
    bool visibility = true;  // false: V = 1 (the lecture's switchable terms; the RSM's reference)
    // The pixel's spp receivers share the VPLs: receiver s gathers only light paths p = s (mod spp),
    // so the gather costs what one receiver per pixel costs and still antialiases; the caller
    // weighs the sums by spp (unbiased: each receiver is a uniform point of the pixel, whichever
    // paths it takes).
    bool split_receivers = false;
};

// Sums per receiver, in units of the VPL powers (per light path): divide by the light paths.
struct GatherSums {
    std::vector<double> direct;     // bounce-0 VPLs (light VPLs): the direct light
    std::vector<double> clamped;    // bounce >= 1, clamped
    std::vector<double> missing;    // bounce >= 1, unclamped minus clamped: the missing energy
    uint64_t pairs = 0;  // VPL-receiver pairs considered
    uint64_t rays = 0;   // pairs that needed visibility (shadow rays traced)

    explicit GatherSums(size_t receivers = 0)
        : direct(3 * receivers), clamped(3 * receivers), missing(3 * receivers) {}
    size_t bytes() const { return (direct.size() + clamped.size() + missing.size()) * sizeof(double); }
};

// Adds VPLs [vpl_begin, vpl_end) of `set` to `sums`.
void gather(const GBuffer& gbuffer, const VplSet& set, size_t vpl_begin, size_t vpl_end, const Bvh& bvh,
            const GatherSettings& settings, GatherSums& sums, const std::atomic<bool>* cancel = nullptr);

// The benchmark's ceiling: the gather over VPLs [vpl_begin, vpl_end) timed against bare Embree
// occlusion loops over exactly the shadow rays it traces (kept in memory, at most `max_rays`: the
// VPL range is cut to fit), on the same threads, taking turns. Rates per second of wall time, best
// of `repeats`.
struct GatherCeiling {
    uint64_t rays = 0;
    uint32_t vpls = 0;
    int threads = 0;
    double gather_rays_per_s = 0.0;    // VPL-pixel evaluations with visibility per second
    double stream_rays_per_s = 0.0;    // Bvh::occluded(span) (rtcOccluded1M) over the stored rays
    double single_rays_per_s = 0.0;    // Bvh::occluded(ray) (rtcOccluded1) over the stored rays
    // The same per second of the process's CPU time (all threads): what a loaded machine's wall
    // clock cannot show.
    double gather_rays_per_cpu_s = 0.0;
    double stream_rays_per_cpu_s = 0.0;
    double single_rays_per_cpu_s = 0.0;
};
GatherCeiling measure_gather_ceiling(const GBuffer& gbuffer, const VplSet& set, size_t vpl_begin, size_t vpl_end,
                                     const Bvh& bvh, const GatherSettings& settings, uint64_t max_rays,
                                     int repeats = 3);

}  // namespace ml
