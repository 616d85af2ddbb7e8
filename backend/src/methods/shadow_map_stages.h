#pragma once
// The GL stages the shadow-map methods share (ir-gl, iir, ism): the device, the rasterised
// G-buffer, the VPLs' shadow maps, and the filter after interleaved sampling; with their parameters.
#include <memory>

#include "cpu/path_tracer.h"
#include "cpu/receiver_direct.h"
#include "vpl/vpl.h"
#include "lights/light_sampler.h"
#include "methods/vpl_stage.h"
#include "cpu/vpl_gather.h"
#include "gl/deferred_gather.h"
#include "gl/device.h"
#include "gl/shadow_maps.h"
#include "pipeline/frame.h"
#include "pipeline/method.h"
#include "rt/bvh.h"
#include "scene/surface_point.h"

namespace ml {

// The GL device, or gl::Unavailable saying why there is none (the CPU methods do not need it).
const gl::Device& gl_device();
// What a GL method's frame says of the device that rendered it (stats "gl"): platform, renderer,
// vendor, and whether it is a software rasteriser (the stage panel says so beside the timings).
ordered_json gl_device_stats();

// shadow_map (hemicube | paraboloid), shadow_map_res, shadow_bias.
Schema& add_shadow_map_params(Schema& schema);
// What a shadow-map stage reads of them: paraboloid_tessellation only for paraboloid maps.
std::vector<std::string> shadow_map_reads(const Params& params);
// interleave, filter, depth_tolerance, normal_tolerance, for every method that interleaves (`filter_applies`:
// when the filter's tolerances apply, added to their help, e.g. " (gather=shadow_maps)"). rsm's
// subsampling has tolerances of its own: a test against the pixel's tangent plane, not the filter's.
Schema& add_interleave_params(Schema& schema, const std::string& filter_applies = "");

struct VplShadowMaps {
    gl::VplCasters casters;
    gl::ShadowMapAtlas atlas;
    std::shared_ptr<const Buffer> image;  // the `shadow_maps` atlas buffer (row 0 at the top)
};
// Reads shadow_map and shadow_map_res: a camera move or a new clamp reuses it. A map already rendered
// for the same caster (a VPL at the same point, facing the same way) is reused, not rendered again:
// counts maps_rendered / maps_reused, and vpl_maps_* for the VPLs' (bounce >= 1) apart from the lights'.
Staged<VplShadowMaps> vpl_shadow_map_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<VplSet>& vpls);

// A preview's share of GL time for the maps it lacks: it answers within ~150 ms (issue 23) with its
// G-buffer, gather and transfer too.
inline constexpr double kPreviewMapMs = 50.0;

// How many times faster than llvmpipe on 2 cores (where the cost models below were measured) this
// GL device draws: 1 on a software rasteriser, 30 on a GPU (a guess: none was measured).
double device_speedup();

// About what one render into a map costs on the device (a model): a fixed part, the triangles (each
// is set up for every render) and the texels. Measured on llvmpipe, 2 cores: a hemicube face of the
// Cornell box (32 triangles) takes 0.22 ms at 128^2 texels and 0.73 ms at 256^2, one of the
// cathedral (124k triangles) 3.4 ms at 128^2; a tessellated paraboloid some 4.5x.
double map_render_ms(const Scene& scene, int resolution, bool tessellated);

// How many of the set's first VPLs a preview gathers (Method::preview_vpls): every one when their
// maps are kept; otherwise those before the first whose maps, not kept, would cost more than a
// preview's share of GL time (vpl_shadow_map_stage renders each, and keeps it for the full frame),
// at map_render_ms scaled by how fast this device last rendered this scene's maps.
long long preview_vpl_count(RenderJob& job, const Staged<Bvh>& bvh, const Staged<VplSet>& vpls);

// A w x h map of distances in GL order (row 0 at the bottom) as an image buffer of `kind`, row 0 at
// the top, with "no surface" (FLT_MAX) shown as 0.
Buffer distance_image(const std::vector<float>& gl_order, int w, int h, const char* kind, std::string help);

// The atlas as an image buffer with its layout in meta (tiles, projections); `shown`: its pixels when
// made already (assemble_atlas), else they are made from the atlas's distances.
std::shared_ptr<const Buffer> shadow_map_image(const gl::ShadowMapAtlas& atlas, std::vector<float> shown = {});
BufferSpec shadow_map_spec(std::vector<std::string> when = {});

// The camera's receivers from rasterised first hits (one per pixel, at its centre), continued
// through mirrors by rays: reads width, height, camera, max_depth.
Staged<GBuffer> raster_gbuffer_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<MaterialTable>& materials);

// The direct light by next-event estimation at the G-buffer's receivers, with ray-traced
// visibility (cpu/receiver_direct.h: one shadow ray a sample; the paper's classic shadow map, exact):
// reads spp, seed, max_depth.
Staged<ReceiverDirect> direct_light_stage(RenderJob& job, const Staged<Bvh>& bvh, const Staged<LightSampler>& lights,
                                          const Staged<GBuffer>& gbuffer);

// The deferred gather of `vpls` through their shadow maps (`maps_key` identifies `atlas`): reads
// clamp_mode, clamp (when something is clamped), max_depth, interleave, shadow_bias.
Staged<gl::GatherImages> deferred_gather_stage(RenderJob& job, const Staged<VplSet>& vpls, StageKey maps_key,
                                               const gl::VplCasters& casters, const gl::ShadowMapAtlas& atlas,
                                               const Staged<GBuffer>& gbuffer);

// The filter after interleaved sampling: reads filter, interleave and the tolerances.
Staged<gl::GatherImages> filter_stage(RenderJob& job, const Staged<GBuffer>& gbuffer,
                                      const Staged<gl::GatherImages>& gathered);

}  // namespace ml
