#include "methods/shadow_map_stages.h"

#include <algorithm>
#include <bit>
#include <chrono>
#include <mutex>
#include <unordered_map>

#include "core/timing.h"
#include "gl/raster_hits.h"
#include "gl/receivers.h"
#include "methods/gbuffer_stage.h"
#include "methods/vpl_stage.h"
#include "scene/pinhole_camera.h"

namespace ml {

const gl::Device& gl_device() { return gl::Device::get(); }

ordered_json gl_device_stats() {
    const gl::DeviceInfo& info = gl_device().info();
    return {{"platform", info.platform}, {"vendor", info.vendor}, {"renderer", info.renderer}, {"software", info.software}};
}

Schema& add_shadow_map_params(Schema& s) {
    return s
        .choice("shadow_map", "hemicube", {"hemicube", "paraboloid"},
                "a VPL's or spot's hemisphere: a hemicube (five perspective renders, exact) or a paraboloid (Brabec et al. "
                "2002: one render; distorted where triangles are large in the map, unless paraboloid_tessellation)")
        .boolean("paraboloid_tessellation", true,
                 "paraboloid maps: split each triangle until no piece spans more than a few texels of the map, so "
                 "large triangles land where they belong (false: drawn as they are, the projection's distortion)")
        .integer("shadow_map_res", 128, 8, 2048, "texels across one shadow-map tile (even)", IntegerValues::even)
        .number("shadow_bias", 0.005, 0.0, 1.0,
                "depth bias relative to the distance, added to a slope term of one texel");
}

Schema& add_interleave_params(Schema& s, const std::string& filter_applies) {
    s.integer("interleave", 1, 1, 64,
              "interleaved sampling (Keller & Heidrich 2001): each pixel of an n x n tile gathers 1/n^2 of the VPLs "
              "(1: every pixel all of them)")
        .choice("filter", "geometry", {"none", "box", "geometry"},
                "after interleaved sampling: none, an n x n box blur, or the geometry-aware filter that skips "
                "neighbours across depth and normal discontinuities");
    const std::string filter = "geometry filter" + filter_applies;
    return s
        .number("depth_tolerance", 0.05, 0.0, 10.0,
                filter + ": the largest relative difference of the distance from the eye")
        .number("normal_tolerance", 0.9, -1.0, 1.0, filter + ": the least cosine between the normals");
}

Buffer distance_image(const std::vector<float>& gl_order, int w, int h, const char* kind, std::string help) {
    std::vector<float> pixels(size_t(w) * h);
    for (int y = 0; y < h; ++y) {  // GL's row 0 is at the bottom; no surface in that direction: 0
        const auto row = gl_order.begin() + size_t(h - 1 - y) * w;
        std::transform(row, row + w, pixels.begin() + size_t(y) * w, gl::shown_distance);
    }
    Buffer b = Buffer::image(w, h, 1, std::move(pixels), kind);
    b.meta["help"] = std::move(help);
    return b;
}

namespace {
const char* const kShadowMapHelp =
    "distance from each map's centre to the nearest surface (0: none); tiles in rows from the bottom left, a "
    "hemicube's front face then its four half side faces two to a tile";
}  // namespace

BufferSpec shadow_map_spec(std::vector<std::string> when) {
    return BufferSpec::image("shadow_maps", 1, kShadowMapHelp, std::move(when), "atlas");
}


std::shared_ptr<const Buffer> shadow_map_image(const gl::ShadowMapAtlas& atlas, std::vector<float> shown) {
    std::shared_ptr<Buffer> b;
    if (shown.empty()) {
        b = std::make_shared<Buffer>(distance_image(atlas.distances, atlas.width(), atlas.height(), "atlas", kShadowMapHelp));
    } else {
        b = std::make_shared<Buffer>(Buffer::image(atlas.width(), atlas.height(), 1, std::move(shown), "atlas"));
        b->meta["help"] = kShadowMapHelp;
    }
    static const char* names[] = {"paraboloid", "hemicube", "cube", "orthographic"};
    nlohmann::ordered_json maps = nlohmann::ordered_json::array();
    for (size_t i = 0; i < atlas.casters.size(); ++i)
        maps.push_back({{"projection", names[int(atlas.casters[i].projection)]},
                        {"first_tile", atlas.first_tile[i]},
                        {"tiles", gl::tiles_of(atlas.casters[i].projection)}});
    b->meta["tile"] = atlas.resolution;
    b->meta["columns"] = atlas.columns;
    b->meta["rows"] = atlas.rows;
    b->meta["maps"] = std::move(maps);
    return b;
}

std::vector<std::string> shadow_map_reads(const Params& params) {
    std::vector<std::string> reads = {"shadow_map", "shadow_map_res"};
    if (params.choice("shadow_map") == "paraboloid") reads.push_back("paraboloid_tessellation");
    return reads;
}

namespace {

// What a map depends on besides the scene and the map parameters: where it looks from and how.
StageKey caster_key(const gl::ShadowCaster& c) {
    const float fields[] = {c.origin.x,  c.origin.y,  c.origin.z,  c.frame.t.x, c.frame.t.y, c.frame.t.z,
                            c.frame.b.x, c.frame.b.y, c.frame.b.z, c.frame.n.x, c.frame.n.y, c.frame.n.z,
                            c.extent};
    StageKey h = hash_combine(0x6361737465ull, uint64_t(c.projection));
    for (float f : fields) h = hash_combine(h, std::bit_cast<uint32_t>(f));
    return h;
}

// A map's tiles are kept apart only while the atlas is a small part of the cache's budget: a set
// whose maps would crowd the cache renders them again instead of evicting what other stages keep.
constexpr size_t kTileShareOfBudget = 4;

// How much slower (or faster) than map_render_ms a render into a map took when last measured on this
// device, per scene, projection (a hemicube's face costs llvmpipe some twice a paraboloid's render:
// five clears and three tile copies a VPL against one) and octave of the resolution (where the fixed
// part or the texels weigh most): a preview's budget then follows the device it runs on, a GPU's
// too, and the model's guess stands only until the first such maps are timed. A render of a few
// maps is too short to time: at least kTimedRenders.
constexpr uint32_t kTimedRenders = 8;

class MeasuredMapSpeed {
public:
    static MeasuredMapSpeed& get() {
        static MeasuredMapSpeed& m = *new MeasuredMapSpeed();  // never destroyed: renders may outlive statics
        return m;
    }
    // `renders` into maps took `ms` (drawn, read back and kept), where the model says `model_ms` each.
    void record(uint64_t key, uint64_t renders, double ms, double model_ms) {
        if (renders < kTimedRenders || !(ms > 0.0) || !(model_ms > 0.0)) return;
        const std::lock_guard lock(mutex_);
        factor_[key] = ms / double(renders) / model_ms;
    }
    double factor(uint64_t key) {
        const std::lock_guard lock(mutex_);
        const auto it = factor_.find(key);
        return it == factor_.end() ? 1.0 : it->second;
    }

private:
    std::mutex mutex_;
    std::unordered_map<uint64_t, double> factor_;
};

uint64_t map_speed_key(StageKey scene, const std::string& projection, bool tessellated, int resolution) {
    const uint64_t octave = std::bit_width(unsigned(std::max(resolution, 1)));
    return hash_combine(hash_combine(hash_combine(scene, hash_string(projection)), tessellated ? 2 : 1), octave);
}

}  // namespace

Staged<VplShadowMaps> vpl_shadow_map_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<VplSet>& vpls) {
    const std::vector<std::string> reads = shadow_map_reads(job.params);
    return job.stages.run<VplShadowMaps>("shadow_maps", reads, {bvh.key, vpls.key}, [&](StageLog& log) {
        const bool paraboloid = log.params.choice("shadow_map") == "paraboloid";
        const int resolution = log.params.int32("shadow_map_res");
        const bool tessellate = paraboloid && log.params.boolean("paraboloid_tessellation");
        VplShadowMaps m;
        m.casters = gl::vpl_casters(*vpls, *job.scene, gl::parse_hemisphere_projection(log.params.choice("shadow_map")));
        const std::vector<gl::ShadowCaster>& casters = m.casters.casters;
        const size_t n = casters.size();

        // A caster is a VPL's (bounce >= 1) or a light's; the counts tell them apart (iir: the new
        // VPLs' maps against the moving spot's).
        std::vector<uint8_t> of_vpl(n, 0);
        for (size_t k = 0; k < vpls->vpls.size(); ++k)
            if (vpls->vpls[k].bounce >= 1 && m.casters.vpl_map[k] >= 0) of_vpl[size_t(m.casters.vpl_map[k])] = 1;

        // Each map is also kept on its own, under its caster: a set that shares VPLs with an earlier
        // one (iir's next frame, ir-gl's `vpls` raised: the VPLs are a prefix) renders only the maps it lacks.
        size_t tile_floats = 0;
        for (const gl::ShadowCaster& c : casters) tile_floats += size_t(gl::tiles_of(c.projection));
        tile_floats *= size_t(resolution) * size_t(resolution);
        const bool keep_tiles = tile_floats * sizeof(float) * kTileShareOfBudget <= job.stages.cache_budget_bytes();
        std::vector<std::shared_ptr<const std::vector<float>>> tiles(n);
        std::vector<size_t> missing;
        if (keep_tiles)
            for (size_t c = 0; c < n; ++c)
                tiles[c] = job.stages.find<std::vector<float>>("shadow_map_tiles", reads, {bvh.key, caster_key(casters[c])});
        std::vector<gl::ShadowCaster> todo;
        for (size_t c = 0; c < n; ++c)
            if (!tiles[c]) {
                missing.push_back(c);
                todo.push_back(casters[c]);
            }
        gl::ShadowMapAtlas fresh;
        const auto start = std::chrono::steady_clock::now();
        try {
            fresh = gl::render_shadow_maps(*job.scene, bvh.key, std::move(todo), resolution, job.cancel.get(), tessellate);
        } catch (const std::invalid_argument& e) {
            throw ParamError("shadow_map_res", e.what());
        }
        job.throw_if_cancelled();  // an incomplete atlas is never cached
        if (keep_tiles)
            for (size_t i = 0; i < missing.size(); ++i) {
                tiles[missing[i]] = std::make_shared<const std::vector<float>>(gl::caster_tiles(fresh, i));
                job.stages.store<std::vector<float>>("shadow_map_tiles", reads, {bvh.key, caster_key(casters[missing[i]])},
                                                     tiles[missing[i]], tiles[missing[i]]->size() * sizeof(float));
            }
        // what the new maps cost, read back and kept, against the model's guess
        MeasuredMapSpeed::get().record(map_speed_key(bvh.key, log.params.choice("shadow_map"), tessellate, resolution),
                                       fresh.renders, ms_since(start), map_render_ms(*job.scene, resolution, tessellate));
        if (missing.size() == n) {  // nothing reused: the render is the atlas
            m.atlas = std::move(fresh);
            m.image = shadow_map_image(m.atlas);
        } else {
            std::vector<const std::vector<float>*> views(n);
            for (size_t c = 0; c < n; ++c) views[c] = tiles[c].get();
            std::vector<float> shown;
            m.atlas = gl::assemble_atlas(casters, resolution, fresh.near_plane, views, &shown);
            m.atlas.renders = fresh.renders;
            m.atlas.render_ms = fresh.render_ms;
            m.image = shadow_map_image(m.atlas, std::move(shown));
        }
        size_t vpl_rendered = 0, vpl_maps = 0;
        for (size_t c = 0; c < n; ++c) vpl_maps += of_vpl[c];
        for (size_t c : missing) vpl_rendered += of_vpl[c];
        log.counts["maps"] = n;
        log.counts["maps_rendered"] = missing.size();
        log.counts["maps_reused"] = n - missing.size();
        log.counts["vpl_maps_rendered"] = vpl_rendered;
        log.counts["vpl_maps_reused"] = vpl_maps - vpl_rendered;
        log.counts["renders"] = m.atlas.renders;
        log.counts["gl_ms"] = m.atlas.render_ms;
        log.bytes = m.atlas.bytes() + m.image->bytes();
        return m;
    });
}

double device_speedup() { return gl_device().info().software ? 1.0 : 30.0; }

double map_render_ms(const Scene& scene, int resolution, bool tessellated) {
    const double ms = 0.06 + 2.6e-5 * double(scene.mesh.triangle_count()) + 1.0e-5 * double(resolution) * resolution;
    return ms * (tessellated ? 4.5 : 1.0) / device_speedup();
}

long long preview_vpl_count(RenderJob& job, const Staged<Bvh>& bvh, const Staged<VplSet>& vpls) {
    const long long all = job.params.integer("vpls");
    const std::vector<std::string> reads = shadow_map_reads(job.params);
    if (job.stages.find<VplShadowMaps>("shadow_maps", reads, {bvh.key, vpls.key})) return all;
    const std::string& projection = job.params.choice("shadow_map");
    const bool tessellated = projection == "paraboloid" && job.params.boolean("paraboloid_tessellation");
    const gl::VplCasters casters = gl::vpl_casters(*vpls, *job.scene, gl::parse_hemisphere_projection(projection));
    const int resolution = job.params.int32("shadow_map_res");
    const double one = map_render_ms(*job.scene, resolution, tessellated) *
                       MeasuredMapSpeed::get().factor(map_speed_key(bvh.key, projection, tessellated, resolution));
    double ms = 0.0;
    std::vector<uint8_t> seen(casters.casters.size(), 0);
    for (size_t k = 0; k < vpls->vpls.size(); ++k) {  // a caster may serve several VPLs (a light's)
        const int c = casters.vpl_map[k];
        if (c < 0 || seen[size_t(c)]) continue;
        seen[size_t(c)] = 1;
        const gl::ShadowCaster& caster = casters.casters[size_t(c)];
        if (job.stages.find<std::vector<float>>("shadow_map_tiles", reads, {bvh.key, caster_key(caster)})) continue;
        ms += one * double(gl::faces_of(caster.projection).size());
        if (ms > kPreviewMapMs) return std::max<long long>(1, std::min<long long>(all, (long long)k));
    }
    return all;
}

Staged<GBuffer> raster_gbuffer_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<MaterialTable>& materials) {
    // A receiver a pixel, which the gathers read from a buffer texture: refused before the raster,
    // by name, where the device's buffer textures cannot hold them.
    const size_t pixels = size_t(job.width()) * size_t(job.height()), most = gl::max_receivers();
    if (pixels > most)
        throw ParamError("width", std::to_string(job.width()) + " x " + std::to_string(job.height()) + " = " +
                                      std::to_string(pixels) + " receivers, more than the " + std::to_string(most) +
                                      " this GL device's buffer textures hold: lower width or height");
    return job.stages.run<GBuffer>(
        "gbuffer_raster", {"width", "height", "camera", "max_depth"}, {bvh.key, materials.key}, [&](StageLog& log) {
            const PinholeCamera camera = view_camera(log.params, *job.scene);
            const std::vector<Hit> hits = gl::raster_first_hits(*job.scene, bvh.key, camera);
            GBuffer g = make_gbuffer(*job.scene, *bvh, *materials, camera, 1, 0, log.params.int32("max_depth"),
                                     log.params.int32("threads"), &hits);
            size_t valid = 0;
            for (const Receiver& r : g.receivers) valid += r.segments > 0;
            log.counts["receivers"] = valid;
            log.bytes = g.bytes();
            return g;
        });
}

Staged<ReceiverDirect> direct_light_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<LightSampler>& lights,
                                          const Staged<GBuffer>& gbuffer) {
    return job.stages.run<ReceiverDirect>(
        "direct", {"spp", "seed", "max_depth"}, {bvh.key, lights.key, gbuffer.key}, [&](StageLog& log) {
            const Params& p = log.params;
            ReceiverDirectSettings s;
            s.seed = static_cast<uint64_t>(p.integer("seed"));
            s.max_depth = p.int32("max_depth");
            s.threads = p.int32("threads");
            ReceiverDirect d(gbuffer->receiver_count());
            receiver_direct(*gbuffer, *bvh, *lights, s, static_cast<uint32_t>(p.integer("spp")), d, job.cancel.get());
            log.counts["rays"] = d.rays;
            log.bytes = d.bytes();
            return d;
        });
}

Staged<gl::GatherImages> deferred_gather_stage(RenderJob& job, const Staged<VplSet>& vpls, StageKey maps_key,
                                               const gl::VplCasters& casters, const gl::ShadowMapAtlas& atlas,
                                               const Staged<GBuffer>& gbuffer) {
    const ClampMode clamp_mode = parse_clamp_mode(job.params.choice("clamp_mode"));
    std::vector<std::string> reads = {"clamp_mode", "max_depth", "interleave", "shadow_bias"};
    add_clamp_reads(reads, clamp_mode);  // c matters only when something is clamped
    return job.stages.run<gl::GatherImages>("gather", reads, {vpls.key, maps_key, gbuffer.key}, [&](StageLog& log) {
        const Params& p = log.params;
        gl::DeferredGatherSettings s;
        s.clamp.mode = clamp_mode;
        s.clamp.c = clamp_constant(p, clamp_mode, *job.scene);
        s.clamp.contribution_scale = vpls->light_paths > 0 ? 1.0f / float(vpls->light_paths) : 0.0f;
        s.max_depth = p.int32("max_depth");
        s.interleave = p.int32("interleave");
        s.shadow_bias = static_cast<float>(p.number("shadow_bias"));
        gl::GatherImages g = gl::deferred_gather(*gbuffer, *vpls, casters, atlas, s, gbuffer.key);
        log.counts["pairs"] = g.pairs;
        log.counts["gl_ms"] = g.ms;
        log.bytes = g.bytes();
        return g;
    });
}

Staged<gl::GatherImages> filter_stage(RenderJob& job, const Staged<GBuffer>& gbuffer,
                                      const Staged<gl::GatherImages>& gathered) {
    const gl::Filter filter = gl::parse_filter(job.params.choice("filter"));
    const int interleave = job.params.int32("interleave");
    if (interleave <= 1 || filter == gl::Filter::none) {
        job.stages.skip("filter", interleave <= 1 ? "interleave = 1: nothing to filter" : "filter = none");
        return gathered;
    }
    std::vector<std::string> reads = {"filter", "interleave"};
    if (filter == gl::Filter::geometry) reads.insert(reads.end(), {"depth_tolerance", "normal_tolerance", "camera"});
    return job.stages.run<gl::GatherImages>("filter", reads, {gbuffer.key, gathered.key}, [&](StageLog& log) {
        const Params& p = log.params;
        gl::FilterSettings s;
        s.filter = filter;
        s.interleave = interleave;
        vec3 eye(0.0f);
        if (filter == gl::Filter::geometry) {  // the depth test measures distances from the eye
            s.depth_tolerance = static_cast<float>(p.number("depth_tolerance"));
            s.normal_tolerance = static_cast<float>(p.number("normal_tolerance"));
            eye = p.camera("camera", job.scene->default_camera()).eye;
        }
        gl::GatherImages f = gl::filter_interleaved(*gbuffer, *gathered, s, eye, gbuffer.key);
        log.counts["gl_ms"] = f.ms;
        log.bytes = f.bytes();
        return f;
    });
}


}  // namespace ml
