#pragma once
// The camera's first hits by rasterisation (a visibility buffer): per pixel, the triangle and its
// barycentrics, with exactly PinholeCamera's projection and pixel centres, so that a G-buffer made
// from them (cpu/vpl_gather.h: make_gbuffer) matches the ray-traced one pixel by pixel.
#include <cstdint>
#include <vector>

#include "rt/bvh.h"
#include "scene/pinhole_camera.h"
#include "scene/scene.h"

namespace ml::gl {

// Row 0 at the top, like every image of the project. Pixels that see nothing have no triangle.
std::vector<Hit> raster_first_hits(const Scene& scene, uint64_t scene_key, const PinholeCamera& camera);

}  // namespace ml::gl
