// `iir`: Incremental Instant Radiosity (Laine et al. 2007; the lecture's slides "Incremental Instant
// Radiosity" to "Sibenik"). A 180-degree cosine spot moves along a path through a static scene;
// `frame` picks the pose. Each frame reuses the previous frame's VPLs (incremental/vpl_manager.h):
//
//   bvh, materials ── vpl_update (frame k from the cached frame k-1, or replayed from the
//                     nearest cached frame before it) ─┐
//   gbuffer (camera) ── interleave (n x n parts) ──────┴─ gather (direct + indirect, filter) ── compose
//
// The session's stage cache keeps every frame's VPL state, so stepping `frame` forward costs one
// update, and random access to frame k replays from the nearest cached state. The gather goes
// through one seam (incremental/frame_vpls.h: the frame's VPLs with stable ids, new ones marked),
// served by the GL device (gather = shadow_maps: every VPL keeps its shadow map while it lives, so a
// frame renders maps for its new VPLs only, plus the moving spot's own hemisphere map; then the
// deferred gather, interleaving and filter of ir-gl) or by the CPU ray-traced gather (gather = rays). Its
// cache key is the VPL set's content, so a frame whose light did not move gathers nothing new either.
#include <bit>
#include <string>

#include "core/rng.h"
#include "core/timing.h"
#include "incremental/disc_tables.h"
#include "incremental/iir_gather.h"
#include "incremental/spot_path.h"
#include "incremental/vpl_manager.h"
#include "methods/gathered_frame.h"
#include "methods/gbuffer_stage.h"
#include "methods/shadow_map_stages.h"
#include "methods/vpl_stage.h"
#include "pipeline/method.h"
#include "pipeline/scene_stages.h"

namespace ml {
namespace {

const std::vector<std::string> kStateReads = {"vpls",        "new_vpls",       "replace_ratio", "update",
                                              "seed",        "path",           "path_radius",   "path_swing_deg",
                                              "path_period", "path_hold"};
constexpr uint32_t kCheckpointEvery = 8;  // replayed frames kept in the cache: every 8th and the last 8

// The buffers' columns and help, for the frame and for the method's declaration.
const std::vector<std::string> kVplColumns = {"x", "y", "z", "nx", "ny", "nz", "r", "g", "b", "kind", "bounce",
                                              "id", "new", "weight", "u", "v"};
const char* const kVplHelp = "the frame's VPLs: position, normal, power Phi = I0 A (W), kind 0 diffuse / 1 glossy, "
                             "bounce (always 1), stable id, new this frame, weight A (Voronoi area), disc point (u, v)";

ordered_json counts_json(const IirCounts& c) {
    return {{"deleted", c.deleted()},
            {"deleted_behind", c.deleted_behind},
            {"deleted_occluded", c.deleted_occluded},
            {"deleted_backfacing", c.deleted_backfacing},
            {"deleted_escape_hits", c.deleted_escape_hits},
            {"deleted_worst", c.deleted_worst},
            {"deleted_regenerated", c.deleted_regenerated},
            {"reprojected", c.reprojected},
            {"created", c.created},
            {"created_escaped", c.created_escaped},
            {"shadow_maps_rendered", c.shadow_maps_rendered},
            {"occlusion_rays", c.occlusion_rays},
            {"creation_rays", c.creation_rays}};
}

class IirStream final : public SingleFrameStream {
public:
    explicit IirStream(RenderJob& job) : job_(job) {
        const Params& p = job.params;
        bvh_ = bvh_stage(job);
        materials_ = material_stage(job);
        spot_ = scene_spot(*job.scene);
        path_.kind = parse_spot_path(p.choice("path"));
        path_.radius = float(p.number("path_radius"));
        path_.swing_deg = float(p.number("path_swing_deg"));
        path_.period = p.number("path_period");
        path_.hold = static_cast<uint32_t>(p.integer("path_hold"));
        diagonal_ = std::max(job.scene->bounds.diagonal(), 1e-6f);
        settings_.budget = static_cast<uint32_t>(p.integer("vpls"));
        settings_.new_per_frame = static_cast<uint32_t>(p.integer("new_vpls"));
        settings_.replace_ratio = p.number("replace_ratio");
        settings_.update = parse_iir_update(p.choice("update"));
        settings_.seed = static_cast<uint64_t>(p.integer("seed"));

        gl_gather_ = p.choice("gather") == "shadow_maps";
        if (gl_gather_) {
            gl_device();  // or a clear error now: no GL device
            gbuffer_ = raster_gbuffer_stage(job, bvh_, materials_);
        } else {
            gbuffer_ = ray_gbuffer_stage(job, bvh_, materials_, GBufferSamples::pixel_centres);
        }
        const int n = p.int32("interleave");
        if (n > 1 && !gl_gather_) {
            parts_ = job.stages.run<InterleavedGBuffer>(
                "interleave", {"interleave"}, {gbuffer_.key}, [&](StageLog& log) {
                    InterleavedGBuffer parts = interleave_gbuffer(*gbuffer_, n);
                    log.counts["parts"] = parts.parts.size();
                    log.bytes = parts.bytes();
                    return parts;
                });
        } else {
            job.stages.skip("interleave", gl_gather_ ? "the GL gather interleaves by pixel position"
                                                     : "interleave=1: every VPL at every pixel");
        }
        if (!gl_gather_)
            job.stages.skip("shadow_maps", "gather=rays: the CPU gather traces shadow rays; gather=shadow_maps "
                                           "renders maps for the new VPLs only (shadow_maps_rendered)");
    }

    Frame render() override {
        const Params& p = job_.params;
        // Advanced here, not when the render starts: replaying many frames can take a while, and only
        // a started render can be cancelled.
        state_ = advance_to(static_cast<uint32_t>(p.integer("frame")));
        FrameVpls f = frame_vpls();
        if (gl_gather_) return gl_frame(f);
        const ClampMode clamp_mode = parse_clamp_mode(p.choice("clamp_mode"));
        const int interleave = p.int32("interleave");
        std::vector<std::string> reads = {"clamp_mode", "interleave", "max_depth"};
        add_clamp_reads(reads, clamp_mode);
        if (interleave > 1) reads.push_back("filter");
        const auto images = job_.stages.run<IirImages>(
            "gather", reads, {gbuffer_.key, bvh_.key, f.content_hash}, [&](StageLog& log) {
                const Params& q = log.params;
                IirGatherSettings gs;
                gs.clamp.mode = clamp_mode;
                gs.clamp.c = clamp_constant(q, clamp_mode, *job_.scene);
                gs.clamp.contribution_scale = 1.0f;  // the VPL powers are absolute
                gs.interleave = interleave;
                if (interleave > 1) gs.filter = parse_iir_filter(q.choice("filter"));
                gs.max_depth = q.int32("max_depth");
                gs.threads = q.int32("threads");
                IirImages im = gather_frame_cpu(f, *gbuffer_, parts_.value.get(), *bvh_, gs, job_.cancel.get());
                log.counts = im.counts;
                log.bytes = im.bytes();
                return im;
            });
        return make_frame(f, *images);
    }

private:
    // The GL path: the frame's VPLs and the spot (a light VPL: its hemisphere map about its axis is
    // the direct light's shadow map), each VPL's map from the cache while the VPL lives, the new
    // ones rendered.
    Frame gl_frame(const FrameVpls& f) {
        RenderJob& job = job_;
        auto set = std::make_shared<VplSet>(f.set);
        Vpl light;
        light.position = f.spot.position;
        light.normal = vec3(0.0f);
        light.intensity = f.spot.intensity;
        light.power = f.spot.intensity;
        light.target = f.spot.position;
        light.emitter = VplEmitter::punctual_light;
        light.bounce = 0;
        light.light = 0;
        light.extra = static_cast<uint32_t>(set->punctual.size());
        set->punctual.push_back({f.spot});
        set->vpls.push_back(light);
        const Staged<VplSet> vpls{set, hash_combine(f.content_hash, 0x6c69676874ull)};
        // A kept VPL's map is reused (its caster is where it was), so a frame renders its new VPLs' maps
        // and the moving spot's.
        const Staged<VplShadowMaps> maps = vpl_shadow_map_stage(job, bvh_, vpls);
        job.throw_if_cancelled();
        const Staged<gl::GatherImages> gathered =
            deferred_gather_stage(job, vpls, maps.key, maps->casters, maps->atlas, gbuffer_);
        const Staged<gl::GatherImages> filtered = filter_stage(job, gbuffer_, gathered);
        Frame frame = compose_gathered(*gbuffer_, *set, *gathered, *filtered, nullptr);
        frame.buffers["shadow_maps"] = maps->image;
        frame.stats["shadow_maps"] = maps->atlas.casters.size();
        frame.stats["gl"] = gl_device_stats();
        finish_frame(frame, f);
        return frame;
    }

    SpotPose pose(uint32_t frame) const { return spot_pose(spot_, path_, diagonal_, frame); }

    // The VPL state of frame k: cached, or advanced from the nearest cached frame before it (frame
    // 0 from nothing). Every frame of a replay is a stage output of its own (key: the frame index).
    Staged<IirFrameState> advance_to(uint32_t k) {
        const std::vector<StageKey> base = {bvh_.key, materials_.key};
        auto inputs = [&](uint32_t j) {
            std::vector<StageKey> in = base;
            in.push_back(StageKey(j) + 1);
            return in;
        };
        std::shared_ptr<const IirFrameState> state;
        uint32_t from = 0;
        for (int64_t j = k; j >= 0; --j)
            if (auto hit = job_.stages.cached<IirFrameState>("vpl_update", kStateReads, inputs(uint32_t(j)))) {
                if (uint32_t(j) == k) return *hit;
                state = hit->value;
                from = uint32_t(j) + 1;
                break;
            }
        const IirManager manager(*job_.scene, *bvh_, *materials_, settings_);
        const auto start = std::chrono::steady_clock::now();
        Staged<IirFrameState> out;
        for (uint32_t j = from; j <= k; ++j) {
            job_.throw_if_cancelled();
            auto next = std::make_shared<const IirFrameState>(state ? manager.advance(*state, pose(j))
                                                                    : manager.first(pose(j)));
            if (j % kCheckpointEvery == 0 || j + kCheckpointEvery > k)
                out = job_.stages.store<IirFrameState>("vpl_update", kStateReads, inputs(j), next, next->bytes());
            state = std::move(next);
        }
        ordered_json counts = counts_json(state->counts);
        counts["replayed_frames"] = k + 1 - from;
        counts["vpl_count"] = state->vpls.size();
        job_.stages.record("vpl_update", "ran", ms_since(start), std::move(counts));
        return out;
    }

    // The seam's input: this frame's VPLs, their ids, which are new, which were deleted.
    FrameVpls frame_vpls() const {
        const IirFrameState& s = *state_;
        FrameVpls f;
        f.frame = s.frame;
        f.spot = spot_light(s.pose, spot_.intensity);
        f.set = frame_vpl_set(s, spot_.intensity, job_.scene->features.glossy, &order_);
        for (uint32_t k : order_) {
            f.ids.push_back(s.vpls[k].id);
            f.is_new.push_back(s.vpls[k].born == s.frame ? 1 : 0);
        }
        for (const IirVpl& v : s.deleted) f.deleted.push_back(v.id);
        uint64_t h = hash_combine(s.content_hash, std::bit_cast<uint32_t>(spot_.intensity.x));
        h = hash_combine(h, std::bit_cast<uint32_t>(spot_.intensity.y));
        f.content_hash = hash_combine(h, std::bit_cast<uint32_t>(spot_.intensity.z));
        return f;
    }

    Frame make_frame(const FrameVpls& f, const IirImages& images) const {
        const GBuffer& g = *gbuffer_;
        std::vector<float> direct = images.direct, color(images.direct.size());
        for (size_t i = 0; i < color.size(); ++i) {
            direct[i] += g.emitted[i];  // what the camera sees of the emitters (through mirrors)
            color[i] = direct[i] + images.indirect[i];
        }
        Frame frame = Frame::of_image(g.width, g.height, std::move(color));
        frame.add_image("direct", 3, std::move(direct));
        frame.add_image("indirect", 3, images.indirect);
        add_gbuffer_images(frame, g);
        finish_frame(frame, f);
        return frame;
    }

    // What both gathers' frames carry: the VPLs, the disc, and the frame's counts.
    void finish_frame(Frame& frame, const FrameVpls& f) const {
        frame.buffers["vpls"] = std::make_shared<Buffer>(vpl_buffer(f));
        add_disc_buffers(frame);
        const IirFrameState& s = *state_;
        ordered_json iir = counts_json(s.counts);
        iir["frame"] = s.frame;
        iir["moved"] = s.moved;
        iir["disc_points"] = s.vpls.size();
        iir["weight_sum"] = s.weight_sum;
        iir["light"] = {{"source", spot_.source},
                        {"position", {s.pose.position.x, s.pose.position.y, s.pose.position.z}},
                        {"axis", {s.pose.axis().x, s.pose.axis().y, s.pose.axis().z}},
                        {"intensity", {spot_.intensity.x, spot_.intensity.y, spot_.intensity.z}}};
        frame.stats["iir"] = std::move(iir);
        frame.stats["vpl_count"] = f.set.vpls.size();
        frame.stats["light_paths"] = s.vpls.size();  // one ray from the spot per disc point
    }

    Buffer vpl_buffer(const FrameVpls& f) const {
        std::vector<std::string> names = kVplColumns;
        std::vector<std::vector<float>> columns(names.size(), std::vector<float>(f.set.vpls.size()));
        for (size_t i = 0; i < f.set.vpls.size(); ++i) {
            const Vpl& v = f.set.vpls[i];
            const IirVpl& s = state_->vpls[order_[i]];
            const float row[] = {v.position.x, v.position.y, v.position.z, v.normal.x, v.normal.y, v.normal.z,
                                 v.power.x, v.power.y, v.power.z, float(v.kind), float(v.bounce), float(s.id),
                                 float(f.is_new[i]), float(s.weight), float(s.disc.x), float(s.disc.y)};
            for (size_t c = 0; c < names.size(); ++c) columns[c][i] = row[c];
        }
        Buffer b = Buffer::table("points", std::move(names), std::move(columns));
        b.meta["help"] = kVplHelp;
        return b;
    }

    void add_disc_buffers(Frame& frame) const {
        auto table = [&](const char* name, const char* kind, const std::vector<std::string>& names, Columns cols,
                         const char* help, ordered_json meta = ordered_json::object()) {
            Buffer b = Buffer::table(kind, names, std::move(cols));
            b.meta["help"] = help;
            for (auto& [key, value] : meta.items()) b.meta[key] = std::move(value);
            frame.buffers[name] = std::make_shared<Buffer>(std::move(b));
        };
        const DiscTriangulation t = triangulate(*state_);
        table("disc_points", "points", kDiscPointColumns, disc_point_columns(*state_), kDiscPointHelp,
              {{"states", {"kept", "new", "deleted"}}});
        table("delaunay", "lines", kDelaunayColumns, delaunay_columns(t), kDelaunayHelp);
        table("voronoi", "polygons", kVoronoiColumns, voronoi_columns(t), kVoronoiHelp);
    }

    RenderJob& job_;
    Staged<Bvh> bvh_;
    Staged<MaterialTable> materials_;
    SceneSpot spot_;
    SpotPath path_;
    float diagonal_ = 1.0f;
    IirSettings settings_;
    Staged<IirFrameState> state_;
    Staged<GBuffer> gbuffer_;
    Staged<InterleavedGBuffer> parts_;
    mutable std::vector<uint32_t> order_;  // frame_vpls' VPL i is state_->vpls[order_[i]]
    bool gl_gather_ = true;
};

Schema iir_schema() {
    Schema s = common_schema(3);  // one bounce: the VPLs are the light's first hits
    s.integer("frame", 0, 0, 100000, "index of the frame in the light's path (frames advance from the previous one)")
        .integer("vpls", 256, 1, 65536, "VPL budget: the most VPLs (disc points) alive at once")
        .integer("new_vpls", 8, 1, 65536,
                 "the most VPLs created per frame after the first (only they need new shadow maps)")
        .choice("path", "orbit", {"orbit", "swing", "static"},
                "the spot's path: orbit (circles, axis fixed), swing (tilts its axis), static")
        .number("path_radius", 0.1, 0.0, 10.0, "orbit radius, as a fraction of the scene's bounding-box diagonal")
        .number("path_swing_deg", 45.0, 0.0, 90.0, "swing: the largest tilt of the spot's axis, degrees")
        .number("path_period", 120.0, 1.0, 1e6, "frames per cycle of the path")
        .integer("path_hold", 0, 0, 100000, "from this frame on the light holds still (0: it never stops)")
        .choice("update", "incremental", {"incremental", "regenerate", "regenerate_fixed"},
                "incremental (Laine et al. 2007); regenerate: all VPLs new every frame from a new pattern; "
                "regenerate_fixed: all new every frame from the same pattern (the baselines)")
        .number("replace_ratio", 1.0, 0.0, kInfinity,
                "a moving light trades the worst VPL for the best spot while the spot's empty-circle radius exceeds "
                "this times the worst's shortest Delaunay edge, and the worst is not new (0: spend the per-frame "
                "budget; inf: only invalid VPLs are replaced)");
    add_clamp_params(s);
    add_interleave_params(s, " (gather=shadow_maps)")
        .choice("gather", "shadow_maps", {"shadow_maps", "rays"},
                "shadow_maps: the GL device, a map per VPL kept while the VPL lives (only new VPLs render one); "
                "rays: the CPU's ray-traced gather");
    add_shadow_map_params(s);
    return s;
}

std::vector<BufferSpec> iir_buffers() {
    std::vector<BufferSpec> b = frame_buffer_specs();
    for (BufferSpec& spec : gathered_buffer_specs({"gather=shadow_maps"}))
        if (spec.name != "vpls") b.push_back(std::move(spec));  // iir's VPL table has columns of its own
    b.push_back(shadow_map_spec({"gather=shadow_maps"}));
    b.push_back(BufferSpec::table("vpls", "points", kVplColumns, kVplHelp));
    b.push_back(BufferSpec::table("disc_points", "points", kDiscPointColumns, kDiscPointHelp));
    b.push_back(BufferSpec::table("delaunay", "lines", kDelaunayColumns, kDelaunayHelp));
    b.push_back(BufferSpec::table("voronoi", "polygons", kVoronoiColumns, kVoronoiHelp));
    return b;
}

}  // namespace

Method iir_method() {
    Method m{"iir", "Incremental Instant Radiosity: VPLs reused from frame to frame under a moving spot light",
             "shadow maps", iir_schema(), iir_buffers(), [](RenderJob& job) { return std::make_unique<IirStream>(job); }};
    m.previews = true;  // its only frame is costly: an interactive stream previews it
    return m;
}

}  // namespace ml
