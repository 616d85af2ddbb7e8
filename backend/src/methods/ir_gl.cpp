// `ir-gl`: Instant Radiosity with shadow-map visibility on the GL device (headless EGL; llvmpipe
// here, the vendor's driver on a GPU) — the lecture's "Digression: Shadow Mapping" and
// "Interleaved Sampling". Stages:
//
//   bvh, lights, materials ── vpls (shared with ir: the same parameters give the same VPLs) ──┐
//                             shadow_maps (one per VPL; one per punctual or directional light) ─┤
//   gbuffer (rasterised first hits, then the CPU's own surface and material evaluation) ────────┴─ gather ─ filter ─┐
//   direct (next-event estimation at the gbuffer's receivers, ray-traced; only when light_vpls = false) ──────────┴─ compose
//
// A camera move re-runs gbuffer onward and reuses the VPLs and their shadow maps; a new `clamp`
// re-runs the gather onward; a new `filter` only the filter.
#include <cmath>

#include "cpu/vpl_gather.h"
#include "gl/deferred_gather.h"
#include "gl/device.h"
#include "gl/raster_hits.h"
#include "gl/shadow_maps.h"
#include "methods/gathered_frame.h"
#include "methods/shadow_map_stages.h"
#include "methods/vpl_stage.h"
#include "pipeline/method.h"
#include "pipeline/scene_stages.h"

namespace ml {
namespace {

class IrGlStream final : public SingleFrameStream {
public:
    explicit IrGlStream(RenderJob& job) : job_(job) {}

    Frame render() override {
        RenderJob& job = job_;
        gl_device();  // or a clear error now: no GL device

        const Staged<Bvh> bvh = bvh_stage(job);
        const Staged<LightSampler> lights = light_stage(job);
        const Staged<MaterialTable> materials = material_stage(job);
        if (lights->empty()) job.stages.skip("light_sampling", "the scene has no light: the image is black");
        const Staged<VplSet> vpls = vpl_stage(job, bvh, lights, materials);
        job.throw_if_cancelled();
        const Staged<VplShadowMaps> maps = vpl_shadow_map_stage(job, bvh, vpls);
        job.throw_if_cancelled();
        const Staged<GBuffer> gbuffer = raster_gbuffer_stage(job, bvh, materials);
        job.throw_if_cancelled();

        const Staged<gl::GatherImages> gathered =
            deferred_gather_stage(job, vpls, maps.key, maps->casters, maps->atlas, gbuffer);
        const Staged<gl::GatherImages> filtered = filter_stage(job, gbuffer, gathered);
        job.throw_if_cancelled();

        std::shared_ptr<const ReceiverDirect> direct;
        if (vpls->light_vpls) {
            job.stages.skip("direct", "light_vpls: the VPLs on the lights carry the direct light");
        } else {
            direct = direct_light_stage(job, bvh, lights, gbuffer).value;
        }

        Frame frame = compose_gathered(*gbuffer, *vpls, *gathered, *filtered, direct.get());
        frame.buffers["shadow_maps"] = maps->image;
        frame.stats["shadow_maps"] = maps->atlas.casters.size();
        frame.stats["shadow_map_renders"] = maps->atlas.renders;
        frame.stats["gl"] = gl_device_stats();
        return frame;
    }

private:
    RenderJob& job_;
};

Schema ir_gl_schema() {
    Schema s = common_schema(8);
    add_vpl_params(s, 256, true);
    add_shadow_map_params(s);
    add_interleave_params(s);
    add_clamp_params(s)
        .integer("spp", 16, 1, 1 << 16,
                 "light_vpls = false: light samples per pixel of the direct light (next-event estimation at the "
                 "G-buffer's receivers, ray-traced shadows)");
    return s;
}

std::vector<BufferSpec> ir_gl_buffers() {
    std::vector<BufferSpec> b = frame_buffer_specs();
    for (BufferSpec& spec : gathered_buffer_specs()) b.push_back(std::move(spec));
    b.push_back(shadow_map_spec());
    return b;
}

}  // namespace

Method ir_gl_method() {
    Method m{"ir-gl",
             "Instant Radiosity on the GL device: VPL shadow maps (hemicube or paraboloid), a deferred gather, "
             "interleaved sampling and the geometry-aware filter",
             "shadow maps", ir_gl_schema(), ir_gl_buffers(), [](RenderJob& job) { return std::make_unique<IrGlStream>(job); }};
    m.previews = true;  // its only frame is costly: an interactive stream previews it
    // A new shadow_map, shadow_map_res or more vpls costs maps, whatever the preview's pixels: its
    // preview gathers the VPLs whose maps it can afford, and the full frame reuses those maps.
    m.preview_vpls = [](RenderJob& job) {
        const Staged<Bvh> bvh = bvh_stage(job);
        return preview_vpl_count(job, bvh, vpl_stage(job, bvh, light_stage(job), material_stage(job)));
    };
    return m;
}

}  // namespace ml
