// `rsm`: Reflective Shadow Maps (Dachsbacher & Stamminger 2005) on the GL device — the lecture's
// "Reflective shadow maps": the light's shadow map, whose texels are VPLs. Stages:
//
//   bvh, materials ── rsm (the light's view: position, normal, flux; no camera) ───────┐
//   gbuffer (rasterised first hits; shared with ir-gl) ─────────────────────────────────┴─ gather ── compose
//
// One bounce, no indirect visibility — by design, as the slide says. A camera move re-runs the
// G-buffer and the gather and reuses the RSM.
#include <cmath>

#include "gl/rsm.h"
#include "scene/gltf_loader.h"
#include "methods/shadow_map_stages.h"
#include "methods/vpl_stage.h"
#include "pipeline/method.h"
#include "pipeline/scene_stages.h"

namespace ml {
namespace {

// The buffers' help, for the frames and for the method's declaration.
const char* const kFluxHelp = "reflected flux of each texel, W: the light's power through the texel times the albedo";
const char* const kNormalHelp = "normal of each texel";
const char* const kPositionHelp = "world position of each texel";
const char* const kRecomputedHelp = "1 where screen-space subsampling computed the indirect light anew (the grid's "
                                    "normals or depths disagree with the pixel's), 0 where it interpolated";
const char* const kSamplesHelp = "the sampling pattern: offsets from the pixel's projection in map widths, r_max xi1 "
                                 "(sin 2 pi xi2, cos 2 pi xi2), and their weights (the paper's xi1^2, or xi1)";
const char* const kPixelSamplesHelp = "the RSM samples rsm_pixel used: texel coordinates (row 0 at the top), weight, "
                                      "and the luminance each added (none where the pixel sees no surface)";
const std::vector<std::string> kSampleColumns = {"x", "y", "weight"};
const std::vector<std::string> kPixelSampleColumns = {"u", "v", "weight", "contribution"};

Buffer rsm_layer(const gl::ReflectiveShadowMap& m, const std::vector<float>& data, std::string help) {
    const int n = m.resolution;
    std::vector<float> rgb(size_t(n) * n * 3);
    for (size_t i = 0; i < size_t(n) * n; ++i)
        for (int c = 0; c < 3; ++c) rgb[3 * i + c] = data[4 * i + c];
    Buffer b = Buffer::image(n, n, 3, std::move(rgb));
    b.meta["help"] = std::move(help);
    return b;
}

// The RSM's buffers as a frame shows them: made with the RSM, not with every frame.
struct RsmLayers {
    std::shared_ptr<const Buffer> flux, normal, position;
    size_t bytes() const { return flux->bytes() + normal->bytes() + position->bytes(); }
};

RsmLayers rsm_layers(const gl::ReflectiveShadowMap& m) {
    return {std::make_shared<Buffer>(rsm_layer(m, m.flux, kFluxHelp)),
            std::make_shared<Buffer>(rsm_layer(m, m.normal, kNormalHelp)),
            std::make_shared<Buffer>(rsm_layer(m, m.position, kPositionHelp))};
}

class RsmStream final : public SingleFrameStream {
public:
    explicit RsmStream(RenderJob& job) : job_(job) {}

    Frame render() override {
        RenderJob& job = job_;
        const Params& p = job.params;
        gl_device();  // or a clear error now: no GL device
        const PunctualLight& light = [&]() -> const PunctualLight& {
            try {
                return gl::rsm_light(*job.scene);
            } catch (const std::invalid_argument& e) {
                throw SceneError(std::string("rsm: ") + e.what());
            }
        }();

        const Staged<Bvh> bvh = bvh_stage(job);
        const Staged<MaterialTable> materials = material_stage(job);
        const Staged<gl::ReflectiveShadowMap> rsm =
            job.stages.run<gl::ReflectiveShadowMap>("rsm", {"shadow_map_res"}, {bvh.key, materials.key}, [&](StageLog& log) {
                gl::ReflectiveShadowMap m =
                    gl::make_rsm(*job.scene, bvh.key, *materials, light, log.params.int32("shadow_map_res"));
                log.counts["texels"] = size_t(m.resolution) * m.resolution;
                log.counts["power_fraction"] = m.power_fraction;
                log.bytes = m.bytes();
                return m;
            });
        job.throw_if_cancelled();
        const Staged<RsmLayers> layers = job.stages.run<RsmLayers>("rsm_layers", {}, {rsm.key}, [&](StageLog& log) {
            RsmLayers l = rsm_layers(*rsm);
            log.bytes = l.bytes();
            return l;
        });
        const Staged<gl::RsmPattern> pattern = job.stages.run<gl::RsmPattern>(
            "rsm_pattern", {"vpls", "rsm_rmax", "rsm_weights", "shadow_map_res", "seed"}, {}, [&](StageLog& log) {
                const Params& q = log.params;
                gl::RsmPattern pat = gl::make_rsm_pattern(q.int32("vpls"), float(q.number("rsm_rmax")),
                                                          gl::parse_rsm_weights(q.choice("rsm_weights")),
                                                          q.int32("shadow_map_res"), uint64_t(q.integer("seed")));
                log.bytes = pat.dx.size() * 12;
                return pat;
            });
        const Staged<GBuffer> gbuffer = raster_gbuffer_stage(job, bvh, materials);
        job.throw_if_cancelled();

        const std::optional<ivec2> traced = p.pixel("rsm_pixel");
        std::vector<std::string> reads = {"subsample", "shadow_bias", "rsm_pixel", "width"};
        if (p.int32("subsample") > 1) reads.insert(reads.end(), {"depth_tolerance", "normal_tolerance", "camera"});
        const Staged<gl::RsmImages> images = job.stages.run<gl::RsmImages>(
            "gather", reads, {rsm.key, pattern.key, gbuffer.key}, [&](StageLog& log) {
                const Params& q = log.params;
                gl::RsmGatherSettings s;
                s.subsample = q.int32("subsample");
                s.shadow_bias = float(q.number("shadow_bias"));
                if (s.subsample > 1) {  // the screen-space interpolation's tests
                    s.depth_tolerance = float(q.number("depth_tolerance"));
                    s.normal_tolerance = float(q.number("normal_tolerance"));
                    s.eye = q.camera("camera", job.scene->default_camera()).eye;
                }
                if (const std::optional<ivec2> pixel = q.pixel("rsm_pixel"))
                    s.trace_pixel = pixel->y * q.int32("width") + pixel->x;
                gl::RsmImages im = gl::rsm_gather(*gbuffer, *rsm, *pattern, s, gbuffer.key);
                log.counts["samples"] = im.samples_evaluated;
                log.bytes = im.bytes();
                return im;
            });

        const int w = gbuffer->width, h = gbuffer->height;
        std::vector<float> color(images->direct.size());
        for (size_t i = 0; i < color.size(); ++i) color[i] = images->direct[i] + images->indirect[i];
        Frame frame = Frame::of_image(w, h, std::move(color));
        frame.add_image("direct", 3, images->direct);
        frame.add_image("indirect", 3, images->indirect);
        frame.add_image("rsm_recomputed", 1, images->recomputed, kRecomputedHelp);
        frame.buffers["rsm_flux"] = layers->flux;
        frame.buffers["rsm_normal"] = layers->normal;
        frame.buffers["rsm_position"] = layers->position;
        Buffer samples = Buffer::table("points", kSampleColumns, {pattern->dx, pattern->dy, pattern->weight});
        samples.meta["r_max"] = pattern->r_max;
        samples.meta["scale"] = pattern->scale;
        samples.meta["help"] = kSamplesHelp;
        frame.buffers["rsm_samples"] = std::make_shared<Buffer>(std::move(samples));
        if (traced) {
            const size_t n = images->trace.size() / 4;
            std::vector<std::vector<float>> cols(4, std::vector<float>(n));
            for (size_t i = 0; i < n; ++i)
                for (int c = 0; c < 4; ++c) cols[c][i] = images->trace[4 * i + c];
            Buffer used = Buffer::table("points", kPixelSampleColumns, std::move(cols));
            used.meta["pixel"] = {traced->x, traced->y};
            used.meta["help"] = kPixelSamplesHelp;
            frame.buffers["rsm_pixel_samples"] = std::make_shared<Buffer>(std::move(used));
        }
        add_gbuffer_images(frame, *gbuffer);
        frame.stats["rsm_power_fraction"] = rsm->power_fraction;
        frame.stats["rsm_light"] = light.name;
        // RSM is the view of one light: the scene's other lights (and emissive surfaces) add nothing here
        frame.stats["lights_ignored"] = job.scene->lights.size() - 1 + (job.scene->features.area_lights ? 1 : 0);
        frame.stats["rsm_samples_evaluated"] = images->samples_evaluated;
        frame.stats["vpl_count"] = pattern->dx.size();  // samples per pixel
        size_t recomputed_pixels = 0;
        for (float r : images->recomputed) recomputed_pixels += r > 0.0f;
        frame.stats["recomputed_pixels"] = recomputed_pixels;
        frame.stats["gl"] = gl_device_stats();
        return frame;
    }

private:
    RenderJob& job_;
};

Schema rsm_schema() {
    Schema s = common_schema(3);  // one bounce: camera, x, x_p, light
    s.integer("shadow_map_res", 512, 8, 4096, "texels across the reflective shadow map")
        .integer("vpls", 400, 1, 65536, "RSM samples per pixel, each texel a VPL (the paper: 400)")
        .number("rsm_rmax", 0.3, 0.0, 2.0,
                "the sampling pattern's radius, in map widths (sqrt 2: the whole map, from any pixel)")
        .choice("rsm_weights", "unbiased", {"unbiased", "paper"},
                "sample weights: xi1, the inverse of the pattern's density (unbiased), or the paper's xi1^2 "
                "(biased low where the nearby texels matter most)")
        .integer("subsample", 4, 1, 64,
                 "screen-space subsampling: the indirect light on every n-th pixel, interpolated where normals "
                 "and depths agree, recomputed elsewhere (1: every pixel)")
        .number("depth_tolerance", 0.05, 0.0, 10.0,
                "subsampling: how far off the pixel's tangent plane a grid pixel may lie, relative to the depth")
        .number("normal_tolerance", 0.9, -1.0, 1.0, "subsampling: the least cosine between the normals")
        .number("shadow_bias", 0.005, 0.0, 1.0, "the direct light's shadow test: depth bias relative to the distance")
        .pixel("rsm_pixel", "a pixel whose RSM samples to return (buffer rsm_pixel_samples)");
    return s;
}

std::vector<BufferSpec> rsm_buffers() {
    std::vector<BufferSpec> b = frame_buffer_specs();
    b.push_back(BufferSpec::image("direct", 3, "the direct light of the RSM's light (shadow-mapped)"));
    b.push_back(BufferSpec::image("indirect", 3, "one bounce gathered from the RSM's texels, without visibility"));
    b.push_back(BufferSpec::image("rsm_recomputed", 1, kRecomputedHelp));
    b.push_back(BufferSpec::image("rsm_flux", 3, kFluxHelp));
    b.push_back(BufferSpec::image("rsm_normal", 3, kNormalHelp));
    b.push_back(BufferSpec::image("rsm_position", 3, kPositionHelp));
    b.push_back(BufferSpec::table("rsm_samples", "points", kSampleColumns, kSamplesHelp));
    b.push_back(BufferSpec::table("rsm_pixel_samples", "points", kPixelSampleColumns, kPixelSamplesHelp, {"rsm_pixel"}));
    return b;
}

}  // namespace

Method rsm_method() {
    Method m{"rsm", "Reflective shadow maps: the light's shadow-map texels as VPLs, one bounce, no indirect visibility",
             "none", rsm_schema(), rsm_buffers(), [](RenderJob& job) { return std::make_unique<RsmStream>(job); }};
    m.previews = true;  // its only frame is a gather of every pixel's samples: an interactive stream previews it
    return m;
}

}  // namespace ml
