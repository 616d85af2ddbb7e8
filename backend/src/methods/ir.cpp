// `ir`: Instant Radiosity (Keller 1997) on the CPU with exact, ray-traced visibility; the lecture's
// slides "Instant radiosity" to "IR as a path-sampling technique". Stages:
//
//   bvh, lights, materials ── vpls (light paths; no camera) ───────────┐
//   gbuffer (camera hits) ─────────────────────────────────────────────┴─ gather (clamp) ─┐
//   direct (next-event estimation, unless light VPLs carry it) ──────────────────────────┤
//   bias_compensation (Kollig & Keller; skipped unless asked) ───────────────────────────┴─ compose
//   vsl_radius (vsl: each VPL's k-th nearest neighbour; reads vsl_k and the VPLs) ──> gather
//
// Progressive: the light paths are split into batches that double in size; each batch adds its VPLs
// to the gather, and the direct light and the compensation keep pace, so every frame is an
// estimate of the same image. Moving the camera re-runs gbuffer onward and reuses the VPLs; a new
// `clamp` re-runs only the gather onward. `vsl` spreads the same VPLs over spheres (virtual spherical
// lights, Hasan et al. 2009): their radii are a stage of their own (no camera), the radius scale and
// the samples are the gather's. A sphere's radius follows the density of the VPLs it is drawn
// from, so a progressive VSL frame is the render of its light paths: its radii from those VPLs
// alone, its gather over all of them again (the batches grow four-fold, so the frames before the
// last cost a third of it); the last frame is the single-pass render.
#include <algorithm>
#include <cmath>

#include "core/timing.h"
#include "cpu/bias_compensation.h"
#include "cpu/gather_ceiling.h"
#include "cpu/path_tracer.h"
#include "cpu/vpl_gather.h"
#include "methods/gbuffer_stage.h"
#include "methods/vpl_stage.h"
#include "pipeline/method.h"
#include "pipeline/scene_stages.h"
#include "vpl/vsl_radius.h"

namespace ml {
namespace {

const char* const kMissingHelp =
    "the energy clamping removed: unclamped minus clamped gather of the same VPLs, whose mean is reference minus "
    "clamped (slide \"Effect of clamping\"); vsl: the unclamped VPL gather minus the VSL gather of the same VPLs "
    "(positive where receivers lie within r of a VPL)";
const std::vector<std::string> kDirectReads = {"width", "height", "camera", "spp", "seed", "max_depth"};
const std::vector<std::string> kVslRadiusReads = {"vsl_k"};

uint32_t share(uint32_t total, uint32_t done, uint32_t of) {  // ceil(total * done / of)
    return of == 0 ? total : static_cast<uint32_t>((uint64_t(total) * done + of - 1) / of);
}

class IrStream final : public FrameStream {
public:
    explicit IrStream(RenderJob& job) : job_(job) {
        const Params& p = job.params;
        clamp_mode_ = parse_clamp_mode(p.choice("clamp_mode"));
        const bool compensate = p.boolean("bias_compensation");
        if (compensate && clamp_mode_ == ClampMode::contribution)
            throw ParamError("bias_compensation", "cannot recover clamp_mode=contribution (its loss depends on each "
                                                  "VPL's power, not on the geometry): use brdf, geometry or distance");
        vsl_ = p.boolean("vsl");
        if (vsl_ && clamp_mode_ != ClampMode::none)
            throw ParamError("clamp_mode", "vsl=true spreads the VPLs over spheres instead of clamping them (Hasan et "
                                           "al. 2009): set clamp_mode=none");
        if (compensate && !p.boolean("visibility"))
            throw ParamError("bias_compensation", "recovers the clamped energy of the visible pairs: it needs visibility=true");
        bvh_ = bvh_stage(job);
        lights_ = light_stage(job);
        materials_ = material_stage(job);
        if (lights_->empty()) job.stages.skip("light_sampling", "the scene has no light: the image is black");

        vpls_ = vpl_stage(job, bvh_, lights_, materials_);  // no camera: every view reuses them

        gbuffer_ = ray_gbuffer_stage(job, bvh_, materials_, GBufferSamples::jittered);

        // vsl_radius: per VPL, the distance to its vsl_k-th nearest VPL (no camera, no scale: moving
        // the camera or the radius slider reuses it). Looked up here; computed when a frame needs
        // the spheres of every VPL (full_radii): a progressive render's earlier frames have those of
        // their own VPLs (set_radii), so its first frame does not wait for all of them.
        if (vsl_) {
            if (auto hit = job.stages.cached<std::vector<float>>("vsl_radius", kVslRadiusReads, {vpls_.key}))
                vsl_radius_ = *hit;
            else
                vsl_radius_.key = job.stages.make_key("vsl_radius", kVslRadiusReads, {vpls_.key}, StageProducer::current());
        } else {
            job.stages.skip("vsl_radius", "vsl=false: the VPLs are points");
        }

        const bool budget = p.number("time_budget_s") > 0.0;  // machine-dependent results are not cached
        // direct: next-event estimation at the first non-specular hit, through mirrors.
        if (vpls_->light_vpls) {
            job.stages.skip("direct", "light_vpls: the VPLs on the lights carry the direct light");
        } else {
            direct_inputs_ = {bvh_.key, lights_.key, materials_.key};
            direct_params_ = job.stages.declared("direct", kDirectReads);
            if (!budget)
                if (auto hit = job.stages.cached<Accumulation>("direct", kDirectReads, direct_inputs_)) direct_ = hit->value;
            if (!direct_) {
                PathTracerSettings s;
                s.max_depth = direct_params_.int32("max_depth");
                s.direct_only = true;
                direct_tracer_ = std::make_unique<PathTracer>(*job.scene, *bvh_, *lights_, *materials_, s);
                direct_acc_ = std::make_shared<Accumulation>(job.width(), job.height());
            }
        }

        // gather: the VPLs at every receiver; `clamp` matters only when something is clamped.
        split_ = p.boolean("split_vpls") && gbuffer_->spp > 1 ? gbuffer_->spp : 1;
        gather_reads_ = {"clamp_mode", "max_depth", "visibility", "split_vpls", "vsl"};
        add_clamp_reads(gather_reads_, clamp_mode_);
        if (vsl_) gather_reads_.insert(gather_reads_.end(), {"vsl_radius_scale", "vsl_samples"});
        gather_inputs_ = {bvh_.key, vpls_.key, gbuffer_.key};
        if (vsl_) gather_inputs_.push_back(vsl_radius_.key);
        gather_params_ = job.stages.declared("gather", gather_reads_);
        if (!budget)
            if (auto hit = job.stages.cached<GatherSums>("gather", gather_reads_, gather_inputs_)) gather_ = hit->value;
        if (!gather_) gather_acc_ = std::make_shared<GatherSums>(gbuffer_->receiver_count());
        // the spheres' radii (scale times the k-th neighbour's distance; scale 0 is the VPLs) of every
        // VPL now, unless the frames set their own (a progressive gather: set_radii)
        const bool frames_set_radii = gather_acc_ && (job.progressive || budget);
        if (vsl_ && !frames_set_radii) set_radii(vpls_->light_paths);

        if (!compensate) {
            job.stages.skip("bias_compensation", "bias_compensation=false");
        } else if (clamp_mode_ == ClampMode::none) {
            job.stages.skip("bias_compensation", "clamp_mode=none: nothing is clamped");
        } else {
            bias_reads_ = {"clamp_mode", "bias_samples", "seed", "max_depth", "rr_depth", "split_vpls"};
            add_clamp_reads(bias_reads_, clamp_mode_);
            bias_inputs_ = {bvh_.key, lights_.key, materials_.key, gbuffer_.key};
            bias_params_ = job.stages.declared("bias_compensation", bias_reads_);
            if (!budget)
                if (auto hit = job.stages.cached<BiasSums>("bias_compensation", bias_reads_, bias_inputs_))
                    bias_ = hit->value;
            if (!bias_) bias_acc_ = std::make_shared<BiasSums>(gbuffer_->receiver_count());
        }
    }

    std::optional<Frame> next() override {
        if (done_) return std::nullopt;
        const Params& p = job_.params;
        const uint32_t paths = vpls_->light_paths;
        const double budget = p.number("time_budget_s");
        // Batches only where something is left to compute (cached results come whole).
        const bool incremental = (job_.progressive || budget > 0.0) && (direct_acc_ || gather_acc_ || bias_acc_);
        while (true) {
            // The next batch of light paths: all at once, or growing from the first frame's.
            // (VSLs regather every frame: four-fold)
            const uint32_t growth = vsl_regather() ? 4 : 2;
            const uint32_t end = !incremental ? paths
                                 : paths_done_ == 0 ? first_batch()
                                                    : std::min<uint32_t>(paths, growth * paths_done_);
            run_batch(paths_done_, end);
            paths_done_ = end;
            const bool finished = paths_done_ >= paths || (budget > 0.0 && job_.elapsed_s() >= budget);
            if (finished) {
                done_ = true;
                if (budget == 0.0) store_results();
                if (p.boolean("measure_ray_ceiling")) measure_ceiling();
                return make_frame();
            }
            if (job_.progressive) return make_frame();
        }
    }

private:
    // A progressive VSL gather starts over each frame (IrStream's comment).
    bool vsl_regather() const { return vsl_ && gather_acc_ != nullptr; }

    // The first frame's light paths: at most 16, and no more than about kFirstFramePairs VPL-receiver
    // pairs, some 50 ms of gather with shadow rays on 2 cores (issue 23: a first frame within 150 ms
    // of a camera move, at any size; 16 paths at 256 x 256 were 2.6M pairs, 170 ms). A receiver that
    // shares its pixel's VPLs (split_vpls) takes 1 / split of them; a sphere's pair costs some 2.5
    // a point's (its lobe's integral: 1.7 against 0.7 CPU s at 128 x 128, 1024 VPLs).
    uint32_t first_batch() const {
        constexpr double kFirstFramePairs = 750e3;
        const uint32_t paths = vpls_->light_paths, most = std::min<uint32_t>(paths, 16);
        if (!gather_acc_ || paths == 0) return most;
        const double pairs_per_path =
            double(vpls_->vpls.size()) / paths * double(gbuffer_->receiver_count()) / split_ * (vsl_ ? 2.5 : 1.0);
        return std::clamp<uint32_t>(uint32_t(kFirstFramePairs / std::max(pairs_per_path, 1.0)), 1, most);
    }

    // The spheres of the VPLs of the first `end` light paths: their own k-th neighbours (the stage's,
    // of every VPL, when that is all of them), times the radius scale.
    void set_radii(uint32_t end) {
        const auto scale = static_cast<float>(gather_params_.number("vsl_radius_scale"));
        const std::vector<float>* base = nullptr;
        std::vector<float> prefix;
        if (end >= vpls_->light_paths) {
            full_radii();
            base = &*vsl_radius_;
        } else {
            const auto start = std::chrono::steady_clock::now();
            const size_t count = vpls_->first_of_path(end);
            prefix = vsl_radii(*vpls_, job_.params.int32("vsl_k"), count);
            job_.stages.record("vsl_radius", "ran", ms_since(start), {{"vpls", uint64_t(count)}});
            base = &prefix;
        }
        radius_.resize(base->size());
        for (size_t i = 0; i < radius_.size(); ++i) radius_[i] = scale * (*base)[i];
    }

    // The vsl_radius stage: the radii of every VPL (looked up in the constructor, else run now).
    void full_radii() {
        if (vsl_radius_.value) return;
        vsl_radius_ = job_.stages.run<std::vector<float>>("vsl_radius", kVslRadiusReads, {vpls_.key}, [&](StageLog& log) {
            std::vector<float> r = vsl_radii(*vpls_, log.params.int32("vsl_k"));
            log.counts["vpls"] = r.size();
            log.bytes = r.size() * sizeof(float);
            return r;
        });
    }

    // Each stage computed here reads the parameters it declared (direct_params_, ...) alone.
    void run_batch(uint32_t begin, uint32_t end) {
        const uint32_t paths = vpls_->light_paths;
        if (direct_acc_) {
            const Params& p = direct_params_;
            const auto spp = static_cast<uint32_t>(p.integer("spp"));
            const uint32_t target = std::max<uint32_t>(1, share(spp, end, paths));
            if (target > direct_acc_->samples) {
                const PinholeCamera camera = view_camera(p, *job_.scene);
                const uint32_t count = target - direct_acc_->samples;
                const auto start = std::chrono::steady_clock::now();
                direct_tracer_->render_pass(camera, static_cast<uint64_t>(p.integer("seed")), direct_acc_->samples,
                                            count, p.int32("threads"), *direct_acc_, std::nullopt, 0, nullptr,
                                            job_.cancel.get());
                job_.stages.record("direct", "ran", ms_since(start),
                                   {{"samples", uint64_t(count) * direct_acc_->width * direct_acc_->height}});
            }
        }
        if (gather_acc_) {
            const Params& p = gather_params_;
            GatherSettings s;
            s.clamp = clamp_settings(p);
            s.max_depth = p.int32("max_depth");
            s.threads = p.int32("threads");
            s.visibility = p.boolean("visibility");
            s.split_receivers = split_ > 1;
            if (vsl_) {
                s.vsl_radius = &radius_;
                s.vsl_samples = p.int32("vsl_samples");
            }
            if (vsl_regather()) {  // the spheres of this frame's VPLs, and the gather over all of them
                set_radii(end);
                if (begin > 0) {
                    *gather_acc_ = GatherSums(gbuffer_->receiver_count());
                    gather_ms_ = 0.0;
                    begin = 0;
                }
            }
            const size_t a = vpls_->first_of_path(begin), b = vpls_->first_of_path(end);
            const uint64_t pairs = gather_acc_->pairs, rays = gather_acc_->rays;
            const auto start = std::chrono::steady_clock::now();
            gather(*gbuffer_, *vpls_, a, b, *bvh_, s, *gather_acc_, job_.cancel.get());
            const double ms = ms_since(start);
            gather_ms_ += ms;
            job_.stages.record("gather", "ran", ms,
                               {{"vpls", uint64_t(b - a)}, {"pairs", gather_acc_->pairs - pairs},
                                {"rays", gather_acc_->rays - rays}});
        }
        if (bias_acc_) {
            const Params& p = bias_params_;
            // split: the pixel's receivers share its samples as they share the VPLs
            const auto samples = share(static_cast<uint32_t>(p.integer("bias_samples")), 1, split_);
            const uint32_t target = share(samples, end, paths);
            if (target > bias_acc_->samples) {
                BiasCompensationSettings s;
                s.clamp = clamp_settings(p);
                s.seed = static_cast<uint64_t>(p.integer("seed"));
                s.max_depth = p.int32("max_depth");
                s.rr_depth = p.int32("rr_depth");
                s.threads = p.int32("threads");
                const uint64_t rays = bias_acc_->rays, traced = bias_acc_->paths;
                const auto start = std::chrono::steady_clock::now();
                compensate_bias(*job_.scene, *bvh_, *lights_, *materials_, *gbuffer_, s, target - bias_acc_->samples,
                                *bias_acc_, job_.cancel.get());
                job_.stages.record("bias_compensation", "ran", ms_since(start),
                                   {{"rays", bias_acc_->rays - rays}, {"paths", bias_acc_->paths - traced}});
            }
        }
    }

    // From a stage's declared parameters: c only where something is clamped (then it is declared).
    ClampSettings clamp_settings(const Params& declared) const {
        ClampSettings c;
        c.mode = clamp_mode_;
        c.c = clamp_constant(declared, c.mode, *job_.scene);
        // contribution clamping bounds what one VPL adds to the final image (all light paths).
        c.contribution_scale = vpls_->light_paths > 0 ? 1.0f / float(vpls_->light_paths) : 0.0f;
        return c;
    }

    void store_results() {
        if (direct_acc_) {
            direct_ = direct_acc_;
            job_.stages.store<Accumulation>("direct", kDirectReads, direct_inputs_, direct_, direct_->color.size() * 32);
        }
        if (gather_acc_) {
            gather_ = gather_acc_;
            job_.stages.store<GatherSums>("gather", gather_reads_, gather_inputs_, gather_, gather_->bytes());
        }
        if (bias_acc_) {
            bias_ = bias_acc_;
            job_.stages.store<BiasSums>("bias_compensation", bias_reads_, bias_inputs_, bias_, bias_->bytes());
        }
    }

    void measure_ceiling() {
        GatherSettings s;
        s.clamp = clamp_settings(job_.params);
        s.max_depth = job_.params.int32("max_depth");
        s.threads = job_.params.int32("threads");
        const GatherCeiling c = measure_gather_ceiling(*gbuffer_, *vpls_, 0, vpls_->vpls.size(), *bvh_, s, 4u << 20, 5);
        auto ratio = [](double a, double b) { return b > 0.0 ? a / b : 0.0; };
        ceiling_ = ordered_json{{"rays", c.rays},
                                {"vpls", c.vpls},
                                {"threads", c.threads},
                                {"gather_rays_per_s", c.gather_rays_per_s},
                                {"stream_rays_per_s", c.stream_rays_per_s},
                                {"single_rays_per_s", c.single_rays_per_s},
                                {"gather_over_stream", ratio(c.gather_rays_per_s, c.stream_rays_per_s)},
                                {"gather_over_single", ratio(c.gather_rays_per_s, c.single_rays_per_s)},
                                {"gather_rays_per_cpu_s", c.gather_rays_per_cpu_s},
                                {"stream_rays_per_cpu_s", c.stream_rays_per_cpu_s},
                                {"single_rays_per_cpu_s", c.single_rays_per_cpu_s},
                                {"gather_over_stream_cpu", ratio(c.gather_rays_per_cpu_s, c.stream_rays_per_cpu_s)},
                                {"gather_over_single_cpu", ratio(c.gather_rays_per_cpu_s, c.single_rays_per_cpu_s)}};
    }

    Frame make_frame() const {
        const GBuffer& g = *gbuffer_;
        const int w = g.width, h = g.height;
        const size_t pixels = size_t(w) * h;
        const GatherSums& sums = gather_ ? *gather_ : *gather_acc_;
        const uint32_t paths = gather_ ? vpls_->light_paths : paths_done_;
        const double inv_paths = paths > 0 ? double(split_) / paths : 0.0;  // a split receiver's VPLs weigh spp
        const BiasSums* bias = bias_ ? bias_.get() : bias_acc_.get();
        const double inv_bias = bias && bias->samples > 0 ? 1.0 / bias->samples : 0.0;

        std::vector<float> direct(pixels * 3, 0.0f), indirect(pixels * 3, 0.0f), missing(pixels * 3, 0.0f);
        std::vector<float> color(pixels * 3);
        if (!vpls_->light_vpls) {
            const Accumulation& acc = direct_ ? *direct_ : *direct_acc_;
            direct = acc.mean(acc.color);
        }
        for (size_t px = 0; px < pixels; ++px) {
            double d[3] = {0, 0, 0}, ind[3] = {0, 0, 0}, miss[3] = {0, 0, 0};
            for (int s = 0; s < g.spp; ++s) {
                const size_t ri = px * g.spp + s;
                const Receiver& r = g.receivers[ri];
                if (r.segments == 0) continue;
                for (int c = 0; c < 3; ++c) {
                    const double wgt = r.weight[c];
                    d[c] += wgt * sums.direct[3 * ri + c] * inv_paths;
                    ind[c] += wgt * sums.clamped[3 * ri + c] * inv_paths;
                    miss[c] += wgt * sums.missing[3 * ri + c] * inv_paths;
                    if (bias) ind[c] += wgt * bias->sum[3 * ri + c] * inv_bias;
                }
            }
            for (int c = 0; c < 3; ++c) {
                const size_t i = 3 * px + c;
                if (vpls_->light_vpls) direct[i] = g.emitted[i] + static_cast<float>(d[c]);
                indirect[i] = static_cast<float>(ind[c]);
                missing[i] = static_cast<float>(miss[c]);
                color[i] = direct[i] + indirect[i];
            }
        }
        Frame frame = Frame::of_image(w, h, std::move(color));
        frame.add_image("direct", 3, std::move(direct));
        frame.add_image("indirect", 3, std::move(indirect));
        frame.add_image("missing_energy", 3, std::move(missing), kMissingHelp);
        add_gbuffer_images(frame, g);
        const size_t used = gather_ ? vpls_->vpls.size() : vpls_->first_of_path(paths_done_);
        Buffer points = vpl_points_buffer(*vpls_, used, paths);
        std::vector<float> radius(used, 0.0f);  // 0: a point (vsl=false)
        if (vsl_) std::copy(radius_.begin(), radius_.begin() + used, radius.begin());
        points.column_names.push_back("radius");
        points.columns.push_back(std::move(radius));
        frame.buffers["vpls"] = std::make_shared<Buffer>(std::move(points));

        frame.stats["vpl_count"] = vpls_->vpls.size();
        frame.stats["light_paths"] = vpls_->light_paths;
        frame.stats["vpls_used"] = used;
        frame.stats["light_paths_used"] = paths;
        if (!vpls_->light_vpls) frame.stats["spp"] = (direct_ ? *direct_ : *direct_acc_).samples;
        if (bias) frame.stats["bias_samples"] = bias->samples;
        frame.stats["gather_pairs"] = sums.pairs;
        frame.stats["gather_rays"] = sums.rays;
        if (gather_ms_ > 0.0) frame.stats["gather_rays_per_s"] = double(sums.rays) / (gather_ms_ * 1e-3);
        if (!ceiling_.is_null()) frame.stats["ray_ceiling"] = ceiling_;
        return frame;
    }

    RenderJob& job_;
    ClampMode clamp_mode_ = ClampMode::none;
    bool vsl_ = false;
    Staged<std::vector<float>> vsl_radius_;  // unscaled: the k-th neighbour's distance
    std::vector<float> radius_;              // the gather's: times vsl_radius_scale
    int split_ = 1;  // split_vpls: the receivers per pixel that share the VPLs (1: each takes them all)
    Staged<Bvh> bvh_;
    Staged<LightSampler> lights_;
    Staged<MaterialTable> materials_;
    Staged<VplSet> vpls_;
    Staged<GBuffer> gbuffer_;

    std::vector<StageKey> direct_inputs_;
    Params direct_params_;
    std::shared_ptr<const Accumulation> direct_;
    std::unique_ptr<PathTracer> direct_tracer_;
    std::shared_ptr<Accumulation> direct_acc_;

    std::vector<std::string> gather_reads_;
    std::vector<StageKey> gather_inputs_;
    Params gather_params_;
    std::shared_ptr<const GatherSums> gather_;
    std::shared_ptr<GatherSums> gather_acc_;
    double gather_ms_ = 0.0;

    std::vector<std::string> bias_reads_;
    std::vector<StageKey> bias_inputs_;
    Params bias_params_;
    std::shared_ptr<const BiasSums> bias_;
    std::shared_ptr<BiasSums> bias_acc_;

    ordered_json ceiling_;
    uint32_t paths_done_ = 0;
    bool done_ = false;
};

Schema ir_schema() {
    Schema s = common_schema(8);
    add_clamp_params(add_vpl_params(s, 1024, false))
        .boolean("bias_compensation", false,
                 "recover the clamped energy by path tracing the residual (Kollig & Keller 2004)")
        .integer("bias_samples", 16, 1, 4096, "bias compensation: gather rays per camera sample")
        .integer("spp", 16, 1, 1 << 16, "samples per pixel of the direct light (next-event estimation)")
        .boolean("visibility", true,
                 "V in the gather: false sets V = 1, every VPL lights every receiver facing it (the slide's "
                 "switchable terms; the reference of rsm, which has no indirect visibility)")
        .integer("gather_spp", 1, 1, 256, "camera samples per pixel of the VPL gather (1: the pixel centre)")
        .boolean("split_vpls", false,
                 "gather_spp > 1: the pixel's receivers share the VPLs, receiver s taking the light paths p = s "
                 "(mod gather_spp), and the bias compensation's samples likewise (bias_samples per pixel): "
                 "the cost of one receiver per pixel, antialiased")
        .boolean("vsl", false,
                 "virtual spherical lights (Hasan et al. 2009): each VPL spread over a sphere, integrated over the "
                 "cone it subtends (no spikes, no clamp: needs clamp_mode=none)")
        // The paper's radius (k = 10, scale 1). The spheres lose light where they meet another
        // surface (the part behind a receiving surface is not seen), about in proportion to r, so as
        // 1 / sqrt(VPLs): measured (tests/bench/vsl_energy.py) 6%, 2.6%, 1.3% of the image at 64, 256,
        // 1024 VPLs on cornell-glossy; neither the normalisation nor the inside of the spheres loses it.
        // A smaller scale loses less and brings the spikes back: the largest excess of the no-spike
        // test (tests/python/test_vsl.py, bound 2.5 means) at seeds 12-14 is 1.0-1.8 at scale 1,
        // 1.7-2.9 at 0.5, 2.4-4.0 at 0.35; and at equal time the paper's radius has the lower
        // relMSE (tests/bench/vsl.py --vsl 'vsl_radius_scale=0.7;vsl_radius_scale=0.5').
        .integer("vsl_k", 10, 1, 1000, "vsl: a sphere's radius is the distance to its VPL's k-th nearest VPL")
        .number("vsl_radius_scale", 1.0, 0.0, 100.0, "vsl: a global scale of the radii (0: points, the VPL image)")
        .integer("vsl_samples", 4, 1, 256,
                 "vsl: directions over a sphere's cone per pair (stratified; shared with the receiver's and a glossy "
                 "VPL's lobe where they are narrow against the cone, balance heuristic; fewer where the cone is "
                 "narrow against every lobe); the diffuse product is exact where the cone clears both surfaces")
        .number("time_budget_s", 0.0, 0.0, 3600.0, "stop after the VPL batch that passes this many seconds (0 = all)")
        .boolean("measure_ray_ceiling", false,
                 "benchmark: time the gather against bare Embree occlusion loops over its own rays (stats ray_ceiling)");
    return s;
}

std::vector<BufferSpec> ir_buffers() {
    std::vector<BufferSpec> b = frame_buffer_specs();
    b.push_back(BufferSpec::image("direct", 3, "the direct light (with what the camera sees of the emitters)"));
    b.push_back(BufferSpec::image("indirect", 3, "the indirect light the VPLs carry, clamped (and compensated)"));
    b.push_back(BufferSpec::image("missing_energy", 3, kMissingHelp));
    BufferSpec points = vpl_points_spec();
    points.columns.push_back("radius");
    points.help += "; radius: the VSL's sphere (vsl; 0: a point)";
    b.push_back(std::move(points));
    return b;
}

}  // namespace

Method ir_method() {
    return {"ir", "Instant Radiosity: VPL tracing and a ray-traced VPL gather, clamping, bias compensation", "rays",
            ir_schema(), ir_buffers(), [](RenderJob& job) { return std::make_unique<IrStream>(job); },
            MemoryModel{"gather_spp"}};  // gather_spp receivers a pixel
}

}  // namespace ml
