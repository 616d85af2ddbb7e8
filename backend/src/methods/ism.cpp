// `ism`: Imperfect Shadow Maps (Ritschel et al. 2008) on the GL device — the lecture's "Imperfect
// Shadow Maps" to "conclusion": point-based paraboloid depth maps for a thousand VPLs at once. Stages:
//
//   bvh, lights, materials ── vpls (the shared VPL stage, or the texels of an RSM) ──┐
//   ism_points (area-weighted, once per scene) ──────────────────────────────────────┴─ shadow_maps (splats + pull-push,
//                                                                                       or classic paraboloid maps) ─┐
//   gbuffer (rasterised first hits) ─────────────────────────────────────────────────────────────── gather ─ filter ─┤
//   direct (next-event estimation at the gbuffer's receivers, ray-traced: the paper's classic shadow map, exact) ──┴─ compose
#include <algorithm>
#include <cmath>

#include "gl/ism.h"
#include "gl/rsm.h"
#include "methods/gathered_frame.h"
#include "methods/shadow_map_stages.h"
#include "methods/vpl_stage.h"
#include "pipeline/method.h"
#include "pipeline/scene_stages.h"
#include "scene/gltf_loader.h"

namespace ml {
namespace {

// The buffers' help, for the frames and for the method's declaration.
const char* const kAtlasHelp = "the depth maps after pull-push: distance from each VPL to the nearest point, 0 where none";
const char* const kRawHelp = "the depth maps as splatted, before pull-push: the holes between the points are 0";
const char* const kLevelsHelp = "pull-push: the pull levels of every tile at once, finest on the left";
const char* const kPointsHelp = "the points the chosen VPL (ism_vpl) splats into its depth map";

// VPLs from an RSM (the paper's option): every k-th texel each way, a diffuse VPL carrying the
// reflected flux of the k x k texels it stands for.
VplSet vpls_from_rsm(const gl::ReflectiveShadowMap& rsm, const Bvh& bvh, uint32_t wanted) {
    VplSet set;
    set.light_paths = 1;
    const int n = rsm.resolution;
    const int k = std::max(1, int(std::lround(n / std::sqrt(double(std::max<uint32_t>(wanted, 1))))));
    for (int y = k / 2; y < n; y += k)
        for (int x = k / 2; x < n; x += k) {
            const size_t i = size_t(y) * n + x;
            if (rsm.position[4 * i + 3] <= 0.0f) continue;
            const vec3 flux = vec3(rsm.flux[4 * i], rsm.flux[4 * i + 1], rsm.flux[4 * i + 2]) * float(k * k);
            if (is_black(flux)) continue;
            Vpl v;
            v.position = vec3(rsm.position[4 * i], rsm.position[4 * i + 1], rsm.position[4 * i + 2]);
            v.normal = vec3(rsm.normal[4 * i], rsm.normal[4 * i + 1], rsm.normal[4 * i + 2]);
            v.power = flux;
            v.intensity = flux * kInvPi;  // a diffuse reflector of flux Phi_p radiates Phi_p cos / pi
            v.target = bvh.offset()(v.position, v.normal);
            v.bounce = 1;
            v.path = 0;
            set.vpls.push_back(v);
        }
    return set;
}

// About what a VPL's imperfect map of `points` points costs: on llvmpipe, 2 cores, some 50 ns a point
// (its share of the pool and its splat: 1024 VPLs of 8192 points took 150-200 ms).
double splat_ms(double points) { return 5e-5 * points / device_speedup(); }

class IsmStream final : public SingleFrameStream {
public:
    explicit IsmStream(RenderJob& job) : job_(job) {}

    Frame render() override {
        RenderJob& job = job_;
        const Params& p = job.params;
        gl_device();  // or a clear error now: no GL device
        const bool from_rsm = p.choice("vpl_source") == "rsm";
        if (p.boolean("light_vpls") && job.scene->features.punctual_lights)
            throw ParamError("light_vpls", "a punctual light's own VPL needs a full shadow map, not a paraboloid ISM: ism takes "
                                           "the direct light from its ray-traced direct stage (light_vpls=false)");

        const Staged<Bvh> bvh = bvh_stage(job);
        const Staged<LightSampler> lights = light_stage(job);
        const Staged<MaterialTable> materials = material_stage(job);
        Staged<VplSet> vpls;
        if (from_rsm) {
            const PunctualLight* light = nullptr;
            try {
                light = &gl::rsm_light(*job.scene);
            } catch (const std::invalid_argument& e) {
                throw ParamError("vpl_source", std::string("rsm: ") + e.what());
            }
            const Staged<gl::ReflectiveShadowMap> rsm = job.stages.run<gl::ReflectiveShadowMap>(
                "vpl_rsm", {"rsm_res"}, {bvh.key, materials.key}, [&](StageLog& log) {
                    gl::ReflectiveShadowMap m =
                        gl::make_rsm(*job.scene, bvh.key, *materials, *light, log.params.int32("rsm_res"));
                    log.bytes = m.bytes();
                    return m;
                });
            vpls = job.stages.run<VplSet>("vpls_rsm", {"vpls"}, {rsm.key, bvh.key}, [&](StageLog& log) {
                VplSet set = vpls_from_rsm(*rsm, *bvh, uint32_t(log.params.integer("vpls")));
                log.counts["vpl_count"] = set.vpls.size();
                log.bytes = set.bytes();
                return set;
            });
        } else {
            vpls = vpl_stage(job, bvh, lights, materials);
        }
        job.throw_if_cancelled();

        // Casters: a paraboloid map per VPL (from just off its surface, as the classic maps).
        const gl::VplCasters casters = gl::vpl_casters(*vpls, *job.scene, gl::Projection::paraboloid);
        const bool imperfect = p.boolean("imperfect");
        // Points per VPL, and at most kMaxSplats in all: beyond that a frame would splat for minutes.
        constexpr int64_t kMaxSplats = int64_t(1) << 24;
        const int points_per_vpl = int(std::min<int64_t>(
            p.integer("ism_points"), std::max<int64_t>(1, kMaxSplats / std::max<int64_t>(1, vpls->vpls.size()))));
        Staged<gl::IsmPoints> points;
        if (imperfect) {
            points = job.stages.run<gl::IsmPoints>("ism_points", {"ism_points", "seed"}, {bvh.key, vpls.key},
                                                   [&](StageLog& log) {
                // one pool; each VPL takes its own stretch of it (all different while the pool holds them)
                const size_t pool = std::min<size_t>(size_t(points_per_vpl) * std::max<size_t>(casters.casters.size(), 1),
                                                     size_t(1) << 20);
                gl::IsmPoints pts = gl::make_ism_points(*job.scene, pool, uint64_t(log.params.integer("seed")));
                log.counts["points"] = pts.count();
                log.bytes = pts.bytes();
                return pts;
            });
        } else {
            job.stages.skip("ism_points", "imperfect=false: classic paraboloid maps from the triangles");
        }
        std::vector<std::string> map_reads = {"imperfect", "shadow_map_res"};
        if (imperfect) map_reads.insert(map_reads.end(), {"ism_points", "pull_push"});
        std::vector<StageKey> map_inputs = {bvh.key, vpls.key};
        if (imperfect) map_inputs.push_back(points.key);
        const Staged<gl::IsmAtlas> maps = job.stages.run<gl::IsmAtlas>("shadow_maps", map_reads, map_inputs, [&](StageLog& log) {
            const Params& q = log.params;
            gl::IsmAtlas a;
            try {
                if (imperfect) {
                    gl::IsmSettings s;
                    s.resolution = q.int32("shadow_map_res");
                    s.points_per_vpl = points_per_vpl;
                    s.pull_push = q.boolean("pull_push");
                    a = gl::render_ism(*job.scene, *points, casters.casters, s);
                } else {
                    a.atlas = gl::render_shadow_maps(*job.scene, bvh.key, casters.casters, q.int32("shadow_map_res"),
                                                     job.cancel.get());
                    a.raw = a.atlas.distances;
                }
            } catch (const std::invalid_argument& e) {
                const std::string what = e.what();
                throw ParamError(!imperfect || what.rfind("shadow_map_res", 0) == 0 ? "shadow_map_res" : "vpls", what);
            }
            job.throw_if_cancelled();  // an incomplete atlas is never cached
            log.counts["maps"] = a.atlas.casters.size();
            log.counts["renders"] = a.atlas.renders;
            log.counts["points"] = a.points_splatted;
            log.counts["gl_ms"] = a.atlas.render_ms;
            log.counts["pull_push_ms"] = a.pull_push_ms;
            log.bytes = a.bytes();
            return a;
        });
        job.throw_if_cancelled();
        const Staged<GBuffer> gbuffer = raster_gbuffer_stage(job, bvh, materials);
        job.throw_if_cancelled();

        const Staged<gl::GatherImages> gathered =
            deferred_gather_stage(job, vpls, maps.key, casters, maps->atlas, gbuffer);
        const Staged<gl::GatherImages> filtered = filter_stage(job, gbuffer, gathered);
        std::shared_ptr<const ReceiverDirect> direct;
        if (vpls->light_vpls) job.stages.skip("direct", "light_vpls: the VPLs on the lights carry the direct light");
        else direct = direct_light_stage(job, bvh, lights, gbuffer).value;

        Frame frame = compose_gathered(*gbuffer, *vpls, *gathered, *filtered, direct.get());
        const gl::ShadowMapAtlas& atlas = maps->atlas;
        const int w = atlas.width(), h = atlas.height();
        auto after = std::make_shared<Buffer>(distance_image(atlas.distances, w, h, "atlas", kAtlasHelp));
        after->meta["tile"] = atlas.resolution;
        after->meta["columns"] = atlas.columns;
        frame.buffers["ism_atlas"] = after;
        auto before = std::make_shared<Buffer>(distance_image(maps->raw, w, h, "atlas", kRawHelp));
        before->meta["tile"] = atlas.resolution;
        before->meta["columns"] = atlas.columns;
        frame.buffers["ism_atlas_raw"] = before;
        if (!maps->pyramid.empty()) {
            // the levels side by side, finest first, each padded to the atlas's height (row 0 at the top)
            int total_w = 0;
            for (int l = 0; l < maps->levels; ++l) total_w += w >> l;
            std::vector<float> strip(size_t(total_w) * h, 0.0f);
            size_t offset = 0;
            int x0 = 0;
            for (int l = 0; l < maps->levels; ++l) {
                const int lw = w >> l, lh = h >> l;
                for (int y = 0; y < lh; ++y)
                    for (int x = 0; x < lw; ++x) {
                        const float v = maps->pyramid[offset + size_t(lh - 1 - y) * lw + x];
                        strip[size_t(y) * total_w + x0 + x] = v >= 1e37f ? 0.0f : v;
                    }
                offset += size_t(lw) * lh;
                x0 += lw;
            }
            auto levels = std::make_shared<Buffer>(Buffer::image(total_w, h, 1, std::move(strip), "pyramid"));
            levels->meta["levels"] = maps->levels;
            levels->meta["help"] = kLevelsHelp;
            frame.buffers["pullpush_levels"] = levels;
        }
        if (imperfect) {
            const int chosen = std::clamp(p.int32("ism_vpl"), 0, std::max(0, int(casters.casters.size()) - 1));
            std::vector<std::vector<float>> cols(3);
            const size_t pool = points->count();
            for (int k = 0; k < points_per_vpl && pool > 0; ++k) {
                const size_t i = (size_t(chosen) * points_per_vpl + k) % pool;
                for (int c = 0; c < 3; ++c) cols[c].push_back(points->xyz[3 * i + c]);
            }
            auto pts = std::make_shared<Buffer>(Buffer::table("points", {"x", "y", "z"}, std::move(cols)));
            pts->meta["vpl"] = chosen;
            pts->meta["help"] = kPointsHelp;
            frame.buffers["ism_points"] = pts;
        }
        frame.stats["shadow_maps"] = atlas.casters.size();
        frame.stats["points_splatted"] = maps->points_splatted;
        frame.stats["points_per_vpl"] = points_per_vpl;
        frame.stats["gl"] = gl_device_stats();
        return frame;
    }

private:
    RenderJob& job_;
};

Schema ism_schema() {
    Schema s = common_schema(8);
    add_vpl_params(s, 1024, false);
    add_interleave_params(s);
    s.choice("vpl_source", "paths", {"paths", "rsm"},
             "the VPLs: the shared VPL stage (light paths), or the texels of a reflective shadow map (the paper)")
        .integer("rsm_res", 256, 8, 4096, "vpl_source=rsm: the RSM's resolution")
        .boolean("imperfect", true, "imperfect shadow maps from points; false: classic paraboloid maps of the same VPLs")
        .integer("shadow_map_res", 32, 2, 1024, "texels across one VPL's depth map (a power of two for pull-push)",
                 IntegerValues::powers_of_two)
        .integer("ism_points", 8192, 0, 65536,
                 "points splatted per VPL (the paper: about 8k), at most 2^24 in all (stats: points_per_vpl)")
        .boolean("pull_push", true, "fill the holes between the points by pull-push, per tile")
        .integer("ism_vpl", 0, 0, 1 << 22, "the VPL whose points buffer ism_points shows")
        .number("shadow_bias", 0.05, 0.0, 1.0,
                "depth bias relative to the distance, added to a slope term of one texel (a texel of points holds "
                "the nearest of them, nearer than its centre's surface: ISMs need more than classic maps)");
    add_clamp_params(s)
        .integer("spp", 4, 1, 1 << 16,
                 "light samples per pixel of the direct light (next-event estimation at the G-buffer's receivers, "
                 "ray-traced shadows)");
    return s;
}

std::vector<BufferSpec> ism_buffers() {
    std::vector<BufferSpec> b = frame_buffer_specs();
    for (BufferSpec& spec : gathered_buffer_specs()) b.push_back(std::move(spec));
    b.push_back(BufferSpec::image("ism_atlas", 1, kAtlasHelp, {}, "atlas"));
    b.push_back(BufferSpec::image("ism_atlas_raw", 1, kRawHelp, {}, "atlas"));
    b.push_back(BufferSpec::image("pullpush_levels", 1, kLevelsHelp, {"imperfect", "pull_push"}, "pyramid"));
    b.push_back(BufferSpec::table("ism_points", "points", {"x", "y", "z"}, kPointsHelp, {"imperfect"}));
    return b;
}

}  // namespace

Method ism_method() {
    Method m{"ism",
             "Imperfect shadow maps: point-splatted paraboloid depth maps with pull-push for a thousand VPLs, "
             "a deferred gather with interleaved sampling",
             "point depth maps", ism_schema(), ism_buffers(), [](RenderJob& job) { return std::make_unique<IsmStream>(job); }};
    m.previews = true;  // its only frame is costly: an interactive stream previews it
    // Its maps cost by the VPL, whatever the preview's pixels. They are one stage of every VPL, not
    // kept per VPL as ir-gl's: the preview splats the first VPLs' maps within a preview's share, always
    // (a camera move then reuses the preview's maps as it reuses the full frame's).
    m.preview_vpls = [](RenderJob& job) {
        const Params& p = job.params;
        const long long all = p.integer("vpls");
        const double ms = p.boolean("imperfect") ? splat_ms(double(p.integer("ism_points")))
                                                 : map_render_ms(*job.scene, p.int32("shadow_map_res"), false);
        return std::clamp<long long>((long long)(kPreviewMapMs / std::max(ms, 1e-9)), 1, all);
    };
    return m;
}

}  // namespace ml
